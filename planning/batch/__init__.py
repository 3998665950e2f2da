"""``ratmotion.planning.batch``: one task (check, sweep, plan) over many scene files.

* :mod:`~ratmotion.planning.batch.discovery`: which files are scenes (standard library only).
* :mod:`~ratmotion.planning.batch.runner`: ``run_batch`` (a local process pool or Dask), the
  rows of each scene and the batch's exit code.
* :mod:`~ratmotion.planning.batch.workers`: the local worker processes and their pool (any
  job function; standard library only).
* :mod:`~ratmotion.planning.batch.preload`: the modules the rows of each task need (imported
  once by a pool's workers).
* :mod:`~ratmotion.planning.batch.rows`: a task's result as one flat row.
* :mod:`~ratmotion.planning.batch.report`: rows as JSON, CSV and HTML.
"""

from __future__ import annotations

from ratmotion._lazy import lazy_exports

#: Where each public name lives (module of this package -> names); imported on first use.
_MODULES = {
    "runner": ("run_batch", "run_dask", "BatchResult", "scene_row", "batch_exit_code", "mismatches",
               "execute", "local_pool"),
    "workers": ("LocalPool",),
    "preload": ("preload_modules",),
    "discovery": ("discover",),
    "report": ("write_report", "rows_to_json", "rows_to_csv", "rows_to_html"),
}
_WHERE = {name: f"{__name__}.{module}" for module, names in _MODULES.items() for name in names}

__all__ = list(_WHERE)

__getattr__, __dir__ = lazy_exports(__name__, _WHERE)
