"""``python -m slip_env``: see :mod:`slip_env.cli`."""

from .cli import main

raise SystemExit(main())
