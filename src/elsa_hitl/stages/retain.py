"""Stage `retain`: the decision rule of Section 8.4 on the ablation metrics, and the retained
configuration of Table 8.2 trained and validated like the baseline (data/models/retained/,
data/metrics/retained.json, data/metrics/retain_decisions.json)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, NamedTuple

from elsa_hitl.campaign.axes import AXIS_NAMES
from elsa_hitl.campaign.retain import DecisionRule, decide, retained_config
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import OPIModel, fit_normalisers, train
from elsa_hitl.learn.transitions import load_transition_set
from elsa_hitl.learn.validate import Validation, ValidationSettings, validate
from elsa_hitl.stages.ablate import read_axis_metrics
from elsa_hitl.stages.common import data_root, round_metrics, write_json

Metrics = dict[str, Any]


class RetainResult(NamedTuple):
    """The decisions, the retained configuration and what they were decided from."""

    decisions: list[dict[str, Any]]
    """Table 8.2 rows (axis, decision, value, justification), as written."""
    baseline_config: OPIConfig
    """The saved baseline model's configuration."""
    config: OPIConfig
    """The baseline with every adopted value applied."""
    model: OPIModel
    validation: Validation
    """The retained model's validation (its metrics are metrics/retained.json, unrounded)."""
    baseline_metrics: Metrics
    """metrics/baseline.json."""
    axis_metrics: dict[str, dict[str, Metrics]]
    """Per axis, per tested value (as written in the variant names), the variant's metrics."""


def run_retain(
    min_gain: float,
    tolerance: float,
    cv_folds: int,
    sensitivity_rel: float,
    saturation_tol: float,
    seed: int,
    *,
    floor_factor: float,
    support_tol: float,
    support_share: float,
    bootstrap_resamples: int,
    bootstrap_width: float,
    oscillation_steps: int,
    oscillation_amplitude: float,
    oscillation_share: float,
    settle_tol: float,
    root: Path | None = None,
) -> RetainResult:
    """Stage `retain`: decide every axis from metrics/baseline.json and
    metrics/ablations/<axis>.json, write the decisions, then train the retained configuration
    from the saved baseline's and validate it (models/retained/, metrics/retained.json).

    The keyword-only arguments are the failure checks' thresholds (the rest of the `validate`
    section; `ValidationSettings`); the retained model gets all four failure checks.
    """
    base = data_root(root)
    metrics = base / "metrics"
    baseline_metrics: Metrics = json.loads((metrics / "baseline.json").read_text())
    axis_metrics = {a: read_axis_metrics(metrics / "ablations" / f"{a}.json") for a in AXIS_NAMES}
    decisions = decide(
        baseline_metrics, axis_metrics, DecisionRule(min_gain=min_gain, tolerance=tolerance)
    )
    write_json(metrics / "retain_decisions.json", decisions)
    baseline = OPIModel.load(base / "models" / "baseline").config
    data = load_transition_set(base / "transitions")
    config = retained_config(baseline, decisions, data, fit_normalisers(data, baseline))
    model = train(data, config)
    model.save(base / "models" / "retained")
    settings = ValidationSettings(
        cv_folds=cv_folds,
        sensitivity_rel=sensitivity_rel,
        saturation_tol=saturation_tol,
        seed=seed,
        floor_factor=floor_factor,
        support_tol=support_tol,
        support_share=support_share,
        bootstrap_resamples=bootstrap_resamples,
        bootstrap_width=bootstrap_width,
        oscillation_steps=oscillation_steps,
        oscillation_amplitude=oscillation_amplitude,
        oscillation_share=oscillation_share,
        settle_tol=settle_tol,
    )
    result = validate(model, data, settings)
    write_json(metrics / "retained.json", round_metrics(result.metrics))
    return RetainResult(decisions, baseline, config, model, result, baseline_metrics, axis_metrics)
