"""CMA-ES on the measured per-block reward (pycma ask/tell), as in Zhang et al. 2017 (Science):
one generation of `popsize` blocks is walked, then told; the recommendation is the
distribution mean. Search runs in the unit cube [0, 1]^3 (pycma's box bounds), started at the
mid-box setting with step size `sigma0`. pycma is imported when a CMA-ES run starts (it takes
about 0.5 s, which every other strategy's stage would pay)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from elsa_hitl.device import TABLE_5_2, ParameterBounds
from elsa_hitl.evaluation.strategies.base import FloatArray, MeasuredBlock, from_unit


@dataclass(frozen=True)
class CMAESSettings:
    """CMA-ES settings."""

    sigma0: float = 0.3
    """Initial step size in unit-cube coordinates (0.3 of each parameter's range)."""
    popsize: int = 0
    """Blocks per generation; 0 keeps pycma's default 4 + floor(3 ln n) = 7 for n = 3."""


class CMAES:
    """Ask/tell CMA-ES: minimises -reward; a generation is told once all its blocks are walked."""

    observes = True
    name = "cma_es"

    def __init__(
        self,
        rng: np.random.Generator,
        reward: object,
        settings: CMAESSettings = CMAESSettings(),
        bounds: ParameterBounds = TABLE_5_2,
    ) -> None:
        import cma

        def randn(*shape: int) -> FloatArray:  # pycma's default draws from numpy's global RNG
            return np.asarray(rng.standard_normal(shape), dtype=float)

        opts: dict[str, object] = {
            "bounds": [0.0, 1.0],
            "seed": int(rng.integers(1, 2**31 - 1)),  # pycma: seed 0 would mean "from the clock"
            "randn": randn,
            "verbose": -9,
        }
        if settings.popsize > 0:
            opts["popsize"] = settings.popsize
        self._es = cma.CMAEvolutionStrategy([0.5, 0.5, 0.5], settings.sigma0, opts)
        self._reward = reward
        self._bounds = bounds
        self._pending: list[FloatArray] = []
        self._told_x: list[FloatArray] = []
        self._told_f: list[float] = []
        self._proposed: FloatArray | None = None

    def propose(self) -> FloatArray:
        if not self._pending:
            self._pending = [np.asarray(x, float) for x in self._es.ask()]
        self._proposed = self._pending.pop(0)
        return from_unit(self._proposed, self._bounds)

    def observe(self, block: MeasuredBlock) -> None:
        if self._proposed is None:
            raise RuntimeError("observe() before propose()")
        value = float(block.measured_reward(self._reward))
        self._told_x.append(self._proposed)
        self._told_f.append(
            -value if np.isfinite(value) else float(np.max(np.abs(self._told_f), initial=1e3))
        )
        self._proposed = None
        if not self._pending:
            self._es.tell(self._told_x, self._told_f)
            self._told_x, self._told_f = [], []

    def recommend(self) -> FloatArray:
        return from_unit(np.asarray(self._es.mean, float), self._bounds)
