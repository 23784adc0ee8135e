"""Stage `calibration` on a small cohort: its tables, its factors and what the clinic reads."""

import json

import numpy as np
import pandas as pd
import pytest

from elsa_hitl.clinic.calibration import cohort_calibration, inflate
from elsa_hitl.evaluation.calibration import cqr_scores
from elsa_hitl.learn.config import DEFAULT_OPI
from elsa_hitl.stages.calibration import TABLES, run_calibration

LEVEL = 0.9
SMALL = dict(cohort_seed=20260101, seed=20261214, exploration=20, deployed=2, config=DEFAULT_OPI,
             resamples=5, ensemble_seed=1, level=LEVEL, progress=False)  # fmt: skip
"""The closed_loop / default_opi / clinic settings of a small calibration."""


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    root = tmp_path_factory.mktemp("calibration")
    out = run_calibration(3, 1, 0, 0, root=root, **SMALL)
    return root, out


def test_the_stage_writes_its_tables_without_wall_times(run):
    root, _ = run
    folder = root / "data" / "calibration"
    for name in (*TABLES, "summary"):
        table = pd.read_csv(folder / f"{name}.csv")
        assert len(table) > 0
        assert not [c for c in table.columns if c.startswith("seconds")]
    assert len(pd.read_csv(folder / "objective.csv")) == 3 * 20  # one query per walked block
    metrics = json.loads((root / "data" / "metrics" / "calibration.json").read_text())
    assert metrics["queries"] == 60 and metrics["participant_runs"] == 3
    assert set(metrics["factors"]) == {"d_plant", "theta_trig", "tau_lim", "next_block_reward"}


def test_the_factors_are_the_conformal_quantile_of_the_cohorts_scores(run):
    """Independent computation: the ceil((n + 1) level)-th smallest score, and in-sample the
    inflated intervals then cover at least that many queries (the conformal property)."""
    root, out = run
    cal = cohort_calibration(root / "data" / "calibration")
    assert cal == out.factors and cal.applies_to(DEFAULT_OPI, LEVEL, 5)
    par = pd.read_csv(root / "data" / "calibration" / "parameters.csv")
    for i, factor in enumerate(cal.parameter_factors):
        f = par[par["index"] == i]
        floor = cal.parameter_floors[i]
        atol = 1e-6 * DEFAULT_OPI.bounds.half_range[i]
        scores = np.sort(cqr_scores(f["low"], f["high"], f["target"], floor, atol))
        k = int(np.ceil((len(scores) + 1) * LEVEL))
        assert factor == scores[k - 1]
        lo, hi = inflate(f["low"], f["high"], factor, floor)
        y = f["target"].to_numpy()
        inside = (np.abs(y - (lo + hi) / 2) <= atol) | ((lo - 1e-12 <= y) & (y <= hi + 1e-12))
        assert inside.sum() >= k
    obj = pd.read_csv(root / "data" / "calibration" / "objective.csv")
    lo, hi = inflate(obj["low"], obj["high"], cal.objective_factor, cal.objective_floor)
    covered = (lo - 1e-12 <= obj["j_pipeline"]) & (obj["j_pipeline"] <= hi + 1e-12)
    assert covered.sum() >= int(np.ceil((len(obj) + 1) * LEVEL))
    assert "3 participants" in cal.source and "simulated" in cal.source


def test_a_cohort_of_one_is_refused(tmp_path):
    with pytest.raises(ValueError, match=r"calibration\.participants"):
        run_calibration(1, 1, 0, 0, root=tmp_path, **SMALL)


def test_the_numbers_do_not_depend_on_the_worker_processes(run):
    """Three tasks of one participant each on two worker processes (started as the study's
    cluster starts them) give the tables of the stage's in-process run, row for row."""
    from elsa_hitl.evaluation.calibration import calibrate_cohort

    _, out = run
    pooled = calibrate_cohort(3, SMALL["cohort_seed"], out.settings, 1, workers=2, chunk=1,
                              progress=False)  # fmt: skip
    for name in TABLES:
        mine, theirs = getattr(pooled, name), getattr(out.result, name)
        timings = [c for c in mine.columns if c.startswith("seconds")]
        pd.testing.assert_frame_equal(
            mine.drop(columns=timings), theirs.drop(columns=timings), check_exact=True
        )
