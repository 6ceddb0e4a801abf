"""``python -m study``: the same entry point as the ``auv-study`` console script."""

import sys

from study.cli import main

if __name__ == "__main__":
    sys.exit(main())
