"""Stage extract_features on the default participant: validity, effects, block summary."""

import numpy as np
import pandas as pd
import pytest

from elsa_hitl.gait.extract import (
    REASONS,
    ExtractSettings,
    ReliabilitySettings,
    extract_participant,
)
from elsa_hitl.gait.features import FEATURES


def test_default_participant_mostly_valid(default_extracted):
    _, cycles, _ = default_extracted
    assert 0.85 <= cycles["valid"].mean() <= 0.97
    assert set(cycles["reject_reason"]) <= {"", *REASONS}
    assert (cycles["valid"] == (cycles["reject_reason"] == "")).all()
    assert cycles.loc[cycles["valid"], list(FEATURES)].notna().all().all()


def test_feature_parameter_relations_visible(default_extracted):
    _, _, blocks = default_extracted

    def r(p, f):
        return np.corrcoef(blocks[p], blocks[f"{f}_mean"])[0, 1]

    assert r("d_plant", "f1") > 0.8
    assert r("theta_trig", "f2") > 0.9
    assert r("tau_lim", "f5") > 0.95
    assert r("tau_lim", "f6") > 0.8


def test_block_summary_counts_add_up(default_extracted):
    _, cycles, blocks = default_extracted
    assert blocks["n_cycles"].sum() == len(cycles)
    per_reason = blocks[[f"n_{r}" for r in REASONS]].sum(axis=1)
    assert (blocks["n_valid"] + per_reason == blocks["n_cycles"]).all()
    b0 = cycles[(cycles["block"] == 0) & cycles["valid"]]
    assert blocks.loc[0, "f5_mean"] == pytest.approx(b0["f5"].mean())


def test_outlier_and_reconstruction_failure_are_caught(default_extracted):
    raw, cycles, _ = default_extracted
    table = raw.telemetry[3].copy()
    c = cycles[(cycles["block"] == 3) & cycles["valid"]]
    boosted, flat = c.iloc[5], c.iloc[10]
    t = table["t_s"]
    win = (t >= boosted["t_po_start"]) & (t <= boosted["t_po_end"])
    table.loc[win, "ankle_torque_nm"] *= 1.6  # a push-off far stronger than its block
    win_f = (t >= flat["t_po_start"] + 0.1) & (t <= flat["t_po_start"] + 0.2)
    table.loc[win_f, "ankle_torque_nm"] = 300.0  # torque reconstruction beyond the physical range
    raw_b = type(raw)(
        raw.folder,
        raw.participant,
        raw.blocks.iloc[3:4],
        [table],
        raw.sample_rate_hz[3:4],
        raw.nan_runs[3:4],
    )
    out = extract_participant(raw_b, ExtractSettings(), progress=False).set_index("cycle")
    assert out.loc[int(boosted["cycle"]), "reject_reason"] == "outlier"
    assert out.loc[int(flat["cycle"]), "reject_reason"] == "reconstruction_failure"


def _one_block(raw, table, k=3):
    return type(raw)(
        raw.folder,
        raw.participant,
        raw.blocks.iloc[k : k + 1],
        [table],
        raw.sample_rate_hz[k : k + 1],
        raw.nan_runs[k : k + 1],
    )


def test_block_with_flat_torque_keeps_its_cycles_as_rejected(default_extracted):
    raw, cycles, _ = default_extracted
    table = raw.telemetry[3].assign(ankle_torque_nm=0.0)
    out = extract_participant(_one_block(raw, table), ExtractSettings(), progress=False)
    n_before = int((cycles["block"] == 3).sum())
    assert abs(len(out) - n_before) <= 2  # segmented by the state channel alone
    assert not out["valid"].any()
    assert set(out["reject_reason"]) <= {"no_loading", "dropout"}  # a dropout still ranks first
    assert (out["reject_reason"] == "no_loading").mean() > 0.8
    assert (out["hs_source"] == "state").all()


def test_block_with_no_loading_and_no_state_keeps_one_row(default_extracted):
    raw, _, _ = default_extracted
    table = raw.telemetry[3].assign(ankle_torque_nm=0.0, fsm_state=0)
    out = extract_participant(_one_block(raw, table), ExtractSettings(), progress=False)
    assert len(out) == 1
    row = out.iloc[0]
    assert row["block"] == 3 and row["reject_reason"] == "no_loading" and not row["valid"]
    assert np.isnan(row["t_hs"]) and np.isnan(row["f1"])


def test_loaded_block_without_a_complete_cycle_keeps_one_row(default_extracted):
    raw, _, _ = default_extracted
    table = raw.telemetry[3].iloc[:400].reset_index(drop=True)  # 0.8 s, less than a stride
    out = extract_participant(_one_block(raw, table), ExtractSettings(), progress=False)
    assert out["reject_reason"].tolist() == ["no_cycles"]


# --- the vectorised block extraction equals its per-cycle definition, bit for bit -------------
# References below are the per-cycle / DataFrame code the block-wise extraction replaced.


def _reference_lowpass(x, fs, cutoff, order):
    from scipy.signal import butter, sosfiltfilt

    sos = butter(order, cutoff, btype="low", fs=fs, output="sos")
    out = np.full_like(x, np.nan, dtype=float)
    finite = np.isfinite(x)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], finite.astype(np.int8), [0]])))
    pad = 3 * (2 * sos.shape[0] + 1)
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        seg = x[start:stop]
        out[start:stop] = sosfiltfilt(sos, seg) if seg.size > pad else seg
    return out


def _reference_reason(s, hs, c, e, settings):
    a, b = int(hs.index[c]), int(hs.index[c + 1])
    if s.empty[max(a - 3, 0) : b].any():
        return "dropout"
    if not hs.stance:
        return "no_loading"
    if hs.source[c] == "signal" and hs.state_trusted and not np.isin(s.fsm[a:b], (1, 2, 3)).any():
        return "missed_heel_strike"
    if ((hs.spurious > a) & (hs.spurious < b)).any():
        return "double_heel_strike"
    if min(e.mpa, e.po_start, e.po_end) < 0:
        return "missing_events"
    if not (a < e.mpa < e.po_start < e.po_end <= b):
        return "events_out_of_order"
    win = s.torque[e.po_start : e.po_end + 1] * np.deg2rad(-s.vel[e.po_start : e.po_end + 1])
    if (
        win.max() <= 0
        or np.nanstd(s.torque[a : e.toe_off]) < settings.min_torque_sd_nm
        or np.nanmax(np.abs(s.torque[a:b])) > settings.max_abs_torque_nm
    ):
        return "reconstruction_failure"
    return ""


def _reference_screen(cycles, settings):
    out = cycles.copy()
    lo, hi = settings.stride_abs_s
    upgradable = ["", "missing_events", "events_out_of_order", "reconstruction_failure"]
    for _, idx in out.groupby("block").groups.items():
        block = out.loc[idx]
        ok = block["reject_reason"].isin(upgradable)
        pool = block.loc[ok, "stride_s"] if ok.any() else block["stride_s"]
        med = float(pool.median())
        bad = (
            (np.abs(block["stride_s"] - med) > settings.stride_rel_tol * med)
            | (block["stride_s"] < lo)
            | (block["stride_s"] > hi)
        )
        out.loc[block.index[bad & ok], "reject_reason"] = "implausible_stride"
    for _, idx in out.groupby("block").groups.items():
        block = out.loc[idx]
        passing = block[block["reject_reason"] == ""]
        if len(passing) < settings.min_cycles_for_outliers:
            continue
        x = passing[list(FEATURES)]
        centre = x.median()
        mad = 1.4826 * (x - centre).abs().median()
        z = (x - centre).abs() / mad.replace(0.0, np.nan)
        out.loc[passing.index[(z > settings.outlier_z).any(axis=1)], "reject_reason"] = "outlier"
    return out["reject_reason"].tolist()


@pytest.fixture(scope="module")
def block_tables(default_extracted):
    """Blocks of the default participant (with its dropouts, double and missed heel strikes)
    and edited copies: a flat torque, no state channel, a torque beyond the physical range."""
    raw, _, _ = default_extracted
    tables = list(raw.telemetry[:6])
    t3 = raw.telemetry[3]
    tables.append(t3.assign(ankle_torque_nm=0.0))
    tables.append(t3.assign(fsm_state=pd.array([pd.NA] * len(t3), dtype="Int8")))
    spiked = t3.copy()
    spiked.loc[spiked.index[5000:5040], "ankle_torque_nm"] = 300.0
    tables.append(spiked)
    return tables


def test_lowpass_equals_scipy_sosfiltfilt_per_run(block_tables):
    from elsa_hitl.gait.events import lowpass, lowpass_rows

    rng = np.random.default_rng(5)
    x = np.cumsum(rng.normal(size=(3, 4000)), axis=1)
    x[:, 1000:1010] = np.nan  # shared gap: the rows are filtered together
    x[:, 3990:] = np.nan  # a run too short to filter
    x[:, 2086:2100] = np.nan
    x[:, 2114:2120] = np.nan  # 14 samples: longer than an odd order's edge, not its padding
    y = x.copy()
    y[1, 2000:2003] = np.nan  # rows with different gaps are filtered one by one
    for rows in (x, y):
        for order in (3, 4):  # odd order: a first-order section (fewer taps in the padding)
            out = lowpass_rows(rows, 500.0, 12.0, order)
            for k in range(rows.shape[0]):
                ref = _reference_lowpass(rows[k], 500.0, 12.0, order)
                np.testing.assert_array_equal(out[k], ref)
                np.testing.assert_array_equal(lowpass(rows[k], 500.0, 12.0, order), ref)
        # a cut-off per row: each row as filtered alone at its own
        mixed = lowpass_rows(rows, 500.0, [12.0, 20.0, 5.0], 4)
        for k, cut in enumerate((12.0, 20.0, 5.0)):
            np.testing.assert_array_equal(mixed[k], _reference_lowpass(rows[k], 500.0, cut, 4))
    angle = block_tables[0]["ankle_angle_deg"].to_numpy(float)
    np.testing.assert_array_equal(
        lowpass(angle, 500.0, 20.0, 4), _reference_lowpass(angle, 500.0, 20.0, 4)
    )


def test_block_events_features_and_reasons_equal_per_cycle_definitions(block_tables):
    from elsa_hitl.gait import extract
    from elsa_hitl.gait.events import EventSignals, block_events, cycle_events, heel_strikes
    from elsa_hitl.gait.features import block_features, cycle_features

    settings = ExtractSettings()
    n_cycles, reasons_seen = 0, set()
    for table in block_tables:
        s = extract._block_signals(extract.BlockChannels.of(table), settings.events)
        hs = heel_strikes(s.t, s.fsm, s.torque, settings.events)
        with_fs = heel_strikes(s.t, s.fsm, s.torque, settings.events, s.fs)
        np.testing.assert_array_equal(with_fs.index, hs.index)
        assert with_fs.stance == hs.stance
        sig = EventSignals.of(s.angle_f1, s.torque, s.vel, s.fsm)
        ev = block_events(hs.index, sig, hs.stance, hs.state_trusted)
        reasons = extract._reject_reasons(s, sig, hs, ev, settings.reliability)
        found = []
        for c in range(hs.index.size - 1):
            a, b = int(hs.index[c]), int(hs.index[c + 1])
            e = cycle_events(a, b, s.angle_f1, s.torque, s.vel, s.fsm, hs.stance, hs.state_trusted)
            assert ev.cycle(c) == e
            assert reasons[c] == _reference_reason(s, hs, c, e, settings.reliability)
            reasons_seen.add(str(reasons[c]))
            if min(e.mpa, e.po_start, e.po_end) >= 0:
                found.append(c)
                ref = cycle_features(
                    s.t, s.angle_f1, s.vel, s.torque, a, e.mpa, e.po_start, e.po_end
                )
                got = block_features(
                    s.t,
                    s.angle_f1,
                    s.vel,
                    s.torque,
                    *(np.array([x]) for x in (a, e.mpa, e.po_start, e.po_end)),
                )[:, 0]
                np.testing.assert_array_equal(got, [ref[f] for f in FEATURES])
            n_cycles += 1
        idx = np.array(found, dtype=np.int64)
        many = block_features(
            s.t,
            s.angle_f1,
            s.vel,
            s.torque,
            ev.hs[idx],
            ev.mpa[idx],
            ev.po_start[idx],
            ev.po_end[idx],
        )
        for j, c in enumerate(found):
            ref = cycle_features(
                s.t,
                s.angle_f1,
                s.vel,
                s.torque,
                int(ev.hs[c]),
                int(ev.mpa[c]),
                int(ev.po_start[c]),
                int(ev.po_end[c]),
            )
            np.testing.assert_array_equal(many[:, j], [ref[f] for f in FEATURES])
    assert n_cycles > 400
    assert {"", "dropout", "no_loading", "reconstruction_failure"} <= reasons_seen


def test_screen_equals_the_dataframe_screen(block_tables):
    from elsa_hitl.gait import extract

    settings = ExtractSettings()
    rows = [
        extract._block_cycles(extract.BlockChannels.of(t), k % 4, settings)
        for k, t in enumerate(block_tables)
    ]
    frame = pd.DataFrame(
        {
            "block": np.concatenate([r.block for r in rows]),
            "stride_s": np.concatenate([r.stride for r in rows]),
            "reject_reason": [x for r in rows for x in r.reason],
            **dict(zip(FEATURES, np.concatenate([r.features for r in rows], axis=1), strict=True)),
        }
    )
    # blocks share ids (k % 4): the screen pools them as the groupby does
    for rel in (settings.reliability, ReliabilitySettings(outlier_z=1.0)):
        got = extract._screen(
            frame["block"].to_numpy(),
            frame["stride_s"].to_numpy(),
            frame[list(FEATURES)].to_numpy().T.copy(),
            frame["reject_reason"].tolist(),
            rel,
        )
        assert got == _reference_screen(frame, rel)
    assert {"outlier", "implausible_stride"} & set(got)


def test_nanmedian_rows_equals_numpy_nanmedian():
    import warnings

    from elsa_hitl.gait.extract import _nanmedian_rows

    rng = np.random.default_rng(11)
    for _ in range(400):
        k, m = int(rng.integers(1, 8)), int(rng.integers(1, 200))  # both of numpy's paths
        x = rng.normal(size=(k, m)) * 10 ** rng.uniform(-3, 3)
        if rng.random() < 0.5:
            x = np.round(x, 1)  # ties in the middle
        x[rng.random((k, m)) < rng.uniform(0, 0.6)] = np.nan
        if rng.random() < 0.2:
            x[0] = np.nan  # an all-NaN row: NaN
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            np.testing.assert_array_equal(_nanmedian_rows(x), np.nanmedian(x, axis=1))
    np.testing.assert_array_equal(_nanmedian_rows(np.array([[3.0, 1.0, 2.0, 10.0]])), [2.5])


def test_std_equals_nanstd():
    from elsa_hitl.gait.extract import _std

    rng = np.random.default_rng(2)
    with pytest.warns(RuntimeWarning):  # as np.nanstd warns of an empty window
        assert np.isnan(_std(np.zeros(0)))
    for n in (1, 2, 7, 8, 9, 127, 128, 129, 1000, 3001):
        x = rng.normal(5.0, 3.0, n)
        assert _std(x) == float(np.nanstd(x))
        if n > 2:
            x[n // 2] = np.nan
            assert _std(x) == float(np.nanstd(x))
