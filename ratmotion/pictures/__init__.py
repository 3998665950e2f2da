"""``ratmotion.pictures``: pictures of motions, scenes, sweeps, plans, collisions and
four-bars (matplotlib, Agg backend; the one package that imports matplotlib).

Modules: ``figure_io`` (backend, saving, progress), ``artists`` (styles, markers, legends),
``mesh_views`` (meshes in 2-D panels), ``spatial`` (spatial scenes in four views),
``fourbar_sphere`` (four-bars on the sphere), ``contacts`` (contact witnesses),
``task_pictures`` (a check's collision, a sweep's region), ``drawing`` (planar pictures; every
public picture function is also importable from it), ``thumbnails`` (batch rows)."""

from __future__ import annotations

from ratmotion._lazy import lazy_exports

#: Where each public name lives (module of this package -> names); imported on first use.
_MODULES = {
    "figure_io": ("PICTURE_SUFFIXES", "save_figure", "Progress"),
    "drawing": ("draw_planar_motion", "draw_weight_positions", "draw_scene_thumbnail",
                "draw_planar_scene", "draw_plan", "draw_sweep"),
    "spatial": ("draw_spatial_views", "draw_spatial_scene", "draw_spatial_sweep", "SPATIAL_VIEWS"),
    "fourbar_sphere": ("draw_fourbar",),
    "task_pictures": ("draw_check", "draw_sweep_result"),
    "contacts": ("Contact", "contact_of"),
    "mesh_views": ("simplify_for_drawing", "DrawMesh", "View"),
}
_WHERE = {name: f"{__name__}.{module}" for module, names in _MODULES.items() for name in names}

__all__ = list(_WHERE)

__getattr__, __dir__ = lazy_exports(__name__, _WHERE)
