"""Typed exceptions: every failure a user can meet has its own class and a one-line message."""

from __future__ import annotations

__all__ = [
    "ClikqpError",
    "DamagedFileError",
    "FailedRunsError",
    "InfeasibleQPError",
    "ModelInputError",
    "NonFiniteError",
    "OutputError",
    "ScenarioError",
    "SizeLimitError",
    "SolverFailureError",
    "SolverNotAvailableError",
    "StartOutsideLimitsError",
    "StepError",
    "TargetNotSetError",
    "UsageError",
]


class ClikqpError(Exception):
    """Base class of every error clikqp raises on purpose."""

    exit_code = 1


class ScenarioError(ClikqpError):
    """A scenario file is malformed: names the file, the field, the value and what was expected."""

    exit_code = 2

    def __init__(self, path: str, field: str, message: str, value: object = None) -> None:
        self.path = str(path)
        self.field = field
        self.value = value
        shown = "" if value is None else f" (got {value!r})"
        super().__init__(f"{self.path}: field '{field}': {message}{shown}")


class ModelInputError(ClikqpError, ValueError):
    """Wrong shape, dtype or a non-finite value in q, targets, limits or gains."""

    exit_code = 3


class TargetNotSetError(ModelInputError):
    """A task was used (computed, or solved for) before its target was ever set: names it."""

    def __init__(self, task: object) -> None:
        self.task = task
        super().__init__(
            f"{task!r}: its target was never set; call set_target(...), "
            "set_target_from_configuration(config) or feed(sample) before the step"
        )


class StartOutsideLimitsError(ClikqpError, ValueError):
    """The start configuration lies outside the joint limits."""

    exit_code = 4

    def __init__(
        self,
        joints: list[str],
        q: list[float],
        lower: list[float],
        upper: list[float],
        where: str = "",
    ):
        self.joints, self.q, self.lower, self.upper = joints, q, lower, upper
        parts = [
            f"{j}={qi:.6g} not in [{lo:.6g}, {hi:.6g}]"
            for j, qi, lo, hi in zip(joints, q, lower, upper, strict=True)
        ]
        super().__init__(
            (f"{where}: " if where else "")
            + "start configuration outside the joint limits (rad): " + ", ".join(parts)
            + "; use start_outside_limits = 'recover' to drive it back inside"
        )


class StepError(ClikqpError):
    """A failure at one control step; carries the step index and time when known."""

    exit_code = 5

    def __init__(self, message: str, step: int | None = None, time: float | None = None):
        self.step, self.time, self.detail = step, time, message
        super().__init__(self._render())

    def _render(self) -> str:
        where = "" if self.step is None else f"step {self.step}"
        if self.time is not None:
            where += f"{', ' if where else ''}t={self.time:.6g} s"
        return f"{where}: {self.detail}" if where else self.detail

    def at(self, step: int, time: float) -> StepError:
        """Return this error with its step index and time (s) filled in."""
        self.step, self.time = step, time
        self.args = (self._render(),)
        return self


class InfeasibleQPError(StepError):
    """The step's QP has no solution: lists the bounds that conflict."""

    exit_code = 6


class SolverFailureError(StepError):
    """The QP solver returned no usable solution (failed, NaN, or did not converge)."""

    exit_code = 7


class NonFiniteError(StepError):
    """A target, velocity or configuration became NaN or infinite during a run."""

    exit_code = 8


class SolverNotAvailableError(ClikqpError, ValueError):
    """A solver was asked for that is not installed; names the installed ones."""

    exit_code = 9

    def __init__(self, solver: str, available: list[str], where: str = ""):
        self.solver, self.available = solver, available
        super().__init__(
            (f"{where}: " if where else "")
            + f"QP solver '{solver}' is not available; installed solvers: "
            + (", ".join(sorted(available)) or "none")
        )


class UsageError(ClikqpError):
    """The command line asks for something its inputs do not have (an unknown method name)."""

    exit_code = 2


class SizeLimitError(UsageError):
    """An input asks for more memory or work than is accepted, refused before any of it is
    allocated: names the field or flag, the value, the estimate and the limit."""

    def __init__(self, where: str, value: object, estimate: str, limit: str, hint: str = ""):
        self.where, self.value, self.estimate, self.limit = where, value, estimate, limit
        super().__init__(f"{where}: {value!r} is too large: {estimate}, above the limit of "
                         f"{limit}" + (f"; {hint}" if hint else ""))


class DamagedFileError(UsageError):
    """Files clikqp wrote earlier cannot be read back (truncated, empty, not its format):
    names each file, what is wrong with it and the way out."""

    def __init__(self, message: str, paths: list[str]):
        self.paths = paths
        super().__init__(message)


class OutputError(ClikqpError):
    """An output folder, file or stdout cannot be created or written: names it and the cause."""

    exit_code = 10

    def __init__(self, message: str, path: object = None):
        self.path = None if path is None else str(path)
        super().__init__(message)


class FailedRunsError(ClikqpError):
    """Some methods or jobs of a command failed; the others ran and every one is recorded.

    Its message and exit code are those of the first failure, as the library raised it.
    """

    def __init__(self, message: str, failed: list[dict], total: int, exit_code: int):
        self.failed, self.total = failed, total  # the failed records and the number of jobs
        self.exit_code = exit_code
        super().__init__(message)


# Exit codes of the command line that are not an error class's own (see README, "Failures").
EXIT_INTERNAL_ERROR = 70  # an unexpected exception: a bug in clikqp (sysexits' EX_SOFTWARE)
EXIT_INTERRUPTED = 130  # SIGINT (Ctrl-C): 128 + 2, as a shell reports it
EXIT_BROKEN_PIPE = 141  # stdout closed early (`| head`): 128 + SIGPIPE, as a shell reports it
EXIT_TERMINATED = 143  # SIGTERM: 128 + 15
