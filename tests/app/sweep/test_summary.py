"""The summary's rates, medians, pairwise fractions and verdicts on rows made by hand."""

import math

import numpy as np
import pytest

from clikqp.app.sweep.stats import wilson
from clikqp.app.sweep.summary import Columns, summarize
from clikqp.app.sweep.tables import markdown
from tests.app.sweep.specs import tiny_spec

N = 100


def _row(run, method, solver, objective, p, posture, **metrics):
    return {"run": run, "arm": "paper_planar3", "method": method, "solver": solver,
            "status": "ok", "objective": objective, "objective_p": p,
            "posture_gain": posture, "drift_deg_count": 2, **metrics}


def _rows(margin_a, margin_b6, drift_last_a, drift_first_rep):
    rows = []
    for r in range(N):
        rows.append(_row(r, "OM A", "numpy", "om_a", None, 0.0, min_margin=margin_a[r],
                         drift_deg_first=5.0, drift_deg_last=drift_last_a[r],
                         max_error_m=2e-3 if r < 10 else 1e-5, violation_deg_max=0.0,
                         chatter_count=0, path_length_deg=100.0 + r, max_step_deg=0.1,
                         step_time_median_us=10.0))
        rows.append(_row(r, "OM B p=6", "numpy", "om_b", 6.0, 0.0, min_margin=margin_b6[r],
                         drift_deg_first=5.0, drift_deg_last=0.0, max_error_m=1e-5,
                         violation_deg_max=2.0 if r < 3 else 0.0, chatter_count=0))
        rows.append(_row(r, "WQP repeatable + bounds", "daqp", "om_a", None, 100.0,
                         min_margin=0.1, drift_deg_first=drift_first_rep[r], drift_deg_last=0.0,
                         max_error_m=1e-5, violation_deg_max=0.0, chatter_count=r % 2))
    return rows


@pytest.fixture
def spec(tmp_path):
    return tiny_spec(tmp_path)


def _summary(spec, rows):
    return summarize(Columns.from_rows(rows), spec)


def _verdict(summary, start):
    return next(v for v in summary.verdicts if v.claim.startswith(start))


def test_rates_and_medians_are_those_of_the_rows(spec):
    rng = np.random.default_rng(0)
    summary = _summary(spec, _rows(rng.uniform(0, 1, N), rng.uniform(0, 1, N),
                                   np.zeros(N), np.zeros(N)))
    om_a, om_b, rep = summary.rows[:3]
    assert (om_a["runs"], om_a["failed"]) == (N, 0)
    assert om_a["tracking_failure_rate"] == 0.10  # max error 2 mm in 10 of 100 runs
    assert (om_a["tracking_failure_low"], om_a["tracking_failure_high"]) == wilson(10, N)[1:]
    assert om_b["limit_violation_rate"] == 0.03
    assert rep["chatter_rate"] == 0.5
    assert om_a["path_length_deg_median"] == np.median(100.0 + np.arange(N))
    assert om_a["path_length_deg_low"] <= om_a["path_length_deg_median"] <= om_a[
        "path_length_deg_high"]
    assert om_a["singular_crossing_n"] == 0 and math.isnan(om_a["singular_crossing_rate"])
    assert "| paper_planar3 | OM A | numpy | 100 | 0 |" in markdown(summary, spec)


def test_pairwise_fractions_count_ties_as_one_half(spec):
    margin_a = np.full(N, 0.2)
    margin_b = np.where(np.arange(N) < 60, 0.3, 0.2)  # 60 wins, 40 ties
    summary = _summary(spec, _rows(margin_a, margin_b, np.zeros(N), np.zeros(N)))
    pair = next(p for p in summary.pairs if p["method"] == "OM B p=6")
    assert pair["against"] == "OM A" and pair["runs"] == N and pair["ties"] == 40
    assert pair["larger_margin"] == pytest.approx(0.8)
    back = next(p for p in summary.pairs if p["method"] == "OM A")
    assert back["larger_margin"] == pytest.approx(0.2)


def test_the_best_objective_claim_holds_fails_or_stays_undecided(spec):
    zero = np.zeros(N)
    better = _summary(spec, _rows(np.full(N, 0.1), np.full(N, 0.2), zero, zero))
    assert _verdict(better, "OM B p = 6").verdict == "holds"
    worse = _summary(spec, _rows(np.full(N, 0.2), np.full(N, 0.1), zero, zero))
    assert _verdict(worse, "OM B p = 6").verdict == "does not hold"
    even = _summary(spec, _rows(np.full(N, 0.1), np.full(N, 0.1), zero, zero))
    assert _verdict(even, "OM B p = 6").verdict == "undecided"


def test_the_repetition_claims_compare_the_closing_rate_with_the_claim_rate(spec):
    margin = np.full(N, 0.1)
    # OM A's second period closes (drift < 0.1 deg) in 99 runs: Wilson low 0.946 >= 0.9.
    nearly = np.where(np.arange(N) < 99, 0.0, 1.0)
    summary = _summary(spec, _rows(margin, margin, nearly, np.zeros(N)))
    assert _verdict(summary, "the second period").verdict == "holds"
    assert _verdict(summary, "the repeatable").verdict == "holds"
    # Closing in 70 runs: the high end (0.78) is below 0.9.
    seventy = np.where(np.arange(N) < 70, 0.0, 1.0)
    summary = _summary(spec, _rows(margin, margin, seventy, seventy))
    assert _verdict(summary, "the second period").verdict == "does not hold"
    assert _verdict(summary, "the repeatable").verdict == "does not hold"
    # Closing in 90 runs: 0.9 lies inside [0.826, 0.945].
    ninety = np.where(np.arange(N) < 90, 0.0, 1.0)
    assert _verdict(_summary(spec, _rows(margin, margin, ninety, ninety)),
                    "the repeatable").verdict == "undecided"
