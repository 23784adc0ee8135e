"""The campaign's stages called directly on a small hand-made project (stages.ablate,
stages.retain), and notebook 07's parameters: an axis always runs its own values."""

from __future__ import annotations

import ast
import dataclasses
import json

import numpy as np
import pytest
import yaml

from elsa_hitl.campaign.axes import AXIS_NAMES, get_axis
from elsa_hitl.figures import style
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import OPIModel, train
from elsa_hitl.learn.validate import ValidationSettings, validate
from elsa_hitl.stages import ablate, retain
from elsa_hitl.stages.validate import load_validation, save_validation_arrays
from tests.conftest import ROOT
from tests.learn.synthetic import random_set

SETTINGS = dict(cv_folds=2, sensitivity_rel=0.02, saturation_tol=1e-6, seed=1)
# the failure checks at their defaults, with a 2-member bootstrap ensemble (2 trainings)
SETTINGS |= {
    f.name: f.default for f in dataclasses.fields(ValidationSettings) if f.name not in SETTINGS
} | {"bootstrap_resamples": 2}
FAST = OPIConfig(n_iterations=4)


@pytest.fixture()
def project(tmp_path, monkeypatch):
    """data/models/baseline and data/validation/baseline.npz of a small random data set;
    the stages read its transitions through a patched loader."""
    data = random_set(np.random.default_rng(5), n_blocks=8)
    for module in (ablate, retain):
        monkeypatch.setattr(module, "load_transition_set", lambda folder: data)
    model = train(data, FAST)
    model.save(tmp_path / "data" / "models" / "baseline")
    result = validate(model, data, ValidationSettings(**SETTINGS))
    save_validation_arrays(result, tmp_path / "data" / "validation" / "baseline.npz")
    return tmp_path


def test_run_ablate_writes_models_and_metrics_from_the_saved_baseline(project):
    out = ablate.run_ablate("gamma", {"gamma": "0.8;0.95", "alpha": "0"}, **SETTINGS, root=project)
    metrics = json.loads((project / "data" / "metrics" / "ablations" / "gamma.json").read_text())
    assert list(metrics) == ["baseline", "gamma=0.8", "gamma=0.95"] and metrics == out.metrics
    for name in ("gamma_0.8", "gamma_0.95"):
        assert OPIModel.load(
            project / "data" / "models" / "ablations" / "gamma" / name
        ).config.gamma
    assert [v.model.config.gamma for v in out.run.variants] == [0.8, 0.95]
    # the baseline is the validate stage's, not re-validated
    saved = load_validation(project / "data" / "validation" / "baseline.npz").metrics
    assert metrics["baseline"] == ablate.round_metrics({**saved, "S_corr_baseline": 1.0})
    assert out.run.baseline.value == 0.9 and out.run.axis is get_axis("gamma")
    with pytest.raises(ValueError, match="no values for axis 'lambda_h'"):
        ablate.run_ablate("lambda_h", {"gamma": "0.8"}, **SETTINGS, root=project)


def test_read_axis_metrics_and_variant_folders(tmp_path):
    path = tmp_path / "R.json"
    path.write_text(json.dumps({"baseline": {"a": 1}, "R_a_per_dim_scale=1,1,5": {"a": 2}}))
    assert ablate.read_axis_metrics(path) == {"1,1,5": {"a": 2}}
    assert ablate.variant_folder("R_a_per_dim_scale=1,1,5") == "R_a_per_dim_scale_1-1-5"


def test_run_retain_on_hand_made_metrics_writes_the_decisions(project):
    metrics = project / "data" / "metrics"
    base = {
        "saturated_at_least_one": 0.70,
        "sensitivity_p95": 14.0,
        "relative_rmse": 0.185,
        "cv_overfit_ratio": 1.83,
    }
    (metrics / "ablations").mkdir(parents=True)
    (metrics / "baseline.json").write_text(json.dumps(base))
    better = {**base, "saturated_at_least_one": 0.40, "sensitivity_p95": 12.0}
    for name in AXIS_NAMES:
        axis = get_axis(name)
        value = axis.thesis_values[0]
        runs = {"baseline": base, f"{name}={axis.parse(value)}": base}
        if name == "R_a_per_dim_scale":
            runs = {"baseline": base, "R_a_per_dim_scale=1,1,5": better}
        (metrics / "ablations" / f"{name}.json").write_text(json.dumps(runs))
    out = retain.run_retain(min_gain=0.05, tolerance=0.02, **SETTINGS, root=project)
    written = json.loads((metrics / "retain_decisions.json").read_text())
    assert written == out.decisions and [d["axis"] for d in written] == list(AXIS_NAMES)
    adopted = [(d["axis"], d["value"]) for d in written if d["decision"] == "adopt"]
    assert adopted == [("R_a_per_dim_scale", "1,1,5")]
    assert out.baseline_config == FAST  # from the saved baseline model
    assert out.config == FAST.replace(R_a_per_dim_scale=(1.0, 1.0, 5.0))
    assert OPIModel.load(project / "data" / "models" / "retained").config == out.config
    retained = json.loads((metrics / "retained.json").read_text())
    assert retained == retain.round_metrics(out.validation.metrics)


def _python(cell):
    """A code cell's source without its IPython magics."""
    return "".join(line for line in cell["source"] if not line.lstrip().startswith("%"))


def _notebook_07_code():
    """(parameters cell, the cell that calls the stage) of notebook 07."""
    nb = json.loads((ROOT / "notebooks" / "07_ablation.ipynb").read_text())
    cells = [c for c in nb["cells"] if c["cell_type"] == "code"]
    return _python(cells[0]), _python(cells[1])


class _Called(Exception):
    pass


@pytest.mark.parametrize("axis", AXIS_NAMES)
def test_notebook_07_given_only_the_axis_runs_that_axis_values(axis, monkeypatch):
    """`papermill notebooks/07_ablation.ipynb out.ipynb -p axis <axis>`: papermill injects
    `axis = ...` after the parameters cell; the stage then receives that axis's own values
    (the params.yaml defaults), never another axis's. The figure stamp, which the notebook
    derives from data/raw (absent before the DAG has run), is a fixed one here."""
    parameters, body = _notebook_07_code()
    calls = []
    monkeypatch.setattr(style, "raw_data_stamp", lambda: style.COHORT_STAMP)

    def fake_run_ablate(axis_name, ablations, **kwargs):
        calls.append((axis_name, ablations[axis_name], kwargs))
        raise _Called

    monkeypatch.setattr(ablate, "run_ablate", fake_run_ablate)
    namespace: dict[str, object] = {}
    exec(parameters, namespace)
    exec(f"axis = {axis!r}", namespace)  # papermill's injected-parameters cell
    with pytest.raises(_Called):
        exec(body, namespace)
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    ((name, values, kwargs),) = calls
    assert name == axis and values == params["ablations"][axis]
    spec = get_axis(axis)
    assert spec.parse_values(values) == spec.parse_values(list(spec.thesis_values))
    assert kwargs == params["validate"]


def test_notebook_07_parameters_are_the_ablations_and_validate_sections():
    parameters, _ = _notebook_07_code()
    tree = ast.parse(parameters)
    names = [t.targets[0].id for t in tree.body if isinstance(t, ast.Assign)]
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    assert names == ["axis", *params["ablations"], *params["validate"]]
