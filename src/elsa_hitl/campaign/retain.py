"""From ablation metrics to the retained configuration (Section 8.4, Table 8.2): the
decision rule, the retained OPIConfig, the most impactful value of each axis (Figure 8.6)
and the campaign's grid beside the thesis's (Table 7.1)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from elsa_hitl.campaign.axes import AXES, get_axis
from elsa_hitl.campaign.findings import finite
from elsa_hitl.campaign.thesis_numbers import BASELINE, TABLE_8_2
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import Normalisers
from elsa_hitl.learn.transitions import TransitionSet

Metrics = Mapping[str, Any]
AxisMetrics = Mapping[str, Mapping[Any, Metrics]]
"""axis_metrics[axis][value]: the validation metrics of that variant."""


@dataclass(frozen=True)
class DecisionRule:
    """Adopt a value only when it improves the principal diagnostics without degrading
    generalisation (Section 8.4).

    Principal diagnostics (lower is better): the share of states with at least one saturated
    parameter and the 95th percentile of the sensitivity. A value qualifies when neither
    principal diagnostic is worse than the baseline by more than `tolerance` (relative), at
    least one improves by `min_gain` (relative) or more, and neither the relative Bellman
    RMSE nor the CV overfit ratio is worse by more than `tolerance`. Among the qualifying
    values of an axis the one with the largest summed relative gain is adopted; otherwise
    the baseline value is kept.
    """

    min_gain: float = 0.05
    """Smallest relative improvement of a principal diagnostic that counts."""
    tolerance: float = 0.02
    """Largest relative worsening accepted on any principal diagnostic or guard."""
    principal: tuple[str, ...] = ("saturated_at_least_one", "sensitivity_p95")
    guards: tuple[str, ...] = ("relative_rmse", "cv_overfit_ratio")


def _relative_change(new: float, base: float) -> float:
    return (
        (new - base) / abs(base)
        if base != 0
        else (0.0 if new == base else np.inf * np.sign(new - base))
    )


def _rejection(value: Any, change: dict[str, float], rule: DecisionRule) -> str | None:
    """Why `value` does not qualify (None when it does)."""
    worse = [k for k in rule.principal if change[k] > rule.tolerance]
    degraded = [k for k in rule.guards if change[k] > rule.tolerance]
    gains = [k for k in rule.principal if -change[k] >= rule.min_gain]
    if not (worse or degraded or not gains):
        return None
    why = []
    if not gains:
        why.append(f"no principal diagnostic improves by {rule.min_gain:.0%}")
    if worse:
        why.append("worse " + ", ".join(worse))
    if degraded:
        why.append("degrades " + ", ".join(degraded))
    return f"{value}: {'; '.join(why)}"


def in_order(values: Iterable[Any]) -> list[Any]:
    """An axis's tested values in numeric order when every one is a number (the metric files
    key them by their text, which sorts 1e-05 after 10), else as given."""
    listed = list(values)
    try:
        return sorted(listed, key=lambda v: float(v))
    except (TypeError, ValueError):
        return listed


def _decide_axis(
    axis: str, baseline: Metrics, by_value: Mapping[Any, Metrics], rule: DecisionRule
) -> dict[str, Any]:
    keys = (*rule.principal, *rule.guards)
    best_value, best_gain, reasons = None, 0.0, []
    for value in in_order(by_value):
        m = by_value[value]
        change = {k: _relative_change(m[k], baseline[k]) for k in keys}
        reason = _rejection(value, change, rule)
        if reason is not None:
            reasons.append(reason)
            continue
        gain = -sum(change[k] for k in rule.principal)
        if gain > best_gain:
            best_value, best_gain = value, gain
    if best_value is None:
        return {
            "axis": axis,
            "decision": "keep baseline",
            "value": None,
            "justification": " | ".join(reasons),
        }
    m = by_value[best_value]
    return {
        "axis": axis,
        "decision": "adopt",
        "value": best_value,
        "justification": "; ".join(f"{k} {baseline[k]:.4g} -> {m[k]:.4g}" for k in keys),
    }


def decide(
    baseline: Metrics, axis_metrics: AxisMetrics, rule: DecisionRule
) -> list[dict[str, Any]]:
    """Table 8.2 rows: for every axis, the decision and its justification from the metrics."""
    return [_decide_axis(axis, baseline, by, rule) for axis, by in axis_metrics.items()]


def retained_config(
    baseline: OPIConfig,
    decisions: Iterable[Mapping[str, Any]],
    data: TransitionSet | None = None,
    norm: Normalisers | None = None,
) -> OPIConfig:
    """The baseline with every adopted value applied (Table 8.2); data and norm are needed
    only when the inverse-variance preset is adopted."""
    cfg = baseline
    for row in decisions:
        if row["decision"] == "adopt":
            axis = get_axis(row["axis"])
            cfg = axis.apply(cfg, axis.parse(str(row["value"])), data, norm)
    return cfg


def most_impactful(
    baseline: Metrics, axis_metrics: AxisMetrics, key: str = "saturated_at_least_one"
) -> dict[str, tuple[str, float]]:
    """Per axis, the value with the largest |change| of `key` and that change in percentage
    points (Figure 8.6); variants without a finite `key` are left out."""
    out = {}
    for axis, by_value in axis_metrics.items():
        changes = {
            v: 100 * (m[key] - baseline[key])
            for v, m in by_value.items()
            if finite(m.get(key), baseline.get(key))
        }
        if not changes:  # no variant of this axis reports the key
            continue
        best = max(changes, key=lambda v: abs(changes[v]))
        out[axis] = (str(best), float(changes[best]))
    return out


def table_7_1(baseline: OPIConfig, tested: Mapping[str, Iterable[Any]]) -> Any:
    """Table 7.1: per axis, the baseline value and the tested values of this run beside the
    thesis's grid (one factor at a time from the baseline)."""
    import pandas as pd

    rows = []
    for axis in AXES:
        rows.append(
            {
                "axis": axis.name,
                "baseline (this run)": axis.of_config(baseline),
                "tested (this run)": "; ".join(
                    axis.display(v) for v in in_order(tested.get(axis.name, []))
                )
                or "-",
                "baseline (thesis)": axis.thesis_baseline,
                "tested (thesis)": "; ".join(axis.thesis_values),
            }
        )
    return pd.DataFrame(rows)


def decisions_table(decisions: Iterable[Mapping[str, Any]]) -> Any:
    """Table 8.2: this run's decisions beside the thesis's."""
    import pandas as pd

    table = pd.DataFrame(list(decisions))
    kept = table["value"].isna()
    table["value"] = table["value"].astype(object).where(~kept, "- (baseline kept)")
    table["thesis (real data)"] = table["axis"].map(TABLE_8_2)
    return table


RETAINED_ROWS = (
    "bellman_rmse",
    "relative_rmse",
    "saturated_at_least_one",
    "saturation_d_plant",
    "saturation_theta_trig",
    "saturation_tau_lim",
    "sensitivity_median",
    "sensitivity_p95",
    "cv_overfit_ratio",
)
"""Metrics on which the retained configuration is set beside the baseline (Section 8.4)."""


def retained_comparison(baseline: Metrics, retained: Metrics) -> Any:
    """The retained configuration against this run's baseline and the thesis's baseline."""
    import pandas as pd

    keys = list(RETAINED_ROWS)
    return pd.DataFrame(
        {
            "baseline": [baseline[k] for k in keys],
            "retained": [retained[k] for k in keys],
            "thesis baseline": [BASELINE.get(k, np.nan) for k in keys],
        },
        index=keys,
    )
