"""What the area modules share: the paper's planar arm and ellipse, and running a scenario
file both through the library and through the command line in process."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from clikqp.app.cli import main
from clikqp.app.methods import method_solvers, run_method
from clikqp.app.scenario import load_scenario
from clikqp.errors import ClikqpError
from clikqp.models.planar import PlanarArm
from clikqp.tasks.position import PositionTask
from clikqp.trajectories import ClosedCurve
from tests.bad_inputs.cases import captured_streams
from tests.helpers import following

ROOT = Path(__file__).resolve().parents[2]
TASKS = ROOT / "tasks"
PLANAR_TEXT = (TASKS / "paper_planar3.toml").read_text()
# The same scenario over 50 steps, so that errors met while running come fast.
BASE = PLANAR_TEXT.replace("duration = 4.0", "duration = 0.05")
assert BASE != PLANAR_TEXT

START = np.deg2rad([180.0, -90.0, -90.0])
ELLIPSE = ClosedCurve(2.0, [0.0, 0.4, 0.0], cos=[[-0.2, 0, 0]], sin=[[0, 0.3, 0]])


def planar_arm(velocity_limit: list[float] | None = None) -> PlanarArm:
    """Return the paper's planar arm (case A), optionally with velocity limits (rad/s)."""
    return PlanarArm(
        [0.5, 0.4, 0.3], np.deg2rad([-360, -160, -160]), np.deg2rad([360, 160, 160]),
        velocity_limit=velocity_limit,
    )


def ellipse_task() -> PositionTask:
    """Return case A's task: the ellipse on the x and y axes, K = 100 1/s."""
    return following(ELLIPSE, axes=("x", "y"), gain=100.0)


def edited(edits: tuple[tuple[str, str], ...] = (), prepend: str = "", base: str = BASE) -> str:
    """Return the base scenario text with each edit (old -> new) made once."""
    text = base
    for old, new in edits:
        if old not in text:
            raise AssertionError(f"edit target not in the base scenario: {old!r}")
        text = text.replace(old, new, 1)
    return prepend + text


def run_library(path: Path) -> list[dict]:
    """Load a scenario file and run each of its methods, as `clikqp run` does; return metrics."""
    scenario = load_scenario(path)
    return [run_method(scenario, spec, method_solvers(scenario, spec)[0])[1]
            for spec in scenario.methods]


def run_cli(path: Path, workdir: Path) -> tuple[int, str]:
    """Return (exit code, stderr) of `clikqp run FILE --no-plots`, run in process."""
    with captured_streams() as (_, err):
        code = main(["run", str(path), "--no-plots", "--out", str(workdir / "out")])
    return code, err.getvalue()


def one_error_line(err: str) -> str:
    """Return stderr's single line, asserting it is one `clikqp: error:` line, no traceback."""
    lines = err.splitlines()
    if "Traceback" in err or len(lines) != 1 or not lines[0].startswith("clikqp: error: "):
        raise AssertionError(f"not one 'clikqp: error:' line on stderr: {err!r}")
    return lines[0]


def run_file(workdir: Path, text: str) -> str:
    """Try a scenario text both ways: raise the library's error after checking that the
    command line printed exactly it on one line and exited with its code."""
    path = workdir / "bad.toml"
    path.write_text(text)
    code, err = run_cli(path, workdir)
    try:
        metrics = run_library(path)
    except ClikqpError as exc:
        line = one_error_line(err)
        if line != f"clikqp: error: {exc}" or code != exc.exit_code:
            raise AssertionError(f"the CLI (exit {code}: {line}) differs from the library "
                                 f"({type(exc).__name__}: {exc})") from exc
        raise
    if code != 0:
        raise AssertionError(f"the library ran, the CLI exited {code}: {err}")
    return f"loads and runs its {len(metrics)} methods"


def mentions(error: BaseException, *parts: str) -> None:
    """Assert that the error's message mentions every part (extra checks inside a case)."""
    missing = [part for part in parts if part not in str(error)]
    if missing:
        raise AssertionError(f"{type(error).__name__} message lacks {missing}: {error}")
