"""Gait-cycle segmentation and the events of Figure 5.1 from prosthesis telemetry.

Heel strikes come from two independent sources that confirm each other:

* the controller's state channel (`fsm_state` going from swing, 0, to early stance, 1);
* the limb-loading signature in the torque: the ankle torque, near zero in swing, departs
  from it at heel strike and stays away from it (through one zero crossing in rollover,
  bridged) until toe-off.

A state-channel heel strike confirmed by the loading onset that follows it keeps the
controller's time: the onset may come up to `hs_confirm_s` after the controller's heel strike
(a soft initial contact carries almost no ankle moment for 100-150 ms in real gait; the
controller sees the contact first) or up to `match_tol_s` before it (the controller registered
the contact late). A loading onset the state channel missed (the controller stayed in swing
mode) is a heel strike the controller did not register; a state-channel heel strike inside
a loaded stance with no loading onset near it is spurious (a double detection). In a block
without any loading (a flat or dead torque channel) the state channel segments alone. Where the
state channel is missing or unreliable altogether, the loading onsets alone segment the log.

Within each cycle [t_HS, next t_HS): t_MPA is the maximal plantarflexion of the loading
response (the deepest angle between heel strike and the earlier of push-off and mid-stance;
Table 5.1; searched on the angle filtered at `f1_cutoff_hz`), t_PO,start the entry into the
push-off state (the signal fallback is the onset of positive power), t_PO,end the time ankle
power falls back to zero or below after its push-off peak. Signals are filtered with
zero-phase Butterworth low-pass filters (scipy.signal) over each run of valid samples; empty
samples stay empty.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.signal import butter, savgol_filter, sosfiltfilt

from elsa_hitl.device import FSM_PUSH_OFF, fsm_heel_strike_indices

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class EventSettings:
    """Segmentation and event-detection settings (the `extract_features` section)."""

    angle_cutoff_hz: float = 12.0
    """Low-pass cut-off for the ankle angle used for velocity and push-off events [Hz]."""
    f1_cutoff_hz: float = 20.0
    """Low-pass cut-off of the angle on which the maximal plantarflexion (t_MPA) is searched
    and f1 is read [Hz]. The loading-response dip lasts about 0.1 s; at 12 Hz the filter
    fills it by up to 0.5 deg on real strides, at 20 Hz by at most 0.22 deg
    (docs/decisions.md, 'f1 filter')."""
    torque_cutoff_hz: float = 20.0
    """Low-pass cut-off for the torque [Hz]."""
    filter_order: int = 4
    """Butterworth order (applied forwards and backwards, zero phase)."""
    load_threshold_nm: float = 2.0
    """|torque| above which the limb counts as loaded [N m]."""
    bridge_s: float = 0.35
    """Unloaded gaps shorter than this inside stance are bridged (rollover zero crossing) [s]."""
    min_stance_s: float = 0.3
    """Shortest loaded period that counts as a stance [s]."""
    match_tol_s: float = 0.04
    """Largest lead of a loading onset before the state-channel heel strike it confirms
    (the controller registered the contact late), and the window searched for loading
    around an unconfirmed state-channel heel strike [s]."""
    hs_confirm_s: float = 0.15
    """Longest delay from a state-channel heel strike to the loading onset (|torque| above
    `load_threshold_nm`) that confirms it: the stance-onset window. Real heel strikes can
    carry less than 2 N m for 100-120 ms (soft initial contact, Moreira 2021 P1) [s]."""
    min_state_trust: float = 0.5
    """Share of loading onsets the state channel must confirm to be used at all [-]."""


def lowpass(x: FloatArray, fs: float, cutoff: float, order: int) -> FloatArray:
    """Zero-phase Butterworth low-pass of x (n,), filtered over each run of finite samples.

    Runs shorter than the filter's padding are left unfiltered; NaN samples stay NaN.
    """
    sos = butter(order, cutoff, btype="low", fs=fs, output="sos")
    out = np.full_like(x, np.nan, dtype=float)
    finite = np.isfinite(x)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], finite.astype(np.int8), [0]])))
    pad = 3 * (2 * sos.shape[0] + 1)
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        seg = x[start:stop]
        out[start:stop] = sosfiltfilt(sos, seg) if seg.size > pad else seg
    return out


def velocity_from_angle(angle_f: FloatArray, fs: float, window_s: float = 0.03) -> FloatArray:
    """Angular velocity [deg/s] of a filtered angle by a Savitzky-Golay derivative."""
    win = max(5, round(window_s * fs) | 1)
    filled = pd.Series(angle_f).interpolate(limit_direction="both").to_numpy(dtype=float)
    vel = savgol_filter(filled, win, 2, deriv=1, delta=1.0 / fs)
    vel[~np.isfinite(angle_f)] = np.nan
    return np.asarray(vel, dtype=float)


def loaded_periods(
    t: FloatArray, torque_f: FloatArray, settings: EventSettings
) -> list[tuple[int, int]]:
    """(start, stop) sample indices of stance periods from the torque loading signature."""
    fs = 1.0 / float(np.median(np.diff(t)))
    loaded = np.abs(np.nan_to_num(torque_f, nan=0.0)) > settings.load_threshold_nm
    # bridge short unloaded gaps (the rollover zero crossing), never across empty samples
    edges = np.flatnonzero(np.diff(np.concatenate([[0], loaded.astype(np.int8), [0]])))
    runs = list(zip(edges[::2], edges[1::2], strict=True))
    merged: list[list[int]] = []
    bridge = int(settings.bridge_s * fs)
    for start, stop in runs:
        gap_ok = merged and start - merged[-1][1] <= bridge
        if gap_ok and np.isfinite(torque_f[merged[-1][1] : start]).all():
            merged[-1][1] = stop
        else:
            merged.append([int(start), int(stop)])
    min_len = int(settings.min_stance_s * fs)
    out = []
    for start, stop in merged:
        truncated = start == 0 or start >= len(t) - min_len  # cut by the recording's start or end
        if stop - start < min_len and not truncated:
            continue
        # refine the onset backwards to where |torque| left the swing level
        j = start
        quiet = 0.5 * settings.load_threshold_nm
        while j > 0 and np.isfinite(torque_f[j - 1]) and abs(torque_f[j - 1]) > quiet:
            j -= 1
        out.append((j, stop))
    return out


@dataclass(frozen=True)
class HeelStrikes:
    """Heel strikes of one block."""

    index: NDArray[np.int64]
    """Sample index of each heel strike, increasing, shape (n,)."""
    source: NDArray[np.str_]
    """'both' (state channel confirmed by loading), 'signal' (loading only: the controller
    missed it), 'state' (state channel only, signals unavailable), shape (n,)."""
    spurious: NDArray[np.int64]
    """Indices of state-channel heel strikes rejected as double detections."""
    state_trusted: bool
    """False when the state channel confirmed too few loading onsets to be used."""
    stance: list[tuple[int, int]]
    """Loaded periods (start, stop) found in the torque."""


def heel_strikes(
    t: FloatArray, fsm: FloatArray, torque_f: FloatArray, settings: EventSettings
) -> HeelStrikes:
    """Combine state-channel and loading heel strikes (see the module docstring)."""
    fs = 1.0 / float(np.median(np.diff(t)))
    tol = round(settings.match_tol_s * fs)
    confirm = round(settings.hs_confirm_s * fs)
    stance = loaded_periods(t, torque_f, settings)
    sig = np.array([s for s, _ in stance], dtype=np.int64)
    st = fsm_heel_strike_indices(fsm)
    if not stance and st.size:
        # no loading anywhere in the block (torque flat or absent): nothing can confirm the
        # state channel, so it segments alone and extraction rejects every cycle (no_loading)
        return HeelStrikes(
            index=st.astype(np.int64),
            source=np.full(st.size, "state"),
            spurious=np.zeros(0, dtype=np.int64),
            state_trusted=True,
            stance=[],
        )
    matched_st = np.zeros(st.size, bool)
    matched_sig = np.zeros(sig.size, bool)
    chosen: list[tuple[int, str]] = []
    for i, s in enumerate(sig):
        # candidates: state heel strikes at most `confirm` before the onset or `tol` after it
        lead = int(s) - st
        cand = np.flatnonzero((lead <= confirm) & (lead >= -tol) & ~matched_st)
        if cand.size:
            k = int(cand[np.argmin(np.abs(lead[cand]))])
            matched_st[k] = True
            matched_sig[i] = True
            chosen.append((int(st[k]), "both"))
            continue
        chosen.append((int(s), "signal"))
    trust = bool(sig.size == 0 or matched_sig.mean() >= settings.min_state_trust) and st.size > 0
    spurious = []
    for kk in np.flatnonzero(~matched_st):
        idx = int(st[kk])
        inside = any(a <= idx < b for a, b in stance)
        window = torque_f[max(idx - tol, 0) : idx + tol + 1]
        if inside or not trust:
            spurious.append(idx)
        elif np.isnan(window).any():
            chosen.append((idx, "state"))  # signals empty here: trust the controller
        else:
            spurious.append(idx)  # no loading at all around it
    if not trust:
        chosen = [(int(s), "signal") for s in sig]
    chosen.sort()
    return HeelStrikes(
        index=np.array([c[0] for c in chosen], dtype=np.int64),
        source=np.array([c[1] for c in chosen], dtype=str),
        spurious=np.array(sorted(spurious), dtype=np.int64),
        state_trusted=trust,
        stance=stance,
    )


@dataclass(frozen=True)
class CycleEvents:
    """Event sample indices of one cycle (-1 when not found) and how they were found."""

    hs: int
    end: int
    mpa: int
    po_start: int
    po_end: int
    toe_off: int
    po_start_source: str


def cycle_events(
    a: int,
    b: int,
    angle_f: FloatArray,
    torque_f: FloatArray,
    vel: FloatArray,
    fsm: FloatArray,
    stance: list[tuple[int, int]],
    use_state: bool,
) -> CycleEvents:
    """Events of the cycle [a, b) (see the module docstring)."""
    seg_fsm = fsm[a:b]
    toe = -1
    for s0, s1 in stance:
        if s0 <= a + 2 and s1 > a:
            toe = s1
            break
    if use_state:
        stance_states = np.flatnonzero(np.isin(seg_fsm, (1, 2, 3)))
        if stance_states.size:
            toe = a + int(stance_states[-1]) + 1
    if toe < 0:
        toe = a + int(0.64 * (b - a))
    power = torque_f * np.deg2rad(-vel)
    po_start, source = -1, "none"
    if use_state:
        po = np.flatnonzero(seg_fsm == FSM_PUSH_OFF)
        if po.size:
            po_start, source = a + int(po[0]), "state"
    # maximal plantarflexion of the loading response: the deepest angle between heel strike
    # and the earlier of push-off and mid-stance
    stop = a + max(3, (toe - a) // 2)
    if po_start > a + 3:
        stop = min(stop, po_start)
    search = angle_f[a:stop]
    mpa = a + int(np.argmin(search)) if search.size > 3 and np.isfinite(search).all() else -1
    if po_start < 0 and mpa >= 0:
        lo, hi = mpa, min(toe + 1, b)
        if hi - lo > 3 and np.isfinite(power[lo:hi]).all():
            peak = lo + int(np.argmax(power[lo:hi]))
            if power[peak] > 0:
                j = peak
                while j > lo and power[j - 1] > 0:
                    j -= 1
                po_start, source = j, "power"
    po_end = -1
    if po_start >= 0:
        hi = min(b, toe + max(3, (b - toe) // 4))
        seg = power[po_start:hi]
        if seg.size > 3 and np.isfinite(seg).all() and seg.max() > 0:
            peak = po_start + int(np.argmax(seg))
            after = np.flatnonzero(power[peak:hi] <= 0)
            po_end = peak + int(after[0]) if after.size else hi - 1
    return CycleEvents(a, b, mpa, po_start, po_end, toe, source)
