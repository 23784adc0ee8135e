"""Calibration of the clinic's intervals and coverage warning (evaluation.calibration)."""

import numpy as np
import pandas as pd
import pytest

from elsa_hitl.clinic.ensemble import Coverage
from elsa_hitl.device import TABLE_5_2
from elsa_hitl.evaluation.calibration import (
    CalibrationSettings,
    CohortCalibration,
    aligned_grid,
    best_bounded_step,
    calibrate_participant,
    conformal_factor,
    coverage_figure,
    cqr_scores,
    cross_conformal,
    hull_queries,
    inflate,
    joint_conformal,
    mesh,
    parameter_table,
    pipeline_reward,
    protocol_schedule,
    summarise,
    trust_region,
    walk_protocol,
)
from elsa_hitl.evaluation.episodes import ENV_STREAM, EpisodeSpec, strategy_stream, stream
from elsa_hitl.evaluation.strategies.opi import OPIStrategy, OPIStrategySettings
from elsa_hitl.evaluation.study import ClosedLoopSettings, deployment_settings
from elsa_hitl.learn.config import DEFAULT_OPI
from elsa_hitl.learn.opi import Normalisers
from elsa_hitl.sim.truth import RewardConfig, TruthScales
from tests.evaluation.fakes import QuadraticTruth, fake_walk, unit

LO, HI, HALF = TABLE_5_2.lower, TABLE_5_2.upper, TABLE_5_2.half_range
H = 0.5 * HALF  # the default trust region's half-widths


def _queries(rng, m=40):
    return LO + (HI - LO) * rng.random((m, 3))


def _bumpy(p):
    """A multimodal objective on the box (several local maxima per trust region)."""
    u = unit(np.atleast_2d(p))
    return np.sin(7 * u[:, 0]) * np.cos(5 * u[:, 1]) + 0.5 * np.sin(11 * u[:, 2] + u[:, 0])


def test_target_is_the_clipped_optimum_of_a_separable_quadratic():
    p_star = np.array([0.31, 8.2, 41.0])

    def quad(p):
        return -np.sum(((np.atleast_2d(p) - p_star) / HALF) ** 2, axis=1)

    params = np.vstack([_queries(np.random.default_rng(1)), p_star + np.array([0.01, -0.2, 1.0])])
    grid = mesh(aligned_grid(TABLE_5_2, H, 3))
    target, value = best_bounded_step(quad, params, H, TABLE_5_2, grid, quad(grid), 4)
    lo, hi = trust_region(params, H, TABLE_5_2)
    expected = np.clip(p_star, lo, hi)  # separable: the box maximum is the coordinate clip
    spacing = (H / 3) / 8  # the pattern search's final spacing
    assert np.all(np.abs(target - expected) <= spacing + 1e-12)
    assert np.all(target >= lo) and np.all(target <= hi)
    assert np.all(value >= quad(expected) - 0.01)
    # p* reachable from the last query: found to the final spacing, value near J* = 0
    assert np.all(np.abs(target[-1] - p_star) <= spacing) and value[-1] > -1e-3


def test_target_beats_every_grid_point_of_its_region():
    params = _queries(np.random.default_rng(2), 30)
    axes = aligned_grid(TABLE_5_2, H, 3)
    grid = mesh(axes)
    target, value = best_bounded_step(_bumpy, params, H, TABLE_5_2, grid, _bumpy(grid), 4)
    np.testing.assert_allclose(value, _bumpy(target))
    lo, hi = trust_region(params, H, TABLE_5_2)
    assert np.all((target >= lo) & (target <= hi))
    assert np.all((target >= LO) & (target <= HI))
    # an independent, finer grid of each region: no node beats the target
    for q in range(len(params)):
        fine = mesh([np.linspace(lo[q, i], hi[q, i], 9) for i in range(3)])
        assert value[q] >= _bumpy(fine).max() - 1e-12
        inside = np.all((grid >= lo[q]) & (grid <= hi[q]), axis=1)
        assert value[q] >= _bumpy(grid[inside]).max()


def test_the_aligned_grid_spans_the_box_at_a_third_of_the_region():
    axes = aligned_grid(TABLE_5_2, H, 3)
    assert [len(a) for a in axes] == [13, 13, 13]
    for a, lo, hi, h in zip(axes, LO, HI, H, strict=True):
        assert a[0] == lo and a[-1] == hi
        np.testing.assert_allclose(np.diff(a), h / 3)


def test_parameter_flags_equal_a_hand_count():
    # one query in the middle of the box, R = p +- H; four others near the bounds
    params = np.array([[0.25, 7.0, 35.0], [0.25, 7.0, 35.0], [0.02, 3.5, 58.0], [0.25, 7.0, 35.0]])
    lo, _ = trust_region(params, H, TABLE_5_2)
    low = np.array([[0.20, 6.0, 30.0], [0.375, 9.0, 47.5], [0.0, 3.0, 60.0], [0.24, 7.0, 22.5]])
    high = np.array([[0.30, 8.0, 40.0], [0.375, 9.0, 47.5], [0.05, 4.0, 60.0], [0.26, 7.0, 22.5]])
    target = np.array([[0.25, 8.5, 30.0], [0.375, 8.0, 47.5], [0.0, 3.0, 59.0], [0.30, 5.0, 22.5]])
    table = parameter_table(params, np.stack([low, high], axis=1), target, target, H, TABLE_5_2)
    covered = (low <= target) & (target <= high)  # the independent count (exact values)
    for i in range(3):
        rows = table[table["index"] == i].sort_values("query")
        np.testing.assert_array_equal(rows["covered"].to_numpy(), covered[:, i])
        np.testing.assert_array_equal(rows["region_lo"].to_numpy(), lo[:, i])
    by = table.set_index(["query", "index"])
    assert by.loc[(1, 0), "trivial"] and by.loc[(1, 0), "covered"]  # both on R's upper end
    assert by.loc[(1, 1), "degenerate"] and not by.loc[(1, 1), "trivial"]  # target interior
    assert by.loc[(2, 2), "degenerate"] and not by.loc[(2, 2), "trivial"]  # at 60, y = 59
    assert not by.loc[(2, 2), "covered"] and by.loc[(2, 2), "region_hi"] == 60.0
    assert not by.loc[(2, 0), "target_interior"]  # 0.0 is the box's (and R's) lower end
    assert by.loc[(3, 2), "trivial"] and by.loc[(3, 2), "covered"]  # lower end of R: 22.5
    assert int(table["covered"].sum()) == int(covered.sum()) == 7
    # summarise's raw figures are the same counts
    frame = table.assign(member=table["query"] % 2, participant="P", seed=0)
    result = CohortCalibration(frame, pd.DataFrame(), _empty_warnings(), pd.DataFrame())
    s = summarise(result, CalibrationSettings(n_boot=50)).set_index(["quantity", "subset", "kind"])
    for i, name in enumerate(("d_plant", "theta_trig", "tau_lim")):
        row = s.loc[(name, "all queries", "raw")]
        assert row["covered"] == covered[:, i].sum() and row["total"] == 4
    assert s.loc[("joint (3 parameters)", "all queries", "raw"), "covered"] == np.sum(
        covered.all(axis=1)
    )


def _empty_warnings():
    return pd.DataFrame({"member": [], "kind": [], "warned": []})


def test_coverage_figure_counts_and_intervals():
    covered = np.array([True] * 17 + [False] * 3)
    fig = coverage_figure(covered, np.repeat(np.arange(4), 5), n_boot=200)
    assert (fig["covered"], fig["total"], fig["rate"]) == (17, 20, 0.85)
    assert fig["ci_lo"] < 0.85 < fig["ci_hi"]
    assert 0.0 <= fig["cluster_lo"] <= fig["cluster_hi"] <= 1.0


def test_conformal_factor_restores_the_stated_coverage_on_held_out_data():
    rng = np.random.default_rng(3)
    n, level = 4000, 0.9
    sd = rng.uniform(0.5, 2.0, 2 * n)  # heteroscedastic truth; the interval knows the shape
    y = rng.normal(0.0, sd)
    for scale in (0.6, 2.5):  # under- (about 45 %) and over-covering (about 99 %) intervals
        low, high = -scale * sd, scale * sd
        raw = np.mean((low[n:] <= y[n:]) & (y[n:] <= high[n:]))
        assert abs(raw - level) > 0.05
        f = conformal_factor(cqr_scores(low[:n], high[:n], y[:n], 0.0), level)
        lo2, hi2 = inflate(low[n:], high[n:], f, 0.0)
        cal = np.mean((lo2 <= y[n:]) & (y[n:] <= hi2))
        assert abs(cal - level) < 0.02, (scale, raw, cal)
    # the cross-fitted version over two halves of "participants" does the same
    frame = pd.DataFrame(
        {"member": np.arange(2 * n) % 20, "low": -0.6 * sd, "high": 0.6 * sd, "y": y}
    )
    halves = (np.arange(0, 20, 2), np.arange(1, 20, 2))
    covered, width, factors = cross_conformal(frame, "y", 0.0, level, halves)
    assert abs(covered.mean() - level) < 0.02 and min(factors) > 0 and np.all(width > 0)


def test_joint_factor_gives_the_stated_joint_coverage():
    rng = np.random.default_rng(7)
    n, level = 3000, 0.9
    members = np.arange(2 * n) % 20
    frames = []
    for spread in (0.5, 1.0, 2.0):  # three parameters, each interval at 80 % alone
        y = rng.normal(0.0, spread, 2 * n)
        half = 1.2816 * spread
        frames.append(
            pd.DataFrame(
                {
                    "member": members,
                    "low": -half,
                    "high": half,
                    "target": y,
                    "region_lo": -100.0,
                    "region_hi": 100.0,
                }
            )
        )
    raw = np.all([(f["low"] <= f["target"]) & (f["target"] <= f["high"]) for f in frames], axis=0)
    assert abs(raw.mean() - 0.8**3) < 0.03
    halves = (np.arange(0, 20, 2), np.arange(1, 20, 2))
    covered, share, factors = joint_conformal(frames, (0.0, 0.0, 0.0), level, halves)
    assert covered.shape == (2 * n, 3) and abs(covered.all(axis=1).mean() - level) < 0.02
    assert all(f > 0 for f in factors) and np.all((share > 0) & (share < 1))


def test_conformal_edge_cases():
    assert conformal_factor([1.0, 2.0], 0.9) == float("inf")  # too few scores
    # y lies in the inflated interval exactly when its score is <= the factor, degenerate
    # intervals (the trust region's trivially covered edge) included
    rng = np.random.default_rng(8)
    low = rng.normal(size=400)
    high = low + np.where(rng.random(400) < 0.3, 0.0, rng.exponential(size=400))
    y = np.where(rng.random(400) < 0.2, (low + high) / 2, rng.normal(size=400))
    scores = cqr_scores(low, high, y, 0.1, atol=1e-12)
    assert np.isneginf(scores[y == (low + high) / 2]).all()
    for f in (-0.9, -0.3, 0.0, 0.4, 2.0):
        lo2, hi2 = inflate(low, high, f, 0.1)
        np.testing.assert_array_equal((lo2 <= y) & (y <= hi2), scores <= f)
    # a negative factor shrinks, never past the centre
    lo, hi = inflate(np.array([0.0]), np.array([2.0]), -5.0, 0.0)
    assert lo[0] == hi[0] == 1.0


def test_the_warning_fires_outside_and_never_on_strict_convex_combinations():
    rng = np.random.default_rng(4)
    states = rng.normal(size=(300, 6)) * [3, 0.2, 40, 0.3, 20, 5]
    cov = Coverage(states, np.zeros((1, 3)), states[:1], np.zeros((4, 6)), HALF)
    settings = CalibrationSettings(n_inside=20, n_outside=24, outside_margins=(0.01, 0.05, 0.25))
    x, kinds, outside = hull_queries(states, np.random.default_rng(5), settings)
    assert x.shape == (44, 6) and outside.sum() == 24 and len(kinds) == 44
    warned = np.array([not cov.inside_hull(q) for q in x])
    assert warned[outside].mean() == 1.0
    assert warned[~outside].mean() == 0.0
    # the construction is independent of the LP: outside points beat every state on a line
    assert {k for k in kinds if k.startswith("outside")} == {
        "outside: 1% beyond",
        "outside: 5% beyond",
        "outside: 25% beyond",
    }


def test_pipeline_reward_is_the_learner_formula():
    rng = np.random.default_rng(6)
    s = rng.normal(size=(5, 6))
    norm = Normalisers(np.zeros(6), np.full(6, 2.0), HALF)
    comfort, assistance = np.array([1.0, 3, 5, 7, 9]), np.array([2.0, 2, 4, 4, 8])
    reward = RewardConfig(lambda_h=0.3, alpha=0.25)
    got = pipeline_reward(s, comfort, assistance, norm, (comfort, assistance), reward)
    cz = (comfort - comfort.mean()) / comfort.std()
    az = (assistance - assistance.mean()) / assistance.std()
    want = 0.7 * -np.sum((s / 2.0) ** 2, axis=1) + 0.3 * (0.25 * cz + 0.75 * az)
    np.testing.assert_allclose(got, want)


@pytest.fixture(scope="module")
def fake_run():
    """Three short fake participants (quadratic truth), protocol walked in lockstep."""
    truths = [QuadraticTruth(), QuadraticTruth((0.1, 0.2, 0.95)), QuadraticTruth((0.7, 0.5, 0.3))]
    settings = CalibrationSettings(
        exploration=20, resamples=4, n_inside=4, n_outside=3, outside_margins=(0.05,)
    )

    def walk(members, params, rngs, previous, block):
        return [
            fake_walk(truths[m])([m], p[None, :], [r], None, block)[0]
            for m, p, r in zip(members, params, rngs, strict=True)
        ]

    keys = [(0, 0), (1, 0), (2, 1)]
    return truths, settings, walk, keys, walk_protocol([0, 1, 2], keys, walk, settings)


class FakeOracle:
    """Noise-free response of the fake environment (its states and ratings without noise)."""

    scales = TruthScales((1.0,) * 6, 0.0, 1.0, 0.0, 1.0)

    def __init__(self, truth):
        self.truth = truth

    def response(self, parameters):
        d = unit(parameters) - np.asarray(self.truth.u_star)
        j = self.truth.value(parameters)
        return 5.0 * np.hstack([d, d**2]), 10 + 10 * j, 9 + 8 * j


def test_protocol_is_the_deployment_studys_default_opi_exploration(fake_run):
    truths, settings, walk, keys, walked = fake_run
    m, seed = keys[1]
    settings_opi = OPIStrategySettings(settings.exploration, 3, DEFAULT_OPI)
    # the stream the deployment study's default_opi episode of (m, seed) draws from
    deployment = deployment_settings(ClosedLoopSettings()).strategies
    rng = strategy_stream(settings.seed, EpisodeSpec(m, seed, "default_opi"), deployment)
    strategy = OPIStrategy(rng, settings_opi, name="default_opi")
    previous = np.full((1, 3), np.nan)
    for b in range(settings.exploration):
        p = strategy.propose()
        env = stream(settings.seed, ENV_STREAM, m, seed, b)
        strategy.observe(walk([m], p[None, :], [env], previous, b)[0])
        previous = p[None, :]
    np.testing.assert_array_equal(
        protocol_schedule(m, seed, settings), np.stack([blk.parameters for blk in walked[1]])
    )
    res = calibrate_participant(walked[1], m, seed, FakeOracle(truths[m]), settings)
    # the deployed model's recommendation from every block is the calibration's
    got = res.parameters.pivot(index="query", columns="index", values="recommended").to_numpy()
    for q, blk in enumerate(walked[1]):
        p = np.asarray(blk.parameters)
        want = p + strategy.model.recommend(blk.states.mean(axis=0), p)
        np.testing.assert_allclose(got[q], want, rtol=0, atol=1e-12)


def test_calibrate_participant_tables_are_consistent(fake_run):
    truths, settings, _, _, walked = fake_run
    res = calibrate_participant(walked[0], 0, 0, FakeOracle(truths[0]), settings, "P0")
    par, obj, warn = res.parameters, res.objective, res.warnings
    assert len(par) == 3 * settings.exploration and len(obj) == settings.exploration
    t = settings.tol * HALF[par["index"].to_numpy()]
    recount = (par["low"] - t <= par["target"]) & (par["target"] <= par["high"] + t)
    np.testing.assert_array_equal(par["covered"].to_numpy(), recount.to_numpy())
    assert np.all(par["target"] >= par["region_lo"]) and np.all(par["target"] <= par["region_hi"])
    assert np.all(par["low"] <= par["high"]) and np.all(obj["low"] <= obj["high"])
    assert np.all(par["recommended"] >= par["region_lo"] - 1e-9)
    assert np.all(par["recommended"] <= par["region_hi"] + 1e-9)
    synthetic = warn[warn["outside"].notna()]
    assert synthetic["warned"].astype(bool).eq(synthetic["outside"].astype(bool)).all()
    assert set(res.summary) >= {"pipeline_slope", "truth_r", "discounted_target_moved"}


def test_summary_calibrates_on_the_other_half(fake_run):
    truths, settings, _, keys, walked = fake_run
    runs = [
        calibrate_participant(b, m, s, FakeOracle(truths[m]), settings, f"P{m}")
        for (m, s), b in zip(keys, walked, strict=True)
    ]
    result = CohortCalibration(
        pd.concat([r.parameters for r in runs], ignore_index=True),
        pd.concat([r.objective for r in runs], ignore_index=True),
        pd.concat([r.warnings for r in runs], ignore_index=True),
        pd.DataFrame([r.summary for r in runs]),
    )
    table = summarise(result, settings).set_index(["quantity", "subset", "kind"])
    raw = table.loc[("next-block objective", "J on the pipeline's scales", "raw")]
    assert raw["covered"] == result.objective["covered"].sum() and raw["total"] == 60
    cal = table.loc[("next-block objective", "J on the pipeline's scales", "calibrated")]
    assert np.isfinite(cal["factor_a"]) and np.isfinite(cal["factor_b"])
    warned = table.loc[("coverage warning fires", "outside: 5% beyond", "hit rate")]
    assert warned["rate"] == 1.0 and warned["total"] == 9


def _summary_row(quantity, subset, kind, rate, lo=None, hi=None):
    return {
        "quantity": quantity,
        "subset": subset,
        "kind": kind,
        "rate": rate,
        "cluster_lo": rate - 0.02 if lo is None else lo,
        "cluster_hi": rate + 0.02 if hi is None else hi,
    }


def test_acceptance_tests_each_target_on_its_band():
    from elsa_hitl.evaluation.calibration import acceptance

    rows = [
        _summary_row("d_plant", "all queries", "calibrated", 0.93),
        _summary_row("theta_trig", "all queries", "calibrated", 0.96),  # above the band
        _summary_row("tau_lim", "all queries", "calibrated", 0.85),  # on its edge
        _summary_row("joint (3 parameters)", "all queries", "calibrated jointly", 0.90),
        _summary_row("next-block objective", "J on the pipeline's scales", "calibrated", 0.80),
        _summary_row("coverage warning fires", "outside: 1% beyond", "hit rate", 0.89),
        _summary_row("coverage warning fires", "outside: 25% beyond", "hit rate", 1.0),
        _summary_row("coverage warning fires", "inside: convex mixture", "hit rate", 0.0),
        _summary_row("coverage warning fires", "inside: next to a vertex", "hit rate", 0.11),
        _summary_row(
            "coverage warning fires", "held-out block (same participant)", "hit rate", 0.2
        ),
    ]
    table = acceptance(pd.DataFrame(rows)).set_index("claim")["holds"]
    assert len(table) == 8  # the held-out blocks have no known side, the joint row no target
    assert table.to_dict() == {
        "d_plant: interval covers the truth's best step": True,
        "theta_trig: interval covers the truth's best step": False,
        "tau_lim: interval covers the truth's best step": True,
        "next-block reward: interval covers the noise-free objective": False,
        "warning fires, outside: 1% beyond": False,
        "warning fires, outside: 25% beyond": True,
        "warning fires, inside: convex mixture": True,
        "warning fires, inside: next to a vertex": False,
    }
    with pytest.raises(ValueError, match="no row 'd_plant'"):
        acceptance(pd.DataFrame(rows[1:]))


def test_the_pools_workers_start_with_the_clusters_allocator_settings(monkeypatch):
    """calibrate_cohort's worker processes are started like the study's cluster workers
    (study.worker_start) and run study.worker_malloc first (the allocator settings a forked
    process does not take from its environment)."""
    from elsa_hitl.evaluation import calibration
    from elsa_hitl.evaluation.study import worker_malloc, worker_start

    monkeypatch.setenv("ELSA_HITL_WORKER_START", "spawn")  # not Linux's default: must be passed
    seen: dict[str, object] = {}

    class Started(Exception):
        pass

    def pool(**kwargs: object) -> None:
        seen.update(kwargs)
        raise Started

    monkeypatch.setattr(calibration, "ProcessPoolExecutor", pool)
    with pytest.raises(Started):
        calibration.calibrate_cohort(2, 1, CalibrationSettings(), workers=2, progress=False)
    assert seen["initializer"] is worker_malloc and seen["max_workers"] == 2
    assert seen["mp_context"].get_start_method() == worker_start() == "spawn"
