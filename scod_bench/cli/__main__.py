"""``python -m scod_bench.cli``."""

import sys

from . import main

sys.exit(main())
