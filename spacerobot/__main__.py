"""``python -m spacerobot``: the ``spacerobot`` console script (:mod:`spacerobot.cli`)."""
import sys

from .cli import main

sys.exit(main())
