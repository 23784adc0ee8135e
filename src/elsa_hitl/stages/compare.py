"""Stage `compare`: every strategy side by side, scored on the truth
(data/closed_loop/compare/, data/metrics/closed_loop.json).

summary.csv: per strategy over participants (seed means), mean, median and 90 % bootstrap
interval of final regret, cumulative regret, blocks to threshold and one-step share, and the
share of episodes that reached the threshold. wilcoxon.csv: paired Wilcoxon signed-rank tests
of each strategy against GP-BO over participants (final and cumulative regret). The headline
sentence is generated from these numbers (`evaluation.closed_loop.headline`) and written to
headline.md, which the book's landing page includes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

import pandas as pd

from elsa_hitl.evaluation.closed_loop import headline, summarise, wilcoxon_against
from elsa_hitl.evaluation.study import ClosedLoopSettings, settings_from_params
from elsa_hitl.stages.closed_loop import closed_loop_dir, load_runs
from elsa_hitl.stages.common import data_root, round_metrics, write_json


class CompareResult(NamedTuple):
    """Episodes and traces of every strategy, the headline table, the tests, the sentence."""

    episodes: pd.DataFrame
    traces: pd.DataFrame
    summary: pd.DataFrame
    wilcoxon: pd.DataFrame
    headline: str
    settings: ClosedLoopSettings


def run_compare(root: Path | None = None, **section: Any) -> CompareResult:
    """Stage `compare`; `section` is the closed_loop section of params.yaml."""
    base = data_root(root)
    settings = settings_from_params(**section)
    episodes, traces = load_runs(base)
    summary = summarise(episodes, settings.interval, settings.n_boot, settings.seed)
    tests = pd.concat(
        [wilcoxon_against(episodes, m, "gp_bo") for m in ("final_regret", "cumulative_regret")],
        ignore_index=True,
    )
    sentence = headline(summary, tests, settings.budget)
    out = closed_loop_dir(base) / "compare"
    out.mkdir(parents=True, exist_ok=True)
    for frame, name in ((summary, "summary.csv"), (tests, "wilcoxon.csv")):
        frame.to_csv(out / name, index=False, lineterminator="\n", float_format="%.10g")
    (out / "headline.md").write_text(headline_markdown(sentence, settings))
    metrics: dict[str, Any] = {"headline": sentence}
    for row in summary.itertuples(index=False):
        for key in ("final_regret_median", "final_regret_mean", "cumulative_regret_mean"):
            metrics[f"{row.strategy}.{key}"] = float(getattr(row, key))
    write_json(base / "metrics" / "closed_loop.json", round_metrics(metrics))
    return CompareResult(episodes, traces, summary, tests, sentence, settings)


def headline_markdown(sentence: str, settings: ClosedLoopSettings) -> str:
    """The landing page's paragraph: the study's size, the headline sentence, where to read on."""
    return (
        f"On {settings.participants} simulated participants x {settings.seeds} seeds, every "
        f"tuning method walked {settings.budget} blocks and was scored on the noise-free truth "
        f"that no learning code sees. {sentence} The numbers describe simulated participants, "
        "not patients; the chapter *Does it tune?* shows how they were measured.\n"
    )
