"""Stage `ablate@<axis>`: one axis of Table 7.1 (Section 7.2) from the saved baseline
(data/models/ablations/<axis>/, data/metrics/ablations/<axis>.json)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

from elsa_hitl.campaign.axes import get_axis
from elsa_hitl.campaign.results import AxisRun
from elsa_hitl.campaign.runs import run_axis
from elsa_hitl.learn.opi import OPIModel
from elsa_hitl.learn.transitions import load_transition_set
from elsa_hitl.learn.validate import ValidationSettings
from elsa_hitl.stages.common import data_root, round_metrics, write_json
from elsa_hitl.stages.validate import load_validation

Metrics = dict[str, Any]


class AblateResult(NamedTuple):
    """The axis run (baseline first) and the metrics written for it."""

    run: AxisRun
    metrics: dict[str, Metrics]
    """{"baseline" | "<axis>=<value>": rounded metrics}, as in the metrics file."""


def run_ablate(
    axis: str,
    ablations: Mapping[str, str | float | Sequence[Any]],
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
) -> AblateResult:
    """Stage `ablate@<axis>`: every tested value of `axis` (its entry of the `ablations`
    section) trained and validated like the baseline.

    The baseline configuration is the saved baseline model's and its validation the one the
    validate stage saved (data/validation/baseline.npz), so the six axes never re-validate
    it. Writes each variant's model to models/ablations/<axis>/<variant folder>/ and all
    metrics (baseline first) to metrics/ablations/<axis>.json.

    The keyword-only arguments are the failure checks' thresholds (the rest of the `validate`
    section; `ValidationSettings`); the variants skip the bootstrap ensemble (`run_axis`).
    """
    if axis not in ablations:
        raise ValueError(f"ablations: no values for axis {axis!r} (given: {sorted(ablations)})")
    base = data_root(root)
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
    run = run_axis(
        get_axis(axis),
        ablations[axis],
        OPIModel.load(base / "models" / "baseline"),
        load_validation(base / "validation" / "baseline.npz"),
        load_transition_set(base / "transitions"),
        settings,
    )
    metrics = {"baseline": round_metrics(run.baseline.validation.metrics)}
    for v in run.variants:
        v.model.save(base / "models" / "ablations" / axis / variant_folder(v.name))
        metrics[v.name] = round_metrics(v.validation.metrics)
    write_json(base / "metrics" / "ablations" / f"{axis}.json", metrics)
    return AblateResult(run, metrics)


def variant_folder(name: str) -> str:
    """Folder of a variant's saved model under models/ablations/<axis>/ ("gamma=0.8" ->
    "gamma_0.8", "R_a_per_dim_scale=1,1,5" -> "R_a_per_dim_scale_1-1-5")."""
    return name.replace("=", "_").replace(",", "-")


def read_axis_metrics(path: Path) -> dict[str, Metrics]:
    """The variants of one metrics/ablations/<axis>.json: {value as written in the variant's
    name ("0.8", "1,1,5"): metrics}; the baseline's entry is left out."""
    import json

    runs: dict[str, Metrics] = json.loads(path.read_text())
    return {name.split("=", 1)[1]: m for name, m in runs.items() if name != "baseline"}
