"""The policy-iteration loop and its stop rule (Section 6.4; Appendix B.2).

Starting from the zero policy, each iteration evaluates the current policy (a fit of S,
evaluation.py), records ||S(i) - S(i-1)||_F (Eq. 6.3) and improves the policy greedily
(improvement.py). It stops on strict convergence or on the plateau / limit-cycle /
no-progress detectors; S_best is the iterate with the smallest ||dS||_F (design decision 8).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi.costs import CostModel
from elsa_hitl.learn.opi.evaluation import current_sums, gram, solve_evaluation
from elsa_hitl.learn.opi.improvement import all_greedy
from elsa_hitl.learn.opi.scaling import Normalisers
from elsa_hitl.learn.transitions import TransitionSet

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class History:
    """Per iteration: ||S(i) - S(i-1)||_F, the solver used, and the iterates."""

    delta: list[float]
    """||S(i) - S(i-1)||_F (Eq. 6.3), S(0) = 0."""
    solver: list[str]
    """Name of the solver that succeeded, " (inaccurate)" when at reduced accuracy."""
    S: list[FloatArray]
    """The iterates S(i), each (n_mu, n_mu)."""
    stop_rule: str
    """converged, limit_cycle, plateau, no_progress or max_iterations."""
    best: int
    """Index (0-based) into delta/S of S_best."""


NEIGHBOURHOOD_STOPS = ("limit_cycle", "plateau", "no_progress")
"""Stop rules that end a run in the neighbourhood of a fixed point, Appendix B's second phase
(the residual band); a run stopped by max_iterations was still contracting, one stopped by
`converged` reached the strict tolerance."""


def residual_band(history: History, start: int) -> tuple[float, float] | None:
    """Range of ||dS||_F from iteration `start` (1-based) on (Appendix B.2's residual band),
    or None when the run never reached it (no neighbourhood stop fired) or has no iterate
    from `start` on."""
    d = np.asarray(history.delta[start - 1 :])
    if history.stop_rule not in NEIGHBOURHOOD_STOPS or not d.size:
        return None
    return float(d.min()), float(d.max())


def stop_rule(delta: list[float], config: OPIConfig) -> str | None:
    """The rule that stops the loop after these ||dS||_F values (Appendix B.2), or None.

    converged: the last < tol; limit_cycle: for some period 2..cycle_max_period, the last
    cycle_repeats periods repeat within cycle_rtol (and the history is not monotone);
    plateau: max - min over stagnation_window < stagnation_atol; no_progress: no new
    minimum for stagnation_patience iterations."""
    h = np.asarray(delta)
    if h[-1] < config.tol:
        return "converged"
    for period in range(2, config.cycle_max_period + 1):
        span = period * config.cycle_repeats
        if h.size >= span + period:
            recent = h[-(span + period) :]
            steps = np.diff(recent)
            if not ((steps > 0).any() and (steps < 0).any()):
                continue  # a monotone approach is progress, not a cycle
            lagged = np.abs(recent[period:] - recent[:-period])
            if np.all(lagged <= config.cycle_rtol * np.maximum(recent[period:], 1e-12)):
                return "limit_cycle"
    w = config.stagnation_window
    if h.size >= w and np.ptp(h[-w:]) < config.stagnation_atol:
        return "plateau"
    best_at = int(np.argmin(h))
    if h.size - 1 - best_at >= config.stagnation_patience:
        return "no_progress"
    return None


def policy_iteration(
    data: TransitionSet, norm: Normalisers, costs: CostModel, config: OPIConfig
) -> History:
    """Evaluate, record ||dS||_F, improve; until a stop rule fires or n_iterations."""
    actions = [np.zeros((len(s), config.n_actions)) for s in data.states]  # zero policy
    current = current_sums(data, norm, costs, config)
    S_prev = np.zeros((config.n_mu, config.n_mu))
    deltas: list[float] = []
    solvers: list[str] = []
    iterates: list[FloatArray] = []
    stop = "max_iterations"
    for _ in range(config.n_iterations):
        g = gram(data, norm, costs, actions, config, current)
        S, solver = solve_evaluation(g.G, g.lin, g.n_pairs, config)  # evaluation (Eq. 5.13)
        deltas.append(float(np.linalg.norm(S - S_prev)))
        solvers.append(solver)
        iterates.append(S)
        actions = all_greedy(S, data, norm, config)  # improvement (Eq. 5.15)
        S_prev = S
        rule = stop_rule(deltas, config)
        if rule is not None:
            stop = rule
            break
    return History(deltas, solvers, iterates, stop, int(np.argmin(deltas)))
