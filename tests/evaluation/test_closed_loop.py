"""Closed-loop strategies and metrics on a hand-made participant with a known truth."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from elsa_hitl.device import TABLE_5_2, TUNED_PARAMETERS
from elsa_hitl.evaluation.closed_loop import (
    EpisodeResult,
    EpisodeSpec,
    blocks_to_threshold,
    bootstrap_interval,
    episode_tables,
    run_episodes,
    summarise,
    wilcoxon_against,
)
from elsa_hitl.evaluation.strategies import (
    FIXED_STRATEGIES,
    STRATEGIES,
    StrategySettings,
    make_strategy,
)
from elsa_hitl.evaluation.strategies.opi import OPIStrategySettings
from elsa_hitl.evaluation.strategies.simple import RandomSearch
from elsa_hitl.learn.config import DEFAULT_OPI
from tests.evaluation.fakes import FakeBlock, QuadraticTruth, fake_walk

TRUTH = QuadraticTruth()
FAST = StrategySettings(
    thesis_opi=OPIStrategySettings(8, 0), iterated_opi=OPIStrategySettings(6, 6)
)


def _run(strategies: list[str], budget: int = 12, seeds: int = 1) -> list[EpisodeResult]:
    specs = [EpisodeSpec(0, s, n) for s in range(seeds) for n in strategies]
    return run_episodes(specs, [None], [TRUTH], fake_walk(TRUTH), None, budget, 7, FAST)


def test_truth_fixture_regret_zero_at_optimum_one_at_worst() -> None:
    assert TRUTH.regret(TRUTH.p_star[None, :])[0] == pytest.approx(0.0)
    worst = np.where(np.asarray(TRUTH.u_star) < 0.5, 1.0, 0.0)
    p_worst = TRUTH.p_star * 0 + (np.array([0, 3, 10]) + worst * np.array([0.5, 8, 50]))
    assert TRUTH.regret(p_worst[None, :])[0] == pytest.approx(1.0)


def test_strategy_handed_p_star_scores_zero() -> None:
    (res,) = _run(["oracle"])
    assert np.allclose(res.regret, 0.0)
    assert res.final_regret == pytest.approx(0.0, abs=1e-12)
    assert res.cumulative_regret == pytest.approx(0.0, abs=1e-12)
    assert res.blocks_to_threshold == 1.0


def test_clinician_default_walks_mid_box() -> None:
    (res,) = _run(["clinician_default"])
    assert np.allclose(res.walked, [0.25, 7.0, 35.0])
    assert np.allclose(res.regret, TRUTH.regret(np.array([[0.25, 7.0, 35.0]]))[0])


def test_fixed_strategies_are_exactly_those_that_observe_nothing() -> None:
    # the closed_loop stage runs these without a cluster: none of them may walk a block
    rng = np.random.default_rng(0)
    observe = {
        name: make_strategy(name, rng, None, TRUTH.p_star, FAST).observes for name in STRATEGIES
    }
    assert set(FIXED_STRATEGIES) == {name for name, obs in observe.items() if not obs}


def test_random_search_recommends_its_best_observed_block() -> None:
    rng = np.random.default_rng(3)
    rs = RandomSearch(rng, None)
    walk = fake_walk(TRUTH)
    rewards, params = [], []
    for b in range(15):
        p = rs.propose()
        (block,) = walk([None], p[None, :], [np.random.default_rng(b)], None, b)
        rs.observe(block)
        rewards.append(block.reward)
        params.append(p)
        assert np.allclose(rs.recommend(), params[int(np.argmax(rewards))])


def test_blocks_to_threshold_and_cumulative_regret_on_a_hand_made_trace() -> None:
    trace = np.array([0.5, 0.2, 0.06, 0.05, 0.01, 0.3])
    assert blocks_to_threshold(trace, 0.05) == 4.0
    assert np.isnan(blocks_to_threshold(trace, 0.001))
    z = np.zeros((6, 3))
    walked = np.array([1.0, 0.5, 0.25, 0.0, 0.0, 0.25])
    res = EpisodeResult(0, 0, "random_search", z, z, trace, walked)
    assert res.cumulative_regret == pytest.approx(2.0)
    assert res.final_regret == pytest.approx(0.3)
    row = res.summary()
    assert row["blocks_to_threshold"] == 4.0 and row["reached_threshold"]


def test_bootstrap_interval_brackets_the_mean_and_collapses_on_constants() -> None:
    x = np.random.default_rng(0).normal(1.0, 0.1, 200)
    lo, hi = bootstrap_interval(x, 0.9, 4000, 1)
    se = x.std(ddof=1) / np.sqrt(len(x))
    assert lo < x.mean() < hi
    assert hi - lo == pytest.approx(2 * 1.645 * se, rel=0.15)
    assert bootstrap_interval(np.full(10, 0.3)) == pytest.approx((0.3, 0.3))


def test_wilcoxon_against_matches_scipy_on_known_pairs() -> None:
    a = np.array([0.1, 0.2, 0.05, 0.3, 0.15, 0.22, 0.4, 0.01])
    b = a + np.array([0.05, 0.1, -0.02, 0.2, 0.07, 0.09, 0.3, 0.04])
    ep = pd.DataFrame(
        {
            "member": np.tile(np.arange(8), 2),
            "strategy": ["random_search"] * 8 + ["gp_bo"] * 8,
            "final_regret": np.concatenate([b, a]),
        }
    )
    w = wilcoxon_against(ep)
    ref = stats.wilcoxon(b, a)
    assert w.loc[0, "p_value"] == pytest.approx(ref.pvalue)
    assert w.loc[0, "median_difference"] == pytest.approx(np.median(b - a))
    same = ep.assign(final_regret=np.concatenate([a, a]))
    assert wilcoxon_against(same).loc[0, "p_value"] == 1.0


def test_every_strategy_runs_and_tables_are_sorted() -> None:
    results = _run(list(STRATEGIES), budget=14, seeds=2)
    episodes, traces = episode_tables(results[::-1])
    assert list(episodes["strategy"][: len(STRATEGIES)]) == list(STRATEGIES)
    assert len(traces) == 14 * len(results)
    assert episodes["final_regret"].between(0, 1).all()
    opi = episodes[episodes["strategy"].isin(["thesis_opi", "iterated_opi"])]
    assert (opi["one_step_total"] > 0).all() and (opi["failures"] == 0).all()
    table = summarise(episodes)
    assert table.loc[table["strategy"] == "oracle", "final_regret_mean"].item() < 1e-12


def test_same_streams_for_every_strategy_and_grouping_independence() -> None:
    together = _run(["random_search", "gp_bo"], budget=8)
    alone = _run(["gp_bo"], budget=8)
    assert np.array_equal(together[1].regret, alone[0].regret)
    assert np.array_equal(together[1].walked, alone[0].walked)


def test_shared_protocol_walks_the_exploration_once_with_the_same_blocks() -> None:
    """With shared_protocol the OPI strategies of one (member, seed) explore the same
    schedule; the runner walks each of those blocks once and hands it to both, and every
    episode is the one it would be alone; without it nothing is shared."""
    walk = fake_walk(TRUTH)
    calls: list[int] = []
    seen: list[list[FakeBlock]] = []

    def counting(members, parameters, rngs, previous, block):  # type: ignore[no-untyped-def]
        calls.append(len(parameters))
        out = walk(members, parameters, rngs, previous, block)
        seen.append(out)
        return out

    shared = dataclasses.replace(
        FAST,
        thesis_opi=OPIStrategySettings(8, 0),
        default_opi=OPIStrategySettings(8, 3, DEFAULT_OPI),
        shared_protocol=True,
    )
    names = ["thesis_opi", "default_opi", "gp_bo"]
    specs = [EpisodeSpec(0, s, n) for s in range(2) for n in names]
    together = run_episodes(specs, [None], [TRUTH], counting, None, 12, 7, shared)
    for s in range(2):
        thesis, default, gp = together[3 * s : 3 * s + 3]
        np.testing.assert_array_equal(thesis.walked[:8], default.walked[:8])
        assert not np.array_equal(gp.walked[:8], thesis.walked[:8])
        assert not np.array_equal(thesis.walked[8:], default.walked[8:])  # then they differ
    assert calls[:8] == [4] * 8  # 2 seeds x (one shared exploration block + GP-BO's)
    assert calls[8:] == [6] * 4  # then every episode its own block
    # the two seeds' schedules are their own
    assert not np.array_equal(together[0].walked[:8], together[3].walked[:8])
    for spec, res in zip(specs, together, strict=True):
        alone = run_episodes([spec], [None], [TRUTH], walk, None, 12, 7, shared)[0]
        np.testing.assert_array_equal(alone.walked, res.walked)
        np.testing.assert_array_equal(alone.regret, res.regret)
    calls.clear()
    own = dataclasses.replace(shared, shared_protocol=False)
    apart = run_episodes(specs[:2], [None], [TRUTH], counting, None, 12, 7, own)
    assert calls == [1] + [2] * 11  # both protocols start at mid-box: that block is shared
    assert not np.array_equal(apart[0].walked[:8], apart[1].walked[:8])


def test_thesis_opi_explores_the_protocol_then_acts_greedily() -> None:
    rng = np.random.default_rng(0)
    st = make_strategy("thesis_opi", rng, None, settings=FAST)
    walk = fake_walk(TRUTH)
    prev: FakeBlock | None = None
    for b in range(12):
        p = st.propose()
        if b < 8:
            assert np.allclose(st.recommend(), [0.25, 7.0, 35.0])
        if b == 0:
            assert np.allclose(p, [0.25, 7.0, 35.0])
        (prev,) = walk([None], p[None, :], [np.random.default_rng(b)], None, b)
        st.observe(prev)
    assert st.model is not None  # type: ignore[attr-defined]
    assert len(st.greedy_steps) == 4  # type: ignore[attr-defined]


def test_dataset_size_rows_per_K_with_shares_in_range() -> None:
    from elsa_hitl.evaluation.closed_loop import dataset_size_episode

    df = dataset_size_episode(0, 0, None, TRUTH, fake_walk(TRUTH), [6, 10], 3, 7)
    assert list(df["K"]) == [6, 10] and not df["failed"].any()
    assert df["final_regret"].between(0, 1).all()
    assert df[["deployed_share", "offline_share"]].stack().between(0, 1).all()


def test_wilcoxon_without_the_reference_is_empty_and_headline_still_reads() -> None:
    from elsa_hitl.evaluation.closed_loop import headline

    ep = pd.DataFrame(
        {
            "member": [0, 1, 0, 1],
            "seed": 0,
            "strategy": ["thesis_opi", "thesis_opi", "clinician_default", "clinician_default"],
            "final_regret": [0.3, 0.5, 0.2, 0.2],
            "cumulative_regret": [1.0, 2.0, 1.0, 1.0],
            "blocks_to_threshold": [np.nan] * 4,
            "one_step_share": [0.2, 0.1, np.nan, np.nan],
            "reached_threshold": [False] * 4,
        }
    )
    tests = wilcoxon_against(ep)
    assert tests.empty and "p_value" in tests.columns
    text = headline(summarise(ep, n_boot=50), tests, 50)
    assert text == (
        "After 50 blocks, the thesis OPI leaves the median participant 40 % of J's range below "
        "their true optimum; the untuned mid-box default 20 % (no learning strategy does better)."
    )


def test_strategy_indices_only_grow() -> None:
    """A strategy's index keys its random stream: new strategies are appended, never inserted."""
    assert STRATEGIES[:7] == (
        "thesis_opi",
        "iterated_opi",
        "gp_bo",
        "cma_es",
        "random_search",
        "clinician_default",
        "oracle",
    )
    assert STRATEGIES[7] == "default_opi"


def test_default_opi_tunes_a_quadratic_participant_and_the_thesis_opi_does_not() -> None:
    """Known answer: on a participant whose ratings and reward follow a quadratic of p
    (tests/evaluation/fakes.py), the post-decision default finds the optimum within a few
    per cent of J's range; the thesis OPI, which does not see p, stays far from it."""
    settings = StrategySettings(
        thesis_opi=OPIStrategySettings(10, 0),
        default_opi=OPIStrategySettings(10, 3, DEFAULT_OPI),
    )
    specs = [EpisodeSpec(0, s, n) for s in range(3) for n in ("thesis_opi", "default_opi")]
    res = run_episodes(specs, [None], [TRUTH], fake_walk(TRUTH), None, 30, 7, settings)
    final = {
        n: np.median([r.final_regret for r in res if r.strategy == n])
        for n in ("thesis_opi", "default_opi")
    }
    assert final["default_opi"] < 0.05
    assert final["thesis_opi"] > 3 * final["default_opi"]
    for r in res:  # the first model's curvature is recorded: floored or not, it is finite
        assert (
            np.isfinite(r.curvature) and r.curvature >= 0.99e-6
        )  # the SDP floor, to solver accuracy


def test_headline_names_the_default_opi_with_its_test() -> None:
    from elsa_hitl.evaluation.closed_loop import headline

    summary = pd.DataFrame(
        {
            "strategy": ["thesis_opi", "gp_bo", "default_opi"],
            "final_regret_median": [0.3, 0.04, 0.06],
        }
    )
    tests = pd.DataFrame(
        {
            "strategy": ["thesis_opi", "default_opi"],
            "metric": ["final_regret", "final_regret"],
            "p_value": [0.001, 0.2],
        }
    )
    assert headline(summary, tests, 50) == (
        "After 50 blocks, GP-BO leaves the median participant 4 % of J's range below their true "
        "optimum; the thesis OPI leaves 30 % (paired Wilcoxon against GP-BO p = 0.001); the "
        "default OPI (post-decision Q) leaves 6 % (paired Wilcoxon against GP-BO p = 0.2)."
    )


def test_deployment_stability_on_hand_made_walks() -> None:
    from elsa_hitl.evaluation.metrics import deployment_stability

    width = TABLE_5_2.upper - TABLE_5_2.lower
    flip = np.array([TABLE_5_2.lower + (0.2 + 0.6 * (b % 2)) * width for b in range(10)])
    settle = np.array([TABLE_5_2.lower + min(b, 4) * 0.1 * width for b in range(10)])
    rows = []
    for name, walked in (("flip", flip), ("settle", settle)):
        for b in range(10):
            rows.append(
                {"member": 0, "seed": 0, "strategy": name, "block": b + 1,
                 **{f"walked_{n}": walked[b, i] for i, n in enumerate(TUNED_PARAMETERS)}}
            )  # fmt: skip
    out = deployment_stability(pd.DataFrame(rows), first_deployed=3).set_index("strategy")
    # blocks 3..10: the flip-flop reverses on every pair of steps, 0.6 of the range each
    assert out.loc["flip", "reversal_share"] == 1.0 and not out.loc["flip", "settled"]
    assert out.loc["flip", "mean_step"] == pytest.approx(0.6)
    # the settling walk moves 0.1 per block up to block 5, then stays
    assert out.loc["settle", "reversal_share"] == 0.0 and out.loc["settle", "settled"]
