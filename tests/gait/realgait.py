"""ELSA-format telemetry blocks built from the real Moreira 2021 strides (tests only).

The six real strides (participant 1, 1.0 km/h; ../shared/data, never copied into the project)
are laid end to end at 500 Hz in the raw contract: ``t_s``, ``ankle_angle_deg`` (dorsiflexion
positive), ``ankle_torque_nm`` (plantarflexion moment positive, N m = N m/kg x body mass) and
a ``fsm_state`` channel derived from the real gait phases of each stride:

* 1 early stance from heel strike to the minimum (maximal plantarflexion) angle of the
  loading response;
* 2 rollover from there to the maximal dorsiflexion;
* 3 push-off from the maximal dorsiflexion to toe-off (vertical GRF back below 2 % body weight);
* 0 swing from toe-off to the next heel strike.

After the six strides as recorded, the same strides repeat with a small, seeded jitter
(stride time +-4 %, angle offset +-0.3 deg, torque gain +-3 %, and each curve blended with a
random other real stride at a weight of at most 0.5, so that repeats spread continuously
between the real strides rather than copying six points), so that a block holds enough
cycles. The known heel-strike times are returned with the block.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from elsa_hitl.healthy import HealthyStrides

FS = 500.0
"""Sample rate of the built blocks [Hz] (ELSA-like)."""
STRIDE_S = 1.8
"""Nominal stride time at 1.0 km/h [s] (design.md plausibility range 1.5-2.1 s)."""


@dataclass(frozen=True)
class RealBlock:
    """One ELSA-format block from real strides and its known events."""

    table: pd.DataFrame
    """t_s, ankle_angle_deg, ankle_torque_nm, fsm_state (raw contract)."""
    hs_s: NDArray[np.float64]
    """Heel-strike times [s], one per stride start (n_strides + 1, the last opens the tail)."""
    stride: NDArray[np.int64]
    """Index of the real stride (0..5) each cycle was built from, shape (n_strides,)."""
    mpa_s: NDArray[np.float64]
    """Time of the loading-response minimum angle of each cycle [s] (unfiltered curve)."""
    f1_deg: NDArray[np.float64]
    """f1 of each cycle on the unfiltered built curve [deg], shape (n_strides,)."""


def stride_phases(
    percent: NDArray[np.float64], angle: NDArray[np.float64], grf: NDArray[np.float64]
) -> tuple[float, float, float]:
    """(MPA, max dorsiflexion, toe-off) of one stride in percent of the cycle.

    MPA is the minimum angle in the first 15 %; max dorsiflexion the maximum angle between
    MPA and toe-off; toe-off the first sample after 30 % with GRF_z below 2 % body weight.
    """
    toe = float(percent[(percent > 30.0) & (grf < 0.02)][0])
    early = percent <= 15.0
    mpa = float(percent[early][int(np.argmin(angle[early]))])
    mid = (percent >= mpa) & (percent <= toe)
    mdf = float(percent[mid][int(np.argmax(angle[mid]))])
    return mpa, mdf, toe


def build_real_block(
    strides: HealthyStrides, n_repeats: int = 5, seed: int = 0, jitter: bool = True
) -> RealBlock:
    """A block of 6 * (1 + n_repeats) cycles from the real strides (see the module docstring).

    The block starts with 0.6 s of the first stride's late swing and ends with the first
    half of one more stride, so every built heel strike opens a complete cycle.
    """
    rng = np.random.default_rng(seed)
    n_real = strides.angle_deg.shape[0]
    order = [k % n_real for k in range(n_real * (1 + n_repeats))]
    pct = strides.percent
    mass = strides.mass_kg
    ang_parts: list[NDArray[np.float64]] = []
    tau_parts: list[NDArray[np.float64]] = []
    fsm_parts: list[NDArray[np.float64]] = []
    hs: list[float] = []
    mpa_s: list[float] = []
    f1: list[float] = []
    t0 = 0.6
    # lead-in: the late swing of stride 0
    n_lead = round(t0 * FS)
    u = np.linspace(100.0 - 100.0 * t0 / STRIDE_S, 100.0, n_lead, endpoint=False)
    ang_parts.append(np.interp(u, pct, strides.angle_deg[0]))
    tau_parts.append(np.interp(u, pct, strides.moment_nm_per_kg[0]) * mass)
    fsm_parts.append(np.zeros(n_lead))
    t = t0
    for j, k in enumerate([*order, order[0]]):
        tail = j == len(order)
        repeat = j >= n_real
        scale = 1.0 + (rng.uniform(-0.04, 0.04) if repeat and jitter else 0.0)
        offset = rng.uniform(-0.3, 0.3) if repeat and jitter else 0.0
        gain = 1.0 + (rng.uniform(-0.03, 0.03) if repeat and jitter else 0.0)
        dur = STRIDE_S * scale
        n = round(dur * FS)
        if tail:
            n //= 2
        u = np.arange(n) / (dur * FS) * 100.0
        # a repeat blends its stride with another real one (weight w of its own >= 0.5)
        other = int(rng.integers(n_real)) if repeat and jitter else k
        w = rng.uniform(0.5, 1.0) if repeat and jitter else 1.0
        ang_k = w * strides.angle_deg[k] + (1.0 - w) * strides.angle_deg[other]
        mom_k = w * strides.moment_nm_per_kg[k] + (1.0 - w) * strides.moment_nm_per_kg[other]
        grf_k = w * strides.grf_z_per_bw[k] + (1.0 - w) * strides.grf_z_per_bw[other]
        a = np.interp(u, pct, ang_k) + offset
        tau = np.interp(u, pct, mom_k) * mass * gain
        mpa, mdf, toe = stride_phases(pct, ang_k, grf_k)
        state = np.select([u < mpa, u < mdf, u < toe], [1.0, 2.0, 3.0], 0.0)
        hs.append(t)
        if not tail:
            i_mpa = int(np.argmin(a[u <= 15.0]))
            mpa_s.append(t + i_mpa / FS)
            f1.append(float(a[i_mpa] - a[0]))
        ang_parts.append(a)
        tau_parts.append(tau)
        fsm_parts.append(state)
        t += n / FS
    # continuity: spread each stride-to-stride angle step over the preceding late swing
    angle = np.concatenate(ang_parts)
    starts = np.round((np.array(hs) - 0.0) * FS).astype(int)
    for s in starts:
        step = angle[s] - angle[s - 1]
        ramp_n = round(0.15 * STRIDE_S * FS)
        lo = max(s - ramp_n, 1)
        angle[lo:s] += step * np.linspace(0.0, 1.0, s - lo, endpoint=False)
    torque = np.concatenate(tau_parts)
    fsm = np.concatenate(fsm_parts)
    table = pd.DataFrame(
        {
            "t_s": np.arange(angle.size) / FS,
            "ankle_angle_deg": angle,
            "ankle_torque_nm": torque,
            "fsm_state": pd.array(fsm.astype(int), dtype="Int8"),
        }
    )
    return RealBlock(
        table=table,
        hs_s=np.array(hs),
        stride=np.array(order, dtype=np.int64),
        mpa_s=np.array(mpa_s),
        f1_deg=np.array(f1),
    )
