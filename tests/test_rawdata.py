"""The raw data contract: every kind of bad input is rejected with file, line/column, what."""

import json
import shutil

import numpy as np
import pandas as pd
import pytest

from elsa_hitl.rawdata import RawDataError, derive_velocity, read_raw
from elsa_hitl.sim.recording import acquire_folder, acquire_virtual, virtual_config


@pytest.fixture(scope="module")
def valid_folder(tmp_path_factory):
    root = tmp_path_factory.mktemp("raw")
    cfg = virtual_config(n_blocks=3, cycles_per_block=6, rated_cycles=3, corruption_scale=0.0)
    raw, _ = acquire_virtual(cfg, root, progress=False)
    shutil.rmtree(raw.folder / "truth")
    return raw.folder


@pytest.fixture()
def folder(valid_folder, tmp_path):
    dest = tmp_path / "P01"
    shutil.copytree(valid_folder, dest)
    return dest


def problems(folder, **kw):
    with pytest.raises(RawDataError) as info:
        read_raw(folder, **kw)
    return info.value.problems, str(info.value)


def edit_block(folder, k, fn):
    path = folder / f"block_{k:03d}.csv"
    table = pd.read_csv(path, dtype=str, keep_default_na=False)
    out = fn(table)
    (table if out is None else out).to_csv(path, index=False)


def test_valid_folder_reads(valid_folder):
    raw = read_raw(valid_folder)
    assert len(raw.telemetry) == 3 and raw.participant.id == "VP01"


def test_missing_telemetry_column(folder):
    edit_block(folder, 1, lambda t: t.drop(columns="ankle_torque_nm"))
    found, text = problems(folder)
    assert found == ["block_001.csv: missing column(s) ankle_torque_nm"]
    assert str(folder) in text


def test_missing_blocks_column(folder):
    b = pd.read_csv(folder / "blocks.csv").drop(columns="theta_trig")
    b.to_csv(folder / "blocks.csv", index=False)
    found, _ = problems(folder)
    assert found == ["blocks.csv: missing column(s) theta_trig"]


def test_non_monotonic_time(folder):
    def swap(t):
        t.loc[100, "t_s"], t.loc[101, "t_s"] = t.loc[101, "t_s"], t.loc[100, "t_s"]

    edit_block(folder, 0, swap)
    found, _ = problems(folder)
    assert any("block_000.csv line 103, column t_s: time goes backwards" in p for p in found)


def test_duplicated_time(folder):
    def dup(t):
        t.loc[50, "t_s"] = t.loc[49, "t_s"]

    edit_block(folder, 2, dup)
    found, _ = problems(folder)
    assert any(p.startswith("block_002.csv line 52, column t_s: duplicated time") for p in found)


def test_gap_breaks_constant_rate(folder):
    edit_block(folder, 0, lambda t: t.drop(index=range(200, 260)))
    found, _ = problems(folder)
    assert any("block_000.csv line 202, column t_s: sample interval 0.122" in p for p in found)


def test_long_nan_run_rejected_short_one_kept(folder):
    def hole(t, n):
        t.loc[300 : 300 + n - 1, "ankle_angle_deg"] = ""

    edit_block(folder, 1, lambda t: hole(t, 50))  # 0.1 s: a dropout, allowed
    raw = read_raw(folder)
    assert raw.telemetry[1]["ankle_angle_deg"].isna().sum() == 50  # kept, not filled or dropped
    edit_block(folder, 1, lambda t: hole(t, 400))  # 0.8 s
    found, _ = problems(folder, max_nan_run_s=0.5)
    assert any(
        p.startswith(
            "block_001.csv lines 302-701, column ankle_angle_deg: 400 consecutive empty samples"
        )
        for p in found
    )


def test_parameter_outside_bounds(folder):
    b = pd.read_csv(folder / "blocks.csv")
    b.loc[1, "tau_lim"] = 65.0
    b.loc[2, "d_plant"] = -0.1
    b.to_csv(folder / "blocks.csv", index=False)
    found, _ = problems(folder)
    assert "blocks.csv line 3, column tau_lim: 65 N m outside Table 5.2 bounds [10, 60]" in found
    assert any(p.startswith("blocks.csv line 4, column d_plant: -0.1") for p in found)


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("11", "11 outside 0-10"),
        ("-1", "-1 outside 0-10"),
        ("6.5", "6.5 is not an integer"),
        ("good", "'good' is not a number"),
    ],
)
def test_bad_rating(folder, value, message):
    b = pd.read_csv(folder / "blocks.csv", dtype=str)
    b.loc[0, "comfort"] = value
    b.to_csv(folder / "blocks.csv", index=False)
    found, _ = problems(folder)
    assert f"blocks.csv line 2, column comfort: {message}" in found


def test_empty_rating_is_allowed(folder):
    b = pd.read_csv(folder / "blocks.csv", dtype=str)
    b.loc[1, "assistance"] = ""
    b.to_csv(folder / "blocks.csv", index=False)
    raw = read_raw(folder)
    assert raw.blocks["assistance"].isna().tolist() == [False, True, False]


def test_block_numbering(folder):
    b = pd.read_csv(folder / "blocks.csv")
    b.loc[2, "block"] = 5
    b.to_csv(folder / "blocks.csv", index=False)
    found, _ = problems(folder)
    assert any(p.startswith("blocks.csv line 4, column block: 5, expected 2") for p in found)


def test_missing_and_unlisted_block_files(folder):
    (folder / "block_001.csv").rename(folder / "block_007.csv")
    found, _ = problems(folder)
    assert "block_001.csv: file missing (blocks.csv line 3 lists block 1)" in found
    assert any(
        p.startswith("block_007.csv: telemetry file not listed in blocks.csv") for p in found
    )


def test_bad_state_and_non_numeric_value(folder):
    def edit(t):
        t.loc[10, "fsm_state"] = "7"
        t.loc[20, "ankle_torque_nm"] = "n/a"

    edit_block(folder, 0, edit)
    found, _ = problems(folder)
    assert any(
        p.startswith("block_000.csv line 12, column fsm_state: 7 is not a state") for p in found
    )
    assert "block_000.csv line 22, column ankle_torque_nm: 'n/a' is not a number" in found


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        ({"mass_kg": -3}, "participant.json, field mass_kg"),
        ({"side": "both"}, "participant.json, field side"),
        ({"speed_kmh": None}, "participant.json, field speed_kmh"),
    ],
)
def test_bad_participant_fields(folder, edit, expected):
    info = json.loads((folder / "participant.json").read_text())
    info.update(edit)
    (folder / "participant.json").write_text(json.dumps(info))
    found, _ = problems(folder)
    assert any(p.startswith(expected) for p in found)


def test_participant_missing_field_and_bad_json(folder):
    info = json.loads((folder / "participant.json").read_text())
    del info["id"]
    (folder / "participant.json").write_text(json.dumps(info))
    found, _ = problems(folder)
    assert any(p.startswith("participant.json, field id: Field required") for p in found)
    (folder / "participant.json").write_text('{\n  "id": "P1",\n')
    found, _ = problems(folder)
    assert found[0].startswith("participant.json line 3: invalid JSON")


def test_import_writes_canonical_copy_and_derives_velocity(folder, tmp_path):
    for k in range(3):
        edit_block(folder, k, lambda t: t.drop(columns="ankle_velocity_dps"))
    info = json.loads((folder / "participant.json").read_text())
    info["id"] = "LAB07"
    info["clinic"] = "kept"
    (folder / "participant.json").write_text(json.dumps(info))
    raw, report = acquire_folder(folder, tmp_path / "out")
    assert raw.folder.name == "LAB07"
    assert report["velocity_derived_blocks"] == [0, 1, 2]
    assert json.loads((raw.folder / "participant.json").read_text())["clinic"] == "kept"
    tab = raw.telemetry[0]
    assert "ankle_velocity_dps" in tab.columns
    original = read_raw(folder).telemetry[0]
    pd.testing.assert_series_equal(tab["ankle_angle_deg"], original["ankle_angle_deg"])


def test_derive_velocity_matches_analytic_derivative():
    t = np.arange(0, 2, 0.002)
    angle = 10 * np.sin(2 * np.pi * 1.0 * t)
    vel = derive_velocity(t, angle)
    true = 10 * 2 * np.pi * np.cos(2 * np.pi * t)
    assert np.max(np.abs(vel[20:-20] - true[20:-20])) < 0.5
    angle[500:510] = np.nan
    vel = derive_velocity(t, angle)
    assert np.isnan(vel[495:515]).all() and np.isfinite(vel[:480]).all()
