"""Stage extract_features on the default participant: validity, effects, block summary."""

import numpy as np
import pytest

from elsa_hitl.gait.extract import REASONS, ExtractSettings, extract_participant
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
