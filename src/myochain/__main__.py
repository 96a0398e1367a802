"""``python -m myochain``: the command line (the same as the ``myochain`` command)."""

import sys

from .cli import main

sys.exit(main())
