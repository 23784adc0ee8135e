"""Stage `closed_loop@<strategy>`: one tuning strategy in closed loop on the virtual cohort
(data/closed_loop/runs/<strategy>/).

Reads the cohort stage's optima (data/closed_loop/cohort/optima.csv), runs every participant x
seed episode of the strategy on Dask (`evaluation.study`; in this process for a strategy that
walks nothing, the clinician default and the oracle: a cluster would only add its start-up, and
the numbers do not depend on where episodes run), and writes episodes.parquet (one row
per episode: final regret, blocks to threshold, cumulative regret, one-step share),
traces.parquet (one row per episode and block: regret of the recommendation and of the walked
block, both parameter sets) and summary.csv (the strategy over participants).
"""

from __future__ import annotations

import contextlib
import shutil
from pathlib import Path
from typing import Any, NamedTuple

import pandas as pd

from elsa_hitl.evaluation.closed_loop import summarise
from elsa_hitl.evaluation.strategies import FIXED_STRATEGIES, STRATEGIES
from elsa_hitl.evaluation.study import (
    ClosedLoopSettings,
    CohortWorld,
    open_client,
    optima_rows,
    run_study,
    settings_from_params,
)
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import OPIModel
from elsa_hitl.stages.common import data_root


class ClosedLoopRun(NamedTuple):
    """One strategy's episodes, per-block traces and summary over participants."""

    strategy: str
    episodes: pd.DataFrame
    traces: pd.DataFrame
    summary: pd.DataFrame
    settings: ClosedLoopSettings


def closed_loop_dir(base: Path) -> Path:
    """data/closed_loop of a project's data root."""
    return base / "closed_loop"


def cohort_world(base: Path, settings: ClosedLoopSettings) -> CohortWorld:
    """The cohort with the cohort stage's optima (refuses a table of another cohort)."""
    path = closed_loop_dir(base) / "cohort" / "optima.csv"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no optima table (run the cohort stage)")
    optima = pd.read_csv(path)
    if len(optima) < settings.participants:
        raise ValueError(
            f"{path} has {len(optima)} participants, the study asks for {settings.participants}"
            " (rerun the cohort stage)"
        )
    return CohortWorld(
        settings.participants,
        settings.cohort_seed,
        settings.reward,
        optima_rows(optima.iloc[: settings.participants]),
    )


def default_opi_config(base: Path) -> OPIConfig:
    """The configuration of the `default_opi` stage's model (data/models/default_opi), which
    the `default_opi` strategy uses; refuses to run without it."""
    path = base / "models" / "default_opi"
    if not (path / "model.json").is_file():
        raise FileNotFoundError(
            f"{path / 'model.json'}: no default model (run the default_opi stage)"
        )
    return OPIModel.load(path).config


def run_closed_loop(strategy: str, root: Path | None = None, **section: Any) -> ClosedLoopRun:
    """Stage `closed_loop@strategy`; `section` is the closed_loop section of params.yaml."""
    if strategy not in STRATEGIES:
        raise ValueError(f"unknown strategy {strategy!r}; known: {', '.join(STRATEGIES)}")
    base = data_root(root)
    default = default_opi_config(base) if strategy == "default_opi" else None
    settings = settings_from_params(**section, default_opi=default)
    world = cohort_world(base, settings)
    walks = strategy not in FIXED_STRATEGIES
    cm = open_client(settings.scheduler, settings.workers) if walks else contextlib.nullcontext()
    with cm as client:
        episodes, traces = run_study(world, [strategy], settings, client)
    summary = summarise(episodes, settings.interval, settings.n_boot, settings.seed)
    out = closed_loop_dir(base) / "runs" / strategy
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    episodes.to_parquet(out / "episodes.parquet", index=False)
    traces.to_parquet(out / "traces.parquet", index=False)
    summary.to_csv(out / "summary.csv", index=False, lineterminator="\n", float_format="%.10g")
    return ClosedLoopRun(strategy, episodes, traces, summary, settings)


def load_runs(base: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(episodes, traces) of every strategy with a run folder, in registry order."""
    eps, trs = [], []
    for name in STRATEGIES:
        folder = closed_loop_dir(base) / "runs" / name
        if (folder / "episodes.parquet").is_file():
            eps.append(pd.read_parquet(folder / "episodes.parquet"))
            trs.append(pd.read_parquet(folder / "traces.parquet"))
    if not eps:
        raise FileNotFoundError(f"{closed_loop_dir(base) / 'runs'}: no strategy runs")
    return pd.concat(eps, ignore_index=True), pd.concat(trs, ignore_index=True)
