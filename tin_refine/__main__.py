"""``python -m tin_refine``: the ``tin-refine`` command line."""

import sys

from .cli import main

sys.exit(main())
