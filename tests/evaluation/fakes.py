"""A hand-made participant for the closed-loop tests: a quadratic truth with a known optimum
and a cheap block environment whose measurements follow it (no simulator)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from elsa_hitl.device import TABLE_5_2

LO, HI = TABLE_5_2.lower, TABLE_5_2.upper


def unit(p: ArrayLike) -> NDArray[np.float64]:
    return np.asarray((np.asarray(p, float) - LO) / (HI - LO), dtype=float)


@dataclass(frozen=True)
class QuadraticTruth:
    """J(p) = -||u(p) - u*||^2 on the unit cube; J_min at the farthest corner."""

    u_star: tuple[float, float, float] = (0.4, 0.9, 0.6)

    @property
    def p_star(self) -> NDArray[np.float64]:
        return np.asarray(LO + np.asarray(self.u_star) * (HI - LO), dtype=float)

    def value(self, p: ArrayLike) -> NDArray[np.float64]:
        u = unit(np.atleast_2d(p))
        return np.asarray(-np.sum((u - np.asarray(self.u_star)) ** 2, axis=1), dtype=float)

    @property
    def j_star(self) -> float:
        return 0.0

    @property
    def j_min(self) -> float:
        far = np.where(np.asarray(self.u_star) < 0.5, 1.0, 0.0)
        return float(-np.sum((far - np.asarray(self.u_star)) ** 2))

    def regret(self, p: ArrayLike) -> NDArray[np.float64]:
        return np.asarray(np.clip(-self.value(p) / -self.j_min, 0.0, 1.0), dtype=float)


@dataclass(frozen=True)
class FakeBlock:
    parameters: NDArray[np.float64]
    states: NDArray[np.float64]
    comfort: float
    assistance: float
    reward: float

    def measured_reward(self, config: object) -> float:
        return self.reward


def fake_walk(truth: QuadraticTruth, noise: float = 0.02, n_cycles: int = 12) -> Any:
    """walk_batch for one truth: states shift with the distance to the optimum, ratings and
    the measured reward follow J with noise."""

    def walk_batch(
        members: Any, parameters: NDArray[np.float64], rngs: Any, previous: Any, block: int
    ) -> list[FakeBlock]:
        out = []
        for p, rng in zip(np.atleast_2d(parameters), rngs, strict=True):
            j = float(truth.value(p[None, :])[0])
            d = unit(p) - np.asarray(truth.u_star)
            base = np.concatenate([d, d**2]) * 5.0
            states = base[None, :] + rng.normal(0.0, 0.3, size=(n_cycles, 6))
            c = float(np.clip(np.round(10 + 10 * j + rng.normal(0, 0.5)), 0, 10))
            a = float(np.clip(np.round(9 + 8 * j + rng.normal(0, 0.5)), 0, 10))
            out.append(FakeBlock(p.copy(), states, c, a, j + rng.normal(0.0, noise)))
        return out

    return walk_batch


@dataclass(frozen=True)
class FakeWorld:
    """A cohort of quadratic participants with different optima (the study's World)."""

    optima: tuple[tuple[float, float, float], ...] = ((0.4, 0.9, 0.6), (0.1, 0.2, 0.95))

    def member(self, index: int) -> Any:
        return index

    def truth(self, index: int) -> QuadraticTruth:
        return QuadraticTruth(self.optima[index])

    def walk_batch(self, n_blocks: int) -> Any:
        truths = [self.truth(i) for i in range(len(self.optima))]

        def batch(
            members: Any, parameters: NDArray[np.float64], rngs: Any, previous: Any, block: int
        ) -> list[FakeBlock]:
            return [
                fake_walk(truths[m])([m], p[None, :], [r], None, block)[0]
                for m, p, r in zip(members, parameters, rngs, strict=True)
            ]

        return batch
