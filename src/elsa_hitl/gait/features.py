"""The six state features of Table 5.1 from one cycle's signals and events.

Units: f1 [deg], f2 [s], f3 [deg/s], f4 [s], f5 [N m], f6 [J].
Power is P = tau * omega_pf with omega_pf = -dtheta/dt in rad/s (plantarflexion velocity;
positive when a plantarflexor moment plantarflexes the ankle, i.e. push-off generation).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FEATURES = ("f1", "f2", "f3", "f4", "f5", "f6")
FEATURE_NAMES = {
    "f1": "plantarflexion drop after heel strike",
    "f2": "MPA to push-off delay",
    "f3": "peak plantarflexion velocity in push-off",
    "f4": "push-off duration",
    "f5": "peak torque in push-off",
    "f6": "push-off mechanical energy",
}
FEATURE_UNITS = {"f1": "deg", "f2": "s", "f3": "deg/s", "f4": "s", "f5": "N m", "f6": "J"}


def cycle_features(
    t: NDArray[np.float64],
    angle: NDArray[np.float64],
    velocity: NDArray[np.float64],
    torque: NDArray[np.float64],
    hs: int,
    mpa: int,
    po_start: int,
    po_end: int,
) -> dict[str, float]:
    """f1-f6 (Table 5.1) of one cycle; arrays (n,) in deg, deg/s, N m; events as indices.

    f1 = theta(t_MPA) - theta(t_HS); f2 = t_PO,start - t_MPA; f3 = max plantarflexion
    velocity over [t_PO,start, t_PO,end]; f4 = t_PO,end - t_PO,start; f5 = max torque over
    the window; f6 = integral of tau * omega_pf dt over the window (trapezoid rule).
    """
    win = slice(po_start, po_end + 1)
    pf_vel = -velocity[win]
    power = torque[win] * np.deg2rad(pf_vel)
    return {
        "f1": float(angle[mpa] - angle[hs]),
        "f2": float(t[po_start] - t[mpa]),
        "f3": float(np.max(pf_vel)),
        "f4": float(t[po_end] - t[po_start]),
        "f5": float(np.max(torque[win])),
        "f6": float(np.trapezoid(power, t[win])),
    }
