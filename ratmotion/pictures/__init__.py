"""``ratmotion.pictures``: pictures of motions, scenes, sweeps, plans and four-bars
(matplotlib, Agg backend; the one package that imports matplotlib)."""

from __future__ import annotations

from ratmotion._lazy import lazy_exports

#: Where each public name lives (module of this package -> names); imported on first use.
_MODULES = {
    "drawing": ("PICTURE_SUFFIXES", "save_figure", "draw_planar_motion", "draw_weight_positions", "draw_spatial_views", "draw_spatial_scene", "draw_scene_thumbnail", "draw_planar_scene", "draw_spatial_sweep", "draw_plan", "draw_fourbar", "draw_sweep"),
}
_WHERE = {name: f"{__name__}.{module}" for module, names in _MODULES.items() for name in names}

__all__ = list(_WHERE)

__getattr__, __dir__ = lazy_exports(__name__, _WHERE)
