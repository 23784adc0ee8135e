"""The DAG's stages called directly (no papermill): what they write, where, and never elsewhere."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pytest

from elsa_hitl.gait.extract import ExtractSettings, block_summary, extract_participant
from elsa_hitl.learn.opi import OPIModel
from elsa_hitl.paths import project_root
from elsa_hitl.rawdata import RawDataError, read_raw
from elsa_hitl.stages.acquire import run_acquire
from elsa_hitl.stages.build_transitions import run_build_transitions
from elsa_hitl.stages.common import round_metric
from elsa_hitl.stages.validate import load_validation
from tests.stages.mini import ACQUIRE, files_under


@pytest.fixture(scope="module")
def project(mini_project):
    """The scratch project of tests/stages/mini.py (built once per test session)."""
    return mini_project


def test_stages_write_and_delete_only_their_declared_outputs(project):
    root, out = project
    assert out["untouched"] == {stage: True for stage in out["untouched"]}
    folders = {p.name for p in (root / "data").iterdir()}
    assert folders == {"raw", "features", "references", "transitions", "models", "metrics",
                       "validation", "clinic", "participants"}  # fmt: skip


def test_extract_stage_equals_the_library_on_the_written_raw_data(project):
    root, out = project
    raw = read_raw(root / "data" / "raw" / "VP09")
    cycles = extract_participant(raw, ExtractSettings(), progress=False)
    pd.testing.assert_frame_equal(out["extract_features"].cycles, cycles)
    pd.testing.assert_frame_equal(out["extract_features"].blocks, block_summary(cycles, raw))
    pd.testing.assert_frame_equal(pd.read_parquet(root / "data/features/cycles.parquet"), cycles)


def test_transitions_link_consecutive_kept_blocks(project):
    _, out = project
    t = out["build_transitions"]
    kept = set(t.data.block.tolist())
    assert len(kept) + len(t.excluded) == ACQUIRE["n_blocks"]
    assert all(b - a == 1 for a, b in t.table[["block_from", "block_to"]].to_numpy())


def test_default_opi_stage_trains_the_post_decision_model_and_has_no_truth_for_vp09(project):
    root, out = project
    run = out["default_opi"]
    assert run.model.config.state == "post_decision" and run.model.S.shape == (4, 4)
    np.testing.assert_array_equal(OPIModel.load(root / "data/models/default_opi").S, run.model.S)
    # VP09 is not the simulated default participant: no truth, so no one-step scoring
    assert run.one_step.empty and run.summary == {} and run.p_star is None
    assert json.loads((root / "data/metrics/default_opi_one_step.json").read_text()) == {}
    assert run.validation.metrics["failure_curvature_lambda_min"] > 0


def test_saved_model_and_validation_read_back_identically(project):
    root, out = project
    model = OPIModel.load(root / "data" / "models" / "baseline")
    np.testing.assert_array_equal(model.S, out["train"].model.S)
    saved = load_validation(root / "data" / "validation" / "baseline.npz")
    result = out["validate"]
    assert saved.metrics == json.loads(json.dumps(result.metrics))
    for name in ("residuals", "sensitivity", "actions", "data_actions"):
        np.testing.assert_array_equal(getattr(saved, name), getattr(result, name))
    assert saved.cv == json.loads(json.dumps(result.cv))
    metrics = json.loads((root / "data" / "metrics" / "baseline.json").read_text())
    assert metrics["bellman_rmse"] == pytest.approx(result.metrics["bellman_rmse"], rel=1e-3)
    assert metrics["bellman_rmse"] == round_metric(result.metrics["bellman_rmse"])


def test_acquire_validates_a_folder_before_deleting_anything(project, tmp_path):
    root, _ = project
    scratch = tmp_path / "proj"
    shutil.copytree(root / "data" / "raw", scratch / "data" / "raw")
    before = files_under(scratch / "data" / "raw")
    bad = tmp_path / "lab" / "P03"
    shutil.copytree(scratch / "data" / "raw" / "VP09", bad)
    (bad / "blocks.csv").write_text("block,d_plant\n0,9\n")
    with pytest.raises(RawDataError):
        run_acquire(**(ACQUIRE | {"source": str(bad)}), root=scratch, progress=False)
    assert files_under(scratch / "data" / "raw") == before


def test_acquire_refuses_a_source_inside_its_own_output(project, tmp_path):
    root, _ = project
    scratch = tmp_path / "proj"
    shutil.copytree(root / "data" / "raw", scratch / "data" / "raw")
    source = scratch / "data" / "raw" / "VP09"
    with pytest.raises(ValueError, match=r"inside .* the stage's own output folder"):
        run_acquire(**(ACQUIRE | {"source": str(source)}), root=scratch, progress=False)
    assert (source / "blocks.csv").is_file()


def test_project_root_is_where_the_user_runs_not_where_the_library_lives(tmp_path, monkeypatch):
    monkeypatch.delenv("ELSA_HITL_ROOT", raising=False)
    (tmp_path / "copy" / "notebooks").mkdir(parents=True)
    (tmp_path / "copy" / "dvc.yaml").write_text("stages: {}\n")
    monkeypatch.chdir(tmp_path / "copy" / "notebooks")
    assert project_root() == (tmp_path / "copy").resolve()
    monkeypatch.chdir(tmp_path)
    with pytest.raises(FileNotFoundError, match=r"no dvc\.yaml here or above"):
        project_root()
    monkeypatch.setenv("ELSA_HITL_ROOT", str(tmp_path / "copy"))
    assert project_root() == (tmp_path / "copy").resolve()


def test_a_single_block_recording_says_why_it_cannot_train(project, tmp_path):
    root, _ = project
    scratch = tmp_path / "proj"
    shutil.copytree(root / "data", scratch / "data")
    blocks = pd.read_parquet(scratch / "data/features/blocks.parquet")
    cycles = pd.read_parquet(scratch / "data/features/cycles.parquet")
    blocks[blocks["block"] == 0].to_parquet(scratch / "data/features/blocks.parquet")
    cycles[cycles["block"] == 0].to_parquet(scratch / "data/features/cycles.parquet")
    with pytest.raises(ValueError, match="no real transition to learn from"):
        run_build_transitions(5, 3.0, root=scratch)


def test_left_out_and_dominant_blocks_are_named(project, tmp_path):
    root, _ = project
    scratch = tmp_path / "proj"
    shutil.copytree(root / "data", scratch / "data")
    cycles = pd.read_parquet(scratch / "data/features/cycles.parquet")
    # block 2 keeps only 2 valid cycles, block 5 is walked ten times as long
    two = cycles.index[(cycles["block"] == 2) & cycles["valid"]][2:]
    cycles.loc[two, "valid"] = False
    long = pd.concat([cycles[cycles["block"] == 5]] * 9, ignore_index=True)
    pd.concat([cycles, long], ignore_index=True).to_parquet(
        scratch / "data/features/cycles.parquet"
    )
    with pytest.warns(UserWarning) as caught:
        result = run_build_transitions(5, 3.0, root=scratch)
    messages = [str(w.message) for w in caught]
    assert any("VP09 block 2 left out: 2 valid cycles" in m for m in messages)
    assert any(
        m.startswith("VP09 block 5 (") and "of the pseudo-transitions" in m for m in messages
    )
    assert result.notes == messages
    assert 2 not in result.data.block.tolist()


@pytest.mark.parametrize("bad", ["../victim", "lab/P03", "", ".hidden"])
def test_acquire_refuses_an_unsafe_participant_id_before_writing(tmp_path, bad):
    (tmp_path / "victim").mkdir()
    (tmp_path / "victim" / "keep.txt").write_text("x")
    root = tmp_path / "proj"
    (root / "data" / "raw" / "VP01").mkdir(parents=True)
    with pytest.raises(ValueError, match=r"acquire\.participant_id"):
        run_acquire(**(ACQUIRE | {"participant_id": bad}), root=root, progress=False)
    assert (tmp_path / "victim" / "keep.txt").read_text() == "x"
    assert (root / "data" / "raw" / "VP01").is_dir()  # nothing deleted either


def test_clinic_stage_saves_the_ensemble_of_the_deployed_model_and_the_worked_example(project):
    from elsa_hitl.clinic import Ensemble, model_hash

    root, out = project
    run = out["clinic"]
    saved = Ensemble.load(root / "data/clinic")
    assert len(saved.members) == 5
    assert saved.model_hash == model_hash(root / "data/models/default_opi")
    np.testing.assert_array_equal(saved.members[2].S, run.ensemble.members[2].S)
    worked = json.loads((root / "data/metrics/clinic.json").read_text())
    assert list(worked) == ["VP09"]
    advice = run.advice[0]
    assert worked["VP09"]["block"] == advice.block
    assert worked["VP09"]["parameters"]["tau_lim"]["next"] == round_metric(
        float(advice.next_parameters[2])
    )
    assert run.data_intervals.shape == (len(run.data.states), 2, 3)
