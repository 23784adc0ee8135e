"""Calibration checks of the virtual participant (sim/checks.py)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from elsa_hitl.device import fsm_heel_strikes
from elsa_hitl.rawdata import ParticipantInfo, RawSession
from elsa_hitl.sim.checks import (
    HEALTHY_PEAK_TORQUE_NM_PER_KG,
    Check,
    calibration_checks,
    checks_table,
    gait_summary,
    prosthesis_shape_checks,
)

RATE = 100.0


def _session(telemetry: list[pd.DataFrame]) -> RawSession:
    info = ParticipantInfo(id="T1", mass_kg=75.0, side="right", speed_kmh=1.0)
    return RawSession(Path("."), info, pd.DataFrame(), telemetry, [RATE] * len(telemetry))


def _block(amplitudes, peaks, stance=65, stride=100):
    """Cycles of `stride` samples at 100 Hz: a heel strike, `stance` samples in states 1-3,
    swing; angle a*sin over the cycle, torque a triangle to `peak` at mid-stance. A leading
    swing sample and a closing heel strike make every cycle visible."""
    fsm, ang, tau = [0.0], [0.0], [0.0]
    for a, p in zip(amplitudes, peaks, strict=True):
        third = stance // 3
        fsm += [1.0] * third + [2.0] * third + [3.0] * (stance - 2 * third)
        fsm += [0.0] * (stride - stance)
        ang += list(a * np.sin(2 * np.pi * np.arange(stride) / stride))
        tri = np.interp(np.arange(stride), [0, stance / 2, stance, stride], [0, p, 0, 0])
        tau += list(tri)
    fsm += [1.0, 1.0]
    ang += [0.0, 0.0]
    tau += [0.0, 0.0]
    n = len(fsm)
    return pd.DataFrame(
        {
            "t_s": np.arange(n) / RATE,
            "ankle_angle_deg": np.array(ang),
            "ankle_torque_nm": np.array(tau),
            "fsm_state": pd.array(np.array(fsm, dtype=np.int8), dtype="Int8"),
        }
    )


def test_gait_summary_known_answers():
    raw = _session([_block([10, 12, 8], [40, 50, 45]), _block([5, 6], [30, 20], stance=60)])
    s = gait_summary(raw)
    assert list(s.columns) == ["block", "stride_s", "stance_frac", "rom_deg", "peak_torque_nm"]
    assert s["block"].tolist() == [0, 0, 0, 1, 1]
    assert np.allclose(s["stride_s"], 1.0)
    assert np.allclose(s["stance_frac"], [0.65, 0.65, 0.65, 0.60, 0.60])
    # range of a*sin over the 100 samples of a cycle: a (sin 25/100 turn) - a (sin 75/100)
    assert np.allclose(s["rom_deg"], [20, 24, 16, 10, 12])
    assert np.allclose(s["peak_torque_nm"], [40, 50, 45, 30, 20], atol=1.0)


def test_gait_summary_skips_a_cycle_with_a_dropout():
    table = _block([10, 12, 8], [40, 50, 45])
    table.loc[150, "ankle_torque_nm"] = np.nan  # inside the second cycle (samples 101-200)
    s = gait_summary(_session([table]))
    assert np.allclose(s["rom_deg"], [20, 16])


def test_gait_summary_of_a_simulated_session_matches_its_truth(small_session):
    raw = _session(small_session.telemetry)
    s = gait_summary(raw)
    truth = small_session.truth_cycles
    assert set(s["block"]) == set(range(len(small_session.telemetry)))
    per_block = s.groupby("block").size()
    assert (per_block <= truth.groupby("block").size()).all()
    assert per_block.sum() >= 0.8 * (truth["corruption"] == "none").sum()
    gaps = []
    for k, group in s.groupby("block"):
        true_strides = truth.loc[truth["block"] == k, "stride_s"].to_numpy()
        gaps += list(
            np.abs(group["stride_s"].to_numpy()[:, None] - true_strides[None, :]).min(axis=1)
        )
    # the strides are the true strides, to the sampling and the heel-strike detection jitter
    # (a few cycles next to a corrupted one are off by more)
    assert np.quantile(gaps, 0.95) < 0.003
    # heel strike to heel strike, re-derived from the state channel of block 0
    t = small_session.telemetry[0]["t_s"].to_numpy(float)
    fsm = small_session.telemetry[0]["fsm_state"].to_numpy(dtype=float, na_value=np.nan)
    strides = np.diff(fsm_heel_strikes(t, fsm))
    assert np.isin(np.round(s.loc[s["block"] == 0, "stride_s"], 9), np.round(strides, 9)).all()
    assert s["stance_frac"].between(0.4, 0.9).all()
    assert (s["rom_deg"] > 0).all() and (s["peak_torque_nm"] > 0).all()


@pytest.mark.parametrize(
    ("value", "ok"),
    [
        (1.5, True),
        (2.1, True),
        (1.8, True),
        (1.5 - 1e-9, False),
        (2.1 + 1e-9, False),
        (-3.0, False),
        (math.nan, False),
        (math.inf, False),
    ],
)
def test_check_passes_inside_and_at_the_bounds_only(value, ok):
    c = Check("stride time [s]", "1.5-2.1", value, 1.5, 2.1)
    assert c.ok is ok


def test_check_is_frozen():
    c = Check("x", "", 1.0, 0.0, 2.0)
    with pytest.raises(AttributeError):
        c.value = 3.0  # type: ignore[misc]


def test_checks_table_shape_and_columns():
    checks = [
        Check("a", "0-1", 0.12345, 0.0, 1.0),
        Check("b", "0-1", 1.5, 0.0, 1.0),
        Check("c", ">= 6", 6.0, 6.0, 10.0),
    ]
    table = checks_table(checks)
    assert table.shape == (3, 4)
    assert list(table.columns) == ["quantity", "target", "this run", "within"]
    assert table["quantity"].tolist() == ["a", "b", "c"]
    assert table["target"].tolist() == ["0-1", "0-1", ">= 6"]
    assert table["this run"].tolist() == ["0.123", "1.5", "6"]  # 3 significant digits
    assert table["within"].tolist() == ["yes", "NO", "yes"]
    assert checks_table([]).shape[0] == 0


def test_calibration_checks_equal_an_independent_computation(small_session):
    summary = gait_summary(_session(small_session.telemetry))
    truth, blocks = small_session.truth_cycles, small_session.truth_blocks
    checks = {c.name: c for c in calibration_checks(summary, truth, blocks, 75.0)}
    assert len(checks) == 13
    assert checks["stride time [s]"].value == pytest.approx(summary["stride_s"].mean())
    assert checks["stance [% of cycle]"].value == pytest.approx(100 * summary["stance_frac"].mean())
    assert checks["ankle range of motion [deg]"].value == pytest.approx(summary["rom_deg"].median())
    usable = ((truth["corruption"] == "none") & truth["delay_s"].notna()).mean()
    assert checks["cycles free of corruption, with a push-off"].value == pytest.approx(usable)
    c = blocks["comfort"].astype(float)
    assert checks["comfort ratings span [points]"].value == c.max() - c.min()
    ok = truth[(truth["corruption"] == "none") & truth["delay_s"].notna()]
    drops = ok.groupby("block")["drop_deg"].mean()
    assert checks["f1 deepest block mean [deg]"].value == pytest.approx(drops.min())
    assert checks["f1 shallowest block mean [deg]"].value == pytest.approx(drops.max())
    cv = ok.groupby("block")["stride_s"].agg(lambda x: x.std() / abs(x.mean()))
    assert checks["within-block CV of stride time"].value == pytest.approx(cv.median())
    # the torque check is a share of the healthy peak, 1.39 N m/kg x 75 kg
    per_block = (
        ok.groupby("block")["peak_torque_nm"]
        .mean()
        .to_frame()
        .join(blocks.set_index("block")["tau_lim"])
    )
    sel = (
        per_block[per_block["tau_lim"] >= 40] if (blocks["tau_lim"] >= 40).sum() >= 3 else per_block
    )
    slope, icpt = np.polyfit(sel["tau_lim"], sel["peak_torque_nm"], 1)
    share = (60 * slope + icpt) / (HEALTHY_PEAK_TORQUE_NM_PER_KG * 75.0)
    assert checks["peak push-off torque at tau_lim = 60, share of healthy"].value == (
        pytest.approx(share)
    )


# --- prosthesis shape: synthetic profiles with known landmarks ----------------------------


def _bump(x, centre, sigma=5.0, height=1.0):
    return height * np.exp(-((x - centre) ** 2) / (2 * sigma**2))


def _profiles(centres=(50, 52, 54)):
    pct = np.arange(100.0)
    return pd.DataFrame(
        {"percent": pct, **{f"quesada_{i + 1}": _bump(pct, c) for i, c in enumerate(centres)}}
    )


def _cycles(centres):
    pct = np.linspace(0, 100, 101)
    return {"percent": pct, "torque_per_kg": np.array([_bump(pct, c) for c in centres])}


def test_prosthesis_shape_checks_known_landmarks():
    # high tau_lim cycles peak at 53 %; a Gaussian of sd 5 falls below 5 % of its peak
    # 13 points after it (exp(-12^2/50) = 0.056, exp(-13^2/50) = 0.034); the low-tau cycles,
    # peaking at 20 %, must not count
    cycles = _cycles([53, 53, 20, 20])
    checks = prosthesis_shape_checks(cycles, np.array([60.0, 58.0, 20.0, 30.0]), _profiles())
    peak, end, corr = checks
    assert peak.value == 53.0 and (peak.low, peak.high) == (47.0, 57.0)
    assert peak.target == "47-57 (Quesada 2016: 50-54, +- 3)"  # the band tested, then the source's
    assert end.value == 66.0 and (end.low, end.high) == (60.0, 70.0)
    assert end.target == "60-70 (Quesada 2016: 63-67, +- 3)"
    assert 0.9 < corr.value <= 1.0
    assert all(c.ok for c in checks)


def test_prosthesis_shape_checks_fail_on_a_late_peak():
    cycles = _cycles([75, 75])
    peak, end, corr = prosthesis_shape_checks(cycles, np.array([60.0, 60.0]), _profiles())
    assert peak.value == 75.0 and not peak.ok
    assert end.value == 88.0 and not end.ok
    assert corr.value < 0.9 and not corr.ok


def test_prosthesis_shape_checks_fall_back_to_the_top_quintile_of_tau_lim():
    # no cycle at tau_lim >= 55: the cycles at or above the 80th percentile are used
    cycles = _cycles([20, 20, 20, 20, 52])
    peak, _, _ = prosthesis_shape_checks(
        cycles, np.array([10.0, 15.0, 20.0, 25.0, 50.0]), _profiles()
    )
    assert peak.value == 52.0 and peak.ok
