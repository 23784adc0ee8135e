"""Gaussian-process Bayesian optimisation on the measured per-block reward.

Library: `bayesian-optimization` (bayes_opt 3.x). Chosen because it is maintained, small and
pure Python on top of scikit-learn's GaussianProcessRegressor, with an ask/tell loop
(`suggest` / `register`) that fits this interface; it needs no torch and no GPU (BoTorch/Ax
would pull in torch, a few hundred MB, for a 3-D problem with 50 points).

Settings: the search runs in the unit cube; a Matern-5/2 kernel with one length scale per
parameter plus a white-noise term (the per-block reward is a noisy measurement: ratings and
stride-to-stride variability), hyperparameters refitted by maximum likelihood at every block;
Expected Improvement maximised over `candidates` uniform random points (bayes_opt's L-BFGS-B
polish is switched off: at 3-D and 50 points it costs 5x the time for no measurable gain);
`initial` uniform random blocks first. The recommendation is the observed setting with the
highest posterior mean (not the best noisy measurement). bayes_opt and scikit-learn are
imported when a GP-BO run starts (about 0.2 s that every other strategy's stage would pay).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from elsa_hitl.device import TABLE_5_2, ParameterBounds
from elsa_hitl.evaluation.strategies.base import FloatArray, MeasuredBlock, from_unit, mid_box

_KEYS = ("u0", "u1", "u2")


@dataclass(frozen=True)
class GPBOSettings:
    """GP-BO settings."""

    initial: int = 5
    """Uniform random blocks before the first model-based proposal."""
    xi: float = 0.01
    """Expected-Improvement exploration margin (in units of the normalised reward)."""
    candidates: int = 3000
    """Uniform random candidates over which the acquisition is maximised per block."""


@functools.cache
def _random_candidate_ei() -> type:
    """bayes_opt's Expected Improvement maximised over random candidates only (no L-BFGS-B
    polish); the class is made on first use, with bayes_opt's import."""
    from bayes_opt import acquisition

    class RandomCandidateEI(acquisition.ExpectedImprovement):
        def __init__(self, xi: float, candidates: int) -> None:
            super().__init__(xi=xi)  # bayes_opt hands the optimiser's random_state to suggest()
            self._candidates = candidates

        def suggest(
            self,
            gp: Any,
            target_space: Any,
            n_random: int = 10_000,
            n_smart: int = 10,
            fit_gp: bool = True,
            random_state: Any = None,
        ) -> Any:
            fitted = getattr(gp, "X_train_", None)
            current = fitted is not None and len(fitted) == len(target_space)
            return super().suggest(
                gp,
                target_space,
                n_random=self._candidates,
                n_smart=0,
                fit_gp=fit_gp and not current,  # recommend() already fitted it on these blocks
                random_state=random_state,
            )

    return RandomCandidateEI


class GPBO:
    """GP Bayesian optimisation (bayes_opt ask/tell) maximising the measured reward."""

    observes = True
    name = "gp_bo"

    def __init__(
        self,
        rng: np.random.Generator,
        reward: object,
        settings: GPBOSettings = GPBOSettings(),
        bounds: ParameterBounds = TABLE_5_2,
    ) -> None:
        from bayes_opt import BayesianOptimization
        from sklearn.gaussian_process.kernels import Matern, WhiteKernel

        seed = int(rng.integers(0, 2**31 - 1))
        self._opt = BayesianOptimization(
            f=None,
            pbounds={k: (0.0, 1.0) for k in _KEYS},
            acquisition_function=_random_candidate_ei()(settings.xi, settings.candidates),
            random_state=seed,
            verbose=0,
            allow_duplicate_points=True,
        )
        self._opt.set_gp_params(
            kernel=Matern(nu=2.5, length_scale=[0.3, 0.3, 0.3], length_scale_bounds=(0.03, 10.0))
            + WhiteKernel(noise_level=0.1, noise_level_bounds=(1e-5, 10.0)),
            n_restarts_optimizer=0,
        )
        self._rng = rng
        self._reward = reward
        self._settings = settings
        self._bounds = bounds
        self._proposed: FloatArray | None = None
        self._x: list[FloatArray] = []
        self._fitted = -1

    def propose(self) -> FloatArray:
        if len(self._x) < self._settings.initial:
            u = self._rng.uniform(0.0, 1.0, 3)
        else:
            s = self._opt.suggest()
            u = np.array([float(s[k]) for k in _KEYS])
        self._proposed = np.clip(u, 0.0, 1.0)
        return from_unit(self._proposed, self._bounds)

    def observe(self, block: MeasuredBlock) -> None:
        if self._proposed is None:
            raise RuntimeError("observe() before propose()")
        value = float(block.measured_reward(self._reward))
        if np.isfinite(value):
            self._opt.register(
                params={k: float(v) for k, v in zip(_KEYS, self._proposed, strict=True)},
                target=value,
            )
            self._x.append(self._proposed)
        self._proposed = None

    def recommend(self) -> FloatArray:
        if not self._x:
            return mid_box(self._bounds)
        if len(self._x) < 2:
            return from_unit(self._x[0], self._bounds)
        X = np.vstack(self._x)
        fit = self._fitted != len(X)
        pred = self._opt.predict([dict(zip(_KEYS, x, strict=True)) for x in X], fit_gp=fit)
        mean = np.atleast_1d(np.asarray(pred, dtype=float))
        self._fitted = len(X)
        return from_unit(X[int(np.argmax(mean))], self._bounds)
