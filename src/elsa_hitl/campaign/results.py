"""Typed results of the campaign: one trained and validated configuration (`VariantRun`),
one ablation axis (`AxisRun`, Chapter 8 and Appendices C-G), and the saved outputs the
reproduction report reads (`RunResults`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.learn.opi import History, OPIModel
from elsa_hitl.learn.transitions import TransitionSet
from elsa_hitl.learn.validate import Validation

if TYPE_CHECKING:
    from elsa_hitl.campaign.axes import Axis

Metrics = dict[str, Any]
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class VariantRun:
    """One configuration of an axis, trained and validated exactly like the baseline."""

    name: str
    """"baseline", or "<axis>=<value>" (the key of the axis's metrics file)."""
    value: Any
    """The axis value of this configuration (for the baseline: its value on the axis)."""
    model: OPIModel
    validation: Validation


@dataclass(frozen=True)
class AxisRun:
    """An ablation axis of Table 7.1: the baseline and one variant per tested value."""

    axis: Axis
    baseline: VariantRun
    variants: list[VariantRun]
    data: TransitionSet
    """The transitions every configuration was trained and validated on."""

    @property
    def configurations(self) -> list[VariantRun]:
        """The baseline followed by the variants (the columns of the axis's table)."""
        return [self.baseline, *self.variants]


@dataclass(frozen=True)
class RunResults:
    """The saved outputs the reproduction report reads (see `stages.report.load_results`)."""

    baseline: Metrics
    """Validation metrics of the baseline (flat, see thesis_numbers.flat_metrics)."""
    ablations: dict[str, dict[str, Metrics]]
    """Per axis, per tested value (Axis.key spelling), the variant's metrics."""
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
