"""Exceptions raised by mrdesign.

Every error about user input names the file (when there is one), the field and the allowed range, so
that the command line can print it as is and exit with a non-zero code.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any


class MrDesignError(Exception):
    """Base class of all errors mrdesign raises on purpose."""

    def __reduce__(self) -> tuple[Any, ...]:
        # raised in a worker process (a comparison's case, a sweep point), it reaches the parent whole: pickle
        # would rebuild it by calling the constructor with the formatted message alone, which fails or loses fields
        return (_restore, (type(self), self.args, dict(self.__dict__)))


def _restore(cls: type[MrDesignError], args: tuple[Any, ...], state: dict[str, Any]) -> MrDesignError:
    error = cls.__new__(cls, *args)
    error.args = args
    error.__dict__.update(state)
    return error


class InputError(MrDesignError, ValueError):
    """Invalid user input: a geometry file, a material curve, a command-line value.

    Parameters
    ----------
    message : str
        What is wrong and what is allowed.
    source : str, optional
        The file (or ``"command line"``) the value came from.
    field : str, optional
        The name of the offending field, e.g. ``"piston.gap"`` or ``"row 7"``.

    Attributes
    ----------
    problems : list of (str or None, str)
        Every (field, message) of the file when several were found at once (`mrdesign.schema`);
        ``[(field, message)]`` otherwise.
    """

    def __init__(self, message: str, source: str | None = None, field: str | None = None):
        self.message = message
        self.source = source
        self.field = field
        self.problems: list[tuple[str | None, str]] = [(field, message)]
        where = ": ".join(str(p) for p in (source, field) if p)
        super().__init__(f"{where}: {message}" if where else message)


class ConvergenceError(MrDesignError, RuntimeError):
    """A nonlinear solver did not converge.

    Parameters
    ----------
    message : str
        Summary of the failure.
    history : list of float
        The relative residual norm after each iteration, so the failure can be diagnosed.
    """

    def __init__(self, message: str, history: Iterable[float]):
        self.history = list(history)
        trail = ", ".join(f"{r:.3e}" for r in self.history)
        super().__init__(f"{message}; relative residual history: [{trail}]")


class NewtonDivergenceError(ConvergenceError):
    """Newton's method of a field solve (magnetostatic or one transient step) did not converge; ``history``
    holds its relative residuals."""


class FitConvergenceError(ConvergenceError):
    """A least-squares stage of the Bouc–Wen identification did not converge; ``history`` holds its last
    costs (weighted sums of squared NRMSE)."""
