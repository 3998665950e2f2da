"""``ratmotion.planning``: scene files, the OMPL keyframe search, one-scene tasks and batch runs.

* :mod:`~ratmotion.planning.scene`: the scene file format (``load_scene``, ``parse_scene``,
  ``dump_scene``), its conversion to geometry (``scene_geometry``) and importers (OMPL.app).
* :mod:`~ratmotion.planning.planner`: the keyframe search (``PlanProblem``, ``plan_problem``,
  ``plan_scene``), its OMPL adapter, validity checkers and time scaling (``time_scale``).
* :mod:`~ratmotion.planning.tasks`: what runs on one scene (``check_scene``, ``sweep_scene``).
* :mod:`~ratmotion.planning.batch`: one task over many scenes (process pool or Dask), rows and
  reports.
* :mod:`~ratmotion.planning.spaces`: the planar and the spatial case, chosen once.

The command line (:mod:`ratmotion.cli`) and the pictures (:mod:`ratmotion.pictures`) sit on
top of this package; it imports neither.  The names below are exported lazily (PEP 562):
``from ratmotion.planning import PlanProblem`` imports the keyframe search, not the rest.

Imports :mod:`ratmotion.geometry` and :mod:`ratmotion.motions`, never the other way round.
"""

from __future__ import annotations

from ratmotion._lazy import lazy_exports

#: Where each public name lives (module of this package -> names); imported on first use.
_MODULES = {
    "scene.loader": ("load_scene", "parse_scene", "dump_scene"),
    "scene.convert": ("scene_geometry",),
    "planner.keyframes": ("PlanProblem", "PlanResult", "plan_problem", "plan_scene"),
    "planner.timing": ("time_scale",),
    "planner.motion_validator": ("CertifiedMotionValidator", "CertifiedStateValidityChecker",
                                 "certified_setup", "setup_certified", "scene_state_space"),
    "tasks.results": ("check_scene", "sweep_scene"),
    "spaces": ("space_of", "PLANAR", "SPATIAL", "CheckOptions"),
    "batch.runner": ("run_batch",),
}
_WHERE = {name: f"{__name__}.{module}" for module, names in _MODULES.items() for name in names}

__all__ = list(_WHERE)

__getattr__, __dir__ = lazy_exports(__name__, _WHERE)
