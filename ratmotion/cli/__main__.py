"""``python -m ratmotion.cli``: the ``ratmotion`` command line.

The call is guarded: a process that imports this module as its main module's copy (a
multiprocessing fork server or spawned worker preloads ``__main__``) must not run the command
again.
"""

import sys

from ratmotion.cli.main import main

__all__: list[str] = []

if __name__ == "__main__":
    sys.exit(main())
