"""Entry point: ``python -m benchmarks.step [options]``."""

import sys

from benchmarks.step.cli import main

sys.exit(main())
