"""Reference strategies: the clinician default, the oracle upper bound and random search."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from elsa_hitl.device import TABLE_5_2, ParameterBounds
from elsa_hitl.evaluation.strategies.base import FloatArray, MeasuredBlock, from_unit, mid_box


class FixedStrategy:
    """Walks and recommends one fixed setting: the clinician default (mid-box) by default."""

    observes = False

    def __init__(
        self,
        parameters: ArrayLike | None = None,
        name: str = "clinician_default",
        bounds: ParameterBounds = TABLE_5_2,
    ) -> None:
        p = mid_box(bounds) if parameters is None else np.asarray(parameters, float)
        if p.shape != (3,) or bounds.violations(p).any():
            raise ValueError(f"{name}: parameters {p} are not an admissible (3,) setting")
        self.name = name
        self._p = p.copy()

    def propose(self) -> FloatArray:
        return self._p.copy()

    def observe(self, block: MeasuredBlock) -> None:
        return None

    def recommend(self) -> FloatArray:
        return self._p.copy()


def oracle(p_star: ArrayLike, bounds: ParameterBounds = TABLE_5_2) -> FixedStrategy:
    """The upper bound: walks and recommends the true optimum p* from the first block (the
    only strategy that is handed the truth; it reads nothing else)."""
    return FixedStrategy(p_star, name="oracle", bounds=bounds)


class RandomSearch:
    """Uniform random settings in the box; recommends the best measured block so far."""

    observes = True
    name = "random_search"

    def __init__(
        self, rng: np.random.Generator, reward: object, bounds: ParameterBounds = TABLE_5_2
    ) -> None:
        self._rng = rng
        self._reward = reward
        self._bounds = bounds
        self._best: FloatArray | None = None
        self._best_value = -np.inf

    def propose(self) -> FloatArray:
        return from_unit(self._rng.uniform(0.0, 1.0, 3), self._bounds)

    def observe(self, block: MeasuredBlock) -> None:
        value = float(block.measured_reward(self._reward))
        if np.isfinite(value) and value > self._best_value:
            self._best_value = value
            self._best = np.asarray(block.parameters, float).copy()

    def recommend(self) -> FloatArray:
        return mid_box(self._bounds) if self._best is None else self._best.copy()
