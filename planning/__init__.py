"""``ratmotion.planning``: scene files, the OMPL keyframe search, batch runs, pictures and the
``ratmotion`` command line.

* Scene files: :mod:`~ratmotion.planning.scene` (``load_scene``, ``parse_scene``, ``dump_scene``)
  on :mod:`~ratmotion.planning.scene_types` (value types), :mod:`~ratmotion.planning.scene_fields`
  (field readers) and :mod:`~ratmotion.planning.scene_sections` (section parsers).
* Planning: :mod:`~ratmotion.planning.keyframes` (``plan_scene``: OMPL polyline, keyframes of
  a C2 rational motion, certified repair, fairing and time scaling with
  :mod:`~ratmotion.planning.timing`), :mod:`~ratmotion.planning.ompl_adapter` (OMPL only).
* Many scenes: :mod:`~ratmotion.planning.batch` (process pool or Dask) and
  :mod:`~ratmotion.planning.report` (JSON, CSV, HTML).
* Interop: :mod:`~ratmotion.planning.omplapp` (OMPL.app problems).
* Pictures: :mod:`~ratmotion.planning.pictures` (matplotlib, Agg backend).
* Command line: :mod:`~ratmotion.planning.cli` dispatching to the ``cmd_<name>`` modules; each
  imports what it needs when it runs, so ``ratmotion --version`` starts in about 0.25 s.

Imports :mod:`ratmotion.geometry` and :mod:`ratmotion.motions`, never the other way round.
"""

__all__: list[str] = []
