"""``python -m spacerobot.sweep SWEEP.toml --out DIR``: see :mod:`spacerobot.sweep.cli`."""
import sys

from .cli import main

sys.exit(main())
