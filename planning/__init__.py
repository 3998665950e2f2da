"""``ratmotion.planning``: scene files, the OMPL keyframe search, batch runs, pictures and the
``ratmotion`` command line.

* Scene files: :mod:`~ratmotion.planning.scene` (``load_scene``, ``parse_scene``, ``dump_scene``)
  on :mod:`~ratmotion.planning.scene_types` (value types), :mod:`~ratmotion.planning.scene_fields`
  (field readers) and :mod:`~ratmotion.planning.scene_sections` (section parsers).
* Geometry of bodies and obstacles: :mod:`~ratmotion.planning.convert` (scene shapes, shapely
  geometries and trimesh meshes as the checks take them; ``scene_geometry``).
* Planning: :mod:`~ratmotion.planning.keyframes` (``PlanProblem.from_scene`` /
  ``PlanProblem.from_geometry`` and ``plan_problem``, or ``plan_scene``: OMPL polyline,
  keyframes of a C2 rational motion, certified repair, fairing and time scaling with
  :mod:`~ratmotion.planning.timing`), :mod:`~ratmotion.planning.validity` (pose and segment
  checks of the grown body), :mod:`~ratmotion.planning.ompl_adapter` (OMPL only).
* Many scenes: :mod:`~ratmotion.planning.batch` (process pool or Dask) and
  :mod:`~ratmotion.planning.report` (JSON, CSV, HTML).
* Interop: :mod:`~ratmotion.planning.omplapp` (OMPL.app problems).
* Pictures: :mod:`~ratmotion.planning.pictures` (matplotlib, Agg backend).
* Command line: :mod:`~ratmotion.planning.cli` dispatching to the ``cmd_<name>`` modules; each
  imports what it needs when it runs, so ``ratmotion --version`` starts in about 0.25 s.

The names below are exported lazily (PEP 562): ``from ratmotion.planning import PlanProblem``
imports the keyframe search, not the rest of the package.

Imports :mod:`ratmotion.geometry` and :mod:`ratmotion.motions`, never the other way round.
"""

from __future__ import annotations

from ratmotion._lazy import lazy_exports

#: Where each public name lives (module of this package -> names); imported on first use.
_MODULES = {
    "scene": ("load_scene", "parse_scene"),
    "convert": ("scene_geometry",),
    "keyframes": ("PlanProblem", "PlanResult", "plan_problem", "plan_scene"),
    "timing": ("time_scale",),
}
_WHERE = {name: f"{__name__}.{module}" for module, names in _MODULES.items() for name in names}

__all__ = list(_WHERE)

__getattr__, __dir__ = lazy_exports(__name__, _WHERE)
