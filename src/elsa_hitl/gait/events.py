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
zero-phase Butterworth low-pass filters (designed with scipy.signal, run as its `sosfiltfilt`,
in a compiled loop where numba is loaded: `zero_phase`) over each run of valid samples; empty
samples stay empty.
"""

from __future__ import annotations

import bisect
import functools
import sys
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.signal import butter, savgol_filter, sosfilt, sosfilt_zi

from elsa_hitl.device import FSM_PUSH_OFF, fsm_heel_strike_indices
from elsa_hitl.gait.windows import window_argmax, window_argmin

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


@functools.lru_cache(maxsize=64)
def _butterworth(order: int, cutoff: float, fs: float) -> tuple[FloatArray, FloatArray]:
    """Low-pass Butterworth sections, shape (n_sections, 6), and their step-response initial
    conditions `sosfilt_zi`, shape (n_sections, 2), designed once per (order, cutoff [Hz],
    fs [Hz]). Shared by every caller, so both are read-only."""
    sos = np.asarray(butter(order, cutoff, btype="low", fs=fs, output="sos"), dtype=float)
    zi = np.asarray(sosfilt_zi(sos), dtype=float)
    sos.setflags(write=False)
    zi.setflags(write=False)
    return sos, zi


def _edge(sos: FloatArray) -> int:
    """`scipy.signal.sosfiltfilt`'s default padding of sections sos (n_sections, 6): three
    times the taps, fewer for first-order sections."""
    ntaps = 2 * int(sos.shape[0]) + 1
    ntaps -= min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    return 3 * ntaps


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(start, stop) sample indices of each run of True in mask (n,), in order."""
    change = (np.flatnonzero(mask[1:] != mask[:-1]) + 1).tolist()
    edges = ([0] if mask.size and mask[0] else []) + change
    if mask.size and mask[-1]:
        edges.append(mask.size)
    return list(zip(edges[::2], edges[1::2], strict=True))


def lowpass(x: FloatArray, fs: float, cutoff: float, order: int) -> FloatArray:
    """Zero-phase Butterworth low-pass of x (n,), filtered over each run of finite samples.

    fs and cutoff in Hz. Runs shorter than the filter's padding are left unfiltered; NaN
    samples stay NaN. The filter is designed once per (order, cutoff, fs).
    """
    out: FloatArray = lowpass_rows(x[None, :], fs, cutoff, order)[0]
    return out


def lowpass_rows(
    x: FloatArray, fs: float, cutoff: float | Sequence[float], order: int
) -> FloatArray:
    """`lowpass` of each row of x (k, n), shape (k, n), bit-identical to filtering the rows
    one by one; `cutoff` [Hz] is one for all rows or one per row. Rows that share their
    empty samples are filtered together (one call per run, each row with its own filter;
    compiled, the rows' recursions side by side: `_zero_phase`)."""
    out = np.full(x.shape, np.nan)
    if x.shape[0] == 0:
        return out
    cutoffs = np.broadcast_to(np.asarray(cutoff, dtype=float), (x.shape[0],))
    designs = [_butterworth(order, float(c), fs) for c in cutoffs]
    sos = np.stack([d[0] for d in designs])
    zi = np.stack([d[1] for d in designs])
    edges = {_edge(d[0]) for d in designs}
    if len(edges) != 1:  # one order: the same sections at every cut-off
        raise ValueError(f"cut-offs {cutoffs.tolist()} Hz give filters of different lengths")
    edge = edges.pop()
    pad = 3 * (2 * sos.shape[1] + 1)  # runs this short or shorter stay as they are
    finite = np.isfinite(x)
    same = bool((finite == finite[:1]).all())
    groups = [np.arange(x.shape[0])] if same else [np.array([i]) for i in range(x.shape[0])]
    for rows in groups:
        for start, stop in _runs(finite[rows[0]]):
            seg = x[rows, start:stop]
            out[rows, start:stop] = (
                _zero_phase(sos[rows], zi[rows], seg, edge) if seg.shape[1] > pad else seg
            )
    return out


def _compiled_filter() -> bool:
    """Whether `_zero_phase` runs the compiled loop: when numba is loaded in this process
    already (the simulator loads it, so the closed-loop study's workers filter compiled)."""
    return "numba" in sys.modules


def _zero_phase(sos: FloatArray, zi: FloatArray, seg: FloatArray, edge: int) -> FloatArray:
    """`scipy.signal.sosfiltfilt` of each finite row of seg (k, n) with its own sections
    sos (k, n_sections, 6), their initial conditions zi (k, n_sections, 2) and the padding
    `edge`: the compiled loop (`zero_phase.filtfilt_rows`) where numba is loaded, else
    scipy's own `sosfilt` in the order of scipy's `sosfiltfilt`. Both give the same numbers to
    the last bit (tests/gait/test_zero_phase.py); a command that reads one block (the
    clinic's) does not pay numba's start-up, about 0.4 s for its import and first compiled
    kernel, for 3 ms of filtering."""
    if _compiled_filter():
        from elsa_hitl.gait.zero_phase import filtfilt_rows

        return filtfilt_rows(sos, zi, seg, edge)
    out = np.empty(seg.shape)
    for i in range(seg.shape[0]):
        x = seg[i]
        ext = np.concatenate((2 * x[0:1] - x[edge:0:-1], x, 2 * x[-1:] - x[-2 : -(edge + 2) : -1]))
        sections = np.array(sos[i])  # scipy's sosfilt takes a writable buffer
        y, _ = sosfilt(sections, ext, zi=zi[i] * ext[0])
        y, _ = sosfilt(sections, y[::-1], zi=zi[i] * y[-1])
        out[i] = y[::-1][edge:-edge]
    return out


def velocity_from_angle(angle_f: FloatArray, fs: float, window_s: float = 0.03) -> FloatArray:
    """Angular velocity [deg/s] of a filtered angle by a Savitzky-Golay derivative."""
    win = max(5, round(window_s * fs) | 1)
    filled = pd.Series(angle_f).interpolate(limit_direction="both").to_numpy(dtype=float)
    vel = savgol_filter(filled, win, 2, deriv=1, delta=1.0 / fs)
    vel[~np.isfinite(angle_f)] = np.nan
    return np.asarray(vel, dtype=float)


def sample_rate(t: FloatArray) -> float:
    """The sample rate [Hz] of a time axis t (n,) [s]: one over the median sample step."""
    return 1.0 / float(np.median(np.diff(t)))


def loaded_periods(
    t: FloatArray, torque_f: FloatArray, settings: EventSettings, fs: float | None = None
) -> list[tuple[int, int]]:
    """(start, stop) sample indices of stance periods from the torque loading signature;
    fs [Hz] is `sample_rate(t)` (computed when not given)."""
    fs = sample_rate(t) if fs is None else fs
    # an empty sample is not loaded (NaN compares False; it counted as zero torque before)
    loaded = np.abs(torque_f) > settings.load_threshold_nm
    finite = np.isfinite(torque_f)
    empty_at = np.flatnonzero(~finite).tolist()  # increasing
    # bridge short unloaded gaps (the rollover zero crossing), never across empty samples
    runs = _runs(loaded)
    merged: list[list[int]] = []
    bridge = int(settings.bridge_s * fs)
    for start, stop in runs:
        gap_ok = merged and start - merged[-1][1] <= bridge
        # no empty sample in the gap [previous stop, start)
        if gap_ok and bisect.bisect_left(empty_at, merged[-1][1]) == bisect.bisect_left(
            empty_at, start
        ):
            merged[-1][1] = stop
        else:
            merged.append([start, stop])
    min_len = int(settings.min_stance_s * fs)
    # refine each onset backwards to where |torque| left the swing level: to just after the
    # last earlier sample that is empty or quiet (0 when there is none)
    quiet = 0.5 * settings.load_threshold_nm
    # the empty or quiet samples, increasing, after a -1 (so that "none" gives 0)
    halt_at = np.flatnonzero(np.r_[True, ~(finite & (np.abs(torque_f) > quiet))]) - 1
    kept = [
        (start, stop)
        for start, stop in merged
        # long enough, or cut by the recording's start or end
        if stop - start >= min_len or start == 0 or start >= len(t) - min_len
    ]
    starts = np.array([start for start, _ in kept], dtype=np.int64)
    onsets = halt_at[np.searchsorted(halt_at, starts, side="left") - 1] + 1
    return list(zip(onsets.tolist(), [stop for _, stop in kept], strict=True))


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
    t: FloatArray,
    fsm: FloatArray,
    torque_f: FloatArray,
    settings: EventSettings,
    fs: float | None = None,
) -> HeelStrikes:
    """Combine state-channel and loading heel strikes (see the module docstring); fs [Hz] is
    `sample_rate(t)` (computed when not given)."""
    fs = sample_rate(t) if fs is None else fs
    tol = round(settings.match_tol_s * fs)
    confirm = round(settings.hs_confirm_s * fs)
    stance = loaded_periods(t, torque_f, settings, fs)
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
    # state heel strikes are increasing: each onset's candidates lie in one window of them
    first = np.searchsorted(st, sig - confirm, side="left").tolist()
    last = np.searchsorted(st, sig + tol, side="right").tolist()
    for i, s in enumerate(sig.tolist()):
        # candidates: state heel strikes at most `confirm` before the onset or `tol` after it;
        # the closest unmatched one (the first of equally close ones)
        cand = [k for k in range(first[i], last[i]) if not matched_st[k]]
        if cand:
            k = min(cand, key=lambda k: abs(s - int(st[k])))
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


@dataclass(frozen=True)
class EventSignals:
    """The block-wide signals the event detection reads, each of shape (n_samples,),
    computed once per block (every cycle reads a slice of them)."""

    angle: FloatArray
    """Filtered ankle angle (the t_MPA search) [deg]."""
    power: FloatArray
    """Ankle power tau * omega_pf = torque * deg2rad(-velocity) [W]."""
    stance_state: NDArray[np.bool_]
    """State channel in a stance state (1, 2 or 3); False where empty."""
    push_off_state: NDArray[np.bool_]
    """State channel in the push-off state; False where empty."""

    @classmethod
    def of(
        cls, angle_f: FloatArray, torque_f: FloatArray, vel: FloatArray, fsm: FloatArray
    ) -> EventSignals:
        """From the filtered angle [deg], torque [N m], velocity [deg/s] and states (n,)."""
        return cls(
            angle=angle_f,
            power=torque_f * np.deg2rad(-vel),
            stance_state=np.isin(fsm, (1, 2, 3)),
            push_off_state=fsm == FSM_PUSH_OFF,
        )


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
    """Events of the cycle [a, b) (see the module docstring); arrays (n_samples,) in deg,
    N m, deg/s and state codes. For many cycles of one block, build `EventSignals` once and
    call `events_of_cycle`."""
    return events_of_cycle(a, b, EventSignals.of(angle_f, torque_f, vel, fsm), stance, use_state)


def events_of_cycle(
    a: int, b: int, sig: EventSignals, stance: list[tuple[int, int]], use_state: bool
) -> CycleEvents:
    """Events of the cycle [a, b) from the block's precomputed signals (module docstring).
    The reference for `block_events`, which finds the same events for all cycles at once."""
    toe = -1
    for s0, s1 in stance:
        if s0 <= a + 2 and s1 > a:
            toe = s1
            break
    if use_state:
        stance_states = np.flatnonzero(sig.stance_state[a:b])
        if stance_states.size:
            toe = a + int(stance_states[-1]) + 1
    if toe < 0:
        toe = a + int(0.64 * (b - a))
    power = sig.power
    po_start, source = -1, "none"
    if use_state:
        po = np.flatnonzero(sig.push_off_state[a:b])
        if po.size:
            po_start, source = a + int(po[0]), "state"
    # maximal plantarflexion of the loading response: the deepest angle between heel strike
    # and the earlier of push-off and mid-stance
    stop = a + max(3, (toe - a) // 2)
    if po_start > a + 3:
        stop = min(stop, po_start)
    search = sig.angle[a:stop]
    mpa = a + int(np.argmin(search)) if search.size > 3 and np.isfinite(search).all() else -1
    if po_start < 0 and mpa >= 0:
        po_start, source = _power_onset(mpa, min(toe + 1, b), power)
    po_end = -1
    if po_start >= 0:
        hi = min(b, toe + max(3, (b - toe) // 4))
        seg = power[po_start:hi]
        if seg.size > 3 and np.isfinite(seg).all() and seg.max() > 0:
            peak = po_start + int(np.argmax(seg))
            after = np.flatnonzero(power[peak:hi] <= 0)
            po_end = peak + int(after[0]) if after.size else hi - 1
    return CycleEvents(a, b, mpa, po_start, po_end, toe, source)


def _power_onset(lo: int, hi: int, power: FloatArray) -> tuple[int, str]:
    """The signal fallback for the push-off start: the onset of the positive-power run around
    the power peak in [lo, hi), (index, 'power'); (-1, 'none') when there is none."""
    if hi - lo > 3 and np.isfinite(power[lo:hi]).all():
        peak = lo + int(np.argmax(power[lo:hi]))
        if power[peak] > 0:
            j = peak
            while j > lo and power[j - 1] > 0:
                j -= 1
            return j, "power"
    return -1, "none"


@dataclass(frozen=True)
class BlockEvents:
    """Event sample indices of the n cycles of one block (-1 when not found), arrays (n,)."""

    hs: NDArray[np.int64]
    end: NDArray[np.int64]
    mpa: NDArray[np.int64]
    po_start: NDArray[np.int64]
    po_end: NDArray[np.int64]
    toe_off: NDArray[np.int64]
    po_start_source: list[str]

    def cycle(self, c: int) -> CycleEvents:
        """The events of cycle c."""
        return CycleEvents(
            int(self.hs[c]),
            int(self.end[c]),
            int(self.mpa[c]),
            int(self.po_start[c]),
            int(self.po_end[c]),
            int(self.toe_off[c]),
            self.po_start_source[c],
        )


def count_in(
    positions: NDArray[np.int64], lo: NDArray[np.int64], hi: NDArray[np.int64]
) -> NDArray[np.int64]:
    """How many of the sorted sample indices `positions` fall in [lo, hi), per window (n,)."""
    count = np.searchsorted(positions, hi) - np.searchsorted(positions, lo)
    return np.asarray(np.maximum(count, 0), dtype=np.int64)


def block_events(
    bounds: NDArray[np.int64], sig: EventSignals, stance: list[tuple[int, int]], use_state: bool
) -> BlockEvents:
    """Events of the n cycles [bounds[c], bounds[c + 1]) of one block, bounds (n + 1,) sample
    indices; for every cycle the same as `events_of_cycle`.

    The window arithmetic and the finiteness / sign tests are integer operations over all
    cycles at once (counts of the block's non-finite or non-positive samples per window),
    and so are the arg-min of the angle and the arg-max of the power (`gait.windows`); only
    the rare power fallback for the push-off start runs cycle by cycle.
    """
    a, b = bounds[:-1], bounds[1:]
    n_samples = sig.angle.size
    toe = np.full(a.size, -1, dtype=np.int64)
    if stance:
        # the first loaded period that starts at most 2 samples after a and ends after a
        per = np.array(stance, dtype=np.int64)
        hit = (per[:, :1] <= a[None, :] + 2) & (per[:, 1:] > a[None, :])  # (n_periods, n)
        toe = np.where(hit.any(axis=0), per[hit.argmax(axis=0), 1], toe)
    po_start = np.full(a.size, -1, dtype=np.int64)
    if use_state:
        # toe-off after the last stance-state sample of the cycle
        st = np.flatnonzero(sig.stance_state)
        k = np.searchsorted(st, b) - 1
        last = st[np.maximum(k, 0)] if st.size else np.zeros_like(a)
        toe = np.where((k >= 0) & (last >= a), last + 1, toe)
        # push-off from the first push-off-state sample of the cycle
        po = np.flatnonzero(sig.push_off_state)
        j = np.searchsorted(po, a)
        first = po[np.minimum(j, po.size - 1)] if po.size else np.zeros_like(a)
        po_start = np.where((j < po.size) & (first < b), first, po_start)
    toe = np.where(toe < 0, a + (0.64 * (b - a)).astype(np.int64), toe)
    source = ["state" if p >= 0 else "none" for p in po_start.tolist()]

    # t_MPA: the deepest angle in [a, stop), the slice clipped to the block as numpy clips it
    stop = a + np.maximum(3, (toe - a) // 2)
    stop = np.where(po_start > a + 3, np.minimum(stop, po_start), stop)
    stop = np.minimum(stop, n_samples)
    bad_angle = np.flatnonzero(~np.isfinite(sig.angle))
    ok = (stop - a > 3) & (count_in(bad_angle, a, stop) == 0)
    mpa = np.full(a.size, -1, dtype=np.int64)
    found = np.flatnonzero(ok)
    mpa[found] = window_argmin(sig.angle, a[found], stop[found])

    power = sig.power
    for c in np.flatnonzero((po_start < 0) & (mpa >= 0)).tolist():
        po_start[c], source[c] = _power_onset(int(mpa[c]), int(min(toe[c] + 1, b[c])), power)

    # t_PO,end: where power falls back to <= 0 after its peak in [po_start, hi)
    hi = np.minimum(b, toe + np.maximum(3, (b - toe) // 4))
    bad_power = np.flatnonzero(~np.isfinite(power))
    ok = (po_start >= 0) & (hi - po_start > 3)
    ok &= count_in(bad_power, np.maximum(po_start, 0), hi) == 0
    # the non-positive samples, then one past the block (no such sample after the peak)
    non_positive = np.append(np.flatnonzero(power <= 0), n_samples)
    po_end = np.full(a.size, -1, dtype=np.int64)
    found = np.flatnonzero(ok)
    s1 = hi[found]
    peak = window_argmax(power, po_start[found], s1)
    rises = power[peak] > 0  # the window's maximum (it is finite)
    after = non_positive[np.searchsorted(non_positive, peak)]
    po_end[found[rises]] = np.where(after < s1, after, s1 - 1)[rises]
    return BlockEvents(a, b, mpa, po_start, po_end, toe, source)
