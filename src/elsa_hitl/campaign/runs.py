"""The ablation campaign of Table 7.1 (Section 7.2): every variant is one factor changed
from the baseline and goes through exactly the baseline's training and validation code."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.campaign.axes import AXES, Axis, get_axis
from elsa_hitl.campaign.results import AxisRun, VariantRun
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import Normalisers, OPIModel, fit_normalisers, train
from elsa_hitl.learn.transitions import TransitionSet
from elsa_hitl.learn.validate import Validation, ValidationSettings, validate


@dataclass(frozen=True)
class Variant:
    """One configuration of the campaign: the baseline, or one axis at one tested value."""

    axis: str
    value: Any
    config: OPIConfig

    @property
    def name(self) -> str:
        """ "baseline" or "<axis>=<value>" (the key of the axis's metrics file)."""
        return "baseline" if self.axis == "baseline" else f"{self.axis}={self.value}"


def variants(
    baseline: OPIConfig,
    grid: Mapping[str, str | float | Sequence[Any]],
    data: TransitionSet | None = None,
    norm: Normalisers | None = None,
) -> list[Variant]:
    """The baseline followed by one variant per tested value, one factor at a time, in the
    registry's axis order. `data` and `norm` are needed only for the inverse-variance preset
    of feature_weights."""
    for name in grid:
        get_axis(name)  # unknown axes raise
    out = [Variant("baseline", None, baseline)]
    for axis in AXES:
        if axis.name in grid:
            for value in axis.parse_values(grid[axis.name]):
                out.append(Variant(axis.name, value, axis.apply(baseline, value, data, norm)))
    return out


def s_correlation(
    S: NDArray[np.float64], S_ref: NDArray[np.float64], use_bias: bool = True
) -> float:
    """Pearson correlation of the entries of two S matrices, the bias slot excluded."""
    off = 1 if use_bias else 0
    a, b = S[off:, off:].ravel(), S_ref[off:, off:].ravel()
    return float(np.corrcoef(a, b)[0, 1])


def _with_metric(result: Validation, key: str, value: float) -> Validation:
    return dataclasses.replace(result, metrics={**result.metrics, key: value})


def run_axis(
    axis: Axis,
    values: str | float | Sequence[Any],
    baseline_model: OPIModel,
    baseline_validation: Validation,
    data: TransitionSet,
    settings: ValidationSettings,
) -> AxisRun:
    """Train and validate every variant of one axis exactly like the baseline.

    The baseline's configuration is the saved baseline model's; its validation (whose arrays
    feed the figures) is the validate stage's, computed once for the whole campaign. Every
    configuration's metrics gain S_corr_baseline, corr(S, S_baseline) without the bias.
    The variants skip the bootstrap ensemble of the failure checks (B trainings each, which
    would multiply the campaign's cost); the other three failure checks are cheap and run.
    """
    config = baseline_model.config
    norm = fit_normalisers(data, config)
    out = []
    for v in variants(config, {axis.name: values}, data, norm)[1:]:
        model = train(data, v.config)
        corr = s_correlation(model.S, baseline_model.S, v.config.use_bias)
        result = _with_metric(
            validate(model, data, settings, bootstrap=False), "S_corr_baseline", corr
        )
        out.append(VariantRun(v.name, v.value, model, result))
    base = VariantRun(
        "baseline",
        axis.of_config(config),
        baseline_model,
        _with_metric(baseline_validation, "S_corr_baseline", 1.0),
    )
    return AxisRun(axis, base, out, data)
