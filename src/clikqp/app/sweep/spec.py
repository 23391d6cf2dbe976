"""Sweep specs (TOML): which arms, how starts, curves and gains are drawn, methods, seed, runs.

Every error names the file and the field, as scenario files do, and is raised before any run
(`load_spec` also builds the first run of every arm through the scenario reader, so that a
bad method row, solver or parameter is met there). Angles follow the spec's `angles`
(default "deg"), lengths are metres, times seconds.
"""

from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from clikqp.app.scenario import FieldReader, load_scenario
from clikqp.app.scenario.parse import SCENARIO_FIELDS, SWEEP_FIELDS
from clikqp.app.sweep.limits import check_curve, check_steps
from clikqp.errors import ClikqpError, ScenarioError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ARM_KINDS = ("scenario", "random_planar")
CURVE_TASKS = ("position", "pose")  # a first task whose target a drawn curve can feed
MAX_SPEC_BYTES = 1 << 20
MAX_SEED = 2**63 - 1


@dataclass(frozen=True)
class Range:
    """A drawn quantity: uniform in [low, high] (low == high: a fixed value)."""

    low: float
    high: float

    def draw(self, rng: np.random.Generator) -> float:
        """Return one value drawn uniformly in [low, high] (the value itself when fixed)."""
        return self.low if self.low == self.high else float(rng.uniform(self.low, self.high))


@dataclass(frozen=True)
class ArmSpec:
    """One arm of a sweep: a scenario file's robot and task, or a random planar n-link arm."""

    name: str
    kind: str
    path: str = ""  # kind "scenario": the scenario file (its robot and tasks are used)
    document: dict[str, Any] = field(default_factory=dict)  # that file's TOML, as read
    links: tuple[int, int] = (3, 3)  # random_planar: n drawn uniformly in [low, high]
    link_length: Range = Range(0.3, 0.3)  # m, each link
    limit: Range = Range(np.pi, np.pi)  # rad: each joint's limits are -U, +U with U drawn
    velocity_limit: float = np.pi  # rad/s, every joint


@dataclass(frozen=True)
class SummaryOptions:
    """Thresholds of the summary's rates and verdicts (see docs/sweep.md)."""

    tracking_failure_m: float = 1e-3
    singular_manipulability: float = 1e-3
    violation_deg: float = 1e-6
    closed_deg: float = 0.1
    claim_rate: float = 0.9
    bootstrap: int = 2000
    compare: tuple[str, ...] = ()


@dataclass
class SweepSpec:
    """A parsed sweep spec: everything a worker needs to draw and run any run index."""

    path: str
    name: str
    description: str
    angles: str
    seed: int
    runs: int
    solvers: tuple[str, ...]
    chunk_runs: int
    arms: tuple[ArmSpec, ...]
    start_margin: float
    period: Range
    semi_axis: Range
    rotation_amplitude: Range  # rad
    samples: int
    ik_tolerance: float
    max_redraws: int
    task_gain: Range | None
    k0: Range | None
    dt: float
    periods: int
    summary: SummaryOptions
    defaults: dict[str, Any]
    methods: list[dict[str, Any]]
    fingerprint: str = ""
    jobs: tuple[tuple[str, str, str], ...] = ()  # (method, resolver, solver) of every run

    @property
    def angle_scale(self) -> float:
        """Return radians per unit of the spec's angles."""
        return np.pi / 180.0 if self.angles == "deg" else 1.0


def read_toml(path: Path) -> dict[str, Any]:
    """Return a spec file's TOML document; raise ScenarioError naming the file."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(str(path), "(file)", f"cannot be read: {exc.strerror}") from exc
    if len(raw) > MAX_SPEC_BYTES:
        raise ScenarioError(str(path), "(file)", f"larger than {MAX_SPEC_BYTES} bytes")
    try:
        return tomllib.loads(raw.decode("utf-8-sig"))
    except UnicodeDecodeError as exc:
        raise ScenarioError(str(path), "(file)", "not UTF-8 text") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(str(path), "(syntax)", f"not valid TOML: {exc}") from exc


def load_spec(path: str | Path) -> SweepSpec:
    """Return the checked SweepSpec of a TOML file: its fields, then the first run of every
    arm built through the scenario reader and every method x solver job built once, the
    methods `[summary] compare` names and the longest run's size (SizeLimitError)."""
    from clikqp.app.sweep.draw import check_jobs, max_joints

    path = Path(path)
    spec = parse_spec(read_toml(path), path)
    check_steps(spec, max_joints(spec))
    spec.jobs = check_jobs(spec)
    known = list(dict.fromkeys(method for method, _, _ in spec.jobs))
    unknown = [name for name in spec.summary.compare if name not in known]
    if unknown:
        raise ScenarioError(str(path), "summary.compare", f"unknown method(s) {unknown}; the "
                            f"spec's methods: {known}", list(spec.summary.compare))
    return spec


def _range(
    reader: FieldReader, key: str, default: Any, positive: bool = False, angle: bool = False
) -> Range | None:
    """Return a number or a [low, high] pair as a Range (scaled to rad if `angle`)."""
    value = reader.get(key, (int, float, list), default, "a number or [low, high]")
    if value is None:
        return None
    pair = value if isinstance(value, list) else [value, value]
    numbers = [v for v in pair if isinstance(v, int | float) and not isinstance(v, bool)]
    if len(pair) != 2 or len(numbers) != 2 or not np.all(np.isfinite(numbers)):
        raise reader.fail(key, "expected a number or [low, high] (two finite numbers)", value)
    low, high = float(pair[0]), float(pair[1])
    if low > high:
        raise reader.fail(key, "expected low <= high", value)
    if positive and low <= 0.0:
        raise reader.fail(key, "must be > 0", value)
    if not positive and low < 0.0:
        raise reader.fail(key, "must be >= 0", value)
    scale = reader.angle_scale if angle else 1.0
    return Range(low * scale, high * scale)


def _integer(reader: FieldReader, key: str, default: Any, minimum: int) -> int:
    value = reader.get(key, int, default, "an integer")
    if value < minimum:
        raise reader.fail(key, f"must be >= {minimum}", value)
    return int(value)


def _read_arm(root: FieldReader, entry: object, index: int, spec_path: Path) -> ArmSpec:
    if not isinstance(entry, dict):
        raise root.fail(f"arms[{index}]", "expected a table", entry)
    arm = FieldReader(spec_path, entry, f"arms[{index}].", root.angle_scale)
    kind = arm.choice("type", ARM_KINDS, "scenario")
    if kind == "scenario":
        relative = arm.get("scenario", str, what="a scenario file (path relative to the spec)")
        file = Path(relative) if Path(relative).is_absolute() else spec_path.parent / relative
        if not file.is_file():
            raise arm.fail("scenario", f"no scenario file {file}", relative)
        try:
            scenario = load_scenario(file)  # the arm's file is checked whole, naming itself
        except ScenarioError:
            raise
        except ClikqpError as exc:
            raise arm.fail("scenario", str(exc), relative) from exc
        if scenario.task_spec["type"] not in CURVE_TASKS:
            raise arm.fail("scenario", f"its first task must be one of {list(CURVE_TASKS)} "
                           f"to follow a drawn curve (got {scenario.task_spec['type']!r})")
        name = arm.get("name", str, scenario.name)
        arm.check_unknown()
        return ArmSpec(name, kind, str(file), scenario.raw)
    links = arm.get("links", (int, list), [3, 3], "an integer or [low, high]")
    pair = links if isinstance(links, list) else [links, links]
    if len(pair) != 2 or not all(isinstance(n, int) and not isinstance(n, bool) for n in pair) \
            or not 2 <= pair[0] <= pair[1] <= 64:
        raise arm.fail("links", "expected an integer or [low, high] with 2 <= low <= high <= 64",
                       links)
    length = _range(arm, "link_length", [0.2, 0.5], positive=True)
    deg = root.angle_scale != 1.0
    limit = _range(arm, "limit", [90.0, 170.0] if deg else [1.57, 2.97], positive=True,
                   angle=True)
    velocity = arm.number("velocity_limit", 180.0 if deg else np.pi, positive=True)
    name = arm.get("name", str, f"random planar {pair[0]}-{pair[1]} links")
    arm.check_unknown()
    assert length is not None and limit is not None
    return ArmSpec(name, kind, links=(pair[0], pair[1]), link_length=length, limit=limit,
                   velocity_limit=velocity * root.angle_scale)


def _read_summary(root: FieldReader) -> SummaryOptions:
    table = root.table_("summary", {})
    compare = table.get("compare", list, [], "a list of method names")
    if not all(isinstance(name, str) for name in compare):
        raise table.fail("compare", "expected a list of method names", compare)
    options = SummaryOptions(
        tracking_failure_m=table.number("tracking_failure_m", 1e-3, positive=True),
        singular_manipulability=table.number("singular_manipulability", 1e-3, positive=True),
        violation_deg=table.number("violation_deg", 1e-6, positive=True),
        closed_deg=table.number("closed_deg", 0.1, positive=True),
        claim_rate=table.number("claim_rate", 0.9, positive=True),
        bootstrap=_integer(table, "bootstrap", 2000, 100),
        compare=tuple(dict.fromkeys(compare)),  # a name given twice is compared once
    )
    if options.claim_rate >= 1.0:
        raise table.fail("claim_rate", "must be below 1", options.claim_rate)
    table.check_unknown()
    return options


def _check_not_a_scenario(root: FieldReader) -> None:
    """Raise ScenarioError naming `clikqp run` if the document is a scenario file."""
    found = [key for key in SCENARIO_FIELDS if root.has(key)]
    if found and not any(root.has(key) for key in SWEEP_FIELDS):
        raise root.fail(
            found[0], f"this is a scenario file, not a sweep spec (it has {found} and no "
            f"[[arms]]); run it with `clikqp run {root.path}`, or list it in a sweep spec's "
            "[[arms]] as `scenario = ...`",
        )


def parse_spec(data: dict[str, Any], path: str | Path = "<sweep>") -> SweepSpec:
    """Return the SweepSpec of a parsed TOML document, every field checked (not the jobs)."""
    path = Path(path)
    root = FieldReader(path, data, "", 1.0)
    _check_not_a_scenario(root)
    angles = root.choice("angles", ("deg", "rad"), "deg")
    root.angle_scale = np.pi / 180.0 if angles == "deg" else 1.0
    name = root.get("name", str, path.stem)
    description = root.get("description", str, "")
    seed = _integer(root, "seed", ..., 0)
    if seed > MAX_SEED:  # the rows' draw_seed column is a 64-bit integer
        raise root.fail("seed", f"must be at most {MAX_SEED} (2**63 - 1)", seed)
    runs = _integer(root, "runs", ..., 1)
    solvers = root.get("solvers", list, ["daqp"], "a list of solver names")
    if not solvers or not all(isinstance(s, str) for s in solvers):
        raise root.fail("solvers", "expected a non-empty list of solver names", solvers)
    chunk_runs = _integer(root, "chunk_runs", 20, 1)
    entries = root.get("arms", list, what="a list of [[arms]] tables")
    if not entries:
        raise root.fail("arms", "must list at least one arm")
    arms = tuple(_read_arm(root, entry, i, path) for i, entry in enumerate(entries))
    names = [arm.name for arm in arms]
    if len(set(names)) != len(names):
        raise root.fail("arms", "arm names must be unique", names)

    start = root.table_("start", {})
    margin = start.number("margin", 0.05, nonneg=True)
    if margin >= 0.5:
        raise start.fail("margin", "must be below 0.5 (a fraction of each joint's range)", margin)
    start.check_unknown()

    curve = root.table_("curve", {})
    period = _range(curve, "period", 2.0, positive=True)
    semi_axis = _range(curve, "semi_axis", [0.05, 0.2], positive=True)
    amplitude = _range(curve, "rotation_amplitude", 0.0, angle=True)
    samples = _integer(curve, "samples", 64, 4)
    tolerance = curve.number("ik_tolerance", 1e-4, positive=True)
    redraws = _integer(curve, "max_redraws", 20, 1)
    curve.check_unknown()
    check_curve(f"{path}: field 'curve.", samples, redraws)

    gains = root.table_("gains", {})
    task_gain = _range(gains, "task", None, positive=True)
    k0 = _range(gains, "k0", None)
    gains.check_unknown()

    sim = root.table_("simulation", {})
    dt = sim.number("dt", 0.001, positive=True)
    periods = _integer(sim, "periods", 2, 1)
    sim.check_unknown()
    assert period is not None and semi_axis is not None and amplitude is not None
    if period.low < 4 * dt:
        raise curve.fail("period", f"must be at least 4 steps (dt = {dt} s)", period.low)

    defaults = root.get("defaults", dict, {})
    methods = root.get("methods", list, what="a list of [[methods]] tables (as in scenarios)")
    if not methods:
        raise root.fail("methods", "must list at least one method")
    summary = _read_summary(root)
    root.check_unknown()
    spec = SweepSpec(
        path=str(path), name=name, description=description, angles=angles, seed=seed,
        runs=runs, solvers=tuple(solvers), chunk_runs=chunk_runs, arms=arms,
        start_margin=margin, period=period, semi_axis=semi_axis, rotation_amplitude=amplitude,
        samples=samples, ik_tolerance=tolerance, max_redraws=redraws, task_gain=task_gain,
        k0=k0, dt=dt, periods=periods, summary=summary, defaults=defaults, methods=methods,
    )
    document = {"spec": data, "arms": [arm.document for arm in arms]}
    spec.fingerprint = hashlib.sha256(
        json.dumps(document, sort_keys=True, default=str).encode()
    ).hexdigest()
    return spec
