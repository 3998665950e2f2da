"""ratmotion: collision-aware motion design with rational B-spline (NURBS) motions.

The layers, each importing only those before it:

* ``ratmotion.errors``: the exception hierarchy (every error is a ``RatmotionError``, a
  ``ValueError``);
* ``ratmotion.motions``: the mathematics (rational B-spline motions, interpolation);
* ``ratmotion.geometry``: bodies and obstacles, certified collision checks, swept areas and
  volumes;
* ``ratmotion.planning``: scene files, the OMPL keyframe search, one-scene tasks, batch runs;
* ``ratmotion.pictures``: pictures (matplotlib, Agg backend);
* ``ratmotion.cli``: the ``ratmotion`` command line.
"""

__all__ = ["__version__"]

__version__ = "0.1.0"
