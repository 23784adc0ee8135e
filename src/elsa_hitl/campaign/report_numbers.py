"""Numbers the thesis states only in its text (convergence, the S matrix, Appendices B-G),
each with the function that computes this run's counterpart from the saved outputs
(`RunResults`), and the matrix helpers behind them."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.campaign.axes import get_axis
from elsa_hitl.campaign.results import RunResults
from elsa_hitl.campaign.retain import most_impactful
from elsa_hitl.gait.features import FEATURES
from elsa_hitl.learn.opi import History
from elsa_hitl.learn.opi.loop import NEIGHBOURHOOD_STOPS

Metrics = dict[str, Any]
FloatArray = NDArray[np.float64]


def has_band(history: History) -> bool:
    """Whether the run reached Appendix B's residual band: a neighbourhood detector stopped it."""
    return history.stop_rule in NEIGHBOURHOOD_STOPS


def band(history: History, start: int) -> tuple[float, float]:
    """Range of ||dS||_F from iteration `start` (1-based) on: the residual band (App. B)."""
    d = np.asarray(history.delta[start - 1 :])
    return (float(d.min()), float(d.max())) if d.size else (math.nan, math.nan)


def _entry(S: FloatArray, row: str, col: str) -> float:
    """S entry by slot name: "1" (bias), "x1".."x6", "a1".."a3" (Figure 8.3's labels)."""
    slots = ["1", *(f"x{i + 1}" for i in range(6)), "a1", "a2", "a3"]
    return float(S[slots.index(row), slots.index(col)])


def _variant(r: RunResults, axis: str, value: str) -> Metrics:
    return r.ablations.get(axis, {}).get(get_axis(axis).key(value), {})


def pct(x: float) -> float:
    return 100.0 * x


def regulariser_scale(m: Metrics) -> dict[str, float]:
    """Appendix G.1 from the baseline's metrics: the data-fit term N RMSE^2 (Eq. G.2), the
    regulariser per unit lambda ||S||_F^2 (Eq. G.3), lambda at parity and at 1 % of the fit,
    and the regulariser's share of the objective at lambda_reg = 1e-3."""
    fit = float(m["n_pseudo_transitions"]) * float(m["bellman_rmse"]) ** 2
    reg = float(m["S_frobenius"]) ** 2
    return {
        "fit": fit,
        "reg_per_lambda": reg,
        "parity": fit / reg,
        "one_percent": 0.01 * fit / reg,
        "share_at_1e-3": 1e-3 * reg / (fit + 1e-3 * reg),
    }


def bias_share_of_change(S: FloatArray, S_ref: FloatArray) -> float:
    """|S[1,1] - S_ref[1,1]| / ||S - S_ref||_F: how much of the change the bias entry
    accounts for (Appendix E.1)."""
    d = S - S_ref
    total = float(np.linalg.norm(d))
    return float(abs(d[0, 0]) / total) if total > 0 else math.nan


def bias_share_of_shrinkage(S: FloatArray, S_ref: FloatArray) -> float:
    """Share of the drop of ||S||_F that the bias entry accounts for (Appendix G.2): the
    drop of S[1,1]^2 over the drop of ||S||_F^2."""
    total = float(np.sum(S_ref**2) - np.sum(S**2))
    return float((S_ref[0, 0] ** 2 - S[0, 0] ** 2) / total) if total != 0 else math.nan


def block_correlation(S: FloatArray, S_ref: FloatArray) -> float:
    """Pearson correlation of the S_xa blocks (6 x 3 state-action couplings)."""
    a, b = S[1:7, 7:10].ravel(), S_ref[1:7, 7:10].ravel()
    return float(np.corrcoef(a, b)[0, 1])


# --------------------------------------------------------------------------- text numbers


@dataclass(frozen=True)
class TextNumber:
    """A number the thesis states in its text, and how to compute ours."""

    section: str
    quantity: str
    thesis: float | str
    ours: Callable[[RunResults, int], float | str]
    """(results, band_from_iteration) -> this run's value."""


def _band_text(h: History | None, start: int) -> str:
    if h is None:
        return "not run"
    lo, hi = band(h, start)
    if not has_band(h):
        n = len(h.delta)
        how = "converged strictly" if h.stop_rule == "converged" else "still contracting"
        return f"no band: {how} at i = {n} ([{lo:.3g}, {hi:.3g}] from i = {start})"
    return f"[{lo:.3g}, {hi:.3g}]"


def _s_best_text(h: History | None) -> str:
    return "not run" if h is None else f"{h.delta[h.best]:.3g} at i = {h.best + 1}"


def _variant_entry(r: RunResults, axis: str, value: str, row: str, col: str) -> float:
    S = r.ablation_S.get(axis, {}).get(get_axis(axis).key(value))
    return math.nan if S is None else _entry(S, row, col)


def _ra_entry(r: RunResults, value: str, row: str, col: str) -> float:
    return _variant_entry(r, "R_a_per_dim_scale", value, row, col)


def _lreg(r: RunResults) -> tuple[FloatArray | None, History | None]:
    top = max(r.ablation_S.get("lambda_reg", {}), key=float, default=None)
    if top is None:
        return None, None
    return r.ablation_S["lambda_reg"][top], r.ablation_history["lambda_reg"][top]


def _lreg_band_change(r: RunResults) -> float:
    _, h = _lreg(r)
    if h is None:
        return math.nan
    return 100.0 * (h.delta[h.best] / r.history.delta[r.history.best] - 1.0)


def lreg_shrinkage(r: RunResults) -> float:
    S, _ = _lreg(r)
    return math.nan if S is None else pct(bias_share_of_shrinkage(S, r.S))


def _lreg_sxa(r: RunResults) -> float:
    S, _ = _lreg(r)
    return math.nan if S is None else block_correlation(S, r.S)


def _gamma_s11(r: RunResults, value: str) -> float:
    return float(_variant(r, "gamma", value).get("S11", math.nan))


def _gamma_bias_share(r: RunResults) -> float:
    S = r.ablation_S.get("gamma", {}).get("0.95")
    return math.nan if S is None else pct(bias_share_of_change(S, r.S))


def _share(r: RunResults, feature: str) -> float:
    if r.feature_shares is None:
        return math.nan
    return pct(float(r.feature_shares[FEATURES.index(feature)]))


TEXT_NUMBERS: list[TextNumber] = [
    TextNumber("8.1.1", "OPI iterations until the stop", 15, lambda r, s: len(r.history.delta)),
    TextNumber("8.1.1", "stop rule", "limit_cycle", lambda r, s: r.history.stop_rule),
    TextNumber(
        "8.1.1",
        "S_best: ||dS||_F and iteration",
        "3.35 at i = 4",
        lambda r, s: _s_best_text(r.history),
    ),
    TextNumber("8.1.1", "residual band of ||dS||_F", "5-7", lambda r, s: _band_text(r.history, s)),
    TextNumber(
        "8.1.1",
        "S[x2, a2]: MPA-to-push-off timing -> trigger angle",
        3.75,
        lambda r, s: _entry(r.S, "x2", "a2"),
    ),
    TextNumber(
        "8.2",
        "Figure 8.6: R_a (1,1,5) change of sat. >= 1 dim [pp]",
        -39.0,
        lambda r, s: pct(
            _variant(r, "R_a_per_dim_scale", "1,1,5").get("saturated_at_least_one", math.nan)
            - r.baseline["saturated_at_least_one"]
        ),
    ),
    TextNumber(
        "8.2",
        "Figure 8.6: most impactful axis on sat. >= 1 dim",
        "R_a_per_dim_scale",
        lambda r, s: most_impactful_axis(r),
    ),
    TextNumber(
        "8.3.1",
        "lambda_h = 1: change of S[x2, a2]",
        -3.29,
        lambda r, s: _variant_entry(r, "lambda_h", "1", "x2", "a2") - _entry(r.S, "x2", "a2"),
    ),
    TextNumber(
        "B.2",
        "S_best of the small-dataset run",
        "3.82 at i = 13",
        lambda r, s: _s_best_text(r.small_history),
    ),
    TextNumber(
        "B.3",
        "band with the small dataset (15 transitions)",
        "[3.8, 13.5]",
        lambda r, s: _band_text(r.small_history, s),
    ),
    TextNumber(
        "B.3", "band with all transitions (52)", "[3.4, 7.2]", lambda r, s: _band_text(r.history, s)
    ),
    TextNumber(
        "C",
        "R_a (1,1,5): S_aa[tau_lim] / baseline",
        4.97,
        lambda r, s: _ra_entry(r, "1,1,5", "a3", "a3") / _entry(r.S, "a3", "a3"),
    ),
    TextNumber(
        "C", "S[x2, a2] under R_a (1,1,5)", 3.59, lambda r, s: _ra_entry(r, "1,1,5", "x2", "a2")
    ),
    TextNumber(
        "C", "S[x2, a2] under R_a (1,3,5)", 4.10, lambda r, s: _ra_entry(r, "1,3,5", "x2", "a2")
    ),
    TextNumber(
        "C", "S[x2, a2] under R_a (1,5,5)", 4.19, lambda r, s: _ra_entry(r, "1,5,5", "x2", "a2")
    ),
    TextNumber(
        "E.1",
        "S[1,1](gamma 0.95) / S[1,1](baseline)",
        2.45,
        lambda r, s: _gamma_s11(r, "0.95") / r.baseline["S11"],
    ),
    TextNumber(
        "E.1", "|dS[1,1]| / ||S(0.95) - S_base||_F [%]", 99.1, lambda r, s: _gamma_bias_share(r)
    ),
    TextNumber(
        "F",
        "Figure F.1: share of f6 in the feature term, W = I [%]",
        26.5,
        lambda r, s: _share(r, "f6"),
    ),
    TextNumber(
        "F",
        "Figure F.1: share of f1 in the feature term, W = I [%]",
        9.0,
        lambda r, s: _share(r, "f1"),
    ),
    TextNumber(
        "G.1",
        "data-fit term N RMSE^2 (Eq. G.2)",
        1.15e5,
        lambda r, s: regulariser_scale(r.baseline)["fit"],
    ),
    TextNumber(
        "G.1",
        "lambda_reg at parity with the data fit",
        92.0,
        lambda r, s: regulariser_scale(r.baseline)["parity"],
    ),
    TextNumber(
        "G.1",
        "lambda_reg for a 1 % contribution",
        0.9,
        lambda r, s: regulariser_scale(r.baseline)["one_percent"],
    ),
    TextNumber(
        "G.1",
        "regulariser share of the objective at 1e-3",
        1e-5,
        lambda r, s: regulariser_scale(r.baseline)["share_at_1e-3"],
    ),
    TextNumber(
        "G.2",
        "lambda_reg = 10: change of ||dS||_F at S_best [%]",
        -27.0,
        lambda r, s: _lreg_band_change(r),
    ),
    TextNumber(
        "G.2",
        "lambda_reg = 10: share of the ||S||_F^2 drop in S[1,1] [%]",
        84.0,
        lambda r, s: lreg_shrinkage(r),
    ),
    TextNumber(
        "G.2", "lambda_reg = 10: corr(S_xa, S_xa baseline)", 0.999, lambda r, s: _lreg_sxa(r)
    ),
]
"""Numbers of Chapter 8 and Appendices B-G that are not in the thesis's tables."""


def most_impactful_axis(r: RunResults) -> str:
    impact = most_impactful(r.baseline, r.ablations)
    return max(impact, key=lambda a: abs(impact[a][1])) if impact else "-"
