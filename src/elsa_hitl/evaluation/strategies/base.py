"""The ask/tell interface every tuning strategy implements, and what it may see of a block.

A strategy proposes the parameters of the next walking block, observes the measured block
(telemetry-derived states, the two ratings and the measured per-block reward, never the
truth) and at any time recommends the parameters it would leave the user with. Parameters are
physical, shape (3,), in the order of `device.TUNED_PARAMETERS`, inside Table 5.2's bounds.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from elsa_hitl.device import TABLE_5_2, ParameterBounds

FloatArray = NDArray[np.float64]


@runtime_checkable
class MeasuredBlock(Protocol):
    """What a strategy sees of one walked block (the environment's `WalkedBlock` conforms)."""

    @property
    def parameters(self) -> FloatArray:
        """Parameters the block was walked with, shape (3,)."""
        ...

    @property
    def states(self) -> FloatArray:
        """s = f - f_ref of the block's valid cycles, shape (n, 6), physical units."""
        ...

    @property
    def comfort(self) -> float:
        """Comfort rating 0-10 (NaN when not rated)."""
        ...

    @property
    def assistance(self) -> float:
        """Perceived-assistance rating 0-10 (NaN when not rated)."""
        ...

    def measured_reward(self, config: object) -> float:
        """The per-block reward of a reward configuration, from what was measured only."""
        ...


class Strategy(Protocol):
    """Ask/tell tuning strategy: `propose` the next block, `observe` it, `recommend` any time.

    Calls alternate propose -> observe; `recommend` may be called between them. A strategy
    sees measured blocks only (the oracle is the one exception, handed p* at construction).
    """

    name: str
    """Registry name (data/closed_loop/<name>/)."""
    observes: bool
    """False for strategies that ignore observations (default, oracle): the runner need not
    walk their blocks to score them."""

    def propose(self) -> FloatArray:
        """Parameters of the next block, shape (3,)."""
        ...

    def observe(self, block: MeasuredBlock) -> None:
        """Take in the block walked at the last proposed parameters."""
        ...

    def recommend(self) -> FloatArray:
        """The parameters the strategy would leave the user with now, shape (3,)."""
        ...


def mid_box(bounds: ParameterBounds = TABLE_5_2) -> FloatArray:
    """The clinician default: the middle of the admissible box, shape (3,)."""
    return np.asarray((bounds.lower + bounds.upper) / 2.0, dtype=float)


def to_unit(p: ArrayLike, bounds: ParameterBounds = TABLE_5_2) -> FloatArray:
    """Physical parameters (..., 3) -> the unit cube [0, 1]^3."""
    return np.asarray(
        (np.asarray(p, float) - bounds.lower) / (bounds.upper - bounds.lower), dtype=float
    )


def from_unit(u: ArrayLike, bounds: ParameterBounds = TABLE_5_2) -> FloatArray:
    """Unit cube (..., 3) -> physical parameters, clipped into the box."""
    x = np.clip(np.asarray(u, float), 0.0, 1.0)
    return np.asarray(bounds.lower + x * (bounds.upper - bounds.lower), dtype=float)
