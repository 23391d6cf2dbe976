"""Entry point: ``python -m benchmarks.peers [options]``."""

import sys

from benchmarks.peers.cli import main

sys.exit(main())
