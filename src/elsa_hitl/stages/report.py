"""Stage `report`: the reproduction report of Chapter 8 and Appendices B-G from every saved
stage output (data/metrics/reproduction_report.csv)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, NamedTuple

from elsa_hitl.campaign.axes import AXES, get_axis
from elsa_hitl.campaign.presets import feature_contributions
from elsa_hitl.campaign.report import report_table, reproduction_report, summary
from elsa_hitl.campaign.results import FloatArray, Metrics, RunResults
from elsa_hitl.campaign.thesis_numbers import flat_metrics
from elsa_hitl.learn.opi import History, OPIModel
from elsa_hitl.learn.transitions import load_transition_set
from elsa_hitl.stages.ablate import read_axis_metrics, variant_folder
from elsa_hitl.stages.common import data_root


class ReportResult(NamedTuple):
    """The report's rows, the table written, and its counts."""

    results: RunResults
    rows: list[dict[str, Any]]
    table: Any
    """The report as display strings (pandas DataFrame), as written to the CSV."""
    counts: dict[str, int]
    """See campaign.report.summary."""


def run_report(band_from_iteration: int, root: Path | None = None) -> ReportResult:
    """Stage `report`: read every saved output, build the report, write
    metrics/reproduction_report.csv. Figure F.1's feature shares come from the transitions
    under the saved baseline's normalisers and weights."""
    base = data_root(root)
    baseline = OPIModel.load(base / "models" / "baseline")
    data = load_transition_set(base / "transitions")
    shares = feature_contributions(data, baseline.normalisers, baseline.config)
    results = load_results(base, shares)
    rows = reproduction_report(results, band_from_iteration)
    table = report_table(rows)
    table.to_csv(base / "metrics" / "reproduction_report.csv", index=False)
    return ReportResult(results, rows, table, summary(rows))


def _load_axis(
    data_dir: Path, axis: str
) -> tuple[dict[str, Metrics], dict[str, FloatArray], dict[str, History]]:
    """One axis's variants: metrics, S and history per value (Axis.key spelling)."""
    metrics: dict[str, Metrics] = {}
    S: dict[str, FloatArray] = {}
    history: dict[str, History] = {}
    spelling = get_axis(axis).key
    for value, m in read_axis_metrics(data_dir / "metrics" / "ablations" / f"{axis}.json").items():
        key = spelling(value)
        metrics[key] = flat_metrics(m)
        folder = data_dir / "models" / "ablations" / axis / variant_folder(f"{axis}={value}")
        if (folder / "model.json").exists():
            variant = OPIModel.load(folder)
            S[key], history[key] = variant.S, variant.history
    return metrics, S, history


def load_results(data_dir: Path, feature_shares: FloatArray | None = None) -> RunResults:
    """Read data/metrics and data/models as the stages wrote them.

    feature_shares (Figure F.1) is computed by the caller from the transitions, since it
    is not a stage output of its own.
    """
    metrics = data_dir / "metrics"
    models = data_dir / "models"
    ablations, ablation_S, ablation_history = {}, {}, {}
    for path in sorted((metrics / "ablations").glob("*.json")):
        axis = path.stem
        ablations[axis], ablation_S[axis], ablation_history[axis] = _load_axis(data_dir, axis)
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
        baseline_values={axis.name: axis.of_config(base.config) for axis in AXES},
        ablation_S=ablation_S,
        ablation_history=ablation_history,
        feature_shares=feature_shares,
    )
