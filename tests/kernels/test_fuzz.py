"""Every kernel survives hostile arguments: it returns or raises a typed error, never crashes,
and the compiled and numpy implementations agree (tests/kernels/fuzz_kernels.py).

Each kernel is fuzzed in its own subprocess (two at a time), so a kernel that crashes the
interpreter fails its own test here instead of killing pytest. The hypothesis profile comes
from HYPOTHESIS_PROFILE (ci: bounded; thorough: thousands of examples per kernel); the seed
from CLIKQP_FUZZ_SEED (default 0), so a failure reruns as it was.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from tests.kernels.fuzz_kernels import KERNELS, PROFILE_EXAMPLES

ROOT = Path(__file__).resolve().parents[2]
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "ci")
SEED = int(os.environ.get("CLIKQP_FUZZ_SEED", "0"))


def fuzz(kernel: str) -> subprocess.CompletedProcess[str]:
    """Return the finished fuzz run of one kernel in a fresh interpreter."""
    env = {**os.environ, "HYPOTHESIS_PROFILE": PROFILE, "PYTHONWARNINGS": "ignore"}
    return subprocess.run(
        [sys.executable, "-m", "tests.kernels.fuzz_kernels", kernel, "--seed", str(SEED)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=1800, check=False,
    )


@pytest.fixture(scope="module")
def runs() -> dict[str, subprocess.CompletedProcess[str]]:
    """Fuzz every kernel, two subprocesses at a time (the machine's two cores)."""
    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(zip(KERNELS, pool.map(fuzz, KERNELS), strict=True))


def test_every_compiled_kernel_is_fuzzed() -> None:
    from clikqp.kernels import _compiled

    compiled = {name for name in dir(_compiled) if not name.startswith("_")}
    assert compiled == set(KERNELS)


@pytest.mark.parametrize("kernel", list(KERNELS))
def test_kernel_returns_or_raises_a_typed_error_and_matches_the_reference(runs, kernel) -> None:
    run = runs[kernel]
    assert run.returncode == 0, (
        f"fuzzing {kernel} (profile {PROFILE}, seed {SEED}) ended with code {run.returncode}"
        f" (negative: killed by that signal, e.g. -11 a segfault)\n{run.stdout[-3000:]}"
        f"\n{run.stderr[-6000:]}"
    )
    summary = json.loads(run.stdout.strip().splitlines()[-1])
    print(json.dumps(summary))  # shown with pytest -rP: the example counts of this run
    assert summary["kernel"] == kernel and summary["profile"] == PROFILE
    assert summary["examples"] >= PROFILE_EXAMPLES[PROFILE], summary
    # Both sides of the contract were exercised: calls that computed, and calls refused.
    assert summary.get("returned", 0) >= 0.05 * summary["examples"], summary
    raised = sum(v for k, v in summary.items() if k.startswith("raised "))
    assert raised >= 0.05 * summary["examples"], summary
