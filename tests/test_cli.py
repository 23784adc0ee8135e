"""The installed `elsa-hitl` command, run as a subprocess on a scratch project."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from elsa_hitl.clinic.advice import RECORD_SCHEMA
from elsa_hitl.device import TABLE_5_2, TUNED_PARAMETERS

COMMAND = Path(sys.executable).parent / "elsa-hitl"


@pytest.fixture(scope="module")
def project(mini_project, tmp_path_factory):
    """A copy of the scratch project (the command writes logs/ into it)."""
    root = tmp_path_factory.mktemp("cli") / "project"
    shutil.copytree(mini_project[0], root)
    return root


def run(args, cwd, env_root=None):
    env = {k: v for k, v in os.environ.items() if k != "ELSA_HITL_ROOT"}
    if env_root is not None:
        env["ELSA_HITL_ROOT"] = str(env_root)
    return subprocess.run(
        [str(COMMAND), *args], cwd=cwd, env=env, capture_output=True, text=True, check=False
    )


def test_the_command_is_installed_and_every_command_has_help(tmp_path):
    assert COMMAND.is_file(), f"{COMMAND}: not installed (pip install -e .)"
    for args in ([], ["check"], ["add"], ["recommend"], ["card"]):
        out = run([*args, "--help"], tmp_path)
        assert out.returncode == 0 and "Usage: elsa-hitl" in out.stdout


def test_check_accepts_a_valid_folder(project):
    out = run(["check", "data/raw/VP09"], project)
    assert out.returncode == 0, out.stderr
    assert "valid (VP09, 8 blocks)" in out.stdout


def test_check_lists_every_problem_without_a_traceback(project, tmp_path):
    bad = tmp_path / "P03"
    shutil.copytree(project / "data/raw/VP09", bad)
    text = (bad / "blocks.csv").read_text().splitlines()
    cols = text[0].split(",")
    row = text[2].split(",")
    row[cols.index("d_plant")] = "0.9"  # outside Table 5.2
    text[2] = ",".join(row)
    (bad / "blocks.csv").write_text("\n".join(text) + "\n")
    out = run(["check", str(bad)], project)
    assert out.returncode == 1 and "Traceback" not in out.stderr
    assert "blocks.csv line 3" in out.stderr and "d_plant" in out.stderr
    (bad / "block_004.csv").unlink()
    shutil.copy(project / "data/raw/VP09/blocks.csv", bad / "blocks.csv")
    out = run(["check", str(bad)], project)
    assert out.returncode == 1 and "block_004.csv: file missing" in out.stderr


def test_recommend_prints_a_valid_record_inside_the_box_and_logs_it(project):
    out = run(["recommend", "data/raw/VP09", "--json"], project)
    assert out.returncode == 0, out.stderr
    record = json.loads(out.stdout)
    jsonschema.validate({k: v for k, v in record.items() if k not in ("identity", "log")},
                        RECORD_SCHEMA)  # fmt: skip
    nxt = np.array([record["parameters"][p]["next"] for p in TUNED_PARAMETERS])
    assert np.all(np.isfinite(nxt)) and np.all(nxt >= TABLE_5_2.lower)
    assert np.all(nxt <= TABLE_5_2.upper)
    for p in TUNED_PARAMETERS:
        lo, hi = record["parameters"][p]["interval"]
        assert TABLE_5_2.lower[TUNED_PARAMETERS.index(p)] <= lo <= hi
    assert record["identity"]["ensemble"] is not None  # the clinic stage's ensemble matches
    log = Path(record["log"])
    assert log == project / "logs" / "VP09.recommendations.jsonl"
    logged = json.loads(log.read_text().splitlines()[-1])
    assert logged["recommendation"] == {k: record[k] for k in logged["recommendation"]}
    assert logged["model_sha256"] == record["identity"]["model_sha256"]
    again = run(["recommend", "data/raw/VP09", "--json"], project)
    assert json.loads(again.stdout)["parameters"] == record["parameters"]  # deterministic
    assert len(log.read_text().splitlines()) == 2
    assert logged == json.loads(log.read_text().splitlines()[1])  # no clock in the record


def test_recommend_text_names_parameters_units_and_interval(project):
    out = run(["recommend", "data/raw/VP09", "--block", "3", "--no-log"], project)
    assert out.returncode == 0, out.stderr
    assert "VP09, after block 3" in out.stdout and "90% interval" in out.stdout
    assert "N m/(deg/s)" in out.stdout and "logged" not in out.stdout


def test_recommend_refuses_a_missing_block_and_a_foreign_model_has_no_interval(project):
    out = run(["recommend", "data/raw/VP09", "--block", "99"], project)
    assert out.returncode == 1 and "no block 99" in out.stderr and "Traceback" not in out.stderr
    out = run(["recommend", "data/raw/VP09", "--model", "data/models/baseline", "--json",
               "--no-log"], project)  # fmt: skip
    assert out.returncode == 0, out.stderr
    record = json.loads(out.stdout)
    assert "interval" in {w["code"] for w in record["warnings"]}
    assert "interval" not in record["parameters"]["d_plant"]


def test_outside_a_project_the_command_says_what_to_pass(project, tmp_path):
    out = run(["recommend", str(project / "data/raw/VP09")], tmp_path)
    assert out.returncode == 1 and "no elsa-hitl project here" in out.stderr


def test_card_is_one_self_contained_page(project, tmp_path):
    out = run(["card", "data/raw/VP09", "-o", str(tmp_path / "card.html"), "--no-log"], project)
    assert out.returncode == 0, out.stderr
    page = (tmp_path / "card.html").read_text()
    assert "<svg" in page and "Session card: VP09" in page
    for p in TUNED_PARAMETERS:
        assert p in page
    for attr in ('src="http', "src='http", 'href="http', "url(http", "<script"):
        assert attr not in page  # nothing to fetch: it opens offline


def test_recommend_uses_the_participants_own_model_once_it_has_one(project):
    """After participant@VP09 the command reads data/participants/VP09/; for the default
    participant that model is the deployed one, so the recommendation is the same."""
    own = run(["recommend", "data/raw/VP09", "--json", "--no-log"], project)
    assert own.returncode == 0, own.stderr
    deployed = run(["recommend", "data/raw/VP09", "--json", "--no-log", "--model",
                    "data/models/default_opi", "--ensemble", "data/clinic"], project)  # fmt: skip
    assert deployed.returncode == 0, deployed.stderr
    a, b = json.loads(own.stdout), json.loads(deployed.stdout)
    assert Path(a["identity"]["model"]) == project / "data/participants/VP09/model"
    assert Path(a["identity"]["ensemble"]) == project / "data/participants/VP09/ensemble"
    assert a["identity"]["model_sha256"] == b["identity"]["model_sha256"]
    strip = ("identity", "log")
    assert {k: v for k, v in a.items() if k not in strip} == {
        k: v for k, v in b.items() if k not in strip
    }


@pytest.fixture
def lab_project(project, tmp_path):
    """The scratch project with the repository's params.yaml, and a lab folder LAB05."""
    from elsa_hitl.sim.recording import acquire_virtual, virtual_config

    root = tmp_path / "project"
    shutil.copytree(project, root, ignore=shutil.ignore_patterns("participants", "logs"))
    shutil.copy(Path(__file__).resolve().parents[1] / "params.yaml", root / "params.yaml")
    raw, _ = acquire_virtual(
        virtual_config(participant_id="LAB05", n_blocks=3, cycles_per_block=8, rated_cycles=4),
        tmp_path / "lab",
        progress=False,
    )
    return root, raw.folder


def test_add_lists_a_valid_folder_and_keeps_the_files_comments(lab_project):
    import yaml

    root, lab = lab_project
    before = (root / "params.yaml").read_text()
    out = run(["add", str(lab)], root)
    assert out.returncode == 0, out.stderr
    assert "added LAB05" in out.stdout and "dvc repro" in out.stdout
    after = (root / "params.yaml").read_text()
    assert yaml.safe_load(after)["participants"] == {"VP01": "data/raw/VP01", "LAB05": str(lab)}
    # every line of the file is still there, comments included; one line is new
    assert after.splitlines()[: len(before.splitlines())] == before.splitlines()
    assert len(after.splitlines()) == len(before.splitlines()) + 1
    again = run(["add", str(lab)], root)  # idempotent
    assert again.returncode == 0 and "already listed" in again.stdout
    assert (root / "params.yaml").read_text() == after
    inside = root / "data" / "raw" / "VP09"  # a folder inside the project: a relative entry
    out = run(["add", str(inside)], root)
    assert out.returncode == 0, out.stderr
    assert yaml.safe_load((root / "params.yaml").read_text())["participants"]["VP09"] == (
        "data/raw/VP09"
    )


def test_add_refuses_a_broken_folder_and_a_second_folder_for_one_id(lab_project, tmp_path):
    root, lab = lab_project
    before = (root / "params.yaml").read_text()
    broken = tmp_path / "broken" / "LAB05"
    shutil.copytree(lab, broken)
    (broken / "block_001.csv").unlink()
    out = run(["add", str(broken)], root)
    assert out.returncode == 1 and "Traceback" not in out.stderr
    assert "block_001.csv: file missing" in out.stderr and "not added" in out.stderr
    assert (root / "params.yaml").read_text() == before
    assert run(["add", str(lab)], root).returncode == 0
    (broken / "block_001.csv").write_bytes((lab / "block_001.csv").read_bytes())
    out = run(["add", str(broken)], root)  # valid now, but LAB05 is another folder already
    assert out.returncode == 1 and "participants.LAB05 already lists" in out.stderr
    out = run(["add", str(lab)], tmp_path)  # outside a project
    assert out.returncode == 1 and "no elsa-hitl project here" in out.stderr
