"""Segmentation, events and f1 on ELSA-format blocks built from the real Moreira 2021 strides.

Skips when ../shared/data is absent (a user's machine). Stated tolerances: heel strikes
within one sample (2 ms at 500 Hz; the state channel is built from the true phases), t_MPA
within 10 ms, f1 within 0.25 deg of the unfiltered curve (mean bias below 0.1 deg).
"""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from elsa_hitl.gait.events import EventSettings
from elsa_hitl.gait.extract import ExtractSettings, ReliabilitySettings, extract_participant
from elsa_hitl.healthy import load_moreira_csv_export
from elsa_hitl.rawdata import ParticipantInfo, RawSession
from tests.conftest import shared_path
from tests.gait.realgait import FS, RealBlock, build_real_block

# the within-block outlier screen is a feature statistic, not segmentation: on these six
# real strides f6 ranges 0.22-0.38 J/kg with four strides within 0.02, so a MAD z-score flags
# healthy strides (reported in docs/decisions.md); it is switched off to test segmentation
NO_OUTLIERS = ReliabilitySettings(min_cycles_for_outliers=10**6)


@pytest.fixture(scope="module")
def block() -> RealBlock:
    strides = load_moreira_csv_export(shared_path("moreira2021_P1_1kmh"))
    return build_real_block(strides)


def extract(block: RealBlock, settings: ExtractSettings) -> pd.DataFrame:
    participant = ParticipantInfo(id="MOREIRA_P1", mass_kg=66.2, side="right", speed_kmh=1.0)
    blocks = pd.DataFrame(
        {
            "block": [0],
            "d_plant": [0.1],
            "theta_trig": [5.0],
            "tau_lim": [40.0],
            "comfort": pd.array([5], dtype="Int64"),
            "assistance": pd.array([5], dtype="Int64"),
        }
    )
    raw = RawSession(Path("."), participant, blocks, [block.table], [FS], [0])
    return extract_participant(raw, settings, progress=False)


def matched(block: RealBlock, cycles: pd.DataFrame) -> pd.DataFrame:
    truth = pd.DataFrame(
        {"t_true": block.hs_s[:-1], "mpa_true": block.mpa_s, "f1_true": block.f1_deg}
    )
    return pd.merge_asof(
        truth,
        cycles.sort_values("t_hs"),
        left_on="t_true",
        right_on="t_hs",
        direction="nearest",
        tolerance=0.05,
    )


def test_block_holds_soft_heel_strikes(block):
    """The built block carries the case: a stride with < 2 N m for >= 100 ms after contact."""
    tau = block.table["ankle_torque_nm"].to_numpy(float)
    quiet_ms = []
    for t_hs in block.hs_s[:-1]:
        i = round(t_hs * FS)
        loaded = np.flatnonzero(np.abs(tau[i : i + round(0.3 * FS)]) > 2.0)
        quiet_ms.append(1000 * loaded[0] / FS)
    assert len(block.hs_s) - 1 >= 30
    assert max(quiet_ms) >= 100.0


def test_real_gait_segments_with_correct_events(block):
    cycles = extract(block, ExtractSettings(reliability=NO_OUTLIERS))
    m = matched(block, cycles)
    assert m["t_hs"].notna().all()  # every real heel strike opens a cycle
    assert len(cycles) == len(m)  # and no extra cycle
    assert cycles["valid"].mean() >= 0.95, cycles["reject_reason"].value_counts()
    assert (m["t_hs"] - m["t_true"]).abs().max() <= 1.0 / FS + 1e-9
    assert (m["t_mpa"] - m["mpa_true"]).abs().max() <= 0.010
    assert (cycles["hs_source"] == "both").all()  # state channel confirmed by the loading


def test_default_settings_reject_real_gait_only_as_feature_outliers(block):
    cycles = extract(block, ExtractSettings())
    assert set(cycles["reject_reason"]) <= {"", "outlier"}


def test_coincidence_rule_alone_loses_soft_heel_strikes(block):
    """The former rule (loading within match_tol_s on either side) loses these strides."""
    old = ExtractSettings(
        events=replace(EventSettings(), hs_confirm_s=EventSettings().match_tol_s),
        reliability=NO_OUTLIERS,
    )
    cycles = extract(block, old)
    assert cycles["valid"].mean() < 0.9
    assert {"double_heel_strike", "events_out_of_order"} & set(cycles["reject_reason"])


def test_f1_bias_against_the_unfiltered_curve(block):
    cycles = extract(block, ExtractSettings(reliability=NO_OUTLIERS))
    m = matched(block, cycles)
    bias = m["f1"] - m["f1_true"]
    assert bias.abs().max() <= 0.25, bias.describe()
    assert abs(bias.mean()) <= 0.1
