"""Stage `validate`: the checks of Section 6.5 on the baseline (data/metrics/baseline*,
data/validation/baseline.npz)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from elsa_hitl.learn.opi import OPIModel
from elsa_hitl.learn.transitions import (
    load_transition_set,
)
from elsa_hitl.learn.validate import Validation, ValidationSettings, validate
from elsa_hitl.stages.common import (
    data_root,
    round_frame,
    round_metrics,
    write_json,
)


def run_validate(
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
) -> Validation:
    """Stage `validate`: metrics/baseline.json (DVC metrics), the plot data (DVC plots) and
    data/validation/baseline.npz (every array, so later stages reuse this validation).

    The keyword-only arguments are the failure checks' thresholds (the rest of the `validate`
    section; `ValidationSettings` documents them); the bootstrap ensemble runs.
    """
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
    model = OPIModel.load(base / "models" / "baseline")
    data = load_transition_set(base / "transitions")
    result = validate(model, data, settings)
    save_validation(result, base / "metrics", "baseline")
    save_validation_arrays(result, base / "validation" / "baseline.npz")
    return result


def save_validation(result: Validation, out: Path, name: str) -> None:
    """<name>.json (rounded metrics), <name>_sensitivity_cdf.csv, <name>_residual_histogram.csv,
    and <name>_cv.csv (when cross-validated)."""
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / f"{name}.json", round_metrics(result.metrics))
    sens = result.sensitivity
    cdf = pd.DataFrame({"sensitivity": sens, "cdf": np.arange(1, sens.size + 1) / sens.size})
    round_frame(cdf.iloc[:: max(1, sens.size // 500)]).to_csv(
        out / f"{name}_sensitivity_cdf.csv", index=False, lineterminator="\n"
    )
    counts, edges = np.histogram(result.residuals, bins=80)
    histogram = pd.DataFrame({"residual": (edges[:-1] + edges[1:]) / 2, "count": counts})
    round_frame(histogram).to_csv(
        out / f"{name}_residual_histogram.csv", index=False, lineterminator="\n"
    )
    if result.cv is not None:
        folds = pd.DataFrame(result.cv).drop(columns=["train_transitions", "val_transitions"])
        round_frame(folds).to_csv(out / f"{name}_cv.csv", index=False, lineterminator="\n")


def save_validation_arrays(result: Validation, path: Path) -> None:
    """Every array and metric of a validation in one .npz (read back by `load_validation`)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        path,
        residuals=result.residuals,
        sensitivity=result.sensitivity,
        actions=result.actions,
        data_actions=result.data_actions,
        metrics=np.array(json.dumps(result.metrics, sort_keys=True)),
        cv=np.array(json.dumps(result.cv, sort_keys=True)),
    )


def load_validation(path: Path) -> Validation:
    """A validation saved by `save_validation_arrays`, identical to the one computed."""
    with np.load(path) as z:
        return Validation(
            metrics=json.loads(str(z["metrics"])),
            residuals=z["residuals"],
            sensitivity=z["sensitivity"],
            actions=z["actions"],
            data_actions=z["data_actions"],
            cv=json.loads(str(z["cv"])),
        )
