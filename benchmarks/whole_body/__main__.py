"""python -m benchmarks.whole_body: the same as benchmarks/bench_whole_body.py."""

import sys

from benchmarks.whole_body.cli import main

sys.exit(main())
