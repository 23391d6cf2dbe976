"""Time clikqp's steps against pink, mink and placo on the Panda problem, side by side.

    python benchmarks/bench_peers.py [--steps 2000] [--block 100] [--repeats 3]
        [--contenders compiled compiled_feed public fast pink mink placo]
        [--placo-python PATH] [--json PATH]

The same as ``python -m benchmarks.peers`` (see benchmarks/README.md). placo runs in its own
virtual environment (placo 0.10.2 needs pin 3.8.0) as a subprocess whose blocks interleave
with the others'. This file is a benchmark, not a test.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.peers.cli import main

if __name__ == "__main__":
    sys.exit(main())
