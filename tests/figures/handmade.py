"""Hand-made telemetry with known cycles, shared by the figure tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from elsa_hitl.rawdata import ParticipantInfo, RawSession

RATE = 100.0
STRIDE = 100
STANCE = 60


def block_table(amplitudes, peaks, start_s=0.0):
    """Cycles of 100 samples at 100 Hz (1 s): heel strike, 60 samples in states 1-3, 40 in
    swing; angle a sin(2 pi phase), torque a triangle peaking at `peak` at 30 % of the cycle.
    A leading swing sample and a closing heel strike make every cycle visible."""
    fsm, ang, tau = [0.0], [0.0], [0.0]
    ph = np.arange(STRIDE)
    for a, p in zip(amplitudes, peaks, strict=True):
        fsm += [1.0] * 20 + [2.0] * 20 + [3.0] * 20 + [0.0] * 40
        ang += list(a * np.sin(2 * np.pi * ph / STRIDE))
        tau += list(np.interp(ph, [0, 30, 60, 100], [0, p, 0, 0]))
    fsm += [1.0, 1.0]
    ang += [0.0, 0.0]
    tau += [0.0, 0.0]
    n = len(fsm)
    t = start_s + np.arange(n) / RATE
    return pd.DataFrame(
        {
            "t_s": t,
            "ankle_angle_deg": np.array(ang),
            "ankle_torque_nm": np.array(tau),
            "fsm_state": pd.array(np.array(fsm, dtype=np.int8), dtype="Int8"),
            "ankle_velocity_dps": np.gradient(np.array(ang), t),
        }
    )


def raw_session(tables, mass_kg=80.0):
    info = ParticipantInfo(id="T1", mass_kg=mass_kg, side="right", speed_kmh=1.0)
    return RawSession(Path("."), info, pd.DataFrame(), list(tables), [RATE] * len(tables))


def protocol_blocks(n=6, seed=0):
    """blocks.csv-like table with parameters inside Table 5.2 and integer ratings."""
    rng = np.random.default_rng(seed)
    return pd.DataFrame(
        {
            "block": np.arange(n),
            "d_plant": np.round(rng.uniform(0, 0.5, n), 2),
            "theta_trig": np.round(rng.uniform(3, 11, n) * 2) / 2,
            "tau_lim": np.round(rng.uniform(10, 60, n)),
            "comfort": rng.integers(0, 11, n),
            "assistance": rng.integers(0, 11, n),
        }
    )
