"""Offline Policy Iteration with a quadratic Q-function (Sections 5.6, 6.4; Appendices B, E).

Q(s, a) = mu^T S mu with mu = [1; s; a] (Eqs. 5.11-5.12, 6.1), s and a normalised. Read the
modules in this order, which is the thesis's:

* `quadratic`: mu, S and its 55 unique entries theta, Q = mu^T S mu;
* `scaling`: the normalised states and actions (Section 6.4, design decision 2);
* `costs`: the immediate cost U_ij of every pseudo-transition from the rewards of
  `elsa_hitl.learn.reward` (Eqs. 5.6-5.10), block-structured;
* `evaluation`: policy evaluation, the Bellman least-squares SDP (Eqs. 5.13-5.14, 6.2): the
  materialised residual first, then the exact Gram form the fit uses (design decision 4);
* `improvement`: policy improvement, the exact box-constrained QP (Eqs. 5.4, 5.15);
* `loop`: policy iteration and its stop rule (Section 6.4, Eq. 6.3, Appendix B.2);
* `model`: `train`, the trained `OPIModel` (save, load, recommend), Appendix E's identity.

Every name below is importable from `elsa_hitl.learn.opi` directly.
"""

from elsa_hitl.learn.config import config_from_params
from elsa_hitl.learn.opi.costs import CostModel, cost_model, mean_pair_cost
from elsa_hitl.learn.opi.evaluation import (
    SOLVER_OPTIONS,
    CurrentSums,
    Gram,
    SolverError,
    bellman_residuals,
    current_sums,
    gram,
    gram_root,
    residual_rows,
    solve_evaluation,
)
from elsa_hitl.learn.opi.improvement import action_box, all_greedy, greedy_actions, greedy_updates
from elsa_hitl.learn.opi.loop import History, policy_iteration, stop_rule
from elsa_hitl.learn.opi.model import OPIModel, appendix_e_identity, train
from elsa_hitl.learn.opi.quadratic import (
    build_mu,
    features_of,
    matrix_to_theta,
    mu_layout,
    q_value,
    svec_weights,
    theta_to_matrix,
)
from elsa_hitl.learn.opi.scaling import Normalisers, fit_normalisers

__all__ = [
    "SOLVER_OPTIONS",
    "CostModel",
    "CurrentSums",
    "Gram",
    "History",
    "Normalisers",
    "OPIModel",
    "SolverError",
    "action_box",
    "all_greedy",
    "appendix_e_identity",
    "bellman_residuals",
    "build_mu",
    "config_from_params",
    "cost_model",
    "current_sums",
    "features_of",
    "fit_normalisers",
    "gram",
    "gram_root",
    "greedy_actions",
    "greedy_updates",
    "matrix_to_theta",
    "mean_pair_cost",
    "mu_layout",
    "policy_iteration",
    "q_value",
    "residual_rows",
    "solve_evaluation",
    "stop_rule",
    "svec_weights",
    "theta_to_matrix",
    "train",
]
