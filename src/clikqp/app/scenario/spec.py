"""What a scenario file says, read once and checked once: frozen specifications.

`parse.py` fills them from the file; `build.py` builds the tasks and limits of one job from
them, and `clikqp.app.methods` the resolver. Apart from the robot model (built once per file:
the rest of the file is checked against its joints and frames) and the trajectories (values
of the model's start pose), nothing here is a library object.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from clikqp.app.scenario.collision import CollisionSpec
from clikqp.models.base import RobotModel
from clikqp.tasks.base import Task
from clikqp.tracking import Tracking
from clikqp.trajectories import Trajectory


@dataclass(frozen=True)
class ObjectiveSpec:
    """One objective of a method: its catalog name, gain k0 (1/s), model order, parameters."""

    kind: str
    k0: float
    order: int = 1
    params: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class MethodSpec:
    """One row of the comparison: how a step is resolved, read from a [[methods]] table.

    The parameters the catalog's resolver, limit and objective entries declare are in
    `params` (radians for angles) and read as attributes too (`spec.damping`, `spec.p`).
    `where` is the row's field path ("methods[3]"), which build errors name.
    """

    name: str
    resolver: str
    objective: str = "none"  # the first objective's name ("none" without objectives)
    k0: float = 0.0
    order: int = 1
    objectives: tuple[ObjectiveSpec, ...] = ()
    limits: tuple[str, ...] = ()
    solver: str | None = None
    posture_gain: float = 0.0
    levels: tuple[tuple[str, ...], ...] = ()
    on_failure: str = "raise"
    fallback_solver: str | None = None
    resolution: str = "velocity"  # or "acceleration": the step solves for qddot
    params: dict[str, Any] = field(default_factory=dict)
    where: str = field(default="methods", compare=False)

    def __getattr__(self, name: str) -> Any:
        params = self.__dict__.get("params", {})
        if name in params:
            return params[name]
        raise AttributeError(f"MethodSpec has no field {name!r}")

    def with_changes(self, **changes: Any) -> MethodSpec:
        """Return a copy with fields or declared parameters (by name) changed."""
        params = {k: v for k, v in changes.items() if k in self.params}
        fields = {k: v for k, v in changes.items() if k not in params}
        return replace(self, params={**self.params, **params}, **fields)


@dataclass(frozen=True)
class TaskSpec(Mapping[str, Any]):
    """One task of the file: `[task]` or a `[[tasks]]` table.

    It reads as a mapping of the task's fields too: "type", "name", "field", "frame" and the
    parameters its catalog entry declares ("gain", "weight", ... ; "axes" for a position
    task), as `spec["gain"]`.

    Attributes:
        type: the catalog name of the task.
        name: the task's name (levels name it).
        field: its field path ("task", "tasks[1]").
        frame: the frame it moves (None: the model's end frame).
        params: what its catalog builder takes (gains in 1/s, costs, axes).
        trajectory: what it follows (None: it holds its start target).
    """

    type: str
    name: str
    field: str
    frame: str | None
    params: dict[str, Any]
    trajectory: Trajectory | None = None

    def _fields(self) -> dict[str, Any]:
        return {"type": self.type, "name": self.name, "field": self.field,
                "frame": self.frame, **self.params}

    def __getitem__(self, key: str) -> Any:
        return self._fields()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._fields())

    def __len__(self) -> int:
        return len(self._fields())

    def default_kd(self) -> tuple[float, str]:
        """Return the task's largest K_D (1/s) and the field it comes from: `kd`, else
        2 K of its (orientation) gain, the acceleration level's default."""
        if self.params.get("kd") is not None:
            return float(np.max(self.params["kd"])), "kd"
        gains = [("gain", self.params.get("gain"))]
        if self.params.get("orientation_gain") is not None:
            gains.append(("orientation_gain", self.params["orientation_gain"]))
        key, gain = max(((k, float(v)) for k, v in gains if v is not None),
                        key=lambda item: item[1], default=("gain", 0.0))
        return 2.0 * gain, key


@dataclass(frozen=True)
class Scenario:
    """A read scenario: everything needed to run each method on the same work.

    Attributes:
        path: the file.
        name: the scenario's name (the file's stem by default).
        description: one line.
        model: the robot, built once from `[robot]`.
        q0: the start (nq,) rad.
        trajectory: the primary (first) task's trajectory.
        task_specs: the tasks, in the file's order.
        dt: the step (s).
        duration: the run's length (s), a whole number of steps.
        methods: the method rows.
        solvers: the QP solvers of `clikqp run`.
        start_outside_limits: "reject" or "recover".
        raw: the TOML document as read.
        collision: `[[obstacles]]` and `[collision]`, if the file has them.
    """

    path: Path
    name: str
    description: str
    model: RobotModel
    q0: np.ndarray  # rad
    trajectory: Trajectory  # the primary (first) task's
    task_specs: tuple[TaskSpec, ...]
    dt: float
    duration: float
    methods: tuple[MethodSpec, ...]
    solvers: tuple[str, ...] = ("daqp",)
    start_outside_limits: str = "reject"
    raw: dict[str, Any] = field(default_factory=dict)
    collision: CollisionSpec | None = None

    @property
    def task_spec(self) -> TaskSpec:
        """Return the primary (first) task."""
        return self.task_specs[0]

    @property
    def task_names(self) -> tuple[str, ...]:
        """Return the tasks' names, in the file's order."""
        return tuple(spec.name for spec in self.task_specs)

    def make_tasks(self) -> tuple[list[Task], list[Tracking]]:
        """Return fresh tasks of this scenario and the trackings that feed them.

        The first task follows `[trajectory]`, the others their own `trajectory` table if
        they have one; a task without one holds the target it has at the start.
        """
        from clikqp.app.scenario.build import build_tasks

        return build_tasks(self)

    def method(self, name: str) -> MethodSpec:
        """Return the method row called `name` (KeyError naming the known ones)."""
        for spec in self.methods:
            if spec.name == name:
                return spec
        raise KeyError(f"{self.path}: no method {name!r}; known: {[m.name for m in self.methods]}")
