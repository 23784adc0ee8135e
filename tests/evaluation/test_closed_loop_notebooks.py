"""Notebooks 10-13 and 16 mirror the closed_loop section; their stages pass all of it."""

from __future__ import annotations

import re

import pytest
import yaml

from tests.conftest import ROOT
from tests.test_notebooks import parameters_of

NOTEBOOKS = ["10_cohort", "11_closed_loop", "12_dataset_size", "13_compare", "16_deployment"]


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_parameters_cell_mirrors_the_closed_loop_section(name: str) -> None:
    section = yaml.safe_load((ROOT / "params.yaml").read_text())["closed_loop"]
    found = parameters_of(ROOT / "notebooks" / f"{name}.ipynb")
    if name == "11_closed_loop":
        assert found.pop("strategy") == "thesis_opi"
    assert found == section


def test_every_stage_passes_every_key() -> None:
    section = yaml.safe_load((ROOT / "params.yaml").read_text())["closed_loop"]
    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    study = {
        "cohort",
        "closed_loop",
        "closed_loop_default_opi",
        "dataset_size",
        "deployment",
        "compare",
    }
    assert study <= set(stages)
    for stage in (stages[name] for name in study):
        body = stage.get("do", stage)
        passed = set(re.findall(r"-p (\w+) ", body["cmd"])) - {"strategy"}
        assert passed == set(section)
