"""Axisymmetric magnetostatics: the nonlinear A_φ solver and the piston-level analysis built on it."""

from .solver import FieldSolution, NewtonReport, Solver

__all__ = ["FieldSolution", "NewtonReport", "Solver"]
