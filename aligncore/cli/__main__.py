"""``python -m aligncore.cli``: the console script's entry point."""

import sys

from . import console

if __name__ == "__main__":
    sys.exit(console())
