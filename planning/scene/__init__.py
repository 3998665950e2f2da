"""``ratmotion.planning.scene``: the scene file format and what reads or converts it.

* :mod:`~ratmotion.planning.scene.loader`: ``load_scene``, ``parse_scene``, ``dump_scene``;
  it validates a document with :mod:`~ratmotion.planning.scene.sections` (one parser per
  section) on :mod:`~ratmotion.planning.scene.fields` (field readers) and
  :mod:`~ratmotion.planning.scene.types` (constants and value types: ``Scene``, ``Shape``, ...).
* :mod:`~ratmotion.planning.scene.convert`: scene shapes as the checks take them (shapely
  geometries, solids); :mod:`~ratmotion.planning.scene.motion`: the motion a scene names.
* Importers, one module per foreign format: :mod:`~ratmotion.planning.scene.omplapp`
  (OMPL.app ``.cfg`` problems).

Imports point types <- fields <- sections <- loader; convert and motion read a loaded ``Scene``.
"""

from __future__ import annotations

from ratmotion._lazy import lazy_exports

#: Where each public name lives (module of this package -> names); imported on first use.
_MODULES = {
    "loader": ("load_scene", "parse_scene", "dump_scene", "outside_bounds"),
    "types": ("Scene", "Shape", "MotionSection", "CheckSection", "PlanSection", "SceneError", "SceneWarning", "scene_to_dict", "FORMAT"),
    "convert": ("scene_geometry", "scene_figures", "scene_solids", "planar_shape", "planar_obstacles",
                "body_radius"),
    "motion": ("scene_motion", "planar_scene_motion", "spatial_scene_motion"),
    "omplapp": ("import_cfg",),
}
_WHERE = {name: f"{__name__}.{module}" for module, names in _MODULES.items() for name in names}

__all__ = list(_WHERE)

__getattr__, __dir__ = lazy_exports(__name__, _WHERE)
