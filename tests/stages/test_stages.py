"""The DAG's stages called directly (no papermill): what they write, where, and never elsewhere."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from elsa_hitl.gait.extract import ExtractSettings, block_summary, extract_participant
from elsa_hitl.learn.opi import OPIModel
from elsa_hitl.learn.validate import ValidationSettings
from elsa_hitl.paths import project_root
from elsa_hitl.rawdata import RawDataError, read_raw
from elsa_hitl.stages.acquire import run_acquire
from elsa_hitl.stages.build_references import run_build_references
from elsa_hitl.stages.build_transitions import run_build_transitions
from elsa_hitl.stages.common import round_metric
from elsa_hitl.stages.default_opi import run_default_opi
from elsa_hitl.stages.extract_features import run_extract_features
from elsa_hitl.stages.train import run_train
from elsa_hitl.stages.validate import load_validation, run_validate
from tests.conftest import ROOT

FAILURE = {  # the failure checks of the validate stage at their defaults, a 2-member ensemble
    f.name: f.default
    for f in dataclasses.fields(ValidationSettings)
    if f.name not in ("cv_folds", "sensitivity_rel", "saturation_tol", "seed")
} | {"bootstrap_resamples": 2}

ACQUIRE = dict(
    source="virtual",
    participant_id="VP09",
    seed=7,
    n_blocks=8,
    cycles_per_block=20,
    rated_cycles=8,
    mass_kg=75.0,
    speed_kmh=1.0,
    side="right",
    sample_rate_hz=500.0,
    corruption_scale=1.0,
    max_nan_run_s=0.5,
)
EXTRACT = dict(
    angle_cutoff_hz=12.0,
    f1_cutoff_hz=20.0,
    torque_cutoff_hz=20.0,
    filter_order=4,
    load_threshold_nm=2.0,
    bridge_s=0.35,
    min_stance_s=0.3,
    match_tol_s=0.04,
    hs_confirm_s=0.15,
    min_state_trust=0.5,
    stride_rel_tol=0.3,
    outlier_z=3.5,
    min_cycles_for_outliers=8,
)
TRAIN = dict(
    gamma=0.9,
    n_iterations=5,
    tol=1e-4,
    lambda_h=0.5,
    alpha=0.5,
    feature_weights="uniform",
    R_a_per_dim_scale="1,1,1",
    sdp_eps=1e-6,
    lambda_reg=0.0,
    cost_shift_margin=1e-3,
    use_bias=True,
    reward_on="next",
    state_scaling="max_abs",
    state="features",
    step_limit=0.0,
    small_dataset_transitions=4,
)
DEFAULT = {  # the default_opi section with fewer iterations
    **{k: v for k, v in TRAIN.items() if k != "small_dataset_transitions"},
    "R_a_per_dim_scale": "0,0,0",
    "state": "post_decision",
    "step_limit": 0.5,
}


def files_under(folder):
    return {p.relative_to(folder) for p in folder.rglob("*") if p.is_file()}


def declared_outputs(stage):
    """The outs, metrics and plots that dvc.yaml declares for a stage."""
    body = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"][stage]
    entries = body.get("outs", []) + body.get("metrics", []) + body.get("plots", [])
    return [Path(e if isinstance(e, str) else next(iter(e))) for e in entries]


def snapshot(root, outputs):
    """Content hash of every file of the project outside the given outputs."""
    out = {}
    for path in sorted(root.rglob("*")):
        rel = path.relative_to(root)
        if path.is_file() and not any(rel.is_relative_to(o) for o in outputs):
            out[rel] = hashlib.md5(path.read_bytes()).hexdigest()
    return out


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    """A scratch project run through acquire ... validate by the stage functions alone; for
    each stage, a snapshot of everything outside its declared outputs before and after."""
    root = tmp_path_factory.mktemp("project")
    (root / "dvc.yaml").write_text("stages: {}\n")
    (root / "data").mkdir()
    runs = {
        "acquire": lambda: run_acquire(**ACQUIRE, root=root, progress=False),
        "extract_features": lambda: run_extract_features(**EXTRACT, root=root, progress=False),
        "build_references": lambda: run_build_references("bundled", "1", 0.25, root=root),
        "build_transitions": lambda: run_build_transitions(5, 3.0, root=root),
        "train": lambda: run_train(**TRAIN, root=root),
        "validate": lambda: run_validate(2, 0.02, 1e-6, 3, **FAILURE, root=root),
        "default_opi": lambda: run_default_opi(**DEFAULT, root=root),
    }
    outputs, untouched = {}, {}
    for stage, run in runs.items():
        declared = declared_outputs(stage)
        before = snapshot(root, declared)
        outputs[stage] = run()
        untouched[stage] = snapshot(root, declared) == before
    outputs["untouched"] = untouched
    return root, outputs


def test_stages_write_and_delete_only_their_declared_outputs(project):
    root, out = project
    assert out["untouched"] == {stage: True for stage in out["untouched"]}
    folders = {p.name for p in (root / "data").iterdir()}
    assert folders == {"raw", "features", "references", "transitions", "models", "metrics",
                       "validation"}  # fmt: skip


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
