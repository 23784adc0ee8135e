"""A scratch project run through the stages by their functions alone (no papermill, no DVC):
shared by the stage tests, the clinic's tests and the command's tests (`tests/conftest.py`
builds it once per test session as the `mini_project` fixture)."""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

import yaml

from elsa_hitl.gait.extract import extract_settings
from elsa_hitl.learn.config import config_from_params
from elsa_hitl.learn.validate import ValidationSettings
from elsa_hitl.stages.acquire import run_acquire
from elsa_hitl.stages.build_references import run_build_references
from elsa_hitl.stages.build_transitions import run_build_transitions
from elsa_hitl.stages.clinic import run_clinic
from elsa_hitl.stages.default_opi import run_default_opi
from elsa_hitl.stages.extract_features import run_extract_features
from elsa_hitl.stages.participant import run_participant
from elsa_hitl.stages.train import run_train
from elsa_hitl.stages.validate import run_validate

ROOT = Path(__file__).resolve().parents[2]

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


CLINIC = dict(resamples=5, seed=3, level=0.9, support_distance=2.0)
"""The clinic section with a 5-member ensemble."""


def files_under(folder):
    return {p.relative_to(folder) for p in folder.rglob("*") if p.is_file()}


def declared_outputs(stage):
    """The outs, metrics and plots that dvc.yaml declares for a stage ("name@key": one
    instance of a foreach stage, its ${key} filled in)."""
    name, _, key = stage.partition("@")
    stage_def = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"][name]
    body = stage_def.get("do", stage_def)
    entries = body.get("outs", []) + body.get("metrics", []) + body.get("plots", [])
    paths = [e if isinstance(e, str) else next(iter(e)) for e in entries]
    return [Path(p.replace("${key}", key)) for p in paths]


def run_participant_stage(root: Path, participant: str, folder: str, **overrides):
    """Stage participant@<participant> on the scratch project's settings (the sections
    above; the validate section with `FAILURE`'s 2-member bootstrap)."""
    settings = dict(
        extract=extract_settings(**EXTRACT),
        references_source="bundled",
        moreira_participants="1",
        speed_far_kmh=0.25,
        min_cycles_per_block=5,
        max_share_ratio=3.0,
        max_nan_run_s=0.5,
        config=config_from_params(**DEFAULT),
        validation=ValidationSettings(cv_folds=2, seed=3, **FAILURE),
        **CLINIC,
    )
    return run_participant(participant, folder, **(settings | overrides), root=root, progress=False)


def snapshot(root, outputs):
    """Content hash of every file of the project outside the given outputs."""
    out = {}
    for path in sorted(root.rglob("*")):
        rel = path.relative_to(root)
        if path.is_file() and not any(rel.is_relative_to(o) for o in outputs):
            out[rel] = hashlib.md5(path.read_bytes()).hexdigest()
    return out


def build(root: Path):
    """Run acquire ... clinic and participant@VP09 into `root`; for each stage, whether
    everything outside its declared outputs was left untouched. Returns
    {stage: result} | {"untouched": {...}}."""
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
        "clinic": lambda: run_clinic(
            **CLINIC,
            speed_far_kmh=0.25,
            min_cycles_per_block=5,
            max_nan_run_s=0.5,
            root=root,
            progress=False,
            **EXTRACT,
        ),
        "participant@VP09": lambda: run_participant_stage(root, "VP09", "data/raw/VP09"),
    }
    outputs, untouched = {}, {}
    for stage, run in runs.items():
        declared = declared_outputs(stage)
        before = snapshot(root, declared)
        outputs[stage] = run()
        untouched[stage] = snapshot(root, declared) == before
    outputs["untouched"] = untouched
    return outputs
