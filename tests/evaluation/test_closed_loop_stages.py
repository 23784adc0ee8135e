"""Stages closed_loop@strategy, dataset_size and compare on a hand-made cohort (file I/O,
tables, the generated headline), and the figures drawn from their outputs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from matplotlib.figure import Figure

from elsa_hitl.figures.closed_loop import (
    fig_cohort,
    fig_final_regret,
    fig_learning_curve,
    fig_regret_curves,
)
from elsa_hitl.learn.config import DEFAULT_OPI
from elsa_hitl.learn.opi import train
from elsa_hitl.stages import closed_loop as stage
from elsa_hitl.stages import dataset_size as ds_stage
from elsa_hitl.stages import deployment as dep_stage
from elsa_hitl.stages.compare import run_compare
from tests.conftest import ROOT
from tests.evaluation.fakes import FakeWorld
from tests.learn.synthetic import random_set

SECTION = yaml.safe_load((ROOT / "params.yaml").read_text())["closed_loop"]
SECTION.update(
    participants=2,
    seeds=1,
    budget=10,
    thesis_opi_exploration=6,
    iterated_opi_exploration=4,
    iterated_opi_every=3,
    default_opi_exploration=4,
    default_opi_every=3,
    deployment_exploration=6,
    deployment_blocks=4,
    dataset_sizes="5,8",
    dataset_deployed=2,
    workers=0,
    n_boot=200,
)
NAMES = ["thesis_opi", "gp_bo", "random_search", "clinician_default", "oracle", "default_opi"]


def default_model(folder: Path) -> None:
    """A saved model of the default configuration (what the default_opi stage writes)."""
    data = random_set(np.random.default_rng(3), n_blocks=8)
    train(data, DEFAULT_OPI).save(folder)


@pytest.fixture(scope="module")
def project(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("project")
    mp = pytest.MonkeyPatch()
    mp.setattr(stage, "cohort_world", lambda base, settings: FakeWorld())
    mp.setattr(ds_stage, "cohort_world", lambda base, settings: FakeWorld())
    mp.setattr(dep_stage, "cohort_world", lambda base, settings: FakeWorld())
    default_model(root / "data" / "models" / "default_opi")
    for name in NAMES:
        stage.run_closed_loop(name, root, **SECTION)
    ds_stage.run_dataset_size(root, **SECTION)
    dep_stage.run_deployment(root, **SECTION)
    mp.undo()
    return root


def test_strategy_stage_writes_its_folder(project: Path) -> None:
    out = project / "data" / "closed_loop" / "runs" / "gp_bo"
    episodes = pd.read_parquet(out / "episodes.parquet")
    traces = pd.read_parquet(out / "traces.parquet")
    assert len(episodes) == 2 and len(traces) == 2 * 10
    assert set(pd.read_csv(out / "summary.csv")["strategy"]) == {"gp_bo"}


def test_strategy_that_walks_nothing_runs_without_a_cluster(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    opened: list[str] = []

    def fake_client(scheduler: str = "", workers: int = 2, processes: bool = True) -> object:
        opened.append(scheduler)
        raise AssertionError("no cluster for a strategy that walks nothing")

    monkeypatch.setattr(stage, "cohort_world", lambda base, settings: FakeWorld())
    monkeypatch.setattr(stage, "open_client", fake_client)
    section = {**SECTION, "workers": 2, "scheduler": "tcp://nowhere:1"}
    for name in ("clinician_default", "oracle"):
        run = stage.run_closed_loop(name, tmp_path, **section)
        assert len(run.episodes) == 2 and (run.traces["walked_regret"] >= 0).all()
    assert opened == []
    with pytest.raises(AssertionError, match="no cluster"):  # a walking strategy asks for one
        stage.run_closed_loop("random_search", tmp_path, **section)
    assert opened == ["tcp://nowhere:1"]
    # the same numbers as the in-process run of the module's project
    ref = stage.run_closed_loop("oracle", tmp_path, **SECTION)
    pd.testing.assert_frame_equal(run.traces, ref.traces)


def test_compare_reads_every_run_and_states_a_headline(project: Path) -> None:
    res = run_compare(project, **SECTION)
    assert list(res.summary["strategy"]) == NAMES
    assert set(res.wilcoxon["strategy"]) == set(NAMES) - {"gp_bo"}
    assert res.headline.startswith("After 10 blocks")
    assert "thesis OPI" in res.headline or "thesis opi" in res.headline
    metrics = json.loads((project / "data" / "metrics" / "closed_loop.json").read_text())
    assert metrics["headline"] == res.headline
    landing = (project / "data" / "closed_loop" / "compare" / "headline.md").read_text()
    assert res.headline in landing and "2 simulated participants x 1 seeds" in landing
    for fig in (fig_regret_curves(res.traces), fig_final_regret(res.episodes)):
        assert isinstance(fig, Figure)


def test_dataset_size_stage_and_learning_curve(project: Path) -> None:
    curve = pd.read_csv(project / "data" / "closed_loop" / "dataset_size" / "curve.csv")
    assert list(curve["K"]) == [5, 8]
    fig = fig_learning_curve(curve, 2)
    assert isinstance(fig, Figure)
    fig.canvas.draw()  # within a decade a log axis labels its minor ticks unless told not to
    for ax in fig.axes:
        assert [t.get_text() for t in ax.get_xticklabels()] == ["5", "8"]
        assert not [t.get_text() for t in ax.get_xticklabels(minor=True) if t.get_text()]


def test_cohort_figure_from_tables() -> None:
    members = pd.DataFrame(
        {
            "archetypes": ["", "flat"],
            "mass_kg": [75, 90],
            "speed_kmh": [1, 1.1],
            "noise_sd": [0.5, 1.4],
        }
    )
    optima = pd.DataFrame(
        {
            "d_plant_star": [0.2, 0.5],
            "theta_trig_star": [11, 6],
            "tau_lim_star": [50, 60],
            "interior": [False, False],
        }
    )
    assert isinstance(fig_cohort(members, optima), Figure)


def test_default_opi_stage_runs_the_saved_models_configuration(project: Path) -> None:
    out = project / "data" / "closed_loop" / "runs" / "default_opi"
    episodes = pd.read_parquet(out / "episodes.parquet")
    assert set(episodes["strategy"]) == {"default_opi"} and len(episodes) == 2
    # the post-decision Q has a 2 x 2 ... 4 x 4 S: its first model's curvature is recorded
    assert np.all(np.isfinite(episodes["curvature_min"])) and np.all(episodes["curvature_min"] > 0)


def test_default_opi_stage_refuses_to_run_without_the_model(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="default_opi"):
        stage.run_closed_loop("default_opi", tmp_path, **SECTION)


def test_deployment_stage_runs_the_acceptance_protocol(project: Path) -> None:
    out = project / "data" / "closed_loop" / "deployment"
    episodes = pd.read_parquet(out / "episodes.parquet")
    traces = pd.read_parquet(out / "traces.parquet")
    assert set(episodes["strategy"]) == {"thesis_opi", "gp_bo", "default_opi"}
    assert traces["block"].max() == 6 + 4  # exploration + deployed, every strategy
    # both OPI strategies recommend the mid-box setting until their first model (block 6)
    opi = traces[(traces["strategy"] == "thesis_opi") & (traces["block"] < 6)]
    assert np.allclose(opi["recommended_d_plant"], 0.25)
    stability = pd.read_csv(out / "stability.csv")
    assert len(stability) == len(episodes)
    assert stability["reversal_share"].between(0, 1).all()
    metrics = json.loads((project / "data" / "metrics" / "deployment.json").read_text())
    assert "default_opi.final_regret_p_vs_gp_bo" in metrics
