"""Pure maths of the joint return distribution: the categorical grid and the projection onto it."""
from .projection import axis_kernel, clipped_mass, project, project_points, project_scatter
from .support import MAX_ABS_VALUE, MAX_ATOMS, Support, SupportError

__all__ = ["MAX_ABS_VALUE", "MAX_ATOMS", "Support", "SupportError", "axis_kernel", "clipped_mass", "project", "project_points",
           "project_scatter"]
