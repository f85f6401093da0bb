"""``python -m agents.grid``: see :mod:`agents.grid.cli`."""

import sys

from .cli import main

sys.exit(main())
