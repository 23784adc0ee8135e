"""Session-level properties of the virtual participant."""

import hashlib

import numpy as np
import pandas as pd

from elsa_hitl.device import TABLE_5_2, TUNED_PARAMETERS
from elsa_hitl.rawdata import read_raw
from elsa_hitl.sim.checks import calibration_checks, gait_summary
from elsa_hitl.sim.recording import acquire_virtual, virtual_config


def _digest(folder):
    h = hashlib.sha256()
    for path in sorted(folder.rglob("*")):
        if path.is_file():
            h.update(path.relative_to(folder).as_posix().encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def test_same_seed_byte_identical_files(tmp_path):
    cfg = virtual_config(n_blocks=3, cycles_per_block=8, rated_cycles=4)
    acquire_virtual(cfg, tmp_path / "a", progress=False)
    acquire_virtual(cfg, tmp_path / "b", progress=False)
    assert _digest(tmp_path / "a" / "VP01") == _digest(tmp_path / "b" / "VP01")
    other = virtual_config(n_blocks=3, cycles_per_block=8, rated_cycles=4, seed=7)
    acquire_virtual(other, tmp_path / "c", progress=False)
    assert _digest(tmp_path / "a" / "VP01") != _digest(tmp_path / "c" / "VP01")


def test_contract_round_trip(tmp_path, small_session):
    raw, report = acquire_virtual(
        virtual_config(n_blocks=14, cycles_per_block=30, rated_cycles=10), tmp_path, progress=False
    )
    assert len(raw.telemetry) == 14 == report["n_blocks"]
    assert np.allclose(raw.sample_rate_hz, 500.0)
    pd.testing.assert_frame_equal(
        raw.blocks[list(TUNED_PARAMETERS)].reset_index(drop=True),
        small_session.blocks[list(TUNED_PARAMETERS)].reset_index(drop=True),
        check_dtype=False,
    )
    again = read_raw(raw.folder)
    assert [len(t) for t in again.telemetry] == [len(t) for t in raw.telemetry]


def test_parameters_and_ratings_in_range(small_session):
    b = small_session.blocks
    assert not TABLE_5_2.violations(b[list(TUNED_PARAMETERS)].to_numpy()).any()
    for name in ("comfort", "assistance"):
        r = b[name].to_numpy()
        assert r.dtype.kind == "i" and r.min() >= 0 and r.max() <= 10


def test_physical_plausibility_of_telemetry(small_session):
    for table in small_session.telemetry:
        t = table["t_s"].to_numpy()
        assert np.allclose(np.diff(t), 0.002)
        ang = table["ankle_angle_deg"].dropna()
        assert -25 < ang.min() and ang.max() < 25
        assert table["ankle_torque_nm"].max() < 72.0 + 1.6 * 25 + 5  # stall + spring + noise
    cycles = small_session.truth_cycles
    clean = cycles[cycles["corruption"] == "none"]
    stance = (clean["t_toe_off"] - clean["t_hs"]) / clean["stride_s"]
    assert clean["stride_s"].between(1.5, 2.1).mean() > 0.99
    assert stance.between(0.60, 0.70).mean() > 0.99


def test_corruptions_are_labelled_and_visible(default_session):
    cycles = default_session.truth_cycles
    counts = cycles["corruption"].value_counts()
    assert {"missed_hs", "double_hs", "dropout"} <= set(counts.index)
    assert 0.90 <= counts["none"] / len(cycles) <= 0.97
    # every dropout shows up as empty samples inside its cycle; a missed heel strike leaves
    # the state channel in swing for the whole stance
    tele = default_session.telemetry
    for _, c in cycles[cycles["corruption"] != "none"].iterrows():
        tab = tele[int(c["block"])]
        inside = (tab["t_s"] >= c["t_hs"]) & (tab["t_s"] < c["t_hs"] + c["stride_s"])
        fsm = tab.loc[inside, "fsm_state"]
        if c["corruption"] == "dropout":
            assert tab.loc[inside, "ankle_angle_deg"].isna().any()
        elif c["corruption"] == "missed_hs":
            assert (fsm.dropna() == 0).all()
        else:  # double_hs: a spurious swing blip right after heel strike
            early = inside & (tab["t_s"] < c["t_hs"] + 0.2)
            assert (tab.loc[early, "fsm_state"] == 0).any()


def test_effect_directions_across_blocks(default_session):
    c = default_session.truth_cycles
    ok = c[(c["corruption"] == "none") & c["delay_s"].notna()]
    per = (
        ok.groupby("block").mean(numeric_only=True).join(default_session.blocks.set_index("block"))
    )

    def r(a, b):
        return np.corrcoef(per[a], per[b])[0, 1]

    assert r("d_plant", "drop_deg") > 0.8  # more damping, smaller (less negative) drop
    assert r("theta_trig", "delay_s") > 0.9
    assert r("tau_lim", "peak_torque_nm") > 0.95
    assert r("tau_lim", "energy_j_per_kg") > 0.9
    assert r("tau_lim", "peak_pf_velocity_dps") > 0.7


def test_default_participant_meets_design_targets(tmp_path, default_session):
    from elsa_hitl.rawdata import write_raw
    from elsa_hitl.sim.recording import write_truth

    folder = tmp_path / "VP01"
    write_raw(
        folder, default_session.participant, default_session.blocks, default_session.telemetry
    )
    write_truth(folder / "truth", default_session)
    raw = read_raw(folder)
    checks = calibration_checks(
        gait_summary(raw), default_session.truth_cycles, default_session.truth_blocks, 75.0
    )
    from elsa_hitl.figures.acquire import normalised_cycles
    from elsa_hitl.healthy import bundled_prosthesis_profiles
    from elsa_hitl.sim.checks import prosthesis_shape_checks

    cycles = normalised_cycles(raw)
    tau = raw.blocks["tau_lim"].to_numpy()[cycles["block"]]
    checks += prosthesis_shape_checks(cycles, tau, bundled_prosthesis_profiles())
    failed = [(c.name, c.value) for c in checks if not c.ok]
    assert not failed


def test_ratings_follow_latent_preference(default_session):
    tb = default_session.truth_blocks
    for name in ("comfort", "assistance"):
        resid = tb[name] - tb[f"{name}_noise_free"]
        assert np.corrcoef(tb[name], tb[f"{name}_noise_free"])[0, 1] > 0.7
        assert 0.3 < resid.std() < 1.5  # rating noise and carry-over of about a point
