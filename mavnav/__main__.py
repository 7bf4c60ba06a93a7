"""``python -m mavnav``: the same CLI as the ``mavnav`` console script."""

import sys

from mavnav.cli import main

sys.exit(main())
