"""The per-axis tables of Chapter 8 and Appendices C-G (Tables 8.1, D.1, E.1, F.1, G.1) for
one `AxisRun`: this run's metrics, beside the thesis's numbers, and the axis's findings."""

from __future__ import annotations

from typing import Any

import numpy as np

from elsa_hitl.campaign.results import AxisRun
from elsa_hitl.campaign.thesis_numbers import flat_metrics
from elsa_hitl.campaign.units import TABLE_ROWS, display_value


def _configs(run: AxisRun) -> list[tuple[str, Any, dict[str, Any]]]:
    """(name, value, flat metrics) of the baseline and of every variant."""
    return [(c.name, c.value, flat_metrics(c.validation.metrics)) for c in run.configurations]


def axis_table(run: AxisRun) -> Any:
    """The per-axis table of this run: one column per configuration (baseline first),
    the rows of TABLE_ROWS in the thesis's units."""
    import pandas as pd

    configs = _configs(run)
    rows = {
        label: [display_value(key, m.get(key, np.nan)) for _, _, m in configs]
        for key, label in TABLE_ROWS
    }
    return pd.DataFrame(rows, index=[name for name, _, _ in configs]).T


def axis_comparison(run: AxisRun) -> Any:
    """This run beside the thesis: columns (configuration, "this run" | "thesis"), rows of
    TABLE_ROWS in the thesis's units; NaN where the thesis reports no number. A variant
    whose value the thesis did not test has an all-NaN thesis column."""
    import pandas as pd

    cols: dict[tuple[str, str], list[float]] = {}
    for name, value, m in _configs(run):
        cols[(name, "this run")] = [display_value(k, m.get(k, np.nan)) for k, _ in TABLE_ROWS]
        cols[(name, "thesis")] = [
            display_value(k, run.axis.thesis_value(value, k)) for k, _ in TABLE_ROWS
        ]
    return pd.DataFrame(
        list(zip(*cols.values(), strict=True)),
        index=[label for _, label in TABLE_ROWS],
        columns=pd.MultiIndex.from_tuples(list(cols)),
    )


def axis_findings(run: AxisRun) -> list[dict[str, Any]]:
    """Each finding of the thesis for an axis: its evidence and verdict in the thesis's
    numbers (where it reports them) and in this run, decided by the same test."""
    axis = run.axis
    configs = _configs(run)
    ours = axis.judge(configs[0][1], configs[0][2], [(v, m) for _, v, m in configs[1:]])
    theirs = axis.judge(axis.thesis_baseline, *axis.thesis_metrics())
    rows = []
    for (claim, here), (_, there) in zip(ours, theirs, strict=True):
        rows.append(
            {
                "thesis finding": claim,
                "thesis (real data)": "not reported" if there is None else there[0],
                "holds there": "-" if there is None else ("yes" if there[1] else "no"),
                "this run": "not tested" if here is None else here[0],
                "holds here": "not testable here"
                if here is None or here[1] is None
                else ("yes" if here[1] else "no"),
            }
        )
    return rows
