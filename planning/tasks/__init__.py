"""``ratmotion.planning.tasks``: what runs on one scene, as library results.

* :mod:`~ratmotion.planning.tasks.results`: ``check_scene`` (certified verdict and clearance
  bound) and ``sweep_scene`` (two-sided swept area or volume).
* :mod:`~ratmotion.planning.tasks.clearance_bracket`: the certified clearance bound bracketed
  by sampled distances.
"""

from __future__ import annotations

from ratmotion._lazy import lazy_exports

#: Where each public name lives (module of this package -> names); imported on first use.
_MODULES = {
    "results": ("check_scene", "sweep_scene", "SceneCheck", "SceneSweep"),
    "clearance_bracket": ("clearance_bracket",),
}
_WHERE = {name: f"{__name__}.{module}" for module, names in _MODULES.items() for name in names}

__all__ = list(_WHERE)

__getattr__, __dir__ = lazy_exports(__name__, _WHERE)
