"""Tiny sweep specs for the tests: short curves, few runs, two or three methods."""

from __future__ import annotations

from pathlib import Path

from clikqp.app.sweep.spec import SweepSpec, load_spec

ROOT = Path(__file__).resolve().parents[3]
TASKS = ROOT / "tasks"

METHODS = '''
[defaults]
k0 = 250.0

[[methods]]
name = "OM A"
resolver = "projected_gradient"
objective = "om_a"

[[methods]]
name = "OM B p=6"
resolver = "projected_gradient"
objective = "om_b"
p = 6

[[methods]]
name = "WQP repeatable + bounds"
resolver = "weighted_qp"
objective = "om_a"
order = 2
posture_gain = 100.0
limits = ["position", "velocity"]
'''

TINY = f'''
name = "tiny"
seed = 7
runs = 6
chunk_runs = 2

[[arms]]
scenario = "{TASKS / 'paper_planar3.toml'}"

[[arms]]
type = "random_planar"
links = [3, 5]

[curve]
period = 0.2
semi_axis = [0.05, 0.15]

[simulation]
periods = 2
''' + METHODS


def write_spec(folder: Path, text: str = TINY, name: str = "tiny.toml") -> Path:
    """Write a spec text into `folder`; return its path."""
    path = folder / name
    path.write_text(text)
    return path


def tiny_spec(folder: Path, text: str = TINY) -> SweepSpec:
    """Return the loaded tiny spec (written into `folder`)."""
    return load_spec(write_spec(folder, text))


def timeless(rows: list[dict]) -> list[dict]:
    """Return the rows sorted by (run, method, solver) without their wall-time columns (the
    only ones that differ between two runs of the same sweep)."""
    kept = [{k: v for k, v in row.items() if not k.startswith("step_time")} for row in rows]
    return sorted(kept, key=lambda r: (r["run"], r["method"], r["solver"]))
