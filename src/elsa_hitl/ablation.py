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

from .opi import Normalisers
from .opi_config import OPIConfig
from .transitions import TransitionSet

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
) -> dict[str, Any]:
    """Train and validate every variant of one axis exactly like the baseline.

    Returns {"variants": [(name, value, model, result)], "baseline": (model, result)} where
    result is validate.validate's output; the baseline is validated again here so that its
    arrays (sensitivity, residuals) are at hand for the figures.
    """
    from .opi import fit_normalisers, train
    from .validate import validate

    norm = fit_normalisers(data, baseline)
    grid = {axis: parse_values(axis, values)}
    out = []
    for v in variants(baseline, grid, data, norm)[1:]:
        model = train(data, v.config)
        result = validate(model, data, settings)
        result["metrics"]["S_corr_baseline"] = s_correlation(
            model.S, baseline_model.S, v.config.use_bias
        )
        out.append((v.name, v.value, model, result))
    base_result = validate(baseline_model, data, settings)
    base_result["metrics"]["S_corr_baseline"] = 1.0
    return {"variants": out, "baseline": (baseline_model, base_result)}


TABLE_ROWS = (
    ("bellman_rmse", "Bellman RMSE"),
    ("relative_rmse", "relative RMSE"),
    ("saturated_at_least_one", "sat. >= 1 dim"),
    ("saturation_d_plant", "sat. d_plant"),
    ("saturation_theta_trig", "sat. theta_trig"),
    ("saturation_tau_lim", "sat. tau_lim"),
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
)
"""Rows of the per-axis tables (Tables 8.1, D.1, E.1, F.1, G.1)."""


def axis_table(run: dict[str, Any]) -> Any:
    """The per-axis table: one column per configuration (baseline first)."""
    import pandas as pd

    cols = {"baseline": run["baseline"][1]["metrics"]}
    for name, _, _, result in run["variants"]:
        cols[name] = result["metrics"]
    rows = {}
    for key, label in TABLE_ROWS:
        vals = []
        for m in cols.values():
            if key.startswith("S_aa_"):
                idx = ("d_plant", "theta_trig", "tau_lim").index(key[5:])
                vals.append(m["S_aa_diagonal"][idx])
            else:
                vals.append(m[key])
        rows[label] = vals
    return pd.DataFrame(rows, index=list(cols)).T


def axis_findings(axis: str, run: dict[str, Any]) -> list[dict[str, Any]]:
    """The thesis's finding for an axis, this run's numbers, and whether it holds here."""
    base_model, base_res = run["baseline"]
    bm = base_res["metrics"]
    vs = run["variants"]
    out: list[dict[str, Any]] = []

    def add(claim: str, evidence: str, holds: bool) -> None:
        out.append(
            {"thesis finding": claim, "this run": evidence, "holds here": "yes" if holds else "no"}
        )

    if axis == "lambda_reg":
        rel = [
            (float(v), float(np.linalg.norm(m.S - base_model.S) / np.linalg.norm(base_model.S)))
            for _, v, m, _ in vs
        ]
        small = [r for v, r in rel if v <= 1e-2]
        add(
            "lambda_reg is inactive up to about 1e-2 (Appendix G)",
            f"largest relative change of S for lambda_reg <= 1e-2: {max(small):.2e}; "
            f"at {rel[-1][0]:g}: {rel[-1][1]:.2e}",
            bool(small) and max(small) < 0.01,
        )
    elif axis == "gamma":
        g = np.array([base_model.config.gamma] + [float(v) for _, v, _, _ in vs])
        s11 = np.array([bm["S11"]] + [r["metrics"]["S11"] for *_, r in vs])
        r = float(np.corrcoef(1 / (1 - g), s11)[0, 1])
        add(
            "S[1,1] tracks 1/(1 - gamma) (bias absorption, Appendix E)",
            "S[1,1] = "
            + ", ".join(f"{s:.2f} at {x:g}" for x, s in sorted(zip(g, s11, strict=True)))
            + f"; r = {r:.3f}",
            r > 0.95,
        )
    elif axis == "lambda_h":
        ones = [(m, r) for _, v, m, r in vs if float(v) == 1.0]
        if ones:
            tr1 = float(np.trace(ones[0][0].S[-3:, -3:]))
            tr0 = float(np.trace(base_model.S[-3:, -3:]))
            add(
                "the action curvature collapses at lambda_h = 1 (Section 8.3.1)",
                f"trace S_aa {tr0:.3f} (baseline) -> {tr1:.3f} (lambda_h = 1)",
                tr1 < 0.5 * tr0,
            )
    elif axis == "R_a_per_dim_scale":
        tau = [(n, r["metrics"]["saturation_tau_lim"]) for n, _, _, r in vs]
        first = tau[0][1] if tau else np.nan
        add(
            "tau_lim saturation falls under the R_a rescaling (Section 8.2.1)",
            f"sat. tau_lim {100 * bm['saturation_tau_lim']:.1f} % (baseline) -> "
            + ", ".join(f"{100 * s:.1f} % ({n})" for n, s in tau),
            first < bm["saturation_tau_lim"],
        )
    elif axis == "alpha":
        a = np.array([base_model.config.alpha] + [float(v) for _, v, _, _ in vs])
        o = np.array([bm["cv_overfit_ratio"]] + [r["metrics"]["cv_overfit_ratio"] for *_, r in vs])
        order = np.argsort(a)
        mono = bool(np.all(np.diff(o[order]) <= 0))
        add(
            "generalisation improves monotonically toward pure comfort (Appendix D.2)",
            "overfit ratio " + ", ".join(f"{o[i]:.2f} at alpha {a[i]:g}" for i in order),
            mono,
        )
    elif axis == "feature_weights" and vs:
        m = vs[0][3]["metrics"]
        add(
            "inverse-variance weights: marginal saturation gain, worse sensitivity (Appendix F)",
            f"sat. >= 1 dim {100 * bm['saturated_at_least_one']:.1f} -> "
            f"{100 * m['saturated_at_least_one']:.1f} %, "
            f"sens. p95 {bm['sensitivity_p95']:.2f} -> {m['sensitivity_p95']:.2f}",
            m["saturated_at_least_one"] <= bm["saturated_at_least_one"]
            and m["sensitivity_p95"] > bm["sensitivity_p95"],
        )
    return out


def save_axis(run: dict[str, Any], models_dir: Any, metrics_path: Any) -> dict[str, Any]:
    """Models under models_dir/<variant>/, metrics of baseline and variants in one JSON."""
    import json
    from pathlib import Path

    models_dir, metrics_path = Path(models_dir), Path(metrics_path)
    out = {"baseline": run["baseline"][1]["metrics"]}
    for name, _, model, result in run["variants"]:
        model.save(models_dir / name.replace("=", "_").replace(",", "-"))
        out[name] = result["metrics"]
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
    points (Figure 8.6)."""
    out = {}
    for axis, by_value in axis_metrics.items():
        changes = {v: 100 * (m[key] - baseline[key]) for v, m in by_value.items()}
        best = max(changes, key=lambda v: abs(changes[v]))
        out[axis] = (str(best), float(changes[best]))
    return out
