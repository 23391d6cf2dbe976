"""The stacked task of the non-QP resolvers (SNS, weighted least norm): one J and v per step."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.limits.base import Limit
from clikqp.resolvers.base import active_tasks
from clikqp.tasks.base import Task


class StackedTask:
    """The active tasks' rows stacked into one task, with buffers kept per set of tasks."""

    def __init__(self, tasks: Sequence[Task]) -> None:
        self.tasks = tuple(tasks)
        self._active: tuple[Task, ...] | None = None
        self._n = -1
        self._blocks: list[tuple[Task, np.ndarray, np.ndarray]] = []
        self._jacobian, self._v = np.empty((0, 0)), np.empty(0)

    def rows(self) -> int:
        """Return the number of rows (m) of the active tasks (0 when none is active)."""
        return sum(task.dim for task in self.tasks if task.active)

    def compute(self, config: Configuration, max_rows: int | None = None,
                proceed: Callable[[], bool] | None = None,
                ) -> tuple[np.ndarray, np.ndarray] | None:
        """Return (J (m, nv), v (m,)) of the active tasks, or None when no task is active.

        Args:
            config: the configuration the tasks are computed at.
            max_rows: None, or the most rows to compute: more give None (no task computed).
            proceed: None, or asked (once the rows are within `max_rows`, before any task
                is computed) whether to go on; False gives None.

        The arrays may be the resolver's buffers (several tasks) or a task's own (one task):
        read them before the next call.
        """
        active = active_tasks(self.tasks)
        if not active:
            return None
        if max_rows is not None:
            # The buffers of the same tasks have their row count: no sum per step.
            rows = (self._v.shape[0] if active == self._active and config.nv == self._n
                    else sum(task.dim for task in active))
            if rows > max_rows:
                return None
        if proceed is not None and not proceed():
            return None
        if len(active) == 1:
            return active[0].compute(config)
        if active != self._active or config.nv != self._n:
            self._active, self._n = active, config.nv
            rows = sum(task.dim for task in active)
            self._jacobian, self._v = np.empty((rows, config.nv)), np.empty(rows)
            # Each task's block of the buffers, as views made once (no slicing per step).
            self._blocks = []
            row = 0
            for task in active:
                block = slice(row, row + task.dim)
                self._blocks.append((task, self._jacobian[block], self._v[block]))
                row += task.dim
        for task, jacobian, v in self._blocks:
            # Item assignment copies as np.copyto does, without its dispatch (~0.6 us each).
            jacobian[...], v[...] = task.compute(config)
        return self._jacobian, self._v


def refuse_row_limits(resolver: str, limits: Sequence[Limit]) -> None:
    """Raise ModelInputError naming the limits that give inequality rows (boxes only here)."""
    rows = [limit for limit in limits if limit.gives_rows]
    if rows:
        names = ", ".join(getattr(limit, "name", type(limit).__name__) for limit in rows)
        raise ModelInputError(
            f"{resolver}: limits must be joint boxes (position, velocity); {names} gives "
            "inequality rows, which only the QP resolvers (weighted_qp, hierarchical_qp) honour"
        )
