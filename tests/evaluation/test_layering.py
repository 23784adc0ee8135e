"""The truth oracle's layering contract covers every learning, analysis and command module."""

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TRUTH_CONTRACT = "Only evaluation sees the truth oracle"


def _contract():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    contracts = config["tool"]["importlinter"]["contracts"]
    found = [c for c in contracts if c["name"].startswith(TRUTH_CONTRACT)]
    assert len(found) == 1, "the truth contract must exist once, under its own name"
    return found[0]


def test_truth_contract_forbids_learning_analysis_campaign():
    c = _contract()
    assert c["type"] == "forbidden"
    assert c["forbidden_modules"] == ["elsa_hitl.sim.truth"]
    assert {"elsa_hitl.learn", "elsa_hitl.gait", "elsa_hitl.campaign"} <= set(c["source_modules"])


def test_lab_command_is_covered_once_it_exists():
    pkg = ROOT / "src" / "elsa_hitl"
    if (pkg / "cli.py").exists() or (pkg / "cli").is_dir():
        assert "elsa_hitl.cli" in _contract()["source_modules"]
