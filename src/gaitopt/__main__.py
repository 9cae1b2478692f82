"""``python -m gaitopt``: the command line of :mod:`gaitopt.cli`."""
import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
