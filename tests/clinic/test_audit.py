"""The audit trail: content hashes and JSON lines, no wall clock."""

import json
import shutil

import numpy as np

from elsa_hitl.clinic import append_record, audit_record, session_hash
from elsa_hitl.clinic.advice import Advice


def _advice():
    return Advice("P1", 3, np.array([0.2, 7.0, 30.0]), np.array([0.05, 1.0, -2.0]), None,
                  np.zeros(6), np.ones(6), 1.5, True, 0.8)  # fmt: skip


def test_session_hash_follows_the_contracts_files_only(mini_project, tmp_path):
    root, _ = mini_project
    folder = tmp_path / "VP09"
    shutil.copytree(root / "data/raw/VP09", folder)
    before = session_hash(folder)
    (folder / "P1.recommendations.jsonl").write_text("{}\n")
    assert session_hash(folder) == before
    with (folder / "block_002.csv").open("a") as f:
        f.write("# a comment\n")
    assert session_hash(folder) != before


def test_records_append_one_line_each_and_carry_no_timestamp(tmp_path):
    log = tmp_path / "logs" / "P1.jsonl"
    rec = audit_record(_advice(), inputs="i", model="m", ensemble=None)
    append_record(log, rec)
    append_record(log, audit_record(_advice(), "i", "m", None, timestamp="2026-01-01"))
    lines = [json.loads(x) for x in log.read_text().splitlines()]
    assert len(lines) == 2 and "timestamp" not in lines[0] and lines[1]["timestamp"]
    assert lines[0]["recommendation"]["parameters"]["tau_lim"]["next"] == 28.0
    assert lines[0] == {k: v for k, v in lines[1].items() if k != "timestamp"}
