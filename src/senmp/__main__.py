"""``python -m senmp``: the command line, as the ``senmp`` script runs it."""

import sys

from senmp.cli import drop_working_directory, main

if __name__ == "__main__":
    drop_working_directory()
    sys.exit(main())
