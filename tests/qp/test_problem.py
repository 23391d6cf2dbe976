"""Every backend checks a problem's shapes and dtypes before any solver sees it (issue #12).

A malformed problem raises ModelInputError naming the argument with the expected and the actual
shape (or dtype), on every solver and both paths, on the first call and on a warm one (after a
good problem has set up the structure), and the solver is never called.
"""

from __future__ import annotations

import numpy as np
import pytest

from clikqp.errors import ModelInputError
from clikqp.qp import QP, SOLVERS, check_qp, make_backend

P3 = np.array([[2.0, 0.5, 0.0], [0.5, 1.0, 0.1], [0.0, 0.1, 1.5]])
Q3 = np.array([-4.0, 1.0, 0.5])
BOX = {"lb": -np.ones(3), "ub": np.ones(3)}
ROW = {"G": np.array([[1.0, 1.0, 0.0]]), "h": np.array([0.5])}
EQ = {"A": np.array([[0.0, 0.0, 1.0]]), "b": np.array([0.1])}
GOOD = {"P": P3, "q": Q3, **ROW, **EQ, **BOX}

# name -> (changes to GOOD, what the message must say)
MALFORMED = {
    "P 2x2 with q of size 3": ({"P": np.eye(2)}, r"P must have shape .*\(3, 3\), got \(2, 2\)"),
    "P not square": ({"P": np.ones((3, 2))}, r"P must have shape .*\(3, 3\), got \(3, 2\)"),
    "P flat": ({"P": np.ones(9)}, r"P must have shape .*\(3, 3\), got \(9,\)"),
    "q a column": ({"q": Q3[:, None]}, r"q must have shape \(n,\), got \(3, 1\)"),
    "q a scalar": ({"q": 1.0}, r"q must have shape \(n,\), got \(\)"),
    "G with 2 columns": ({"G": np.ones((1, 2))}, r"G must have shape .*\(1, 3\), got \(1, 2\)"),
    "h longer than G": ({"h": np.ones(2)}, r"G must have shape .*\(2, 3\), got \(1, 3\)"),
    "h a matrix": ({"h": np.ones((1, 1))}, r"h must have shape \(m,\), got \(1, 1\)"),
    "G without h": ({"h": None}, "G is given without h"),
    "h without G": ({"G": None}, "h is given without G"),
    "A with 4 columns": ({"A": np.ones((1, 4))}, r"A must have shape .*\(1, 3\), got \(1, 4\)"),
    "b without A": ({"A": None}, "b is given without A"),
    "lb of size 2": ({"lb": -np.ones(2)}, r"lb must have shape .*\(3,\), got \(2,\)"),
    "ub a column": ({"ub": np.ones((3, 1))}, r"ub must have shape .*\(3,\), got \(3, 1\)"),
    "complex P": ({"P": P3.astype(complex)}, "P must hold real numbers.*complex128"),
    "object q": ({"q": Q3.astype(object)}, "q must hold real numbers.*object"),
    "bool lb": ({"lb": np.zeros(3, dtype=bool)}, "lb must hold real numbers.*bool"),
    "string h": ({"h": np.array(["a"])}, "h must hold real numbers"),
    "P missing": ({"P": None}, "P is missing"),
}
PATHS = [(s, f) for s in SOLVERS for f in (True, False)]
PATH_IDS = [f"{s}-{'native' if f else 'qpsolvers'}" for s, f in PATHS]


def malformed(case: str) -> dict[str, object]:
    changes, _ = MALFORMED[case]
    return {**GOOD, **changes}


def forbid_solver_calls(monkeypatch: pytest.MonkeyPatch, backend: object) -> None:
    def called(*args: object, **kwargs: object) -> None:
        raise AssertionError("the solver was called with a malformed problem")

    monkeypatch.setattr(backend, "_solve_once", called)
    monkeypatch.setattr("qpsolvers.solve_problem", called)


@pytest.mark.parametrize(("solver", "fast"), PATHS, ids=PATH_IDS)
@pytest.mark.parametrize("case", list(MALFORMED))
def test_a_malformed_problem_is_refused_before_any_solver_call(
    monkeypatch, solver, fast, case
) -> None:
    _, message = MALFORMED[case]
    backend = make_backend(solver, fast=fast)
    forbid_solver_calls(monkeypatch, backend)
    with pytest.raises(ModelInputError, match=message) as info:
        backend.solve(**malformed(case))
    assert solver in str(info.value)


@pytest.mark.parametrize(("solver", "fast"), PATHS, ids=PATH_IDS)
@pytest.mark.parametrize("case", ["P 2x2 with q of size 3", "lb of size 2", "h longer than G",
                                  "complex P", "G without h"])
def test_a_malformed_problem_is_refused_after_a_good_one_set_up_the_solver(
    monkeypatch, solver, fast, case
) -> None:
    backend = make_backend(solver, fast=fast)
    backend.solve(**GOOD)  # the structure is cached: the next call takes the warm path
    forbid_solver_calls(monkeypatch, backend)
    with pytest.raises(ModelInputError, match=MALFORMED[case][1]):
        backend.solve(**malformed(case))


@pytest.mark.parametrize(("solver", "fast"), PATHS, ids=PATH_IDS)
def test_real_data_of_other_dtypes_and_layouts_is_solved_as_float64(solver, fast) -> None:
    backend = make_backend(solver, fast=fast)
    expected = make_backend(solver, fast=fast).solve(**GOOD)
    odd = {
        **GOOD,
        "P": np.asfortranarray(P3),
        "q": Q3.astype(np.float32),
        "lb": -np.ones(3, dtype=np.int64),
        "ub": np.ones(6)[::2],
        "G": np.ones((1, 6))[:, ::2] * 1.0,
        "b": [0.1],
    }
    np.testing.assert_allclose(backend.solve(**odd), expected, atol=1e-6)
    np.testing.assert_allclose(backend.solve(**GOOD), expected, atol=1e-6)


def test_check_qp_returns_float64_arrays_and_drops_rows_without_entries() -> None:
    qp = check_qp("test", P3.astype(int), [1, 2, 3], G=np.empty((0, 3)), h=np.empty(0),
                  lb=-np.ones(3))
    assert isinstance(qp, QP)
    assert qp.P.dtype == np.float64 and qp.q.dtype == np.float64 and qp.P.flags.c_contiguous
    assert qp.G is None and qp.h is None and qp.ub is None
    assert qp.layout == (3, 0, 0, 1, 0)


@pytest.mark.parametrize(
    ("bounds", "message"),
    [
        ({"lb": np.array([0.0, 2.0, 0.0]), "ub": np.ones(3)}, r"lb\[1\]=2 > ub\[1\]=1"),
        ({"lb": np.array([0.0, np.inf, 0.0])}, r"lb\[1\]=inf, ub\[1\]=inf leave no room"),
        ({"ub": np.array([0.0, 1.0, -np.inf])}, r"lb\[2\]=-inf, ub\[2\]=-inf leave no room"),
    ],
)
def test_bounds_that_leave_no_room_are_infeasible_before_any_solver_call(bounds, message):
    from clikqp.errors import InfeasibleQPError

    with pytest.raises(InfeasibleQPError, match=message):
        check_qp("test", P3, Q3, **bounds)


def test_the_compiled_check_confirms_exactly_the_clean_cached_layout() -> None:
    from clikqp import kernels

    qp = check_qp("test", **GOOD)
    layout = qp.layout
    assert layout == (3, 1, 1, 1, 1)
    assert kernels.qp_check(layout, *qp.args().values())
    for change in ({"P": np.eye(2)}, {"lb": None}, {"h": np.array([np.nan])},
                   {"q": Q3.astype(np.float32)}, {"P": np.asfortranarray(P3)},
                   {"ub": -2.0 * np.ones(3)}):
        args = {**qp.args(), **change}
        assert not kernels.qp_check(layout, *args.values()), change
    # G and A may be any view: every backend copies them into its own layout.
    strided = {**qp.args(), "G": np.ones((1, 6))[:, ::2]}
    assert kernels.qp_check(layout, *strided.values())


def test_non_finite_data_names_the_vector_its_role_and_the_entries() -> None:
    from clikqp.errors import SolverFailureError

    P, q = np.eye(3), np.array([0.0, np.nan, np.inf])
    with pytest.raises(SolverFailureError, match=r"q \(the cost's linear term\) has NaN or inf "
                                                 r"at \[1, 2\]"):
        check_qp("daqp", P, q)
    P[0, 2] = np.nan
    with pytest.raises(SolverFailureError, match=r"P \(the cost's Hessian\) has NaN or inf at "
                                                 r"\[\(0, 2\)\]"):
        check_qp("daqp", P, np.zeros(3))
    with pytest.raises(SolverFailureError, match=r"ub \(the upper bound\) has NaN or inf at \[0\]"):
        check_qp("daqp", np.eye(3), np.zeros(3), ub=np.array([np.nan, 1.0, 1.0]))


def test_a_task_whose_rows_are_not_finite_is_named_with_the_qp_vector() -> None:
    from clikqp.configuration import Configuration
    from clikqp.errors import SolverFailureError
    from clikqp.resolvers.weighted_qp import WeightedQP
    from clikqp.tasks.position import PositionTask
    from tests.helpers import paper_planar_arm

    config = Configuration(paper_planar_arm(), np.array([0.1, 0.2, 0.3]))
    with np.errstate(over="ignore"):  # its acceleration gains K^2 overflow too
        task = PositionTask(axes=("x", "y"), gain=1e308)  # finite gain, overflowing rows
    task.set_target(config.position + 1e10)
    with np.errstate(all="ignore"), pytest.raises(
            SolverFailureError, match=r"q \(the cost's linear term\).*; from PositionTask\("
                                      r"axes='xy', frame=None, gain=1e\+308"):
        WeightedQP([task]).velocity(config, 0.0, 1e-3)
