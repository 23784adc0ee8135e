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


# ---- robustness: unsafe ids, wrong units, malformed files (issue "Robustness") ----


def lines_of(path):
    return path.read_text().splitlines()


def write_lines(path, lines, newline="\n"):
    path.write_bytes((newline.join(lines) + newline).encode())


@pytest.mark.parametrize("bad_id", ["../victim", "lab/P03", "", ".hidden", "a b", "x" * 65])
def test_unsafe_participant_id_rejected(folder, bad_id):
    info = json.loads((folder / "participant.json").read_text())
    info["id"] = bad_id
    (folder / "participant.json").write_text(json.dumps(info))
    found, _ = problems(folder)
    assert len(found) == 1
    assert found[0].startswith("participant.json, field id: Value error, must be 1-64 letters")
    assert repr(bad_id) in found[0]


def test_safe_participant_id_accepted(folder):
    info = json.loads((folder / "participant.json").read_text())
    info["id"] = "LAB_07-b"
    (folder / "participant.json").write_text(json.dumps(info))
    assert read_raw(folder).participant.id == "LAB_07-b"


def _scale(column, factor):
    def edit(t):
        t[column] = (t[column].astype(float) * factor).map(repr)

    return edit


def test_angle_in_radians_detected(folder):
    edit_block(folder, 1, _scale("ankle_angle_deg", np.pi / 180))
    found, _ = problems(folder)
    assert len(found) == 1
    assert found[0].startswith("block_001.csv, column ankle_angle_deg: range of motion")
    assert "looks like radians" in found[0] and "multiply by 180/pi" in found[0]


def test_flipped_torque_sign_detected(folder):
    edit_block(folder, 2, _scale("ankle_torque_nm", -1.0))
    found, _ = problems(folder)
    assert len(found) == 1
    assert found[0].startswith("block_002.csv, column ankle_torque_nm: median -")
    assert "during push-off (fsm_state 3)" in found[0] and "sign looks flipped" in found[0]


def test_time_in_milliseconds_detected(folder):
    edit_block(folder, 0, _scale("t_s", 1000.0))
    found, _ = problems(folder)
    assert len(found) == 1
    assert found[0].startswith("block_000.csv, column t_s: median sample interval 2 s")
    assert "divide t_s by 1000" in found[0]


def test_implausible_block_duration_detected():
    from elsa_hitl.rawdata import validate_telemetry

    t = np.arange(0.0, 4000.01, 0.05)
    table = pd.DataFrame(
        {
            "t_s": t,
            "ankle_angle_deg": 10 * np.sin(t),
            "ankle_torque_nm": 40 * np.sin(t) ** 2,
            "fsm_state": np.zeros(t.size, dtype=int),
        }
    )
    found, _, _ = validate_telemetry(table, "block_004.csv", 0.5)
    assert found == [
        "block_004.csv, column t_s: the block lasts 4000 s, more than 3600 s (expected seconds; "
        "is t_s in milliseconds?)"
    ]


def test_duplicated_column_header_detected(folder):
    path = folder / "block_001.csv"
    lines = lines_of(path)
    header = lines[0].split(",")
    lines = [",".join([*header, "ankle_angle_deg"])] + [f"{ln},0" for ln in lines[1:]]
    write_lines(path, lines)
    found, _ = problems(folder)
    pos = header.index("ankle_angle_deg") + 1
    assert found == [
        f"block_001.csv line 1: column 'ankle_angle_deg' appears 2 times in the header "
        f"(fields {pos}, {len(header) + 1})"
    ]


@pytest.mark.parametrize("name", ["blocks.csv", "block_002.csv"])
def test_empty_and_header_only_csv(folder, name):
    path = folder / name
    header = lines_of(path)[0]
    path.write_bytes(b"")
    found, _ = problems(folder)
    assert found == [f"{name}: empty file (0 bytes), expected a header line"]
    write_lines(path, [header])
    found, _ = problems(folder)
    assert found == [f"{name}: header only, no data rows"]


def test_empty_participant_json(folder):
    (folder / "participant.json").write_bytes(b"")
    found, _ = problems(folder)
    assert found[0].startswith("participant.json: empty file (0 bytes)")


@pytest.mark.parametrize(("sep", "word"), [(";", "semicolons"), ("\t", "tabs")])
@pytest.mark.parametrize("name", ["blocks.csv", "block_001.csv"])
def test_other_separator_named(folder, name, sep, word):
    path = folder / name
    table = pd.read_csv(path, dtype=str, keep_default_na=False)
    table.to_csv(path, sep=sep, index=False)
    found, _ = problems(folder)
    assert found == [
        f"{name} line 1: fields are separated by {word} ({sep!r}); the contract uses commas (',')"
    ]


def test_all_empty_velocity_column_is_absent(folder, tmp_path):
    edit_block(folder, 1, lambda t: t.assign(ankle_velocity_dps=""))
    raw = read_raw(folder)
    assert "ankle_velocity_dps" not in raw.telemetry[1].columns
    assert "ankle_velocity_dps" in raw.telemetry[0].columns
    _, report = acquire_folder(folder, tmp_path / "out")
    assert report["velocity_derived_blocks"] == [1]


def test_comment_and_blank_lines_keep_physical_line_numbers(folder):
    path = folder / "block_000.csv"
    lines = lines_of(path)
    original = list(lines)
    cols = lines[0].split(",")
    row = lines[11].split(",")  # data row 10, line 12 of the unedited file
    row[cols.index("ankle_torque_nm")] = "n/a"
    lines[11] = ",".join(row)
    # a comment before the header, a comment after it and a blank line in the data
    lines = ["# exported by the lab", lines[0], "# units: s, deg, N m", *lines[1:6], "", *lines[6:]]
    write_lines(path, lines)
    found, _ = problems(folder)
    assert found == ["block_000.csv line 15, column ankle_torque_nm: 'n/a' is not a number"]
    assert lines[14].split(",")[cols.index("ankle_torque_nm")] == "n/a"  # line 15, 1-based
    b = folder / "blocks.csv"
    blines = lines_of(b)
    write_lines(path, original)
    assert read_raw(folder)  # the telemetry is fine again
    bad = blines[2].split(",")
    bad[3] = "75"  # tau_lim of block 1
    write_lines(
        b, [blines[0], "", "# block 0 was a warm-up", blines[1], ",".join(bad), *blines[3:]]
    )
    found, _ = problems(folder)
    assert found == ["blocks.csv line 5, column tau_lim: 75 N m outside Table 5.2 bounds [10, 60]"]


def test_comment_lines_alone_are_read(folder):
    before = read_raw(folder).telemetry[2]
    path = folder / "block_002.csv"
    lines = lines_of(path)
    write_lines(path, ["# ELSA export v2", lines[0], *lines[1:], "", "# end of block"])
    pd.testing.assert_frame_equal(read_raw(folder).telemetry[2], before)


def test_non_numeric_state_and_empty_time(folder):
    def edit(t):
        t.loc[30, "fsm_state"] = "swing"
        t.loc[40, "t_s"] = ""

    edit_block(folder, 0, edit)
    found, _ = problems(folder)
    assert "block_000.csv line 32, column fsm_state: 'swing' is not a number" in found
    assert "block_000.csv line 42, column t_s: empty or not a number" in found


def test_duplicated_block_row(folder):
    b = folder / "blocks.csv"
    lines = lines_of(b)
    write_lines(b, [*lines[:3], lines[2], *lines[3:]])
    found, _ = problems(folder)
    assert (
        "blocks.csv line 4, column block: block 1 listed again (first on line 3); "
        "each block has one row"
    ) in found


def test_bom_and_crlf_accepted(folder):
    for name in ("blocks.csv", "block_000.csv"):
        path = folder / name
        text = path.read_text().replace("\n", "\r\n")
        path.write_bytes(b"\xef\xbb\xbf" + text.encode())
    info = (folder / "participant.json").read_text()
    (folder / "participant.json").write_bytes(b"\xef\xbb\xbf" + info.replace("\n", "\r\n").encode())
    raw = read_raw(folder)
    assert list(raw.blocks.columns[:1]) == ["block"]
    assert raw.telemetry[0].columns[0] == "t_s" and len(raw.telemetry[0]) > 100


def test_constant_angle_reported_as_dead_channel(folder):
    edit_block(folder, 0, lambda t: t.assign(ankle_angle_deg="1.5"))
    found, _ = problems(folder)
    assert found == [
        "block_000.csv, column ankle_angle_deg: constant 1.5 over the block (a dead angle channel?)"
    ]


def test_flat_torque_channel_is_imported(folder):
    edit_block(folder, 1, lambda t: t.assign(ankle_torque_nm="0"))
    assert (read_raw(folder).telemetry[1]["ankle_torque_nm"] == 0).all()  # extract rejects it


def test_reading_only_some_blocks_gives_those_blocks_of_the_full_read(tmp_path):
    """read_raw(only_blocks=...) holds exactly those blocks' rows and telemetry; "last" is
    the last row of blocks.csv; an unknown block is named."""
    raw, _ = acquire_virtual(
        virtual_config(participant_id="P5", n_blocks=5, cycles_per_block=8, rated_cycles=3),
        tmp_path,
        progress=False,
    )
    full = read_raw(raw.folder)
    part = read_raw(raw.folder, only_blocks=[1, 3])
    assert part.blocks["block"].tolist() == [1, 3]
    for k, b in enumerate([1, 3]):
        pd.testing.assert_frame_equal(part.telemetry[k], full.telemetry[b])
        assert part.sample_rate_hz[k] == full.sample_rate_hz[b]
    last = read_raw(raw.folder, only_blocks="last")
    assert last.blocks["block"].tolist() == [4] and len(last.telemetry) == 1
    with pytest.raises(RawDataError, match=r"blocks\.csv: no block 7"):
        read_raw(raw.folder, only_blocks=[7])
