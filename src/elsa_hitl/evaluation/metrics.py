"""Scoring on the truth and aggregation over participants (see `closed_loop`).

Normalised regret, blocks to a threshold, the one-step improvement share; `summarise` and
`learning_curve` aggregate over participants (seeds averaged within a participant first):
mean, median, 90 % percentile-bootstrap interval of the mean; `wilcoxon_against` pairs
participants against a reference strategy; `headline` puts the numbers in one sentence.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from elsa_hitl.device import TABLE_5_2, TUNED_PARAMETERS
from elsa_hitl.evaluation.strategies import STRATEGIES

FloatArray = NDArray[np.float64]

LABELS = {
    "thesis_opi": "the thesis OPI",
    "iterated_opi": "iterated OPI",
    "gp_bo": "GP-BO",
    "cma_es": "CMA-ES",
    "random_search": "random search",
    "clinician_default": "the clinician default",
    "oracle": "the oracle",
    "default_opi": "the default OPI (post-decision Q)",
}
"""Names of the strategies in sentences."""


class Truth(Protocol):
    """What the scoring needs from a participant's truth oracle (evaluation code only)."""

    @property
    def p_star(self) -> FloatArray:
        """The true optimum, shape (3,)."""
        ...

    def value(self, p: ArrayLike) -> FloatArray:
        """Noise-free J at parameters (m, 3) -> (m,)."""
        ...

    @property
    def j_star(self) -> float:
        """J(p*)."""
        ...

    @property
    def j_min(self) -> float:
        """The smallest J over the box."""
        ...


def values_at(truth: Truth, *points: ArrayLike) -> list[FloatArray]:
    """J at several point sets (each (m_i, 3)) in one truth call on their unique rows."""
    arrays = [np.asarray(p, float).reshape(-1, 3) for p in points]
    allp = np.vstack(arrays) if arrays else np.empty((0, 3))
    if len(allp) == 0:
        return [np.empty(0) for _ in arrays]
    uniq, inverse = np.unique(allp, axis=0, return_inverse=True)
    vals = np.asarray(truth.value(uniq), float)[np.ravel(inverse)]
    return np.split(vals, np.cumsum([len(a) for a in arrays])[:-1])


def blocks_to_threshold(trace: ArrayLike, threshold: float = 0.05) -> float:
    """Blocks walked until the recommendation's regret is <= threshold (1-based: the trace's
    entry b follows block b + 1); NaN when never reached."""
    r = np.asarray(trace, float)
    hit = np.flatnonzero(r <= threshold)
    return float(hit[0] + 1) if hit.size else float("nan")


def one_step_share(truth: Truth, steps: Sequence[tuple[FloatArray, FloatArray]]) -> tuple[int, int]:
    """(improving, total): greedy steps p_k -> p_{k+1} with J(p_{k+1}) > J(p_k)."""
    if not steps:
        return 0, 0
    before, after = values_at(
        truth, np.vstack([a for a, _ in steps]), np.vstack([b for _, b in steps])
    )
    return int(np.sum(after > before)), len(steps)


def regret_of(truth: Truth, values: ArrayLike) -> FloatArray:
    """Normalised regret (J* - J) / (J* - J_min) of J values, clipped to [0, 1]."""
    span = truth.j_star - truth.j_min
    v = np.asarray(values, float)
    if span <= 0:
        return np.zeros(v.shape)
    return np.asarray(np.clip((truth.j_star - v) / span, 0.0, 1.0), dtype=float)


# --------------------------------------------------------------------------- aggregation


def bootstrap_interval(
    x: ArrayLike, level: float = 0.9, n_boot: int = 2000, seed: int = 0
) -> tuple[float, float]:
    """Percentile-bootstrap interval of the mean of x (NaN ignored) at `level`."""
    v = np.asarray(x, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan")
    if v.size == 1:
        return float(v[0]), float(v[0])
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, v.size, size=(n_boot, v.size))].mean(axis=1)
    tail = (1.0 - level) / 2.0
    lo, hi = np.quantile(means, [tail, 1.0 - tail])
    return float(lo), float(hi)


def per_participant(episodes: pd.DataFrame, metric: str) -> pd.DataFrame:
    """Participants x strategies table of a metric, averaged over seeds first."""
    return episodes.pivot_table(index="member", columns="strategy", values=metric, aggfunc="mean")


def wilcoxon_against(
    episodes: pd.DataFrame, metric: str = "final_regret", reference: str = "gp_bo"
) -> pd.DataFrame:
    """Paired two-sided Wilcoxon signed-rank test of every strategy against `reference`
    over participants (seed means). p = 1 when all paired differences are zero."""
    table = per_participant(episodes, metric)
    rows = []
    for name in [s for s in STRATEGIES if s in table.columns and s != reference]:
        if reference not in table.columns:
            break
        pair = table[[name, reference]].dropna()
        d = (pair[name] - pair[reference]).to_numpy(float)
        if len(d) == 0 or np.allclose(d, 0.0):
            stat, p = 0.0, 1.0
        else:
            from scipy import stats  # imported here: every stage of the study imports this module

            res = stats.wilcoxon(pair[name].to_numpy(float), pair[reference].to_numpy(float))
            stat, p = float(res.statistic), float(res.pvalue)
        rows.append(
            {
                "strategy": name,
                "reference": reference,
                "metric": metric,
                "n": len(d),
                "median_difference": float(np.median(d)) if len(d) else float("nan"),
                "statistic": stat,
                "p_value": p,
            }
        )
    columns = ["strategy", "reference", "metric", "n", "median_difference", "statistic", "p_value"]
    return pd.DataFrame(rows, columns=columns)


def summarise(
    episodes: pd.DataFrame, level: float = 0.9, n_boot: int = 2000, seed: int = 0
) -> pd.DataFrame:
    """Per strategy, over participants (seed means): mean, median and bootstrap interval of
    final regret, cumulative regret, blocks to threshold (reached episodes only) and the
    one-step improvement share; the share of episodes that reached the threshold."""
    rows = []
    for name in [s for s in STRATEGIES if s in set(episodes["strategy"])]:
        ep = episodes[episodes["strategy"] == name]
        row: dict[str, Any] = {
            "strategy": name,
            "participants": ep["member"].nunique(),
            "episodes": len(ep),
        }
        for metric in (
            "final_regret",
            "cumulative_regret",
            "blocks_to_threshold",
            "one_step_share",
        ):
            v = ep.groupby("member")[metric].mean().to_numpy(float)
            lo, hi = bootstrap_interval(v, level, n_boot, seed)
            finite = v[np.isfinite(v)]
            row[f"{metric}_mean"] = float(finite.mean()) if finite.size else float("nan")
            row[f"{metric}_median"] = float(np.median(finite)) if finite.size else float("nan")
            row[f"{metric}_lo"], row[f"{metric}_hi"] = lo, hi
        row["reached_share"] = float(ep["reached_threshold"].mean())
        rows.append(row)
    return pd.DataFrame(rows)


def learning_curve(
    results: pd.DataFrame, level: float = 0.9, n_boot: int = 2000, seed: int = 0
) -> pd.DataFrame:
    """Per K of the dataset-size study, over participants (seed means): mean, median and
    bootstrap interval of the final regret and of the deployed and offline one-step shares,
    and the number of failed training runs."""
    rows = []
    for K in sorted(int(k) for k in results["K"].unique()):
        part = results[results["K"] == K]
        row: dict[str, Any] = {"K": K, "participants": part["member"].nunique()}
        for metric in ("final_regret", "deployed_share", "offline_share"):
            v = part.groupby("member")[metric].mean().to_numpy(float)
            finite = v[np.isfinite(v)]
            lo, hi = bootstrap_interval(v, level, n_boot, seed)
            row[f"{metric}_mean"] = float(finite.mean()) if finite.size else float("nan")
            row[f"{metric}_median"] = float(np.median(finite)) if finite.size else float("nan")
            row[f"{metric}_lo"], row[f"{metric}_hi"] = lo, hi
        row["failed"] = int(part["failed"].sum())
        rows.append(row)
    return pd.DataFrame(rows)


def headline(summary: pd.DataFrame, tests: pd.DataFrame, budget: int) -> str:
    """One plain sentence on the headline numbers: the best learning strategy by median final
    regret, the thesis OPI's and the default OPI's median final regrets with their paired
    Wilcoxon p against GP-BO, and the mid-box default. Generated from the numbers, good or
    bad."""
    med = {
        str(n): float(v)
        for n, v in zip(summary["strategy"], summary["final_regret_median"], strict=True)
    }
    learners = [n for n in med if n not in ("oracle", "clinician_default")]
    if not learners:
        return "No learning strategy was run."
    best = min(learners, key=lambda n: med[n])

    def pct(name: str) -> str:
        return f"{100 * med[name]:.0f} %"

    parts = [
        f"After {budget} blocks, {LABELS.get(best, best)} leaves the median participant "
        f"{pct(best)} of J's range below their true optimum"
    ]
    for name in ("thesis_opi", "default_opi"):
        if name not in med or name == best:
            continue
        t = tests[(tests["strategy"] == name) & (tests["metric"] == "final_regret")]
        sig = (
            f" (paired Wilcoxon against GP-BO p = {float(t['p_value'].to_numpy(float)[0]):.2g})"
            if len(t)
            else ""
        )
        parts.append(f"{LABELS[name]} leaves {pct(name)}{sig}")
    if "clinician_default" in med:
        beaten = med["clinician_default"] <= med[best]
        note = " (no learning strategy does better)" if beaten else ""
        parts.append(f"the untuned mid-box default {pct('clinician_default')}{note}")
    return "; ".join(parts) + "."


def deployment_stability(
    traces: pd.DataFrame,
    first_deployed: int,
    big: float = 0.1,
    settle_tol: float = 0.02,
    tail: int = 5,
) -> pd.DataFrame:
    """Does a strategy settle once deployed, or flip-flop? Per episode, over the walked blocks
    from `first_deployed` (1-based) on, with every step as a share of each parameter's range
    (Table 5.2): `reversal_share`, the share of consecutive step pairs of some parameter that
    are both larger than `big` and of opposite sign; `settled`, whether every step of the
    last `tail` blocks is within `settle_tol` for every parameter; `mean_step`, the mean of
    the largest per-parameter step. One row per (member, seed, strategy)."""
    width = TABLE_5_2.upper - TABLE_5_2.lower
    cols = [f"walked_{n}" for n in TUNED_PARAMETERS]
    rows = []
    for (member, seed, strategy), ep in traces.groupby(["member", "seed", "strategy"], sort=True):
        ordered = ep.sort_values("block")
        walked = ordered[ordered["block"] >= first_deployed][cols].to_numpy(float)
        steps = np.diff(walked, axis=0) / width
        if len(steps) < 2:
            continue
        large = np.abs(steps) > big
        flips = large[1:] & large[:-1] & (steps[1:] * steps[:-1] < 0)
        rows.append(
            {
                "member": member,
                "seed": seed,
                "strategy": strategy,
                "reversal_share": float(flips.any(axis=1).mean()),
                "settled": bool(np.all(np.abs(steps[-tail:]) <= settle_tol)),
                "mean_step": float(np.abs(steps).max(axis=1).mean()),
            }
        )
    return pd.DataFrame(rows)
