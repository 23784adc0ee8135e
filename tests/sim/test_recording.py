"""The acquire stage's library (sim/recording.py): configuration, writing, reading back."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest

from elsa_hitl.device import TUNED_PARAMETERS
from elsa_hitl.rawdata import block_file_name, read_raw
from elsa_hitl.sim.participant import VirtualParticipantConfig
from elsa_hitl.sim.recording import (
    REPORT,
    acquire_virtual,
    load_truth_cycles,
    virtual_config,
)

TINY = {"n_blocks": 2, "cycles_per_block": 6, "rated_cycles": 3}


def _diff(a, b, path=""):
    """Paths of the leaves where two nested dataclasses differ."""
    if dataclasses.is_dataclass(a):
        out = []
        for f in dataclasses.fields(a):
            out += _diff(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}".lstrip("."))
        return out
    return [] if a == b else [path]


def test_virtual_config_without_arguments_is_the_dataclass_default():
    assert virtual_config() == VirtualParticipantConfig()


@pytest.mark.parametrize(
    ("kwargs", "changed"),
    [
        ({"participant_id": "VP07"}, ["participant_id"]),
        ({"seed": 3}, ["seed"]),
        ({"side": "left"}, ["side"]),
        ({"mass_kg": 82.0}, ["gait.mass_kg"]),
        ({"speed_kmh": 1.5}, ["gait.speed_kmh"]),
        ({"sample_rate_hz": 250.0}, ["sensor.sample_rate_hz"]),
        ({"n_blocks": 5}, ["protocol.n_blocks"]),
        (
            {"cycles_per_block": 20, "rated_cycles": 4},
            ["protocol.cycles_per_block", "protocol.rated_cycles"],
        ),
        (
            {"corruption_scale": 2.0},
            ["corruption.p_missed_hs", "corruption.p_double_hs", "corruption.p_dropout"],
        ),
    ],
)
def test_virtual_config_overrides_only_what_it_is_given(kwargs, changed):
    cfg = virtual_config(**kwargs)
    assert _diff(cfg, VirtualParticipantConfig()) == changed
    for key, value in kwargs.items():
        if key == "corruption_scale":
            continue
        where = {"mass_kg": cfg.gait, "speed_kmh": cfg.gait, "sample_rate_hz": cfg.sensor}
        holder = where.get(key, cfg.protocol if key in TINY else cfg)
        assert getattr(holder, key) == value


def test_corruption_scale_multiplies_the_default_rates():
    base = VirtualParticipantConfig().corruption
    c = virtual_config(corruption_scale=2.5).corruption
    assert c.p_missed_hs == pytest.approx(2.5 * base.p_missed_hs)
    assert c.p_double_hs == pytest.approx(2.5 * base.p_double_hs)
    assert c.p_dropout == pytest.approx(2.5 * base.p_dropout)
    assert c.dropout_s == base.dropout_s  # durations are not rates


def test_corruption_scale_zero_gives_zero_rates():
    c = virtual_config(corruption_scale=0.0).corruption
    assert (c.p_missed_hs, c.p_double_hs, c.p_dropout) == (0.0, 0.0, 0.0)


def test_negative_corruption_scale_is_rejected_with_the_field_named():
    with pytest.raises(ValueError, match=r"acquire\.corruption_scale.*-0\.5"):
        virtual_config(corruption_scale=-0.5)


@pytest.mark.parametrize("scale", [float("nan"), float("inf")])
def test_a_corruption_scale_that_is_not_a_finite_number_is_rejected(scale):
    # NaN rates would compare False with every draw: silently clean data
    with pytest.raises(ValueError, match=r"acquire\.corruption_scale must be a finite number"):
        virtual_config(corruption_scale=scale)


def test_rated_cycles_beyond_cycles_per_block_is_rejected_with_the_fields_named():
    with pytest.raises(ValueError, match=r"acquire\.rated_cycles \(11\).*cycles_per_block \(10\)"):
        virtual_config(cycles_per_block=10, rated_cycles=11)
    # against the default cycles_per_block (60) too
    with pytest.raises(ValueError, match=r"rated_cycles \(61\)"):
        virtual_config(rated_cycles=61)
    assert virtual_config(cycles_per_block=10, rated_cycles=10).protocol.rated_cycles == 10


@pytest.fixture(scope="module")
def acquired(tmp_path_factory):
    """The tiny participant acquired twice with the default seed and once with another."""
    root = tmp_path_factory.mktemp("acquire")
    cfg = virtual_config(**TINY)
    out = {
        "a": acquire_virtual(cfg, root / "a", progress=False),
        "b": acquire_virtual(cfg, root / "b", progress=False),
        "c": acquire_virtual(virtual_config(seed=7, **TINY), root / "c", progress=False),
    }
    return root, out


def test_acquire_virtual_writes_a_folder_read_raw_accepts(acquired):
    root, out = acquired
    raw, report = out["a"]
    folder = root / "a" / "VP01"
    assert raw.folder == folder
    again = read_raw(folder)
    assert again.participant.id == "VP01" and again.participant.mass_kg == 75.0
    assert len(again.telemetry) == 2
    assert again.blocks["block"].tolist() == [0, 1]
    for k in range(2):
        assert (folder / block_file_name(k)).is_file()
    assert report["n_blocks"] == 2
    assert report["n_samples"] == sum(len(t) for t in again.telemetry)
    assert report["seed"] == VirtualParticipantConfig().seed
    assert json.loads((folder / REPORT).read_text()) == report


def test_truth_blocks_carry_the_parameters_and_ratings_of_blocks_csv(acquired):
    root, _ = acquired
    folder = root / "a" / "VP01"
    blocks = pd.read_csv(folder / "blocks.csv")
    truth = pd.read_csv(folder / "truth" / "blocks.csv")
    cols = ["block", *TUNED_PARAMETERS, "comfort", "assistance"]
    pd.testing.assert_frame_equal(truth[cols], blocks[cols], check_dtype=False)
    cycles = load_truth_cycles(folder)
    assert cycles["block"].value_counts().sort_index().tolist() == [6, 6]
    latent = json.loads((folder / "truth" / "latent.json").read_text())
    assert latent["protocol"]["n_blocks"] == 2


def _files(folder):
    return {
        p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()
    }


def test_same_seed_gives_byte_identical_files_and_another_seed_different(acquired):
    root, _ = acquired
    a, b, c = (_files(root / x / "VP01") for x in "abc")
    assert sorted(a) == sorted(b) and len(a) >= 8
    assert a == b
    assert sorted(a) == sorted(c)
    differing = [name for name in a if a[name] != c[name]]
    assert {block_file_name(0), "blocks.csv", "truth/cycles.csv"} <= set(differing)


def test_zero_corruption_gives_no_corrupted_cycles_and_an_old_folder_is_replaced(tmp_path):
    stale = tmp_path / "VP01" / "block_099.csv"
    stale.parent.mkdir(parents=True)
    stale.write_text("old\n")
    cfg = virtual_config(n_blocks=2, cycles_per_block=6, rated_cycles=3, corruption_scale=0.0)
    raw, report = acquire_virtual(cfg, tmp_path, progress=False)
    assert not stale.exists()
    assert len(raw.telemetry) == 2
    assert report["corrupted_cycles"] == {"none": 12}
    assert not any(np.isnan(t["ankle_angle_deg"].to_numpy(float)).any() for t in raw.telemetry)
