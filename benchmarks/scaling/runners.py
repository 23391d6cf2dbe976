"""clikqp's and pink's steps on a workload, as runners of benchmarks/step's interleaved loop."""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np
import pinocchio as pin

from benchmarks.scaling.workloads import DT, Workload
from benchmarks.step.settings import QPSOLVERS_SETTINGS
from clikqp.configuration import Configuration

Array = np.ndarray


class ClikqpRunner:
    """clikqp's step as `simulate` runs it: feed the target at t = k dt, resolver.velocity,
    Configuration.integrate. Untimed after each step: the position error of the tracked
    frame and, for the QPs, which path answered (qp/low_rank.py)."""

    def __init__(self, workload: Workload, resolver: str, solver: str) -> None:
        self.label = resolver
        self.workload = workload
        stack = workload.stack()
        self.tracking = stack.tracking
        self.frame = getattr(stack.tracked, "frame", None) or workload.arm.end_frame
        self.resolver = workload.resolver(resolver, stack, solver)
        self.config = Configuration(workload.arm, workload.q0)
        self.rewind()

    def rewind(self) -> None:
        """Go back to q0, clear the statistics."""
        self.config.update(self.workload.q0)
        self.max_error = 0.0
        self.paths: Counter[str] = Counter()

    def step(self, k: int) -> None:
        """Run step k from t = k dt."""
        self.tracking.update(k * DT)
        self.config.integrate(self.resolver.velocity(self.config, k * DT, DT), DT)

    def after(self, k: int) -> None:
        """Record the position error at q_{k+1} against the target of step k + 1 and the path."""
        assert self.workload.targets is not None
        target = self.workload.targets.position[k + 1]
        error = float(np.linalg.norm(self.config.frame_position(self.frame) - target))
        self.max_error = max(self.max_error, error)
        for level, path in enumerate(_low_rank_paths(self.resolver)):
            if path is not None:
                self.paths[f"{level}:{path}"] += 1

    @property
    def q(self) -> Array:
        """Return the current configuration (rad)."""
        return self.config.q


def _low_rank_paths(resolver: Any) -> list[str | None]:
    """Return the path that answered each QP level at the last step ("free", "active set" or
    "solver"; None for a level without the low-rank path): the hierarchical QP's levels, or
    the weighted QP's one."""
    levels = getattr(resolver, "_free", None)
    if isinstance(levels, list):
        return [None if level is None else level.path or "solver" for level in levels]
    found = getattr(resolver, "_low_rank", None)
    return [] if found is None else [found.path or "solver"]


class PinkRunner:
    """pink's step: configuration.update(q), the tracked FrameTask's target of step k + 1,
    solve_ik with the same tasks, ConfigurationLimit (gain 1) + VelocityLimit and the
    benchmark's solver settings, q += v dt."""

    label = "pink"

    def __init__(self, workload: Workload, solver: str) -> None:
        import pink
        from pink.limits import ConfigurationLimit, VelocityLimit

        model = pin.Model(workload.arm.model)  # pink attaches attributes to its model
        self.workload = workload
        self.solve_ik = pink.solve_ik
        self.configuration = pink.Configuration(model, model.createData(), workload.q0)
        self.tracked, self.tasks = workload.pink_tasks()
        self.options: dict[str, Any] = {
            "solver": solver, **QPSOLVERS_SETTINGS[solver],
            "limits": [ConfigurationLimit(model, config_limit_gain=1.0), VelocityLimit(model)],
        }
        self.frame_id = model.getFrameId(self.tracked.frame)
        self.error: str | None = None
        self.rewind()

    def rewind(self) -> None:
        """Go back to q0, clear the tracking error."""
        self.q = self.workload.q0.copy()
        self.max_error = 0.0

    def step(self, k: int) -> None:
        """Run step k: track the target of step k + 1."""
        if self.error is not None:
            return
        targets = self.workload.targets
        assert targets is not None
        try:
            self.configuration.update(self.q)
            self.tracked.set_target(pin.SE3(targets.rotation[k + 1], targets.position[k + 1]))
            v = self.solve_ik(self.configuration, self.tasks, DT, **self.options)
            self.q += DT * v
        except Exception as exc:  # pink's failure is reported, the other runners go on
            self.error = f"{type(exc).__name__}: {exc}"

    def after(self, k: int) -> None:
        """Record the position error at q_k (the configuration pink updated) against step k."""
        if self.error is None and self.workload.targets is not None:
            placement = self.configuration.data.oMf[self.frame_id]
            error = float(np.linalg.norm(placement.translation
                                         - self.workload.targets.position[k]))
            self.max_error = max(self.max_error, error)
