"""Time one full clikqp control step against a hand-written floor and against pink.

    python benchmarks/bench_step.py [--steps 5000] [--warmup 500] [--json PATH]
        [--robots panda planar3 spatial4] [--solvers daqp proxqp quadprog osqp clarabel piqp]
        [--resolvers projected_gradient weighted_qp hierarchical_qp] [--block 100]
        [--check-steps 20]

The same as ``python -m benchmarks.step``: the benchmark lives in the package
``benchmarks/step/`` (see its docstring and benchmarks/README.md).  This file is a benchmark,
not a test.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.step.cli import main

if __name__ == "__main__":
    sys.exit(main())
