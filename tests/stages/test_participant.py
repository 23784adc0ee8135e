"""Stage participant@<id>: one participant's own model, validation and recommendation, by the
pipeline's steps on that folder alone."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from elsa_hitl.clinic import Ensemble, model_hash
from elsa_hitl.learn.opi import OPIModel
from elsa_hitl.learn.transitions import load_transition_set
from elsa_hitl.rawdata import RawDataError
from elsa_hitl.sim.recording import acquire_virtual, virtual_config
from elsa_hitl.stages.participant import parameter_ranges, resolve_folder
from tests.stages.mini import files_under, run_participant_stage, snapshot


@pytest.fixture(scope="module")
def project(mini_project):
    return mini_project


def test_the_default_participant_gets_exactly_the_pipelines_model_and_recommendation(project):
    """VP09 is the scratch project's only participant: the stage, on its folder alone, must
    reproduce the pooled pipeline's transitions, the default_opi model, the clinic's ensemble
    and the clinic's worked recommendation."""
    root, out = project
    run = out["participant@VP09"]
    own = root / "data/participants/VP09"
    pipeline = load_transition_set(root / "data/transitions")
    mine = load_transition_set(own / "transitions")
    np.testing.assert_array_equal(mine.pairs, pipeline.pairs)
    for a, b in zip(mine.states, pipeline.states, strict=True):
        np.testing.assert_array_equal(a, b)
    pd.testing.assert_frame_equal(
        pd.read_csv(own / "references.csv"), pd.read_csv(root / "data/references/references.csv")
    )
    deployed = OPIModel.load(root / "data/models/default_opi")
    np.testing.assert_array_equal(OPIModel.load(own / "model").S, deployed.S)
    ensemble = Ensemble.load(own / "ensemble")
    assert ensemble.model_hash == model_hash(own / "model")
    clinic = out["clinic"].ensemble
    for m, c in zip(ensemble.members, clinic.members, strict=True):
        np.testing.assert_array_equal(m.S, c.S)
    worked = json.loads((root / "data/metrics/clinic.json").read_text())["VP09"]
    metrics = json.loads((root / "data/metrics/participants/VP09.json").read_text())
    assert metrics["recommendation"] == worked
    assert metrics["virtual"] is True and run.virtual
    assert metrics["blocks"] == 8 and metrics["transitions"] == len(pipeline.pairs)
    assert metrics["valid_cycles"] == int(run.cycles["valid"].sum()) <= metrics["cycles"]
    assert metrics["validation"]["failure_flags"] == run.validation.metrics["failure_flags"]


def test_the_stage_writes_only_its_declared_outputs(project):
    assert project[1]["untouched"]["participant@VP09"]


def test_a_second_participant_from_a_lab_folder_gets_its_own_model(project, tmp_path):
    root, _ = project
    scratch = tmp_path / "proj"
    shutil.copytree(root, scratch)
    lab = tmp_path / "lab"
    raw, _ = acquire_virtual(
        virtual_config(participant_id="LAB02", n_blocks=6, cycles_per_block=20, rated_cycles=8,
                       seed=11, mass_kg=82.0),
        lab,
        progress=False,
    )  # fmt: skip
    shutil.rmtree(raw.folder / "truth")  # a lab's recording has no truth
    before = snapshot(scratch, [Path("data/participants/LAB02")])
    run = run_participant_stage(scratch, "LAB02", str(raw.folder))
    after = snapshot(scratch, [Path("data/participants/LAB02")])
    changed = {k for k in after if before.get(k) != after[k]}
    assert changed == {Path("data/metrics/participants/LAB02.json")}
    assert not run.virtual and run.metrics["blocks"] == 6
    assert set(run.references["participant"]) == {"LAB02"}
    own = OPIModel.load(scratch / "data/participants/LAB02/model")
    assert not np.array_equal(own.S, OPIModel.load(scratch / "data/models/default_opi").S)
    assert {p.name for p in files_under(scratch / "data/participants/LAB02")} >= {
        "cycles.parquet", "blocks.parquet", "references.csv", "model.json", "ensemble.json",
    }  # fmt: skip
    ranges = parameter_ranges(run.blocks)
    assert list(ranges.index) == ["d_plant", "theta_trig", "tau_lim"]
    assert np.all(ranges["min"] <= ranges["median"]) and np.all(ranges["median"] <= ranges["max"])
    assert ranges.loc["tau_lim", "max"] == run.blocks["tau_lim"].max()


def test_the_key_must_be_the_folders_participant_and_the_folder_must_be_valid(project, tmp_path):
    root, _ = project
    with pytest.raises(ValueError, match=r"participants\.P77: .*participant\.json has id 'VP09'"):
        run_participant_stage(root, "P77", "data/raw/VP09")
    bad = tmp_path / "VP09"
    shutil.copytree(root / "data/raw/VP09", bad)
    (bad / "block_002.csv").unlink()
    with pytest.raises(RawDataError, match=r"block_002\.csv: file missing"):
        run_participant_stage(root, "VP09", str(bad))
    assert resolve_folder("data/raw/VP09", root) == root / "data/raw/VP09"
    assert resolve_folder(str(bad), root) == bad
