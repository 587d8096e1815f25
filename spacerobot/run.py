"""``python -m spacerobot.run CONFIG [--out DIR]``: the run CLI (implemented in :mod:`spacerobot.study.run`)."""
import sys

from .study.run import main

if __name__ == "__main__":
    sys.exit(main())
