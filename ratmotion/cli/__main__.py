"""``python -m ratmotion.cli``: the ``ratmotion`` command line."""

import sys

from ratmotion.cli.main import main

__all__: list[str] = []

sys.exit(main())
