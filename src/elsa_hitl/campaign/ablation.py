"""Ablation grid (Table 7.1), the inverse-variance feature-weight preset (Appendix F) and the
decision rule that turns ablation metrics into the retained configuration (Table 8.2).

The stages that run the campaign build on these pieces; every variant is one factor changed
from the baseline and goes through exactly the baseline's training and validation code.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.campaign.thesis_numbers import (
    AXIS_VALUES,
    BASELINE_VALUES,
    flat_metrics,
    thesis_value,
    value_key,
)
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import Normalisers
from elsa_hitl.learn.transitions import TransitionSet
from elsa_hitl.learn.validate import Validation

AXES = ("feature_weights", "R_a_per_dim_scale", "gamma", "lambda_reg", "lambda_h", "alpha")

TABLE_7_1: dict[str, list[Any]] = {
    "feature_weights": ["inverse_variance"],
    "R_a_per_dim_scale": ["1,1,5", "1,3,5", "1,5,5"],
    "gamma": [0.80, 0.85, 0.95],
    "lambda_reg": [1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0, 10.0],
    "lambda_h": [0.0, 0.25, 0.75, 1.0],
    "alpha": [0.0, 0.25, 0.75, 1.0],
}
"""The tested values of Table 7.1 (the baseline is the `train` section)."""


@dataclass(frozen=True)
class Variant:
    """One configuration of the campaign: the baseline, or one axis at one tested value."""

    axis: str
    value: Any
    config: OPIConfig

    @property
    def name(self) -> str:
        return "baseline" if self.axis == "baseline" else f"{self.axis}={self.value}"


def feature_term_states(
    data: TransitionSet, norm: Normalisers, config: OPIConfig
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Normalised states entering the feature term of Eq. 5.7 and their pair weights.

    With the reward on the outcome block each next state j of transition k counts n_k times
    (once per pseudo-transition); with reward_on='current' each current state counts n_{k+1}.
    """
    states, weights = [], []
    for k, j in data.pairs:
        own, other = (j, k) if config.reward_on == "next" else (k, j)
        states.append(norm.states(data.states[own]))
        weights.append(np.full(len(data.states[own]), float(len(data.states[other]))))
    return np.vstack(states), np.concatenate(weights)


def feature_contributions(
    data: TransitionSet,
    norm: Normalisers,
    config: OPIConfig,
    weights: tuple[float, ...] | None = None,
) -> NDArray[np.float64]:
    """<w_i x_i^2> / <sum_j w_j x_j^2> over the pseudo-transitions (Figure F.1), shape (6,)."""
    w = np.asarray(config.feature_weights if weights is None else weights, dtype=float)
    x, pw = feature_term_states(data, norm, config)
    per = w * np.average(np.square(x), axis=0, weights=pw)
    return np.asarray(per / per.sum(), dtype=float)


def inverse_variance_weights(
    data: TransitionSet, norm: Normalisers, config: OPIConfig
) -> tuple[float, ...]:
    """The `fw_invvar` preset of Appendix F: w_i proportional to 1 / <x_i^2>, normalised so
    that sum_i w_i = n_features; every feature then contributes 1 / n_features."""
    x, pw = feature_term_states(data, norm, config)
    inv = 1.0 / np.average(np.square(x), axis=0, weights=pw)
    w = config.n_features * inv / inv.sum()
    return tuple(float(v) for v in w)


def variants(
    baseline: OPIConfig,
    grid: dict[str, list[Any]],
    data: TransitionSet | None = None,
    norm: Normalisers | None = None,
) -> list[Variant]:
    """The baseline followed by one variant per tested value, one factor at a time.

    `data` and `norm` are needed only for the inverse-variance preset of feature_weights.
    """
    unknown = set(grid) - set(AXES)
    if unknown:
        raise ValueError(f"ablations: unknown axis {sorted(unknown)} (axes: {', '.join(AXES)})")
    out = [Variant("baseline", None, baseline)]
    for axis in AXES:
        for value in grid.get(axis, []):
            if axis == "feature_weights":
                if value != "inverse_variance":
                    raise ValueError(f"ablations.feature_weights: unknown preset {value!r}")
                if data is None or norm is None:
                    raise ValueError(
                        "the inverse-variance preset needs the training data and normalisers"
                    )
                cfg = baseline.replace(
                    feature_weights=inverse_variance_weights(data, norm, baseline)
                )
            elif axis == "R_a_per_dim_scale":
                scales = tuple(float(s) for s in str(value).split(","))
                if len(scales) != 3:
                    raise ValueError(f"ablations.R_a_per_dim_scale: {value!r} needs three scales")
                cfg = baseline.replace(R_a_per_dim_scale=scales)
            else:
                cfg = baseline.replace(**{axis: float(value)})
            out.append(Variant(axis, value, cfg))
    return out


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
    tolerance: float = 0.02
    principal: tuple[str, ...] = ("saturated_at_least_one", "sensitivity_p95")
    guards: tuple[str, ...] = ("relative_rmse", "cv_overfit_ratio")


def _relative_change(new: float, base: float) -> float:
    return (
        (new - base) / abs(base)
        if base != 0
        else (0.0 if new == base else np.inf * np.sign(new - base))
    )


def decide(
    baseline: dict[str, float],
    axis_metrics: dict[str, dict[Any, dict[str, float]]],
    rule: DecisionRule,
) -> list[dict[str, Any]]:
    """Table 8.2 rows: for every axis, the decision and its justification from the metrics.

    axis_metrics[axis][value] holds the validation metrics of that variant.
    """
    rows = []
    for axis, by_value in axis_metrics.items():
        best_value, best_gain, reasons = None, 0.0, []
        for value, m in by_value.items():
            change = {
                k: _relative_change(m[k], baseline[k]) for k in (*rule.principal, *rule.guards)
            }
            worse = [k for k in rule.principal if change[k] > rule.tolerance]
            degraded = [k for k in rule.guards if change[k] > rule.tolerance]
            gains = [k for k in rule.principal if -change[k] >= rule.min_gain]
            if worse or degraded or not gains:
                why = []
                if not gains:
                    why.append(f"no principal diagnostic improves by {rule.min_gain:.0%}")
                if worse:
                    why.append("worse " + ", ".join(worse))
                if degraded:
                    why.append("degrades " + ", ".join(degraded))
                reasons.append(f"{value}: {'; '.join(why)}")
                continue
            gain = -sum(change[k] for k in rule.principal)
            if gain > best_gain:
                best_value, best_gain = value, gain
        if best_value is None:
            rows.append(
                {
                    "axis": axis,
                    "decision": "keep baseline",
                    "value": None,
                    "justification": " | ".join(reasons),
                }
            )
        else:
            m = by_value[best_value]
            parts = [
                f"{k} {baseline[k]:.4g} -> {m[k]:.4g}" for k in (*rule.principal, *rule.guards)
            ]
            rows.append(
                {
                    "axis": axis,
                    "decision": "adopt",
                    "value": best_value,
                    "justification": "; ".join(parts),
                }
            )
    return rows


def parse_values(axis: str, values: str) -> list[Any]:
    """Tested values of one axis from params.yaml, separated by ';' (an R_a triplet keeps its
    commas): "0.80;0.85;0.95" -> [0.8, 0.85, 0.95]."""
    items = [v.strip() for v in str(values).split(";") if v.strip()]
    if not items:
        raise ValueError(f"ablations.{axis}: no values")
    if axis in ("feature_weights", "R_a_per_dim_scale"):
        return items
    return [float(v) for v in items]


def s_correlation(
    S: NDArray[np.float64], S_ref: NDArray[np.float64], use_bias: bool = True
) -> float:
    """Pearson correlation of the entries of two S matrices, the bias slot excluded."""
    off = 1 if use_bias else 0
    a, b = S[off:, off:].ravel(), S_ref[off:, off:].ravel()
    return float(np.corrcoef(a, b)[0, 1])


def run_axis(
    axis: str,
    values: str,
    baseline: OPIConfig,
    data: TransitionSet,
    settings: Any,
    baseline_model: Any,
    baseline_result: Validation | None = None,
) -> dict[str, Any]:
    """Train and validate every variant of one axis exactly like the baseline.

    Returns {"variants": [(name, value, model, result)], "baseline": (model, result)} where
    result is validate.validate's output. The baseline's own result (its arrays feed the
    figures) is `baseline_result` when given (a campaign validates it once), else computed
    here with the same settings.
    """
    from elsa_hitl.learn.opi import fit_normalisers, train
    from elsa_hitl.learn.validate import validate

    norm = fit_normalisers(data, baseline)
    grid = {axis: parse_values(axis, values)}
    out = []
    for v in variants(baseline, grid, data, norm)[1:]:
        model = train(data, v.config)
        result = validate(model, data, settings)
        result.metrics["S_corr_baseline"] = s_correlation(
            model.S, baseline_model.S, v.config.use_bias
        )
        out.append((v.name, v.value, model, result))
    base_result = baseline_result or validate(baseline_model, data, settings)
    base_result.metrics["S_corr_baseline"] = 1.0
    return {"variants": out, "baseline": (baseline_model, base_result)}


TABLE_ROWS = (
    ("bellman_rmse", "Bellman RMSE"),
    ("relative_rmse", "relative RMSE [%]"),
    ("saturated_at_least_one", "sat. >= 1 dim [%]"),
    ("saturation_d_plant", "sat. d_plant [%]"),
    ("saturation_theta_trig", "sat. theta_trig [%]"),
    ("saturation_tau_lim", "sat. tau_lim [%]"),
    ("saturation_budget", "saturation budget [%]"),
    ("sensitivity_median", "sens. median"),
    ("sensitivity_p95", "sens. p95"),
    ("sensitivity_max", "sens. max"),
    ("cv_train_rmse", "CV train RMSE"),
    ("cv_val_rmse", "CV val RMSE"),
    ("cv_overfit_ratio", "CV overfit ratio"),
    ("S_frobenius", "||S||_F"),
    ("S11", "S[1,1] (bias)"),
    ("S_aa_d_plant", "S_aa[d_plant]"),
    ("S_aa_theta_trig", "S_aa[theta_trig]"),
    ("S_aa_tau_lim", "S_aa[tau_lim]"),
    ("S_corr_baseline", "corr(S, S_baseline), bias excluded"),
    ("inaccurate_solves", "evaluation solves at reduced accuracy"),
)
"""Rows of the per-axis tables (Tables 8.1, D.1, E.1, F.1, G.1); [%] rows are shares
printed as percentages, like the thesis."""

PERCENT_ROWS = frozenset(
    {
        "relative_rmse",
        "saturated_at_least_one",
        "saturation_d_plant",
        "saturation_theta_trig",
        "saturation_tau_lim",
        "saturation_budget",
        "saturation_tau_lim_upper",
    }
)


def _configs(run: dict[str, Any]) -> list[tuple[str, Any, dict[str, Any]]]:
    """(name, value, flat metrics) of the baseline (value None) and of every variant."""
    out = [("baseline", None, flat_metrics(run["baseline"][1].metrics))]
    out += [(name, value, flat_metrics(res.metrics)) for name, value, _, res in run["variants"]]
    return out


def display_value(key: str, value: float) -> float:
    """A metric in the thesis's units: shares (PERCENT_ROWS) in percent, others as they are."""
    return 100.0 * value if key in PERCENT_ROWS else value


def variant_folder(name: str) -> str:
    """Folder of a variant's saved model under models/ablations/<axis>/ ("gamma=0.8" ->
    "gamma_0.8", "R_a_per_dim_scale=1,1,5" -> "R_a_per_dim_scale_1-1-5")."""
    return name.replace("=", "_").replace(",", "-")


def axis_table(run: dict[str, Any]) -> Any:
    """The per-axis table of this run: one column per configuration (baseline first),
    the rows of TABLE_ROWS in the thesis's units."""
    import pandas as pd

    configs = _configs(run)
    rows = {
        label: [display_value(key, m.get(key, np.nan)) for _, _, m in configs]
        for key, label in TABLE_ROWS
    }
    return pd.DataFrame(rows, index=[name for name, _, _ in configs]).T


def axis_comparison(axis: str, run: dict[str, Any]) -> Any:
    """This run beside the thesis: columns (configuration, "this run" | "thesis"), rows of
    TABLE_ROWS in the thesis's units; NaN where the thesis reports no number. A variant
    whose value the thesis did not test has an all-NaN thesis column."""
    import pandas as pd

    base_value = baseline_value(axis, run["baseline"][0].config)
    cols: dict[tuple[str, str], list[float]] = {}
    for name, value, m in _configs(run):
        v = base_value if value is None else value
        cols[(name, "this run")] = [display_value(k, m.get(k, np.nan)) for k, _ in TABLE_ROWS]
        cols[(name, "thesis")] = [display_value(k, thesis_value(axis, v, k)) for k, _ in TABLE_ROWS]
    return pd.DataFrame(
        list(zip(*cols.values(), strict=True)),
        index=[label for _, label in TABLE_ROWS],
        columns=pd.MultiIndex.from_tuples(list(cols)),
    )


def baseline_value(axis: str, config: OPIConfig) -> Any:
    """The baseline's value on an axis, spelled like the tested values."""
    if axis == "R_a_per_dim_scale":
        return ",".join(f"{s:g}" for s in config.R_a_per_dim_scale)
    if axis == "feature_weights":
        return "uniform" if all(w == 1.0 for w in config.feature_weights) else "custom"
    return getattr(config, axis)


Metrics = dict[str, Any]
Evidence = tuple[str, bool] | None


def _finite(*values: Any) -> bool:
    return all(isinstance(v, int | float) and np.isfinite(v) for v in values)


def _pick(variants: list[tuple[Any, Metrics]], axis: str, value: str) -> Metrics | None:
    """The metrics of one tested value (None when not among the variants)."""
    for v, m in variants:
        if value_key(axis, v) == value_key(axis, value):
            return m
    return None


def _lambda_reg_inactive(base_value: Any, base: Metrics, vs: list[tuple[Any, Metrics]]) -> Evidence:
    keys = [k for k in LAMBDA_REG_KEYS if _finite(base.get(k))]
    worst, where = 0.0, ""
    small = [(float(v), m) for v, m in vs if float(v) <= 1e-2]
    if not small or not keys:
        return None
    for v, m in small:
        for k in keys:
            if _finite(m.get(k)) and base[k] != 0:
                rel = abs(m[k] - base[k]) / abs(base[k])
                if rel >= worst:
                    worst, where = rel, f"{k} at lambda_reg = {v:g}"
    return (
        f"largest relative change of a diagnostic for lambda_reg <= 1e-2: "
        f"{100 * worst:.2f} % ({where})",
        worst < 0.01,
    )


def _lambda_reg_overfit(base_value: Any, base: Metrics, vs: list[tuple[Any, Metrics]]) -> Evidence:
    v, m = max(vs, key=lambda vm: float(vm[0]))
    if not _finite(base.get("cv_overfit_ratio"), m.get("cv_overfit_ratio")):
        return None
    b, x = base["cv_overfit_ratio"], m["cv_overfit_ratio"]
    return f"CV overfit ratio {b:.2f} (baseline) -> {x:.2f} (lambda_reg = {float(v):g})", x >= b


def _gamma_bias(base_value: Any, base: Metrics, vs: list[tuple[Any, Metrics]]) -> Evidence:
    pts = [(float(base_value), base.get("S11"))] + [(float(v), m.get("S11")) for v, m in vs]
    pts = sorted((g, s) for g, s in pts if _finite(s))
    if len(pts) < 3:
        return None
    g, s11 = np.array(pts).T
    r = float(np.corrcoef(1 / (1 - g), s11)[0, 1])
    text = ", ".join(f"{s:.2f} at {x:g}" for x, s in pts)
    return f"S[1,1] = {text}; r(S[1,1], 1/(1 - gamma)) = {r:.3f}", r > 0.95


def _baseline_best(key: str, axis_label: str) -> Any:
    def finding(base_value: Any, base: Metrics, vs: list[tuple[Any, Metrics]]) -> Evidence:
        vals = sorted(
            (float(v), x)
            for v, x in [(base_value, base.get(key))] + [(v, m.get(key)) for v, m in vs]
            if _finite(x)
        )
        if len(vals) < 2 or not _finite(base.get(key)):
            return None
        text = ", ".join(f"{x:.3g} at {axis_label} {v:g}" for v, x in vals)
        return text, all(base[key] <= x for _, x in vals)

    return finding


def _lambda_h_collapse(base_value: Any, base: Metrics, vs: list[tuple[Any, Metrics]]) -> Evidence:
    one = _pick(vs, "lambda_h", "1")
    keys = ("S_aa_d_plant", "S_aa_theta_trig", "S_aa_tau_lim")
    if one is None or not _finite(*(base.get(k) for k in keys), *(one.get(k) for k in keys)):
        return None
    tr0, tr1 = sum(base[k] for k in keys), sum(one[k] for k in keys)
    diag = "/".join(f"{one[k]:.3f}" for k in keys)
    return (
        f"S_aa diagonal {'/'.join(f'{base[k]:.3f}' for k in keys)} -> {diag}; "
        f"trace {tr0:.3f} -> {tr1:.3f}",
        tr1 < 0.5 * tr0,
    )


def _ra_change(key: str, falls: bool, min_change: float = 0.0) -> Any:
    """Under the x5 rescaling of tau_lim (1,1,5), `key` falls (or rises) by more than
    min_change (in the row's display units)."""

    def finding(base_value: Any, base: Metrics, vs: list[tuple[Any, Metrics]]) -> Evidence:
        m = _pick(vs, "R_a_per_dim_scale", "1,1,5")
        if m is None or not _finite(base.get(key), m.get(key)):
            return None
        b, x = display_value(key, base[key]), display_value(key, m[key])
        label = dict(TABLE_ROWS)[key]
        change = (b - x) if falls else (x - b)
        return f"{label} {b:.3g} (baseline) -> {x:.3g} (1,1,5)", change > min_change

    return finding


def _alpha_monotone(base_value: Any, base: Metrics, vs: list[tuple[Any, Metrics]]) -> Evidence:
    pts = [(float(base_value), base.get("cv_overfit_ratio"))]
    pts += [(float(v), m.get("cv_overfit_ratio")) for v, m in vs]
    pts = sorted((a, o) for a, o in pts if _finite(o))
    if len(pts) < 3:
        return None
    text = ", ".join(f"{o:.2f} at alpha {a:g}" for a, o in pts)
    return "overfit ratio " + text, bool(np.all(np.diff([o for _, o in pts]) <= 0))


def _invvar_tradeoff(base_value: Any, base: Metrics, vs: list[tuple[Any, Metrics]]) -> Evidence:
    m = _pick(vs, "feature_weights", "inverse_variance")
    keys = ("saturated_at_least_one", "sensitivity_p95")
    if m is None or not _finite(*(base.get(k) for k in keys), *(m.get(k) for k in keys)):
        return None
    return (
        f"sat. >= 1 dim {100 * base[keys[0]]:.1f} -> {100 * m[keys[0]]:.1f} %, "
        f"sens. p95 {base[keys[1]]:.2f} -> {m[keys[1]]:.2f}",
        m[keys[0]] <= base[keys[0]] and m[keys[1]] > base[keys[1]],
    )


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

FINDINGS: dict[str, list[tuple[str, Any]]] = {
    "R_a_per_dim_scale": [
        (
            "tau_lim saturation falls under the x5 rescaling (Section 8.2.1)",
            _ra_change("saturation_tau_lim", falls=True),
        ),
        (
            "the 95th-percentile sensitivity falls (Section 8.2.1)",
            _ra_change("sensitivity_p95", falls=True),
        ),
        (
            "saturation moves to d_plant, by more than 1 pp: the balloon squeeze (Section 8.2.2)",
            _ra_change("saturation_d_plant", falls=False, min_change=1.0),
        ),
    ],
    "lambda_h": [
        ("the action curvature collapses at lambda_h = 1 (Section 8.3.1)", _lambda_h_collapse),
        (
            "the CV overfit ratio is lowest at the hybrid baseline (Table 8.1)",
            _baseline_best("cv_overfit_ratio", "lambda_h"),
        ),
    ],
    "alpha": [
        (
            "generalisation improves monotonically toward pure comfort (Appendix D.2)",
            _alpha_monotone,
        ),
    ],
    "gamma": [
        ("S[1,1] tracks 1/(1 - gamma): bias absorption (Appendix E.1)", _gamma_bias),
        (
            "the baseline gamma has the lowest Bellman RMSE of the sweep (Table E.1)",
            _baseline_best("bellman_rmse", "gamma"),
        ),
    ],
    "feature_weights": [
        (
            "inverse-variance weights: marginal saturation gain, worse sensitivity (Appendix F.1)",
            _invvar_tradeoff,
        ),
    ],
    "lambda_reg": [
        ("lambda_reg is inactive up to about 1e-2 (Appendix G.2)", _lambda_reg_inactive),
        ("regularisation does not reduce the CV overfit ratio (Appendix G.3)", _lambda_reg_overfit),
    ],
}
"""Per axis, the thesis's qualitative findings and the test that decides each from the
metrics of a baseline and its variants; the same test reads the thesis's own numbers."""


def judge_findings(
    axis: str, base_value: Any, base: Metrics, variants: list[tuple[Any, Metrics]]
) -> list[tuple[str, Evidence]]:
    """Each FINDINGS test of an axis on one set of metrics: (claim, (evidence, holds) or
    None when these metrics lack the numbers it needs). Metrics use flat_metrics keys."""
    return [(claim, test(base_value, base, variants)) for claim, test in FINDINGS.get(axis, [])]


def thesis_metrics(axis: str) -> tuple[Metrics, list[tuple[Any, Metrics]]]:
    """The thesis's numbers for an axis in the shape judge_findings reads."""
    keys = [k for k, _ in TABLE_ROWS]
    base = {k: thesis_value(axis, BASELINE_VALUES[axis], k) for k in keys}
    variants = [(v, {k: thesis_value(axis, v, k) for k in keys}) for v in AXIS_VALUES.get(axis, {})]
    return base, variants


def axis_findings(axis: str, run: dict[str, Any]) -> list[dict[str, Any]]:
    """Each finding of the thesis for an axis: its evidence and verdict in the thesis's
    numbers (where it reports them) and in this run, decided by the same test."""
    configs = _configs(run)
    ours = judge_findings(
        axis,
        baseline_value(axis, run["baseline"][0].config),
        configs[0][2],
        [(v, m) for _, v, m in configs[1:]],
    )
    theirs = judge_findings(axis, BASELINE_VALUES[axis], *thesis_metrics(axis))
    rows = []
    for (claim, here), (_, there) in zip(ours, theirs, strict=True):
        rows.append(
            {
                "thesis finding": claim,
                "thesis (real data)": "not reported" if there is None else there[0],
                "holds there": "-" if there is None else ("yes" if there[1] else "no"),
                "this run": "not tested" if here is None else here[0],
                "holds here": "-" if here is None else ("yes" if here[1] else "no"),
            }
        )
    return rows


def save_axis(run: dict[str, Any], models_dir: Any, metrics_path: Any) -> dict[str, Any]:
    """Models under models_dir/<variant>/, metrics of baseline and variants in one JSON."""
    import json
    from pathlib import Path

    models_dir, metrics_path = Path(models_dir), Path(metrics_path)
    out = {"baseline": run["baseline"][1].metrics}
    for name, _, model, result in run["variants"]:
        model.save(models_dir / variant_folder(name))
        out[name] = result.metrics
    clean = {
        k: {kk: (round(vv, 10) if isinstance(vv, float) else vv) for kk, vv in v.items()}
        for k, v in out.items()
    }
    metrics_path.parent.mkdir(parents=True, exist_ok=True)
    metrics_path.write_text(json.dumps(clean, indent=1, sort_keys=True) + "\n")
    return clean


AXIS_INFO: dict[str, dict[str, str]] = {
    "R_a_per_dim_scale": {
        "title": "Action-cost rescaling R_a",
        "thesis": "Section 8.2, Figures 8.7-8.9, Appendix C",
    },
    "lambda_h": {
        "title": "Human/prosthesis balance lambda_h",
        "thesis": "Section 8.3, Table 8.1, Figure 8.10",
    },
    "alpha": {"title": "Comfort/assistance balance alpha", "thesis": "Appendix D, Table D.1"},
    "gamma": {"title": "Discount factor gamma", "thesis": "Appendix E, Table E.1, Figure E.1"},
    "feature_weights": {
        "title": "Feature weights W",
        "thesis": "Appendix F, Table F.1, Figures F.1-F.2",
    },
    "lambda_reg": {
        "title": "Tikhonov regularisation lambda_reg",
        "thesis": "Appendix G, Table G.1, Figures G.1-G.2",
    },
}
"""Chapter titles and the thesis material each axis regenerates."""


def retained_config(
    baseline: OPIConfig,
    decisions: list[dict[str, Any]],
    data: TransitionSet | None = None,
    norm: Normalisers | None = None,
) -> OPIConfig:
    """The baseline with every adopted value applied (Table 8.2); data and norm are needed
    only when the inverse-variance preset is adopted."""
    cfg = baseline
    for row in decisions:
        if row["decision"] != "adopt":
            continue
        axis, value = row["axis"], row["value"]
        if axis == "R_a_per_dim_scale":
            cfg = cfg.replace(R_a_per_dim_scale=tuple(float(s) for s in str(value).split(",")))
        elif axis == "feature_weights":
            if data is None or norm is None:
                raise ValueError(
                    "adopting the inverse-variance preset needs the data and normalisers"
                )
            cfg = cfg.replace(feature_weights=inverse_variance_weights(data, norm, baseline))
        else:
            cfg = cfg.replace(**{axis: float(value)})
    return cfg


def most_impactful(
    baseline: dict[str, float],
    axis_metrics: dict[str, dict[Any, dict[str, float]]],
    key: str = "saturated_at_least_one",
) -> dict[str, tuple[str, float]]:
    """Per axis, the value with the largest |change| of `key` and that change in percentage
    points (Figure 8.6); variants without a finite `key` are left out."""
    out = {}
    for axis, by_value in axis_metrics.items():
        changes = {
            v: 100 * (m[key] - baseline[key])
            for v, m in by_value.items()
            if _finite(m.get(key), baseline.get(key))
        }
        if not changes:  # no variant of this axis reports the key
            continue
        best = max(changes, key=lambda v: abs(changes[v]))
        out[axis] = (str(best), float(changes[best]))
    return out


def table_7_1(baseline: OPIConfig, tested: dict[str, list[Any]]) -> Any:
    """Table 7.1: per axis, the baseline value and the tested values of this run beside the
    thesis's grid (one factor at a time from the baseline)."""
    import pandas as pd

    rows = []
    for axis in AXES:
        rows.append(
            {
                "axis": axis,
                "baseline (this run)": baseline_value(axis, baseline),
                "tested (this run)": "; ".join(str(v) for v in tested.get(axis, [])) or "-",
                "baseline (thesis)": BASELINE_VALUES[axis],
                "tested (thesis)": "; ".join(str(v) for v in TABLE_7_1[axis]),
            }
        )
    return pd.DataFrame(rows)


def format_axis_table(table: Any) -> Any:
    """Display strings for axis_table / axis_comparison: shares in percent with one
    decimal, counts as integers, everything else to four significant digits, '-' where a
    number is missing."""
    labels = dict(TABLE_ROWS)
    percent = {labels[k] for k in PERCENT_ROWS if k in labels}
    counts = {labels["inaccurate_solves"]}

    def cell(label: str, value: float) -> str:
        if not np.isfinite(value):
            return "-"
        if label in percent:
            return f"{value:.1f}"
        if label in counts:
            return f"{value:.0f}"
        return f"{value:.4g}"

    out = table.astype(object)
    for label in table.index:
        out.loc[label] = [cell(str(label), float(v)) for v in table.loc[label]]
    return out
