"""Policy improvement: the exact greedy step over the admissible box (Eqs. 5.4, 5.15).

pi(s) = argmin_a Q(s, a) = argmin_a  a^T S_aa a + 2 a^T (S_as s + S_a1)  over the state's own
box lo <= a <= hi, lo = p_min - p, hi = p_max - p for the block parameters p (Eq. 5.4), in
normalised units. The problem is a convex 3-D QP (S_aa > 0 by Eq. 5.14), solved exactly for
all states at once by enumerating the 27 faces of the box (design decision 5).
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi.quadratic import mu_layout
from elsa_hitl.learn.opi.scaling import Normalisers, q_actions, q_states
from elsa_hitl.learn.transitions import TransitionSet

FloatArray = NDArray[np.float64]

_FACES = np.array(list(itertools.product((0, 1, 2), repeat=3)))
"""The 27 faces of a 3-D box: per coordinate 0 free, 1 at the lower, 2 at the upper bound."""
_FREE_SETS, _FACE_SET = np.unique(_FACES == 0, axis=0, return_inverse=True)
"""The 8 sets of free coordinates, and the set of each face (faces differ in where the fixed
coordinates sit, not in the map of the free ones)."""
_AT_LOWER = (_FACES == 1).astype(float)[:, :, None]
_AT_UPPER = (_FACES == 2).astype(float)[:, :, None]
"""(27, 3, 1): which coordinates each face fixes at the lower / the upper bound."""


def _face_maps(Saa: FloatArray) -> FloatArray:
    """Per face f, M_f (d, d) = -E_F S_FF^-1 E_F^T for its free coordinates F, so that the
    face's stationary point is a = a_fix + M_f (lin + S_aa a_fix); shape (27, d, d). One
    inverse per set of free coordinates (7 of them; none for the vertices)."""
    d = Saa.shape[0]
    maps = np.zeros((len(_FREE_SETS), d, d))
    for k, mask in enumerate(_FREE_SETS):
        free = np.flatnonzero(mask)
        if free.size:
            maps[k][np.ix_(free, free)] = -np.linalg.inv(Saa[np.ix_(free, free)])
    return maps[_FACE_SET.ravel()]


def greedy_actions(
    S: FloatArray,
    s_tilde: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    config: OPIConfig,
    chunk: int = 20_000,
) -> FloatArray:
    """Exact minimiser of Q(s, .) over the box [lo, hi] for every state (Eq. 5.15).

    s_tilde (m, n_state) the state part of mu, lo/hi (m, 3) the box of its action part
    (normalised; `greedy_updates` maps post-decision coordinates) -> (m, 3). Enumerates the 27
    faces of the box (each coordinate free, at its lower or at its upper bound); on each
    face the free coordinates solve the restricted stationarity equations; the best feasible
    candidate is the global minimum of this convex problem (S_aa > 0). States are processed
    `chunk` at a time, all faces at once.
    """
    bias, ss, aa = mu_layout(config)
    Saa = S[aa, aa]
    if config.n_actions != _FACES.shape[1]:
        raise ValueError(f"greedy_actions handles 3 actions, not {config.n_actions}")
    maps = _face_maps(Saa)
    out = np.empty((s_tilde.shape[0], config.n_actions))
    for start in range(0, s_tilde.shape[0], chunk):
        part = slice(start, start + chunk)
        # states along the last axis: (faces, coordinates, states)
        lin = S[aa, ss] @ s_tilde[part].T  # S_as s + S_a1, (3, m)
        if bias is not None:
            lin = lin + S[aa, bias][:, None]
        low, high = lo[part].T, hi[part].T
        a_fix = _AT_LOWER * low[None] + _AT_UPPER * high[None]  # (27, 3, m)
        a = a_fix + maps @ (lin[None] + Saa @ a_fix)
        tol = 1e-12 * (1.0 + np.abs(low) + np.abs(high))
        inside = ((a >= low - tol) & (a <= high + tol)).all(axis=1)  # (27, m)
        value = ((Saa @ a + 2.0 * lin[None]) * a).sum(axis=1)  # Q minus a constant
        best = np.argmin(np.where(inside, value, np.inf), axis=0)  # all-free face first:
        out[part] = a[best, :, np.arange(a.shape[2])]  # ties keep the interior point
    return np.clip(out, lo, hi)


def action_box(
    params: FloatArray, norm: Normalisers, config: OPIConfig
) -> tuple[FloatArray, FloatArray]:
    """Normalised admissible box (Eq. 5.4) for parameters (m, 3): (lo, hi), each (m, 3),
    intersected with the trust region |a_i| <= step_limit when `config.step_limit` > 0."""
    lo, hi = config.bounds.action_box(params)
    lo_t, hi_t = norm.actions(lo), norm.actions(hi)
    if config.step_limit > 0:
        lo_t = np.maximum(lo_t, -config.step_limit)
        hi_t = np.minimum(hi_t, config.step_limit)
    return lo_t, hi_t


def greedy_updates(
    S: FloatArray,
    s_q: FloatArray,
    params: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    norm: Normalisers,
    config: OPIConfig,
) -> FloatArray:
    """pi(s) in normalised action units (m, 3) for the state parts s_q (m, n_state) of states
    of blocks at parameters params (m, 3), each in its action box [lo, hi] (m, 3).

    With the thesis's mu the QP variable is the action itself; with a post-decision mu it is
    p_tilde + a_tilde over the shifted box, and the action is recovered by subtracting p_tilde
    (the same problem in other coordinates)."""
    if not config.post_decision:
        return greedy_actions(S, s_q, lo, hi, config)
    shift = q_actions(np.zeros_like(lo), params, norm, config)
    x = greedy_actions(S, s_q, lo + shift, hi + shift, config)
    return np.asarray(np.clip(x - shift, lo, hi), dtype=float)


def state_boxes(
    data: TransitionSet, norm: Normalisers, config: OPIConfig
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Every state of every block with its block's parameters and box (Eq. 5.4):
    (s_q, params, lo, hi): the state part of mu (n_states, n_state), the parameters
    (n_states, 3, physical) and the normalised action box (n_states, 3) each."""
    sizes = [len(s) for s in data.states]
    params = np.repeat(data.params, sizes, axis=0)
    lo, hi = action_box(params, norm, config)
    return q_states(np.vstack(data.states), params, norm, config), params, lo, hi


def all_greedy(
    S: FloatArray, data: TransitionSet, norm: Normalisers, config: OPIConfig
) -> list[FloatArray]:
    """pi(s) for every state of every block, each in its own block's box (one batched QP);
    per block b an array (n_b, 3), normalised units."""
    s_q, params, lo, hi = state_boxes(data, norm, config)
    acts = greedy_updates(S, s_q, params, lo, hi, norm, config)
    return np.split(acts, np.cumsum([len(s) for s in data.states])[:-1])
