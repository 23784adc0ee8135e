"""The reproduction report: every number the thesis reports in Chapter 8 and Appendices B-G
beside this run's value, and every qualitative finding with its verdict here.

Everything is read from saved stage outputs (metrics files and saved models), never
recomputed from raw data. Table rows come from three sources:

* the thesis's baseline numbers and its axis tables (`thesis_numbers`), matched to this run's
  metrics key by key, so a new transcription appears in the report automatically;
* numbers the thesis gives only in its text (convergence, the S matrix, Appendices B-G),
  listed in `TEXT_NUMBERS` with the function that computes this run's counterpart;
* qualitative findings: the per-axis tests of `ablation.FINDINGS` and those of `FINDINGS`
  below (baseline, convergence, retained configuration), each decided on this run's numbers.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.campaign.ablation import (
    AXES,
    TABLE_ROWS,
    baseline_value,
    display_value,
    judge_findings,
    most_impactful,
    thesis_metrics,
    variant_folder,
)
from elsa_hitl.campaign.thesis_numbers import AXIS_VALUES, BASELINE, BASELINE_VALUES, flat_metrics
from elsa_hitl.campaign.thesis_numbers import value_key as _value_key
from elsa_hitl.gait.features import FEATURES
from elsa_hitl.learn.opi import History, OPIModel

Metrics = dict[str, Any]
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RunResults:
    """The saved outputs the report reads (see `load_results`)."""

    baseline: Metrics
    """Validation metrics of the baseline (flat, see thesis_numbers.flat_metrics)."""
    ablations: dict[str, dict[str, Metrics]]
    """Per axis, per tested value (value_key spelling), the variant's metrics."""
    retained: Metrics
    decisions: list[dict[str, Any]]
    """Table 8.2 rows as written by the retain stage."""
    S: FloatArray
    """The baseline's S_best (10, 10), normalised units."""
    history: History
    small_history: History | None
    """The baseline trained on the first real transitions only (Figure B.2)."""
    n_small: int
    baseline_values: dict[str, Any]
    """The baseline's value on every axis (this run's `train` section)."""
    ablation_S: dict[str, dict[str, FloatArray]] = field(default_factory=dict)
    """Per axis and value, the variant's S (for Appendix C and G)."""
    ablation_history: dict[str, dict[str, History]] = field(default_factory=dict)
    feature_shares: FloatArray | None = None
    """<w_i x_i^2> / <sum_j w_j x_j^2> under the baseline weights (Figure F.1), shape (6,)."""


def load_results(data_dir: Path, feature_shares: FloatArray | None = None) -> RunResults:
    """Read data/metrics and data/models as the stages wrote them.

    feature_shares (Figure F.1) is computed by the caller from the transitions, since it
    is not a stage output of its own.
    """
    metrics = data_dir / "metrics"
    models = data_dir / "models"
    ablations: dict[str, dict[str, Metrics]] = {}
    ablation_S: dict[str, dict[str, FloatArray]] = {}
    ablation_history: dict[str, dict[str, History]] = {}
    for path in sorted((metrics / "ablations").glob("*.json")):
        axis = path.stem
        ablations[axis], ablation_S[axis], ablation_history[axis] = {}, {}, {}
        for name, m in json.loads(path.read_text()).items():
            if name == "baseline":
                continue
            key = _value_key(axis, name.split("=", 1)[1])
            ablations[axis][key] = flat_metrics(m)
            folder = models / "ablations" / axis / variant_folder(name)
            if (folder / "model.json").exists():
                variant = OPIModel.load(folder)
                ablation_S[axis][key] = variant.S
                ablation_history[axis][key] = variant.history
    base = OPIModel.load(models / "baseline")
    small_dir = models / "small_dataset"
    small = OPIModel.load(small_dir) if (small_dir / "model.json").exists() else None
    return RunResults(
        baseline=flat_metrics(json.loads((metrics / "baseline.json").read_text())),
        ablations=ablations,
        retained=flat_metrics(json.loads((metrics / "retained.json").read_text())),
        decisions=json.loads((metrics / "retain_decisions.json").read_text()),
        S=base.S,
        history=base.history,
        small_history=None if small is None else small.history,
        n_small=0 if small is None else int(small.meta["n_transitions"]),
        baseline_values={axis: baseline_value(axis, base.config) for axis in AXES},
        ablation_S=ablation_S,
        ablation_history=ablation_history,
        feature_shares=feature_shares,
    )


# --------------------------------------------------------------------------- helpers


def band(history: History, start: int) -> tuple[float, float]:
    """Range of ||dS||_F from iteration `start` (1-based) on: the residual band (App. B)."""
    d = np.asarray(history.delta[start - 1 :])
    return (float(d.min()), float(d.max())) if d.size else (math.nan, math.nan)


def _entry(S: FloatArray, row: str, col: str) -> float:
    """S entry by slot name: "1" (bias), "x1".."x6", "a1".."a3" (Figure 8.3's labels)."""
    slots = ["1", *(f"x{i + 1}" for i in range(6)), "a1", "a2", "a3"]
    return float(S[slots.index(row), slots.index(col)])


def _variant(r: RunResults, axis: str, value: str) -> Metrics:
    return r.ablations.get(axis, {}).get(_value_key(axis, value), {})


def _pct(x: float) -> float:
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
    return f"[{lo:.3g}, {hi:.3g}]"


def _s_best_text(h: History | None) -> str:
    return "not run" if h is None else f"{h.delta[h.best]:.3g} at i = {h.best + 1}"


def _variant_entry(r: RunResults, axis: str, value: str, row: str, col: str) -> float:
    S = r.ablation_S.get(axis, {}).get(_value_key(axis, value))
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


def _lreg_shrinkage(r: RunResults) -> float:
    S, _ = _lreg(r)
    return math.nan if S is None else _pct(bias_share_of_shrinkage(S, r.S))


def _lreg_sxa(r: RunResults) -> float:
    S, _ = _lreg(r)
    return math.nan if S is None else block_correlation(S, r.S)


def _gamma_s11(r: RunResults, value: str) -> float:
    return float(_variant(r, "gamma", value).get("S11", math.nan))


def _gamma_bias_share(r: RunResults) -> float:
    S = r.ablation_S.get("gamma", {}).get("0.95")
    return math.nan if S is None else _pct(bias_share_of_change(S, r.S))


def _share(r: RunResults, feature: str) -> float:
    if r.feature_shares is None:
        return math.nan
    return _pct(float(r.feature_shares[FEATURES.index(feature)]))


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
        lambda r, s: _pct(
            _variant(r, "R_a_per_dim_scale", "1,1,5").get("saturated_at_least_one", math.nan)
            - r.baseline["saturated_at_least_one"]
        ),
    ),
    TextNumber(
        "8.2",
        "Figure 8.6: most impactful axis on sat. >= 1 dim",
        "R_a_per_dim_scale",
        lambda r, s: _most_impactful_axis(r),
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
        lambda r, s: _lreg_shrinkage(r),
    ),
    TextNumber(
        "G.2", "lambda_reg = 10: corr(S_xa, S_xa baseline)", 0.999, lambda r, s: _lreg_sxa(r)
    ),
]
"""Numbers of Chapter 8 and Appendices B-G that are not in the thesis's tables."""


def _most_impactful_axis(r: RunResults) -> str:
    impact = most_impactful(r.baseline, r.ablations)
    return max(impact, key=lambda a: abs(impact[a][1])) if impact else "-"


# --------------------------------------------------------------------------- findings


Verdict = tuple[str, str, bool] | None
"""(thesis evidence, this run's evidence, holds here) or None when not computable."""


def _f_no_strict_convergence(r: RunResults, s: int) -> Verdict:
    """A neighbourhood detector (limit cycle, plateau, no progress) ended the run: ||dS||_F
    stopped contracting without reaching tol. Still contracting at the iteration limit, or
    strict convergence, does not count."""
    h = r.history
    return (
        "never below tol; limit cycle detected at i = 15",
        f"stop rule {h.stop_rule} after {len(h.delta)} iterations, "
        f"||dS||_F {h.delta[-1]:.3g} at the end",
        h.stop_rule in ("limit_cycle", "plateau", "no_progress"),
    )


def _f_tau_most_saturated(r: RunResults, s: int) -> Verdict:
    sat = {p: r.baseline[f"saturation_{p}"] for p in ("d_plant", "theta_trig", "tau_lim")}
    text = ", ".join(f"{p} {_pct(v):.1f} %" for p, v in sat.items())
    return (
        "d_plant 16.8 %, theta_trig 0.5 %, tau_lim 68.4 %",
        text,
        max(sat.items(), key=lambda kv: kv[1])[0] == "tau_lim",
    )


def _f_theta_rarely(r: RunResults, s: int) -> Verdict:
    v = r.baseline["saturation_theta_trig"]
    return "0.5 %", f"{_pct(v):.1f} %", v < 0.05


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
    return (
        "width 9.7 with 15 transitions, 3.8 with 52",
        f"width {hi_s - lo_s:.3g} with {r.n_small}, {hi - lo:.3g} with all",
        (hi - lo) < (hi_s - lo_s),
    )


def _f_ra_most_impactful(r: RunResults, s: int) -> Verdict:
    if not r.ablations:
        return None
    best = _most_impactful_axis(r)
    return "R_a_per_dim_scale (-39 pp)", best, best == "R_a_per_dim_scale"


def _f_only_ra_adopted(r: RunResults, s: int) -> Verdict:
    adopted = sorted(d["axis"] for d in r.decisions if d["decision"] == "adopt")
    text = ", ".join(f"{d['axis']} = {d['value']}" for d in r.decisions if d["decision"] == "adopt")
    return "R_a x5 on tau_lim only", text or "nothing adopted", adopted == ["R_a_per_dim_scale"]


def _f_retained_improves(r: RunResults, s: int) -> Verdict:
    keys = ("saturated_at_least_one", "sensitivity_p95")
    b, m = r.baseline, r.retained
    return (
        "sat. >= 1 dim 69.7 -> 31 %, sens. p95 13.87 -> 9.22",
        f"sat. >= 1 dim {_pct(b[keys[0]]):.1f} -> {_pct(m[keys[0]]):.1f} %, "
        f"sens. p95 {b[keys[1]]:.2f} -> {m[keys[1]]:.2f}",
        all(m[k] <= b[k] for k in keys) and any(m[k] < b[k] for k in keys),
    )


def _f_unequal_shares(r: RunResults, s: int) -> Verdict:
    if r.feature_shares is None:
        return None
    sh = r.feature_shares
    top = FEATURES[int(np.argmax(sh))]
    return (
        "f6 26.5 % (largest), f1 9.0 %: roughly 3 : 1",
        f"{top} {_pct(float(sh.max())):.1f} % (largest), ratio {sh.max() / sh.min():.1f} : 1",
        top == "f6",
    )


def _f_bias_absorbs_shrinkage(r: RunResults, s: int) -> Verdict:
    share = _lreg_shrinkage(r)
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


# --------------------------------------------------------------------------- the table


_LABELS = dict(TABLE_ROWS) | {
    "mean_immediate_cost": "mean immediate cost",
    "residual_mean": "residual mean",
    "residual_sd": "residual sd",
    "saturation_tau_lim_upper": "sat. tau_lim at its upper bound [%]",
}


AXIS_SECTIONS: dict[str, str] = {
    "R_a_per_dim_scale": "8.2 / C",
    "lambda_h": "8.3 (Table 8.1)",
    "alpha": "D (Table D.1)",
    "gamma": "E (Table E.1)",
    "feature_weights": "F (Table F.1)",
    "lambda_reg": "G (Table G.1)",
}
"""Section label of each axis's rows in the report."""

_CHAPTERS = ("8.1", "8.2", "8.3", "8.4", "B", "C", "D", "E", "F", "G")


def _chapter_rank(section: str) -> int:
    for i, chapter in enumerate(_CHAPTERS):
        if section == chapter or section.startswith((chapter + ".", chapter + " ")):
            return i
    return len(_CHAPTERS)


def _yes_no(holds: bool) -> str:
    return "yes" if holds else "no"


def reproduction_report(r: RunResults, band_from_iteration: int = 5) -> list[dict[str, Any]]:
    """One row per reported number and per finding: section, quantity, thesis (real data),
    this run (simulated), holds here ("yes"/"no" for findings, "" for numbers)."""
    rows: list[dict[str, Any]] = []

    def number(section: str, quantity: str, thesis: Any, ours: Any) -> None:
        rows.append(
            {
                "section": section,
                "quantity": quantity,
                "thesis (real data)": thesis,
                "this run (simulated)": ours,
                "finding holds here": "",
            }
        )

    for key, reported_value in BASELINE.items():
        number(
            "8.1 baseline",
            _LABELS.get(key, key),
            display_value(key, reported_value),
            display_value(key, float(r.baseline.get(key, math.nan))),
        )
    for t in TEXT_NUMBERS:
        number(t.section, t.quantity, t.thesis, t.ours(r, band_from_iteration))
    for axis in AXES:
        for tested, reported in AXIS_VALUES.get(axis, {}).items():
            variant = r.ablations.get(axis, {}).get(tested, {})
            for key, thesis in reported.items():
                number(
                    AXIS_SECTIONS[axis],
                    f"{axis} = {tested}: {_LABELS.get(key, key)}",
                    display_value(key, thesis),
                    display_value(key, float(variant.get(key, math.nan))),
                )
    for section, claim, test in FINDINGS:
        verdict = test(r, band_from_iteration)
        rows.append(
            {
                "section": section,
                "quantity": claim,
                "thesis (real data)": "-" if verdict is None else verdict[0],
                "this run (simulated)": "not computed" if verdict is None else verdict[1],
                "finding holds here": "-" if verdict is None else _yes_no(verdict[2]),
            }
        )
    for axis in AXES:
        if axis not in r.ablations:
            continue
        ours = judge_findings(
            axis, r.baseline_values[axis], r.baseline, list(r.ablations[axis].items())
        )
        theirs = judge_findings(axis, BASELINE_VALUES[axis], *thesis_metrics(axis))
        for (claim, here), (_, there) in zip(ours, theirs, strict=True):
            rows.append(
                {
                    "section": AXIS_SECTIONS[axis],
                    "quantity": claim,
                    "thesis (real data)": "-" if there is None else there[0],
                    "this run (simulated)": "not tested" if here is None else here[0],
                    "finding holds here": "-" if here is None else _yes_no(here[1]),
                }
            )
    return sorted(rows, key=lambda row: _chapter_rank(row["section"]))  # stable: numbers first


def _cell(value: Any) -> str:
    if isinstance(value, bool | np.bool_):
        return _yes_no(bool(value))
    if isinstance(value, int | np.integer):
        return str(value)
    if isinstance(value, float | np.floating):
        return "-" if not np.isfinite(value) else f"{value:.4g}"
    return str(value)


def report_table(rows: list[dict[str, Any]]) -> Any:
    """The report as a DataFrame of display strings (4 significant digits, '-' for a number
    this run does not have)."""
    import pandas as pd

    return pd.DataFrame([{k: _cell(v) for k, v in row.items()} for row in rows])


def summary(rows: list[dict[str, Any]]) -> dict[str, int]:
    """Counts: reported numbers, findings, findings that hold here, findings not decidable."""
    findings = [r["finding holds here"] for r in rows if r["finding holds here"]]
    return {
        "numbers": sum(1 for r in rows if not r["finding holds here"]),
        "findings": len(findings),
        "hold": findings.count("yes"),
        "do_not_hold": findings.count("no"),
        "undecided": findings.count("-"),
    }
