"""Time the Unitree G1's whole-body step: clikqp's weighted and hierarchical QPs against pink.

    python benchmarks/bench_whole_body.py [--steps 2000] [--warmup 200] [--block 100]
        [--repeats 3] [--dt 0.001] [--solver daqp] [--pink-solvers daqp proxqp]
        [--no-constraints] [--json PATH]

The same as ``python -m benchmarks.whole_body`` (the package ``benchmarks/whole_body/``; see
benchmarks/README.md). This file is a benchmark, not a test.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.whole_body.cli import main

if __name__ == "__main__":
    sys.exit(main())
