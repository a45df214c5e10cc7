"""``python -m stormbo``: the command line (:mod:`stormbo.cli`)."""

import sys

from stormbo.cli import main

if __name__ == "__main__":
    sys.exit(main())
