"""Materials: B-H curves as monotone reluctivities, linear materials, MR fluids, and the shipped library."""

from .bh import MU0, BHCurve, LinearMaterial, read_bh_table, validate_bh_points
from .library import conductivity, magnetic, material, names
from .mrfluid import MRFluid

__all__ = [
    "MU0",
    "BHCurve",
    "LinearMaterial",
    "MRFluid",
    "conductivity",
    "magnetic",
    "material",
    "names",
    "read_bh_table",
    "validate_bh_points",
]
