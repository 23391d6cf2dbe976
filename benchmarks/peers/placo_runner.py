"""placo as a contender: its worker (placo_worker.py) runs in placo's own virtual
environment as a subprocess, driven block by block so that its blocks interleave with the
in-process contenders' in the same run."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np

from benchmarks.peers.problem import POSTURE_COST, PeerProblem

Array = np.ndarray
REPO = Path(__file__).resolve().parents[2]
WORKER = Path(__file__).resolve().with_name("placo_worker.py")
PLACO_PYTHON_VARIABLE = "PLACO_PYTHON"


def default_placo_python() -> Path:
    """Return $PLACO_PYTHON, else placo-venv/bin/python beside the repository."""
    return Path(os.environ.get(PLACO_PYTHON_VARIABLE, REPO.parent / "placo-venv" / "bin" /
                               "python"))


def placo_missing(python: Path) -> str | None:
    """Return why placo's contender cannot run with this interpreter (none there), or None
    (a worker that cannot import placo is reported when it starts)."""
    if not python.exists():
        return (f"no placo environment at {python} (create it: python3 -m venv "
                "<dir>/placo-venv && <dir>/placo-venv/bin/pip install placo==0.10.2 "
                f"example-robot-data; or set {PLACO_PYTHON_VARIABLE})")
    return None


class PlacoProcess:
    """The placo worker as a contender: `run_block`, `track`, `rewind` are sent to it."""

    label = "placo"

    def __init__(self, problem: PeerProblem, urdf: Path, python: Path, folder: Path) -> None:
        self.folder = folder
        archive = folder / "placo_problem.npz"
        np.savez(archive, urdf=str(urdf), q0=problem.q0, dt=problem.dt,
                 middle=problem.arm.middle, targets=problem.transforms(),
                 posture_weight=POSTURE_COST**2)
        self.process = subprocess.Popen(
            [str(python), str(WORKER), str(archive)], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, bufsize=1,
        )
        try:
            ready = self._read()
        except RuntimeError:
            assert self.process.stderr is not None
            last = self.process.stderr.read().strip().splitlines()[-1:]
            raise RuntimeError(f"{python} could not run the placo worker: {last}") from None
        if not ready.startswith("ready"):
            raise RuntimeError(f"placo worker did not start: {ready!r}")
        self.versions = ready.split()[1:]
        self.note = (f"{' '.join(self.versions)} in its own environment ({python}), a "
                     "subprocess timed block by block: KinematicsSolver, soft FrameTask "
                     f"(weight 1) + soft JointsTask (weight {POSTURE_COST**2:g} = the "
                     "square of the posture cost: placo weighs squared residuals, pink and "
                     "mink the residual; joint-range middle), joint + velocity limits, "
                     "fingers masked; T_world_frame = target (t + dt), solve(apply=True), "
                     "update_kinematics")

    def _send(self, line: str) -> str:
        assert self.process.stdin is not None
        self.process.stdin.write(line + "\n")
        self.process.stdin.flush()
        return self._read()

    def _read(self) -> str:
        assert self.process.stdout is not None
        line = self.process.stdout.readline()
        if not line:
            raise RuntimeError(f"placo worker ended (code {self.process.poll()})")
        return line.strip()

    def run_block(self, start: int, count: int) -> int:
        """Return the worker's wall time (ns) of steps start .. start + count - 1."""
        return int(self._send(f"block {start} {count}"))

    def track(self, steps: int) -> Array:
        """Return the arm's q after each step of one untimed run, (steps, 7)."""
        path = self.folder / "placo_track.npy"
        answer = self._send(f"track {path}")
        if answer != "ok":
            raise RuntimeError(f"placo worker: {answer}")
        return np.load(path)[:steps]

    def rewind(self) -> None:
        """Send the worker back to q0."""
        self._send("rewind")

    def close(self) -> None:
        """Stop the worker."""
        if self.process.poll() is None:
            assert self.process.stdin is not None
            self.process.stdin.write("quit\n")
            self.process.stdin.flush()
            self.process.wait(timeout=30)
