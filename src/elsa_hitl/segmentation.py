"""Heel strikes from the controller's state channel (a first, simple segmentation).

The feature stage refines this with angle/torque signals; here it serves plots of raw data.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .gait_events import fsm_heel_strike_indices


def fsm_heel_strikes(t_s: NDArray[np.float64], fsm: NDArray[np.float64]) -> NDArray[np.float64]:
    """Times [s] where the state channel goes from swing (0) to early stance (1).

    Empty samples (NaN) never count as a transition. Shapes: t_s, fsm (n,) -> (n_hs,).
    """
    return np.asarray(t_s[fsm_heel_strike_indices(fsm)], dtype=float)


def clean_cycles(
    t_s: NDArray[np.float64],
    fsm: NDArray[np.float64],
    signals: NDArray[np.float64],
    rel_tolerance: float = 0.3,
) -> list[tuple[int, int]]:
    """(start, stop) sample ranges of cycles whose stride is within rel_tolerance of the
    median and whose signals (n, m) hold no empty sample. A plotting helper, not the
    reliability screening of Section 5.3.2."""
    hs_t = fsm_heel_strikes(t_s, fsm)
    idx = np.searchsorted(t_s, hs_t)
    if idx.size < 2:
        return []
    strides = np.diff(hs_t)
    med = float(np.median(strides))
    out = []
    for k in range(idx.size - 1):
        a, b = int(idx[k]), int(idx[k + 1])
        if abs(strides[k] - med) > rel_tolerance * med:
            continue
        if np.isnan(signals[a:b]).any():
            continue
        out.append((a, b))
    return out
