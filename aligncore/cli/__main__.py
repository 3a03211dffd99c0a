"""``python -m aligncore.cli``: the console script's entry point."""

import sys

from .parser import main

if __name__ == "__main__":
    sys.exit(main())
