"""``ratmotion.cli``: the ``ratmotion`` command line.

:mod:`~ratmotion.cli.main` builds the parser and dispatches to one module per subcommand
(``check``, ``sweep``, ``plan``, ``interpolate``, ``show``, ``import_scene``, ``fourbar``,
``batch``, ``examples``); :mod:`~ratmotion.cli.command` holds what they share (one line per
problem, the field-to-flag names).  The library never imports this package.
"""

__all__: list[str] = []
