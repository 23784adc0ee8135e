"""The reproduction report: every number the thesis reports in Chapter 8 and Appendices B-G
beside this run's value, and every qualitative finding with its verdict here.

Everything is read from saved stage outputs (`RunResults`, loaded by the report stage), never
recomputed from raw data. Table rows come from three sources:

* the thesis's baseline numbers and each axis's table (`thesis_numbers`, reached through the
  axis registry), matched to this run's metrics key by key, so a new transcription appears in
  the report automatically;
* numbers the thesis gives only in its text (convergence, the S matrix, Appendices B-G),
  listed in `report_numbers.TEXT_NUMBERS` with the function that computes this run's value;
* qualitative findings: the per-axis tests of the registry (`Axis.findings`) and those of
  `report_findings.FINDINGS` (baseline, convergence, retained configuration).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from elsa_hitl.campaign.axes import AXES
from elsa_hitl.campaign.report_findings import FINDINGS
from elsa_hitl.campaign.report_numbers import TEXT_NUMBERS
from elsa_hitl.campaign.results import RunResults
from elsa_hitl.campaign.thesis_numbers import BASELINE
from elsa_hitl.campaign.units import TABLE_ROWS, display_value

Row = dict[str, Any]

_LABELS = dict(TABLE_ROWS) | {
    "mean_immediate_cost": "mean immediate cost",
    "residual_mean": "residual mean",
    "residual_sd": "residual sd",
    "saturation_tau_lim_upper": "sat. tau_lim at its upper bound [%]",
}

_CHAPTERS = ("8.1", "8.2", "8.3", "8.4", "B", "C", "D", "E", "F", "G")


def _chapter_rank(section: str) -> int:
    for i, chapter in enumerate(_CHAPTERS):
        if section == chapter or section.startswith((chapter + ".", chapter + " ")):
            return i
    return len(_CHAPTERS)


NOT_TESTABLE = "not testable here"
"""The third outcome of a finding: the contrast it needs does not exist in this run (nothing
moved), or the run did not compute what it needs."""


def _yes_no(holds: bool | None) -> str:
    return NOT_TESTABLE if holds is None else ("yes" if holds else "no")


def _number(section: str, quantity: str, thesis: Any, ours: Any) -> Row:
    return {
        "section": section,
        "quantity": quantity,
        "thesis (real data)": thesis,
        "this run (simulated)": ours,
        "finding holds here": "",
    }


def _finding(section: str, claim: str, thesis: str, ours: str, holds: str) -> Row:
    return {
        "section": section,
        "quantity": claim,
        "thesis (real data)": thesis,
        "this run (simulated)": ours,
        "finding holds here": holds,
    }


def _number_rows(r: RunResults, band_from_iteration: int) -> list[Row]:
    """The baseline's numbers, the text numbers, and every axis table's numbers."""
    rows = [
        _number(
            "8.1 baseline",
            _LABELS.get(key, key),
            display_value(key, reported_value),
            display_value(key, float(r.baseline.get(key, math.nan))),
        )
        for key, reported_value in BASELINE.items()
    ]
    rows += [
        _number(t.section, t.quantity, t.thesis, t.ours(r, band_from_iteration))
        for t in TEXT_NUMBERS
    ]
    for axis in AXES:
        for tested, reported in axis.reported.items():
            variant = r.ablations.get(axis.name, {}).get(tested, {})
            rows += [
                _number(
                    axis.section,
                    f"{axis.name} = {tested}: {_LABELS.get(key, key)}",
                    display_value(key, thesis),
                    display_value(key, float(variant.get(key, math.nan))),
                )
                for key, thesis in reported.items()
            ]
    return rows


def _finding_rows(r: RunResults, band_from_iteration: int) -> list[Row]:
    """The run-level findings, then each ablated axis's findings."""
    rows = []
    for section, claim, test in FINDINGS:
        v = test(r, band_from_iteration)
        rows.append(
            _finding(section, claim, "-", "not computed", NOT_TESTABLE)
            if v is None
            else _finding(section, claim, v[0], v[1], _yes_no(v[2]))
        )
    for axis in AXES:
        if axis.name not in r.ablations:
            continue
        variants = list(r.ablations[axis.name].items())
        ours = axis.judge(r.baseline_values[axis.name], r.baseline, variants)
        theirs = axis.judge(axis.thesis_baseline, *axis.thesis_metrics())
        for (claim, here), (_, there) in zip(ours, theirs, strict=True):
            rows.append(
                _finding(
                    axis.section,
                    claim,
                    "-" if there is None else there[0],
                    "not tested" if here is None else here[0],
                    NOT_TESTABLE if here is None else _yes_no(here[1]),
                )
            )
    return rows


def reproduction_report(r: RunResults, band_from_iteration: int = 5) -> list[Row]:
    """One row per reported number and per finding: section, quantity, thesis (real data),
    this run (simulated), holds here ("yes"/"no" for findings, "" for numbers)."""
    rows = _number_rows(r, band_from_iteration) + _finding_rows(r, band_from_iteration)
    return sorted(rows, key=lambda row: _chapter_rank(row["section"]))  # stable: numbers first


def _cell(value: Any) -> str:
    if isinstance(value, bool | np.bool_):
        return _yes_no(bool(value))
    if isinstance(value, int | np.integer):
        return str(value)
    if isinstance(value, float | np.floating):
        return "-" if not np.isfinite(value) else f"{value:.4g}"
    return str(value)


def report_table(rows: list[Row]) -> Any:
    """The report as a DataFrame of display strings (4 significant digits, '-' for a number
    this run does not have)."""
    import pandas as pd

    return pd.DataFrame([{k: _cell(v) for k, v in row.items()} for row in rows])


def summary(rows: list[Row]) -> dict[str, int]:
    """Counts: reported numbers, findings, findings that hold here, findings not decidable."""
    findings = [r["finding holds here"] for r in rows if r["finding holds here"]]
    return {
        "numbers": sum(1 for r in rows if not r["finding holds here"]),
        "findings": len(findings),
        "hold": findings.count("yes"),
        "do_not_hold": findings.count("no"),
        "undecided": findings.count(NOT_TESTABLE),
    }
