"""Policy improvement: the exact greedy step over the admissible box (Eqs. 5.4, 5.15).

pi(s) = argmin_a Q(s, a) = argmin_a  a^T S_aa a + 2 a^T (S_as s + S_a1)  over the state's own
box lo <= a <= hi, lo = p_min - p, hi = p_max - p for the block parameters p (Eq. 5.4), in
normalised units. The problem is a convex 3-D QP (S_aa > 0 by Eq. 5.14), solved exactly for
every state by enumerating the 27 faces of the box (design decision 5), in compiled scalar
code (`box_qp_kernel`).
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

_FACES = np.array(list(itertools.product((0, 1, 2), repeat=3)), dtype=np.int64)
"""The 27 faces of a 3-D box: per coordinate 0 free, 1 at the lower, 2 at the upper bound."""


def greedy_actions(
    S: FloatArray,
    s_tilde: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    config: OPIConfig,
) -> FloatArray:
    """Exact minimiser of Q(s, .) over the box [lo, hi] for every state (Eq. 5.15).

    s_tilde (m, n_state) the state part of mu, lo/hi (m, 3) the box of its action part
    (normalised; `greedy_updates` maps post-decision coordinates) -> (m, 3). Enumerates the 27
    faces of the box (each coordinate free, at its lower or at its upper bound); on each
    face the free coordinates solve the restricted stationarity equations; the best feasible
    candidate (the interior one whenever it is inside) is the global minimum of this convex
    problem (S_aa > 0). Compiled, state by state in scalar code: `box_qp_kernel.box_qp`.
    """
    from elsa_hitl.learn.opi.box_qp_kernel import box_qp

    bias, ss, aa = mu_layout(config)
    if config.n_actions != _FACES.shape[1]:
        raise ValueError(f"greedy_actions handles 3 actions, not {config.n_actions}")
    m = s_tilde.shape[0]
    if s_tilde.shape != (m, ss.stop - ss.start) or lo.shape != (m, 3) or hi.shape != (m, 3):
        raise ValueError(
            f"greedy_actions: states {s_tilde.shape}, boxes {lo.shape} and {hi.shape} do not "
            f"fit {m} states of {ss.stop - ss.start} features and 3 actions"
        )
    Saa = np.ascontiguousarray(S[aa, aa], dtype=np.float64)
    out = np.empty((m, config.n_actions))
    solved = box_qp(
        Saa,
        np.ascontiguousarray(S[aa, ss], dtype=np.float64),
        np.ascontiguousarray(S[aa, bias], dtype=np.float64)
        if bias is not None
        else np.zeros(config.n_actions),
        np.ascontiguousarray(s_tilde, dtype=np.float64),
        np.ascontiguousarray(lo, dtype=np.float64),
        np.ascontiguousarray(hi, dtype=np.float64),
        _FACES,
        out,
    )
    if not solved:
        raise np.linalg.LinAlgError(
            f"greedy_actions: the action block S_aa {Saa.tolist()} has a singular principal "
            "block, so a face of the box has no stationary point (S_aa must be positive "
            "definite, Eq. 5.14)"
        )
    return out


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
