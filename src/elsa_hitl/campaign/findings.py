"""The thesis's qualitative findings per ablation axis (Sections 8.2-8.3, Appendices D-G),
each with the test that decides it from the metrics of a baseline and its variants.

The same test reads the thesis's own numbers and this run's, so a finding's verdict is
computed, never written by hand. The axis registry (`campaign.axes`) attaches each tuple of
findings to its axis; tests receive the variants' values in their axis's key spelling
(`Axis.key`), e.g. "1,1,5", "0.8", "1e-05".
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from elsa_hitl.campaign.units import TABLE_ROWS, display_value

Metrics = dict[str, Any]
Evidence = tuple[str, bool | None] | None
"""(evidence text, the finding holds: True, False, or None when the contrast it needs does not
exist in these metrics, "not testable here"), or None when the metrics lack the numbers
needed."""
GAMMA_RATIO_BAND = 1.5
"""S[1,1] tracks 1/(1 - gamma) when, across the sweep, its ratio (largest gamma over smallest)
is within this factor of the ratio of 1/(1 - gamma) (Appendix E.3: 0.8 -> 0.95 quadruples it;
the thesis: 19.6 -> 80.7, x4.1), besides a correlation above 0.95."""
CEILING = 0.999
"""A share at or above this is at its ceiling: it cannot rise, so a gain needs it below."""
Variants = list[tuple[str, Metrics]]
"""(value key, metrics) of every variant of an axis."""
FindingTest = Callable[[Any, Metrics, Variants], Evidence]
"""(baseline value, baseline metrics, variants) -> evidence."""


@dataclass(frozen=True)
class Finding:
    """One claim of the thesis about an axis and the test that decides it."""

    claim: str
    """The claim, with the section or table it comes from."""
    test: FindingTest


def finite(*values: Any) -> bool:
    """Every value is a finite int or float."""
    return all(isinstance(v, int | float) and np.isfinite(v) for v in values)


def _pick(variants: Variants, key: str) -> Metrics | None:
    """The metrics of one tested value (None when not among the variants)."""
    for k, m in variants:
        if k == key:
            return m
    return None


LAMBDA_REG_KEYS = (
    "bellman_rmse",
    "saturated_at_least_one",
    "sensitivity_median",
    "sensitivity_p95",
    "cv_train_rmse",
    "cv_val_rmse",
    "cv_overfit_ratio",
    "S_frobenius",
    "S11",
)
"""The diagnostics of Table G.1 over which 'inactive' is judged."""


def _lambda_reg_inactive(base_value: Any, base: Metrics, vs: Variants) -> Evidence:
    keys = [k for k in LAMBDA_REG_KEYS if finite(base.get(k))]
    worst, where = 0.0, ""
    small = [(float(v), m) for v, m in vs if float(v) <= 1e-2]
    if not small or not keys:
        return None
    for v, m in small:
        for k in keys:
            if finite(m.get(k)) and base[k] != 0:
                rel = abs(m[k] - base[k]) / abs(base[k])
                if rel >= worst:
                    worst, where = rel, f"{k} at lambda_reg = {v:g}"
    return (
        f"largest relative change of a diagnostic for lambda_reg <= 1e-2: "
        f"{100 * worst:.2f} % ({where})",
        worst < 0.01,
    )


def _lambda_reg_overfit(base_value: Any, base: Metrics, vs: Variants) -> Evidence:
    v, m = max(vs, key=lambda vm: float(vm[0]))
    if not finite(base.get("cv_overfit_ratio"), m.get("cv_overfit_ratio")):
        return None
    b, x = base["cv_overfit_ratio"], m["cv_overfit_ratio"]
    return f"CV overfit ratio {b:.2f} (baseline) -> {x:.2f} (lambda_reg = {float(v):g})", x >= b


def _gamma_bias(base_value: Any, base: Metrics, vs: Variants) -> Evidence:
    pts = [(float(base_value), base.get("S11"))] + [(float(v), m.get("S11")) for v, m in vs]
    pts = sorted((g, s) for g, s in pts if finite(s))
    if len(pts) < 3:
        return None
    g, s11 = np.array(pts).T
    r = float(np.corrcoef(1 / (1 - g), s11)[0, 1])
    ratio, predicted = s11[-1] / s11[0], (1 - g[0]) / (1 - g[-1])
    text = ", ".join(f"{s:.2f} at {x:g}" for x, s in pts)
    in_band = 1 / GAMMA_RATIO_BAND <= ratio / predicted <= GAMMA_RATIO_BAND
    return (
        f"S[1,1] = {text}; r(S[1,1], 1/(1 - gamma)) = {r:.3f}; S[1,1] x{ratio:.2f} where "
        f"1/(1 - gamma) goes x{predicted:.2f} (band: within x{GAMMA_RATIO_BAND:g})",
        bool(r > 0.95 and in_band),
    )


def _baseline_best(key: str, axis_label: str) -> FindingTest:
    """The baseline has the lowest `key` of the sweep."""

    def finding(base_value: Any, base: Metrics, vs: Variants) -> Evidence:
        vals = sorted(
            (float(v), x)
            for v, x in [(base_value, base.get(key))] + [(v, m.get(key)) for v, m in vs]
            if finite(x)
        )
        if len(vals) < 2 or not finite(base.get(key)):
            return None
        text = ", ".join(f"{x:.3g} at {axis_label} {v:g}" for v, x in vals)
        return text, all(base[key] <= x for _, x in vals)

    return finding


def _lambda_h_collapse(base_value: Any, base: Metrics, vs: Variants) -> Evidence:
    one = _pick(vs, "1")
    keys = ("S_aa_d_plant", "S_aa_theta_trig", "S_aa_tau_lim")
    if one is None or not finite(*(base.get(k) for k in keys), *(one.get(k) for k in keys)):
        return None
    tr0, tr1 = sum(base[k] for k in keys), sum(one[k] for k in keys)
    diag = "/".join(f"{one[k]:.3g}" for k in keys)
    return (
        f"S_aa diagonal {'/'.join(f'{base[k]:.3g}' for k in keys)} -> {diag}; "
        f"trace {tr0:.3g} -> {tr1:.3g}",
        tr1 < 0.5 * tr0,
    )


def _ra_change(key: str, falls: bool, min_change: float = 0.0) -> FindingTest:
    """Under the x5 rescaling of tau_lim (1,1,5), `key` falls (or rises) by more than
    min_change (in the row's display units)."""

    def finding(base_value: Any, base: Metrics, vs: Variants) -> Evidence:
        m = _pick(vs, "1,1,5")
        if m is None or not finite(base.get(key), m.get(key)):
            return None
        b, x = display_value(key, base[key]), display_value(key, m[key])
        label = dict(TABLE_ROWS)[key]
        change = (b - x) if falls else (x - b)
        return f"{label} {b:.3g} (baseline) -> {x:.3g} (1,1,5)", change > min_change

    return finding


def _alpha_monotone(base_value: Any, base: Metrics, vs: Variants) -> Evidence:
    pts = [(float(base_value), base.get("cv_overfit_ratio"))]
    pts += [(float(v), m.get("cv_overfit_ratio")) for v, m in vs]
    pts = sorted((a, o) for a, o in pts if finite(o))
    if len(pts) < 3:
        return None
    text = ", ".join(f"{o:.2f} at alpha {a:g}" for a, o in pts)
    return "overfit ratio " + text, bool(np.all(np.diff([o for _, o in pts]) <= 0))


def _invvar_tradeoff(base_value: Any, base: Metrics, vs: Variants) -> Evidence:
    """Inverse-variance weights lower the at-least-one saturation (a gain, however small)
    and raise the sensitivity p95; not testable when the saturation is at its ceiling under
    both weightings (nothing can show a gain)."""
    m = _pick(vs, "inverse_variance")
    keys = ("saturated_at_least_one", "sensitivity_p95")
    if m is None or not finite(*(base.get(k) for k in keys), *(m.get(k) for k in keys)):
        return None
    text = (
        f"sat. >= 1 dim {100 * base[keys[0]]:.1f} -> {100 * m[keys[0]]:.1f} %, "
        f"sens. p95 {base[keys[1]]:.2f} -> {m[keys[1]]:.2f}"
    )
    if min(base[keys[0]], m[keys[0]]) >= CEILING:
        return text + " (saturation at its ceiling under both)", None
    return text, bool(m[keys[0]] < base[keys[0]] and m[keys[1]] > base[keys[1]])


R_A_FINDINGS = (
    Finding(
        "tau_lim saturation falls under the x5 rescaling (Section 8.2.1)",
        _ra_change("saturation_tau_lim", falls=True),
    ),
    Finding(
        "the 95th-percentile sensitivity falls (Section 8.2.1)",
        _ra_change("sensitivity_p95", falls=True),
    ),
    Finding(
        "saturation moves to d_plant, by more than 1 pp: the balloon squeeze (Section 8.2.2)",
        _ra_change("saturation_d_plant", falls=False, min_change=1.0),
    ),
)
LAMBDA_H_FINDINGS = (
    Finding("the action curvature collapses at lambda_h = 1 (Section 8.3.1)", _lambda_h_collapse),
    Finding(
        "the CV overfit ratio is lowest at the hybrid baseline (Table 8.1)",
        _baseline_best("cv_overfit_ratio", "lambda_h"),
    ),
)
ALPHA_FINDINGS = (
    Finding(
        "generalisation improves monotonically toward pure comfort (Appendix D.2)",
        _alpha_monotone,
    ),
)
GAMMA_FINDINGS = (
    Finding("S[1,1] tracks 1/(1 - gamma): bias absorption (Appendix E.1)", _gamma_bias),
    Finding(
        "the baseline gamma has the lowest Bellman RMSE of the sweep (Table E.1)",
        _baseline_best("bellman_rmse", "gamma"),
    ),
)
FEATURE_WEIGHTS_FINDINGS = (
    Finding(
        "inverse-variance weights: marginal saturation gain, worse sensitivity (Appendix F.1)",
        _invvar_tradeoff,
    ),
)
LAMBDA_REG_FINDINGS = (
    Finding("lambda_reg is inactive up to about 1e-2 (Appendix G.2)", _lambda_reg_inactive),
    Finding(
        "regularisation does not reduce the CV overfit ratio (Appendix G.3)", _lambda_reg_overfit
    ),
)
