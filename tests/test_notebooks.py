"""Notebook conventions, and the acquire notebook run on an imported (non-virtual) folder."""

import ast
import json
import os
import shutil
import sys
import warnings

import pytest
import yaml

from tests.conftest import ROOT

NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
STAGE_OF = {
    "01_acquire": "acquire",
    "02_extract_features": "extract_features",
    "03_build_references": "build_references",
    "04_build_transitions": "build_transitions",
    "05_train": ("train", "report.band_from_iteration"),
    "06_validate": "validate",
    "07_ablation": ("ablations", "validate"),
    "08_retain": ("retain", "validate"),
    "09_report": "report",
    "10_cohort": "closed_loop",
    "11_closed_loop": "closed_loop",
    "12_dataset_size": "closed_loop",
    "13_compare": "closed_loop",
    "14_diagnosis": "validate.floor_factor",
    "15_default_opi": "default_opi",
    "16_deployment": "closed_loop",
    "17_clinic": (
        "clinic",
        "extract_features",
        "build_references.speed_far_kmh",
        "build_transitions.min_cycles_per_block",
        "acquire.max_nan_run_s",
    ),
    "18_participant": (
        "extract_features",
        "build_references",
        "build_transitions",
        "acquire.max_nan_run_s",
        "default_opi",
        "validate",
        "clinic",
    ),
    "19_calibration": (
        "calibration",
        "closed_loop.cohort_seed",
        "closed_loop.deployment_exploration",
        "closed_loop.deployment_blocks",
        "default_opi",
        "clinic.resamples",
        "clinic.level",
    ),
}
"""The params.yaml section(s) each notebook's parameters cell mirrors ("section.key": one key)."""
RENAMED = {
    "18_participant": {"validate_seed": "validate.seed"},
    "19_calibration": {"walk_seed": "closed_loop.seed", "ensemble_seed": "clinic.seed"},
}
"""Parameters named otherwise than their params.yaml key, where two sections share a key."""


def code_cells(path):
    nb = json.loads(path.read_text())
    return [c for c in nb["cells"] if c["cell_type"] == "code"]


def parameters_of(path):
    cell = code_cells(path)[0]
    assert "parameters" in cell["metadata"].get("tags", []), (
        f"{path.name}: first code cell not tagged"
    )
    tree = ast.parse("".join(cell["source"]))
    return {
        t.targets[0].id: ast.literal_eval(t.value) for t in tree.body if isinstance(t, ast.Assign)
    }


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_parameters_cell_mirrors_params_yaml(path):
    all_params = yaml.safe_load((ROOT / "params.yaml").read_text())
    sections = STAGE_OF[path.stem]
    sections = (sections,) if isinstance(sections, str) else sections
    params: dict[str, object] = {}
    for name in sections:
        section, _, key = name.partition(".")
        params.update({key: all_params[section][key]} if key else all_params[section])
    params.pop("small_dataset_transitions", None) if path.stem != "05_train" else None
    found = parameters_of(path)
    found.pop("strategy", None) if path.stem == "11_closed_loop" else None
    if path.stem == "07_ablation":  # one stage per axis: the axis, then every axis's values
        assert found.pop("axis") in all_params["ablations"]
    if path.stem == "18_participant":  # one stage per participant
        assert all_params["participants"][found.pop("participant_id")] == found.pop("folder")
    for name, dotted in RENAMED.get(path.stem, {}).items():
        section, _, key = dotted.partition(".")
        assert found.pop(name) == all_params[section][key], name
    assert found == params


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebooks_define_no_functions_and_have_no_outputs(path):
    for cell in code_cells(path):
        src = "".join(line for line in cell["source"] if not line.lstrip().startswith("%"))
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # e.g. an invalid escape sequence in a string
            tree = ast.parse(src)
        assert not [
            n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.ClassDef | ast.Lambda)
        ]
        assert cell["outputs"] == [] and cell["execution_count"] is None


@pytest.mark.pipeline
def test_acquire_notebook_imports_a_lab_folder(tmp_path):
    """A lab's recordings (no truth/, no velocity column) run through the same notebook."""
    import pandas as pd
    import papermill as pm

    from elsa_hitl.sim.recording import acquire_virtual, virtual_config

    lab = tmp_path / "lab"
    raw, _ = acquire_virtual(
        virtual_config(participant_id="LAB03", n_blocks=4, cycles_per_block=10, rated_cycles=4),
        lab,
        progress=False,
    )
    shutil.rmtree(raw.folder / "truth")
    for f in raw.folder.glob("block_*.csv"):
        pd.read_csv(f).drop(columns="ankle_velocity_dps").to_csv(f, index=False)
    proj = tmp_path / "proj"
    (proj / "data").mkdir(parents=True)
    shutil.copy(ROOT / "dvc.yaml", proj / "dvc.yaml")
    out = tmp_path / "out.ipynb"
    env_before = os.environ.get("ELSA_HITL_ROOT")
    os.environ["ELSA_HITL_ROOT"] = str(proj)
    try:
        pm.execute_notebook(
            str(ROOT / "notebooks" / "01_acquire.ipynb"),
            str(out),
            parameters={"source": str(raw.folder)},
            kernel_name="python3",
            progress_bar=False,
            cwd=str(tmp_path),
        )
    finally:
        if env_before is None:
            del os.environ["ELSA_HITL_ROOT"]
        else:
            os.environ["ELSA_HITL_ROOT"] = env_before
    dest = proj / "data" / "raw" / "LAB03"
    assert sorted(p.name for p in dest.glob("block_*.csv")) == [
        f"block_{k:03d}.csv" for k in range(4)
    ]
    assert "ankle_velocity_dps" in pd.read_csv(dest / "block_000.csv").columns
    assert not (dest / "truth").exists()
    text = out.read_text()
    assert "imported and validated" in text and sys.executable  # the notebook reported the import
