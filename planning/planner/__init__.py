"""``ratmotion.planning.planner``: the keyframe search and the timing of its motions.

* :mod:`~ratmotion.planning.planner.keyframes`: ``PlanProblem``, ``plan_problem``,
  ``plan_scene`` (OMPL polyline, keyframes of a C2 rational motion, certified repair, fairing).
* :mod:`~ratmotion.planning.planner.ompl_adapter`: the one module that talks to OMPL.
* :mod:`~ratmotion.planning.planner.validity`: pose and segment checks of the grown body.
* :mod:`~ratmotion.planning.planner.timing`: time scaling under speed and acceleration limits.
* :mod:`~ratmotion.planning.planner.certified_segments` and
  :mod:`~ratmotion.planning.planner.motion_validator`: certified checks of OMPL's segments, and
  OMPL's motion validator and state checker built on them.
"""

from __future__ import annotations

from ratmotion._lazy import lazy_exports

#: Where each public name lives (module of this package -> names); imported on first use.
_MODULES = {
    "keyframes": ("PlanProblem", "PlanResult", "plan_problem", "plan_scene"),
    "timing": ("time_scale", "TimeScaling"),
    "motion_validator": ("CertifiedMotionValidator", "CertifiedStateValidityChecker",
                         "certified_setup", "setup_certified", "scene_state_space"),
    "certified_segments": ("SegmentCertificate", "certify_segment", "segment_geometry"),
}
_WHERE = {name: f"{__name__}.{module}" for module, names in _MODULES.items() for name in names}

__all__ = list(_WHERE)

__getattr__, __dir__ = lazy_exports(__name__, _WHERE)
