"""Findings of Chapter 8 and Appendices B-G outside the per-axis tests (baseline,
convergence, campaign and retained configuration), each decided on this run's numbers."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from elsa_hitl.campaign.report_numbers import (
    band,
    has_band,
    lreg_shrinkage,
    most_impactful_axis,
    pct,
)
from elsa_hitl.campaign.results import RunResults
from elsa_hitl.gait.features import FEATURES

Verdict = tuple[str, str, bool | None] | None
"""(thesis evidence, this run's evidence, holds here: True, False, or None when the contrast
it needs does not exist in this run), or None when not computable."""
RELAXED = 0.10
"""A limitation counts as relaxed when it falls by at least this share of its baseline value
(the thesis's retained configuration: -55 % saturation, -34 % sensitivity p95)."""
NARROWED = 0.30
"""The residual band counts as narrower with more transitions when its width falls by at least
this share (the thesis: 9.7 -> 3.8, -61 %; half of that, rounded down)."""


def _f_no_strict_convergence(r: RunResults, s: int) -> Verdict:
    """A neighbourhood detector (limit cycle, plateau, no progress) ended the run: ||dS||_F
    stopped contracting without reaching tol. Still contracting at the iteration limit, or
    strict convergence, does not count."""
    h = r.history
    return (
        "never below tol; limit cycle detected at i = 15",
        f"stop rule {h.stop_rule} after {len(h.delta)} iterations, "
        f"||dS||_F {h.delta[-1]:.3g} at the end",
        has_band(h),
    )


def _f_tau_most_saturated(r: RunResults, s: int) -> Verdict:
    sat = {p: r.baseline[f"saturation_{p}"] for p in ("d_plant", "theta_trig", "tau_lim")}
    text = ", ".join(f"{p} {pct(v):.1f} %" for p, v in sat.items())
    return (
        "d_plant 16.8 %, theta_trig 0.5 %, tau_lim 68.4 %",
        text,
        max(sat.items(), key=lambda kv: kv[1])[0] == "tau_lim",
    )


def _f_theta_rarely(r: RunResults, s: int) -> Verdict:
    v = r.baseline["saturation_theta_trig"]
    return "0.5 %", f"{pct(v):.1f} %", v < 0.05


def _f_heavy_tail(r: RunResults, s: int) -> Verdict:
    m, p = r.baseline["sensitivity_median"], r.baseline["sensitivity_p95"]
    return (
        f"p95 / median = {13.87 / 2.85:.1f}",
        f"p95 / median = {p / m:.1f}",
        p >= 3.0 * m,
    )


def _f_centred(r: RunResults, s: int) -> Verdict:
    mean, rmse = r.baseline["residual_mean"], r.baseline["bellman_rmse"]
    return (
        f"|mean| / RMSE = {0.088 / 1.18:.3f}",
        f"|mean| / RMSE = {abs(mean) / rmse:.3f}",
        abs(mean) < 0.1 * rmse,
    )


def _f_band_narrows(r: RunResults, s: int) -> Verdict:
    if r.small_history is None:
        return None
    lo_s, hi_s = band(r.small_history, s)
    lo, hi = band(r.history, s)
    text = f"width {hi_s - lo_s:.3g} with {r.n_small}, {hi - lo:.3g} with all"
    if not (has_band(r.small_history) and has_band(r.history)):
        # a run still contracting at its iteration limit has no band to compare
        stops = f"stops: {r.small_history.stop_rule}, {r.history.stop_rule}"
        return "width 9.7 with 15 transitions, 3.8 with 52", f"{text} ({stops})", None
    return (
        "width 9.7 with 15 transitions, 3.8 with 52",
        text,
        (hi - lo) <= (1.0 - NARROWED) * (hi_s - lo_s),
    )


def _f_ra_most_impactful(r: RunResults, s: int) -> Verdict:
    if not r.ablations:
        return None
    best = most_impactful_axis(r)
    return "R_a_per_dim_scale (-39 pp)", best, best == "R_a_per_dim_scale"


def _f_only_ra_adopted(r: RunResults, s: int) -> Verdict:
    """Table 8.2: the thesis adopts one value, R_a scales (1, 1, 5) (tau_lim's action cost x5),
    and nothing else; the finding holds only for that axis with that value."""
    adopted = {d["axis"]: str(d["value"]) for d in r.decisions if d["decision"] == "adopt"}
    text = ", ".join(f"{axis} = {value}" for axis, value in adopted.items())
    return (
        "R_a_per_dim_scale = 1,1,5 (R_a x5 on tau_lim only)",
        text or "nothing adopted",
        adopted == {"R_a_per_dim_scale": "1,1,5"},
    )


def _f_retained_improves(r: RunResults, s: int) -> Verdict:
    """Both limitations (at-least-one saturation, sensitivity p95) fall by at least RELAXED of
    their baseline; not testable when the retained configuration is the baseline."""
    keys = ("saturated_at_least_one", "sensitivity_p95")
    b, m = r.baseline, r.retained
    adopted = any(d["decision"] == "adopt" for d in r.decisions)
    relaxed = [b[k] > 0 and (b[k] - m[k]) / b[k] >= RELAXED for k in keys]
    return (
        "sat. >= 1 dim 69.7 -> 31 %, sens. p95 13.87 -> 9.22 (-55 %, -34 %)",
        f"sat. >= 1 dim {pct(b[keys[0]]):.1f} -> {pct(m[keys[0]]):.1f} %, "
        f"sens. p95 {b[keys[1]]:.2f} -> {m[keys[1]]:.2f} "
        f"(each must fall by {pct(RELAXED):.0f} %)",
        all(relaxed) if adopted else None,
    )


def _f_unequal_shares(r: RunResults, s: int) -> Verdict:
    if r.feature_shares is None:
        return None
    sh = r.feature_shares
    top = FEATURES[int(np.argmax(sh))]
    return (
        "f6 26.5 % (largest), f1 9.0 %: roughly 3 : 1",
        f"{top} {pct(float(sh.max())):.1f} % (largest), ratio {sh.max() / sh.min():.1f} : 1",
        top == "f6",
    )


def _f_bias_absorbs_shrinkage(r: RunResults, s: int) -> Verdict:
    share = lreg_shrinkage(r)
    if not np.isfinite(share):
        return None
    return "84-86 %", f"{share:.1f} %", share > 50.0


FINDINGS: list[tuple[str, str, Callable[[RunResults, int], Verdict]]] = [
    (
        "8.1.1 / B.1",
        "OPI settles in a band instead of converging strictly",
        _f_no_strict_convergence,
    ),
    ("8.1.1", "the Bellman residual is centred: |mean| below 10 % of the RMSE", _f_centred),
    ("8.1.2", "tau_lim is the most saturated parameter", _f_tau_most_saturated),
    ("8.1.2", "theta_trig almost never saturates (below 5 %)", _f_theta_rarely),
    ("8.1.3", "the sensitivity has a heavy upper tail (p95 at least 3x the median)", _f_heavy_tail),
    ("B.3", "more real transitions narrow the residual band", _f_band_narrows),
    ("8.2", "R_a is the most impactful axis on the at-least-one saturation", _f_ra_most_impactful),
    ("8.4", "Table 8.2: only the R_a rescaling is adopted", _f_only_ra_adopted),
    ("8.4", "the retained configuration relaxes both limitations", _f_retained_improves),
    ("F", "under W = I the features contribute unequally, f6 the most", _f_unequal_shares),
    ("G.2", "S[1,1] absorbs most of the Tikhonov shrinkage", _f_bias_absorbs_shrinkage),
]
"""Findings of Chapter 8 and Appendices B-G outside the per-axis tests."""
