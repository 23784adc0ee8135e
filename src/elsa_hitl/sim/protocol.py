"""The data-collection protocol of Section 7.1.2: random admissible updates between blocks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.device import TABLE_5_2, ParameterBounds


@dataclass(frozen=True)
class ProtocolConfig:
    """Block schedule and the random parameter updates between blocks."""

    n_blocks: int = 53
    """Walking blocks (Section 7.1.3: 52 real transitions, so 53 blocks)."""
    cycles_per_block: int = 60
    """Prosthesis-side gait cycles per block (Section 7.1.2)."""
    rated_cycles: int = 15
    """Cycles at the end of each block over which the two ratings are collected (7.1.2)."""
    initial: tuple[float, float, float] = (0.25, 7.0, 35.0)
    """Parameters of the first block (d_plant, theta_trig, tau_lim): mid-range."""
    max_step: tuple[float, float, float] = (0.15, 3.0, 20.0)
    """Largest random update per parameter between two blocks, a_k ~ U(-max, max)."""
    resolution: tuple[float, float, float] = (0.01, 0.5, 1.0)
    """Setting resolution of the tuning dashboard per parameter (values are rounded to it)."""


def random_schedule(
    config: ProtocolConfig,
    rng: np.random.Generator,
    bounds: ParameterBounds = TABLE_5_2,
) -> NDArray[np.float64]:
    """Parameters p_k of every block, shape (n_blocks, 3), columns as TUNED_PARAMETERS.

    a_k is drawn uniformly in [-max_step, max_step], rounded to the dashboard resolution, and
    applied with Eq. 5.5, p_{k+1} = clip(p_k + a_k, p_min, p_max), so every p_k is admissible
    (Eq. 5.4 holds for the realised a_k = p_{k+1} - p_k).
    """
    if config.n_blocks < 2:
        raise ValueError(f"n_blocks must be at least 2, got {config.n_blocks}")
    res = np.asarray(config.resolution, float)
    step = np.asarray(config.max_step, float)
    p = np.empty((config.n_blocks, 3))
    p[0] = np.asarray(config.initial, float)
    if bounds.violations(p[0]).any():
        raise ValueError(f"initial parameters {config.initial} outside Table 5.2 bounds")
    for k in range(config.n_blocks - 1):
        a = np.round(rng.uniform(-step, step) / res) * res
        p[k + 1] = np.round(bounds.clip_update(p[k], a) / res) * res
    return np.clip(p, bounds.lower, bounds.upper)
