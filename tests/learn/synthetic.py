"""Small synthetic datasets and matrices shared by the learn/ tests."""

import numpy as np

from elsa_hitl.device import ParameterBounds
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import History, Normalisers, OPIModel
from elsa_hitl.learn.transitions import TransitionSet


def random_set(rng, n_blocks=6, per_block=(3, 9), rated=True):
    """n_blocks consecutive blocks of one participant, random states, parameters, ratings."""
    states = [
        rng.normal(size=(rng.integers(*per_block), 6)) * [3, 0.2, 40, 0.3, 20, 5]
        for _ in range(n_blocks)
    ]
    lo, hi = np.array([0, 3, 10.0]), np.array([0.5, 11, 60.0])
    params = lo + (hi - lo) * rng.random((n_blocks, 3))
    cz = rng.normal(size=n_blocks) if rated else np.zeros(n_blocks)
    return TransitionSet(
        states=states,
        params=params,
        comfort_z=cz,
        assistance_z=rng.normal(size=n_blocks),
        pairs=np.array([(k, k + 1) for k in range(n_blocks - 1)]),
        participant=np.array(["P"] * n_blocks),
        block=np.arange(n_blocks),
    )


def interior_set(rng, n_blocks=6):
    """random_set with parameters well inside Table 5.2 (every box contains 0 strictly)."""
    data = random_set(rng, n_blocks=n_blocks)
    lo, hi = np.array([0.1, 4.0, 20.0]), np.array([0.4, 10.0, 50.0])
    return type(data)(
        data.states,
        lo + (hi - lo) * rng.random((n_blocks, 3)),
        data.comfort_z,
        data.assistance_z,
        data.pairs,
        data.participant,
        data.block,
    )


def random_S(rng, n=10, eps=0.1):
    """A random symmetric S (with bias) whose S_aa block is >= eps I."""
    M = rng.normal(size=(n, n))
    S = (M + M.T) / 2
    B = rng.normal(size=(3, 3))
    S[7:, 7:] = B @ B.T + eps * np.eye(3)
    return S


def model_with(S, bounds=None, scale=None, c_shift=1.0):
    """An OPIModel around a given S: zero state offsets, unit (or given) state scales."""
    cfg = OPIConfig() if bounds is None else OPIConfig(bounds=bounds)
    norm = Normalisers(
        np.zeros(6),
        np.ones(6) if scale is None else scale,
        (bounds or ParameterBounds()).half_range,
    )
    return OPIModel(
        S=S,
        normalisers=norm,
        c_shift=c_shift,
        config=cfg,
        history=History([1.0], ["CLARABEL"], [S], "converged", 0),
    )
