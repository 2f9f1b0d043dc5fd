"""mrdesign: magnetorheological damper design, from the piston drawing to the vibration it removes.

The scripting API (`mrdesign.api`) is importable from here: ``import mrdesign as md`` then
``md.solve_field(...)``, ``md.force_velocity_map(...)``, ``md.fit_bouc_wen(...)``, ``md.simulate_machine(...)``,
``md.compare(...)``. It is loaded on first use, so that ``import mrdesign`` (and the command line's start)
stays light.

The stages, in data-flow order (a stage imports only from earlier ones):

- `mrdesign.materials`   B-H curves, MR-fluid yield stress and viscosity, conductivities
- `mrdesign.magnetics`   the FEM stage: pistons (parametric and CAD), meshing, nonlinear and transient
  axisymmetric magnetics, post-processing
- `mrdesign.gapfield`    the FEM → damper interface: yield stress of the gap against coil current
- `mrdesign.damper`      gap flow, hydraulics, electrics, force–velocity maps, virtual tests, Bouc–Wen model
- `mrdesign.fit`         identification of the Bouc–Wen parameters from tests
- `mrdesign.machine`     the compiled washing-machine multibody model
- `mrdesign.control`     semi-active controllers, comparison and tuning
- `mrdesign.pipeline`    declared runs of the chain, sweeps and optimisation on Dask
"""

__version__ = "0.2.0"

_API = (
    "BoucWenParameters",
    "Comparison",
    "DamperDesign",
    "DamperMap",
    "FieldSweep",
    "FitOptions",
    "FitResult",
    "FittedDamper",
    "ForceStep",
    "MachineConfig",
    "MachineRun",
    "PistonFieldResult",
    "compare",
    "fit_bouc_wen",
    "fit_design",
    "force_velocity_map",
    "load_design",
    "load_machine",
    "read_tests",
    "run_pipeline",
    "simulate_machine",
    "solve_field",
    "step_response",
    "sweep_field",
    "virtual_tests",
)

__all__ = ["__version__", *_API]


def __getattr__(name):
    if name in _API:
        from . import api

        return getattr(api, name)
    raise AttributeError(f"module 'mrdesign' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
