"""mrdesign: magnetorheological damper design, from the piston drawing to the vibration it removes.

Stages (each a sub-package or module with no I/O in its numerics):

- :mod:`mrdesign.materials`  B-H curves, MR-fluid yield stress and viscosity
- :mod:`mrdesign.magnetics.geometry`   parametric piston geometry and its gmsh model
- :mod:`mrdesign.magnetics`  axisymmetric nonlinear magnetostatics (scikit-fem) and post-processing
"""

__version__ = "0.2.0"
