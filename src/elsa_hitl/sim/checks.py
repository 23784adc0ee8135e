"""Plausibility of a session: gait summary from telemetry and, for the virtual participant,
the calibration targets of design.md checked against its ground truth.

Healthy push-off references (Moreira et al. 2021, P1, 1 km/h, six strides; computed from the
files in ../shared/data as described in its README, re-derived by tests/test_healthy.py):
peak plantarflexion moment 1.39 N m/kg, push-off energy 0.29 J/kg.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from elsa_hitl.device import clean_cycles
from elsa_hitl.rawdata import RawSession

HEALTHY_PEAK_TORQUE_NM_PER_KG = 1.39
"""Healthy peak push-off moment at 1 km/h [N m/kg] (Moreira 2021 P1, mean of 6 strides)."""
HEALTHY_PUSH_OFF_ENERGY_J_PER_KG = 0.29
"""Healthy push-off energy at 1 km/h [J/kg] (Moreira 2021 P1, mean of 6 strides)."""


def gait_summary(raw: RawSession) -> pd.DataFrame:
    """Per clean cycle (state-channel segmentation): block, stride [s], stance share [-],
    range of motion [deg], peak torque [N m]."""
    rows = []
    for k, table in enumerate(raw.telemetry):
        t = table["t_s"].to_numpy(float)
        fsm = table["fsm_state"].to_numpy(dtype=float, na_value=np.nan)
        ang = table["ankle_angle_deg"].to_numpy(float)
        tau = table["ankle_torque_nm"].to_numpy(float)
        sig = np.column_stack([ang, tau, fsm])
        for a, b in clean_cycles(t, fsm, sig):
            rows.append(
                {
                    "block": k,
                    "stride_s": t[b] - t[a],
                    "stance_frac": float(np.mean(fsm[a:b] > 0)),
                    "rom_deg": float(ang[a:b].max() - ang[a:b].min()),
                    "peak_torque_nm": float(tau[a:b].max()),
                }
            )
    return pd.DataFrame(rows)


@dataclass(frozen=True)
class Check:
    """One plausibility target."""

    name: str
    target: str
    value: float
    low: float
    high: float

    @property
    def ok(self) -> bool:
        return bool(self.low <= self.value <= self.high)


def _at_60(blocks: pd.DataFrame, column: str) -> float:
    """Block-mean `column` predicted at tau_lim = 60 N m by a linear fit over tau_lim >= 40."""
    sel = blocks[blocks["tau_lim"] >= 40.0]
    if len(sel) < 3:
        sel = blocks
    slope, icpt = np.polyfit(sel["tau_lim"], sel[column], 1)
    return float(slope * 60.0 + icpt)


def calibration_checks(
    summary: pd.DataFrame,
    truth_cycles: pd.DataFrame,
    truth_blocks: pd.DataFrame,
    mass_kg: float,
) -> list[Check]:
    """The design.md plausibility targets of the virtual participant, from this run."""
    ok = truth_cycles[(truth_cycles["corruption"] == "none") & truth_cycles["delay_s"].notna()]
    per_block = (
        ok.groupby("block")
        .mean(numeric_only=True)
        .join(truth_blocks.set_index("block")[["d_plant", "theta_trig", "tau_lim"]])
    )
    groups = ok.groupby("block")[["stride_s", "peak_torque_nm", "energy_j_per_kg"]]
    cv = groups.std() / groups.mean().abs()
    usable = len(ok) / len(truth_cycles)
    torque60 = _at_60(per_block, "peak_torque_nm") / (HEALTHY_PEAK_TORQUE_NM_PER_KG * mass_kg)
    energy60 = _at_60(per_block, "energy_j_per_kg") / HEALTHY_PUSH_OFF_ENERGY_J_PER_KG
    c = truth_blocks["comfort"].astype(float)
    a = truth_blocks["assistance"].astype(float)
    return [
        Check("stride time [s]", "1.5-2.1", float(summary["stride_s"].mean()), 1.5, 2.1),
        Check("stance [% of cycle]", "60-70", 100 * float(summary["stance_frac"].mean()), 60, 70),
        Check("ankle range of motion [deg]", "15-35", float(summary["rom_deg"].median()), 15, 35),
        Check(
            "f1 deepest block mean [deg]",
            "about -12 (low d_plant)",
            float(per_block["drop_deg"].min()),
            -14,
            -6,
        ),
        Check(
            "f1 shallowest block mean [deg]",
            "about -1 (high d_plant)",
            float(per_block["drop_deg"].max()),
            -3,
            -0.5,
        ),
        Check(
            "peak push-off torque at tau_lim = 60, share of healthy",
            "0.70-0.80",
            torque60,
            0.70,
            0.80,
        ),
        Check(
            "push-off energy at tau_lim = 60, share of healthy", "0.70-0.80", energy60, 0.70, 0.80
        ),
        Check(
            "within-block CV of stride time", "a few %", float(cv["stride_s"].median()), 0.01, 0.06
        ),
        Check(
            "within-block CV of peak torque",
            "a few %",
            float(cv["peak_torque_nm"].median()),
            0.01,
            0.08,
        ),
        Check(
            "within-block CV of push-off energy",
            "a few %",
            float(cv["energy_j_per_kg"].median()),
            0.01,
            0.10,
        ),
        Check("cycles free of corruption, with a push-off", "0.85-0.97", usable, 0.85, 0.97),
        Check("comfort ratings span [points]", ">= 6 of 10", float(c.max() - c.min()), 6, 10),
        Check("assistance ratings span [points]", ">= 6 of 10", float(a.max() - a.min()), 6, 10),
    ]


def checks_table(checks: list[Check]) -> pd.DataFrame:
    """The checks as a table for the book."""
    return pd.DataFrame(
        {
            "quantity": [c.name for c in checks],
            "target": [c.target for c in checks],
            "this run": [f"{c.value:.3g}" for c in checks],
            "within": ["yes" if c.ok else "NO" for c in checks],
        }
    )


def prosthesis_shape_checks(
    cycles: dict[str, np.ndarray], tau_of_cycle: np.ndarray, profiles: pd.DataFrame
) -> list[Check]:
    """Shape of the push-off torque at high tau_lim against Quesada et al. (2016)'s emulator
    profiles: peak timing, end of push-off torque, and correlation with their mean shape.

    `cycles` from figures.acquire.normalised_cycles; tau_of_cycle (n_cycles,) [N m].
    """
    from elsa_hitl.healthy import torque_shape_landmarks

    pct = profiles["percent"].to_numpy(float)
    cols = [c for c in profiles.columns if c.startswith("quesada_")]
    marks = np.array([torque_shape_landmarks(pct, profiles[c].to_numpy(float)) for c in cols])
    high = tau_of_cycle >= 55.0
    if not high.any():
        high = tau_of_cycle >= np.quantile(tau_of_cycle, 0.8)
    mean = cycles["torque_per_kg"][high].mean(axis=0)
    peak, end = torque_shape_landmarks(cycles["percent"], mean)
    r = float(
        np.corrcoef(
            np.interp(pct, cycles["percent"], mean), profiles[cols].to_numpy(float).mean(axis=1)
        )[0, 1]
    )
    lo_p, hi_p = marks[:, 0].min(), marks[:, 0].max()
    lo_e, hi_e = marks[:, 1].min(), marks[:, 1].max()
    return [
        Check(
            "push-off torque peak at high tau_lim [% of cycle]",
            f"{lo_p - 3:.0f}-{hi_p + 3:.0f} (Quesada 2016: {lo_p:.0f}-{hi_p:.0f}, +- 3)",
            peak,
            lo_p - 3,
            hi_p + 3,
        ),
        Check(
            "push-off torque back below 5 % of peak [% of cycle]",
            f"{lo_e - 3:.0f}-{hi_e + 3:.0f} (Quesada 2016: {lo_e:.0f}-{hi_e:.0f}, +- 3)",
            end,
            lo_e - 3,
            hi_e + 3,
        ),
        Check("correlation with the mean Quesada 2016 torque shape", ">= 0.9", r, 0.9, 1.0),
    ]
