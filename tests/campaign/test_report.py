"""The reproduction report: rows line up with the thesis's numbers, helper known answers."""

import math

import numpy as np
import pytest

from elsa_hitl.campaign.axes import AXES, get_axis
from elsa_hitl.campaign.report import report_table, reproduction_report, summary
from elsa_hitl.campaign.report_findings import FINDINGS
from elsa_hitl.campaign.report_numbers import (
    TEXT_NUMBERS,
    band,
    bias_share_of_change,
    bias_share_of_shrinkage,
    block_correlation,
    regulariser_scale,
)
from elsa_hitl.campaign.results import RunResults
from elsa_hitl.campaign.thesis_numbers import BASELINE
from elsa_hitl.learn.opi import History


def hist(delta, best, stop_rule):
    """An OPI history with only what the report reads."""
    return History(delta=list(delta), solver=[], S=[], stop_rule=stop_rule, best=best)


def thesis_as_run() -> RunResults:
    """A run whose metrics are exactly the thesis's reported numbers."""
    S = np.eye(10)
    h = hist([10.0, 5.0, 4.0, 3.35, 6.0, 5.5, 7.0], best=3, stop_rule="limit_cycle")
    ablations = {a.name: {v: dict(m) for v, m in a.reported.items()} for a in AXES}
    tau5 = get_axis("R_a_per_dim_scale").reported["1,1,5"]
    return RunResults(
        baseline={**BASELINE, "n_pseudo_transitions": 83200},
        ablations=ablations,
        retained=dict(tau5) | {k: v for k, v in BASELINE.items() if k not in tau5},
        decisions=[
            {
                "axis": a,
                "decision": "adopt" if a == "R_a_per_dim_scale" else "keep baseline",
                "value": "1,1,5" if a == "R_a_per_dim_scale" else None,
            }
            for a in (axis.name for axis in AXES)
        ],
        S=S,
        history=h,
        small_history=hist([12.0, 3.82, 13.5, 4.0], best=1, stop_rule="no_progress"),
        n_small=15,
        baseline_values={a.name: a.thesis_baseline for a in AXES},
    )


def test_table_rows_line_up_with_the_thesis():
    rows = reproduction_report(thesis_as_run())
    numeric = [
        r
        for r in rows
        if r["finding holds here"] == ""
        and isinstance(r["thesis (real data)"], float)
        and r["quantity"] not in {t.quantity for t in TEXT_NUMBERS}
    ]
    # every transcribed number of the thesis's tables appears once, matched to the same key
    n_table = len(BASELINE) + sum(len(m) for a in AXES for m in a.reported.values())
    assert len(numeric) == n_table
    for r in numeric:
        assert r["this run (simulated)"] == pytest.approx(r["thesis (real data)"]), r
    # and the text numbers are all present, in the order of the chapters
    quantities = [r["quantity"] for r in rows]
    assert all(t.quantity in quantities for t in TEXT_NUMBERS)
    ranks = ["8.1", "8.2", "8.3", "8.4", "B", "C", "D", "E", "F", "G"]
    first = [next(i for i, c in enumerate(ranks) if r["section"].startswith(c)) for r in rows]
    assert first == sorted(first)


def test_axis_findings_hold_when_the_run_is_the_thesis():
    rows = reproduction_report(thesis_as_run())
    findings = [r for r in rows if r["finding holds here"]]
    assert len(findings) >= len(FINDINGS)
    axis_rows = [r for r in findings if "(Table" in r["section"] or r["section"] == "8.2 / C"]
    assert axis_rows and all(r["finding holds here"] == "yes" for r in axis_rows), axis_rows
    counts = summary(rows)
    assert counts["findings"] == len(findings)
    assert counts["hold"] + counts["do_not_hold"] + counts["undecided"] == counts["findings"]


def test_regulariser_scale_reproduces_the_thesis_arithmetic():
    """Appendix G.1: N = 83,200, RMSE 1.18, ||S||_F 35.31 -> fit 1.15e5, parity about 92,
    1 % at about 0.9, share about 1e-5 at lambda_reg = 1e-3."""
    g = regulariser_scale(
        {"n_pseudo_transitions": 83200, "bellman_rmse": 1.18, "S_frobenius": 35.31}
    )
    assert g["fit"] == pytest.approx(1.15e5, rel=0.01)
    assert g["reg_per_lambda"] == pytest.approx(1247, rel=0.001)
    assert g["parity"] == pytest.approx(92, rel=0.02)
    assert g["one_percent"] == pytest.approx(0.92, rel=0.02)
    assert g["share_at_1e-3"] == pytest.approx(1.08e-5, rel=0.02)


def test_matrix_helpers_known_answers():
    ref = np.zeros((10, 10))
    S = ref.copy()
    S[0, 0], S[3, 3] = 3.0, 4.0  # |dS11| / ||dS|| = 3 / 5
    assert bias_share_of_change(S, ref) == pytest.approx(0.6)
    big, small = np.diag([10.0] + [1.0] * 9), np.diag([8.0] + [1.0] * 9)
    assert bias_share_of_shrinkage(small, big) == pytest.approx(1.0)  # only S[1,1] shrank
    rng = np.random.default_rng(0)
    A = rng.normal(size=(10, 10))
    assert block_correlation(2.0 * A + 1.0, A) == pytest.approx(1.0)
    assert band(hist([5.0, 4.0, 1.0, 2.0, 3.0], 2, "x"), 3) == (1.0, 3.0)
    assert all(math.isnan(x) for x in band(hist([1.0], 0, "x"), 5))


def test_report_table_formats_cells():
    t = report_table([{"a": 1.234567, "b": float("nan"), "c": 3, "d": "text"}])
    assert list(t.iloc[0]) == ["1.235", "-", "3", "text"]


def _verdict(name, run):
    test = next(t for _, claim, t in FINDINGS if t.__name__ == name)
    return test(run, 5)


def test_run_level_verdicts_test_the_magnitude_and_can_be_not_testable():
    """Table 8.2 holds only for R_a = 1,1,5; "relaxes both limitations" needs each to fall by
    10 % and is not testable when nothing was adopted (the retained model is the baseline)."""
    import dataclasses

    thesis = thesis_as_run()
    assert _verdict("_f_only_ra_adopted", thesis)[2] is True
    assert _verdict("_f_retained_improves", thesis)[2] is True  # -55 % and -34 %
    other = [dict(d) | ({"value": "1,5,5"} if d["decision"] == "adopt" else {})
             for d in thesis.decisions]  # fmt: skip
    assert _verdict("_f_only_ra_adopted", dataclasses.replace(thesis, decisions=other))[2] is False
    flat = dict(thesis.retained) | {"saturated_at_least_one": 1.0}
    stuck = dataclasses.replace(
        thesis, baseline=dict(thesis.baseline) | {"saturated_at_least_one": 1.0}, retained=flat
    )  # 100 % -> 100 %: the sensitivity alone does not make "both"
    assert _verdict("_f_retained_improves", stuck)[2] is False
    none = [dict(d) | {"decision": "keep baseline", "value": None} for d in thesis.decisions]
    kept = dataclasses.replace(thesis, decisions=none, retained=dict(thesis.baseline))
    assert _verdict("_f_retained_improves", kept)[2] is None
    rows = reproduction_report(kept)
    row = next(r for r in rows if r["quantity"].startswith("the retained configuration relaxes"))
    assert row["finding holds here"] == "not testable here"
    assert summary(rows)["undecided"] >= 1


def test_the_band_verdict_needs_two_bands_and_a_real_narrowing():
    """ "More transitions narrow the band" is not testable when a run was still contracting at
    its iteration limit (no band), and holds only for a narrowing of NARROWED or more."""
    import dataclasses

    from elsa_hitl.campaign.report_findings import NARROWED

    thesis = thesis_as_run()
    # from i = 2: the small run's band [3.82, 13.5] (width 9.68), all transitions' [3.35, 7.0]
    # (width 3.65): narrower by 62 %; then a band only 27 % narrower
    test = next(t for _, _, t in FINDINGS if t.__name__ == "_f_band_narrows")
    assert test(thesis, 2)[2] is True
    barely = hist([10.0, 3.82, 13.5 - 0.9 * NARROWED * 9.68], best=1, stop_rule="plateau")
    assert test(dataclasses.replace(thesis, history=barely), 2)[2] is False
    contracting = hist([10.0, 5.0, 4.0, 3.0], best=3, stop_rule="max_iterations")
    verdict = test(dataclasses.replace(thesis, history=contracting), 2)
    assert verdict[2] is None and "max_iterations" in verdict[1]
    from elsa_hitl.campaign.report_numbers import TEXT_NUMBERS

    b3 = next(t for t in TEXT_NUMBERS if t.quantity.startswith("band with all"))
    assert b3.ours(dataclasses.replace(thesis, history=contracting), 2).startswith("no band")
