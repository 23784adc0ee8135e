"""Segmentation and events against the simulator's ground truth, and signal processing."""

import numpy as np
import pandas as pd
import pytest

from elsa_hitl.gait.events import lowpass
from elsa_hitl.gait.extract import ExtractSettings, extract_participant
from elsa_hitl.rawdata import read_raw, write_raw
from elsa_hitl.sim.participant import simulate_session
from elsa_hitl.sim.recording import virtual_config, write_truth

# stated tolerances of the event detection (noise, 500 Hz sampling, zero-phase filtering)
TOL = {"t_hs": 0.005, "t_mpa": 0.02, "t_po_start": 0.005, "t_po_end": 0.07}


@pytest.fixture(scope="module")
def extracted(tmp_path_factory):
    cfg = virtual_config(
        n_blocks=10, cycles_per_block=40, rated_cycles=10, corruption_scale=4.0, seed=11
    )
    session = simulate_session(cfg, progress=False)
    folder = tmp_path_factory.mktemp("raw") / "VP01"
    write_raw(folder, session.participant, session.blocks, session.telemetry)
    write_truth(folder / "truth", session)
    raw = read_raw(folder)
    cycles = extract_participant(raw, ExtractSettings(), progress=False)
    return raw, session, cycles


def match(truth, cycles, tol=0.05):
    left = truth.sort_values("t_hs")
    right = cycles.sort_values("t_hs").rename(
        columns=lambda c: f"x_{c}" if c not in ("block",) else c
    )
    right["t_hs"] = right["x_t_hs"]
    return pd.merge_asof(left, right, on="t_hs", by="block", direction="nearest", tolerance=tol)


def test_events_recovered_within_tolerance(extracted):
    _, session, cycles = extracted
    m = match(session.truth_cycles, cycles)
    clean = m[(m["corruption"] == "none") & m["x_valid"].eq(True)]
    assert len(clean) > 0.8 * (session.truth_cycles["corruption"] == "none").sum()
    for key, tol in TOL.items():
        err = (clean[f"x_{key}"] - clean[key]).abs()
        assert err.quantile(0.95) <= tol, f"{key}: p95 error {err.quantile(0.95):.4f} s"
    assert (clean["x_f1"] - clean["drop_deg"]).abs().median() < 0.2  # f1 vs the noise-free drop


def test_each_corruption_rejected_with_its_reason(extracted):
    _, session, cycles = extracted
    m = match(session.truth_cycles, cycles)
    expected = {
        "missed_hs": "missed_heel_strike",
        "double_hs": "double_heel_strike",
        "dropout": "dropout",
    }
    for kind, reason in expected.items():
        rows = m[m["corruption"] == kind]
        assert len(rows) >= 5
        found = rows["x_reject_reason"].dropna()
        # a dropout that swallows the heel strike moves it: its cycle may be unmatched, never valid
        assert (found == reason).mean() >= (0.8 if kind == "dropout" else 1.0), (
            kind,
            found.value_counts(),
        )
    assert not m.loc[m["corruption"] != "none", "x_valid"].fillna(False).astype(bool).any()


def test_faulty_state_channel_still_segments(extracted):
    raw, session, _ = extracted
    broken = [t.assign(fsm_state=pd.array([0] * len(t), dtype="Int8")) for t in raw.telemetry[:3]]
    raw_b = type(raw)(
        raw.folder,
        raw.participant,
        raw.blocks.iloc[:3],
        broken,
        raw.sample_rate_hz[:3],
        raw.nan_runs[:3],
    )
    cycles = extract_participant(raw_b, ExtractSettings(), progress=False)
    assert (cycles["hs_source"] == "signal").all()
    assert (cycles["po_start_source"] != "state").all()
    truth = session.truth_cycles[session.truth_cycles["block"] < 3]
    m = match(truth, cycles, tol=0.05)
    clean = m[m["corruption"] == "none"]
    assert clean["x_t_hs"].notna().mean() > 0.95
    assert (clean["x_t_hs"] - clean["t_hs"]).abs().quantile(0.95) < 0.03
    assert cycles["valid"].mean() > 0.7


def test_lowpass_keeps_gaps_and_removes_noise():
    fs = 500.0
    t = np.arange(0, 4, 1 / fs)
    clean = np.sin(2 * np.pi * 1.5 * t)
    noisy = clean + np.random.default_rng(0).normal(0, 0.2, t.size)
    noisy[800:850] = np.nan
    out = lowpass(noisy, fs, 12.0, 4)
    assert np.isnan(out[800:850]).all() and np.isfinite(out[:800]).all()
    ok = np.isfinite(out)
    assert np.std(out[ok] - clean[ok]) < 0.25 * np.std(noisy[ok] - clean[ok])
    # zero phase: no lag against the clean signal
    lag = (
        np.argmax(
            np.correlate(out[:800] - out[:800].mean(), clean[:800] - clean[:800].mean(), "full")
        )
        - 799
    )
    assert lag == 0


def _reference_loaded_periods(t, torque_f, settings):
    """loaded_periods written out one period at a time (bisect over Python lists)."""
    import bisect

    from elsa_hitl.gait.events import _runs, sample_rate

    fs = sample_rate(t)
    loaded = np.abs(np.nan_to_num(torque_f, nan=0.0)) > settings.load_threshold_nm
    finite = np.isfinite(torque_f)
    empty_at = np.flatnonzero(~finite).tolist()
    merged = []
    for start, stop in _runs(loaded):
        if (
            merged
            and start - merged[-1][1] <= int(settings.bridge_s * fs)
            and bisect.bisect_left(empty_at, merged[-1][1]) == bisect.bisect_left(empty_at, start)
        ):
            merged[-1][1] = stop
        else:
            merged.append([start, stop])
    min_len = int(settings.min_stance_s * fs)
    halt = np.flatnonzero(~(finite & (np.abs(torque_f) > 0.5 * settings.load_threshold_nm)))
    out = []
    for start, stop in merged:
        if stop - start < min_len and not (start == 0 or start >= len(t) - min_len):
            continue
        k = bisect.bisect_left(halt.tolist(), start)
        out.append((int(halt[k - 1]) + 1 if k > 0 else 0, stop))
    return out


def test_loaded_periods_equal_the_period_by_period_definition(extracted):
    from elsa_hitl.gait.events import EventSettings, loaded_periods

    raw, _, _ = extracted
    settings = EventSettings()
    tables = list(raw.telemetry)  # dropouts, missed and double heel strikes
    t = tables[0]["t_s"].to_numpy(float)
    loud = np.full(t.size, 5.0)  # loaded from the first sample: onset 0, no quiet sample
    loud[4000:4600] = 0.0  # one swing
    edited = [loud, np.full(t.size, np.nan), np.zeros(t.size)]
    n_periods = 0
    signals = [(x["t_s"].to_numpy(float), x["ankle_torque_nm"].to_numpy(float)) for x in tables]
    for tt, torque in signals + [(t, x) for x in edited]:
        got = loaded_periods(tt, torque, settings)
        assert got == _reference_loaded_periods(tt, torque, settings)
        n_periods += len(got)
    assert loaded_periods(t, loud, settings)[0][0] == 0
    assert loaded_periods(t, edited[1], settings) == []
    assert n_periods > 300
