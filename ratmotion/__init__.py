"""ratmotion: collision-aware motion design with rational B-spline (NURBS) motions.

The subpackages are ``ratmotion.motions`` (mathematics), ``ratmotion.geometry`` (bodies,
certified collision checks, swept areas and volumes) and ``ratmotion.planning`` (scene files,
OMPL keyframe search, command line, pictures).  Imports point one way:
motions <- geometry <- planning.
"""

__all__ = ["__version__"]

__version__ = "0.1.0"
