"""``python -m study``: the same entry point as the ``auv-study`` console script."""

import sys

from study.cli import main

sys.exit(main())
