"""``python -m senmp``: the command line, as the ``senmp`` script runs it."""

import sys

from senmp.cli import main

if __name__ == "__main__":
    sys.exit(main())
