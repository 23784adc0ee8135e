"""Policy evaluation: the least-squares Bellman fit of S (Eqs. 2.7, 5.13-5.14, 6.2).

For every pseudo-transition (i in block k, j in block k+1; Eq. 7.1) of real transition t with
action a_k, the Bellman residual of the current policy pi is

    e_ij = Q(s_i, a_k) - gamma Q(s_j, pi(s_j)) - U_ij                          (Eq. 6.4)
         = x_i . theta + rho_i - (gamma y_j . theta + q_j),

with x_i = features of mu(s_i, a_k), y_j = features of mu(s_j, pi(s_j)) (see quadratic.py)
and -U_ij = rho_i - q_j (see costs.py). Evaluation solves

    min_theta  sum_ij e_ij^2 + lambda_reg ||S||_F^2   s.t.   S_aa >= sdp_eps I   (Eq. 5.14).

Two ways to the same sum, in this order in the module:
1. materialised (the reference form, for tests, histograms and the benchmark): one row per
   pair, `residual_rows` / `bellman_residuals`;
2. the Gram route the fit uses (design decision 4): e_ij is linear in the 55 entries theta of
   S, so the sum over the n_k n_{k+1} pairs of a block pair follows exactly from per-block sums
   of x, x x^T, y, y y^T and their products with rho and q; the solver sees a 55 x 55 Gram
   matrix and a vector, whatever the number of pairs. Tests check it against route 1.
The SDP is solved by cvxpy (CLARABEL, then SCS), parametrised so it is canonicalised once.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi.costs import CostModel
from elsa_hitl.learn.opi.quadratic import (
    features_of,
    lift_matrix,
    matrix_to_theta,
    mu_layout,
    svec_weights,
    theta_to_matrix,
)
from elsa_hitl.learn.opi.scaling import Normalisers, block_mu, q_mu
from elsa_hitl.learn.transitions import TransitionSet

if TYPE_CHECKING:  # cvxpy is imported where an SDP is built or solved: a process that only
    import cvxpy as cp  # recommends from a saved model (elsa-hitl recommend) starts 0.8 s sooner

FloatArray = NDArray[np.float64]


SOLVER_OPTIONS: dict[str, dict[str, Any]] = {
    "CLARABEL": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10},
    "SCS": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 200_000},
}
"""Accuracy settings per solver (SCS is first-order: its defaults are too loose here)."""


class SolverError(RuntimeError):
    """Every configured solver failed on a policy-evaluation problem."""


def current_features(
    data: TransitionSet, k: int, a_tilde: FloatArray, norm: Normalisers, config: OPIConfig
) -> FloatArray:
    """x_i for the states of block k, all with that block's action a_k (3,), normalised;
    shape (n_k, 55) for the thesis's mu (n_mu (n_mu + 1) / 2 in general)."""
    return features_of(block_mu(data, k, a_tilde, norm, config))


# --------------------------------------------------------------------------- 1. materialised


def residual_rows(
    data: TransitionSet,
    norm: Normalisers,
    costs: CostModel,
    next_actions: list[FloatArray],
    config: OPIConfig,
) -> tuple[FloatArray, FloatArray]:
    """Materialised design: rows r_ij = x_i - gamma y_j and offsets o_ij = rho_i - q_j with
    e_ij = r_ij . theta + o_ij, shapes (N_pairs, 55) and (N_pairs,).

    next_actions[b] holds pi(s_j) (normalised) for the states of block b, shape (n_b, 3).
    For tests and the benchmark only: the fit never needs it."""
    rows, offs = [], []
    a_t = norm.actions(data.actions)
    for t, (k, j) in enumerate(data.pairs):
        x = current_features(data, k, a_t[t], norm, config)
        y = features_of(block_mu(data, j, next_actions[j], norm, config))
        rows.append((x[:, None, :] - config.gamma * y[None, :, :]).reshape(-1, x.shape[1]))
        offs.append((costs.rho(t, k)[:, None] - costs.q(j)[None, :]).ravel())
    return np.vstack(rows), np.concatenate(offs)


def bellman_residuals(
    S: FloatArray,
    data: TransitionSet,
    norm: Normalisers,
    costs: CostModel,
    next_actions: list[FloatArray],
    config: OPIConfig,
) -> FloatArray:
    """e_ij (Eq. 6.4) for every pseudo-transition, in the order of `residual_rows`,
    shape (N_pairs,) (materialised values, for histograms and the RMSE)."""
    theta = matrix_to_theta(S)
    out = []
    a_t = norm.actions(data.actions)
    for t, (k, j) in enumerate(data.pairs):
        qa = current_features(data, k, a_t[t], norm, config) @ theta
        qb = features_of(block_mu(data, j, next_actions[j], norm, config)) @ theta
        rho = costs.rho(t, k)
        out.append(((qa + rho)[:, None] - (config.gamma * qb - costs.h_next[j])[None, :]).ravel())
    return np.concatenate(out)


# --------------------------------------------------------------------------- 2. Gram route


@dataclass(frozen=True)
class Gram:
    """sum_ij e_ij^2 = theta^T G theta + 2 lin^T theta + c, over every pseudo-transition."""

    G: FloatArray
    """(55, 55) symmetric PSD."""
    lin: FloatArray
    """(55,)."""
    c: float
    n_pairs: int
    """Number of pseudo-transitions summed."""


@dataclass(frozen=True)
class CurrentSums:
    """The policy-independent half of the Gram sums, per real transition t (current block k):
    sum_i x_i (T, 55), sum_i rho_i (T,) and n_k (T,), with the terms that do not involve the
    next block already summed over t: sum_t n_j sum_i x_i x_i^T (55, 55), sum_t n_j sum_i
    x_i rho_i (55,) and sum_t n_j sum_i rho_i^2 (n_j the size of t's next block)."""

    xsum: FloatArray
    rho_sum: FloatArray
    n: NDArray[np.int64]
    xx_weighted: FloatArray
    xrho_weighted: FloatArray
    rho_sq_weighted: float


def current_sums(
    data: TransitionSet, norm: Normalisers, costs: CostModel, config: OPIConfig
) -> CurrentSums:
    """The current-block half of the Gram sums; computed once per training run."""
    a_t = norm.actions(data.actions)
    p = config.n_mu * (config.n_mu + 1) // 2
    xsum, rho_sum, n = np.zeros((len(data.pairs), p)), np.zeros(len(data.pairs)), []
    xx, xrho, rho_sq = np.zeros((p, p)), np.zeros(p), 0.0
    for t, (k, j) in enumerate(data.pairs):
        x = current_features(data, k, a_t[t], norm, config)
        rho = costs.rho(t, k)
        nj = len(data.states[j])
        xx += nj * (x.T @ x)
        xrho += nj * (x.T @ rho)
        rho_sq += nj * float(rho @ rho)
        xsum[t], rho_sum[t] = x.sum(axis=0), float(rho.sum())
        n.append(len(data.states[k]))
    return CurrentSums(xsum, rho_sum, np.asarray(n, dtype=np.int64), xx, xrho, rho_sq)


def gram(
    data: TransitionSet,
    norm: Normalisers,
    costs: CostModel,
    next_actions: list[FloatArray],
    config: OPIConfig,
    current: CurrentSums | None = None,
) -> Gram:
    """The exact sum of squared Bellman residuals over all pairs from per-block sums.

    For one block pair, with n_i, n_j states, sum_ij (x_i.th + rho_i - gamma y_j.th - q_j)^2
    expands into n_j sum x x^T + n_i gamma^2 sum y y^T - gamma (sum x)(sum y)^T - transpose
    (quadratic), n_j sum x rho + n_i gamma sum y q - sum x sum q - gamma sum y sum rho (linear)
    and n_j sum rho^2 + n_i sum q^2 - 2 sum rho sum q (constant). Summed over the real
    transitions t = (k, j): the n_j terms are policy-independent (`current_sums`); the n_i
    terms weight each next block b's sums by w_b = sum of n_k over the transitions into b, so
    the whole next-state half is one pass over the states of the next blocks (features y of
    mu(s_j, pi(s_j)) for all of them at once) and a few matrix products.

    next_actions[b] holds pi(s_j) (normalised) for the states of block b, shape (n_b, 3);
    `current` (from current_sums) saves recomputing the policy-independent half.
    """
    cur = current or current_sums(data, norm, costs, config)
    gamma = config.gamma
    nxt = np.asarray(data.pairs[:, 1], dtype=np.int64)
    blocks, into = np.unique(nxt, return_inverse=True)  # the next blocks; t -> its index
    sizes = np.array([len(data.states[b]) for b in blocks])
    y = features_of(
        q_mu(
            np.vstack([data.states[b] for b in blocks]),
            np.repeat(np.asarray(data.params, dtype=float)[blocks], sizes, axis=0),
            np.vstack([next_actions[b] for b in blocks]),
            norm,
            config,
        )
    )
    q = np.concatenate([costs.q(int(b)) for b in blocks])
    member = np.repeat(np.arange(len(blocks)), sizes)
    if not sizes.all():
        raise ValueError("gram: a next block without states (train on trainable data only)")
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])  # each next block's states, in order

    def per_block(values: FloatArray) -> FloatArray:
        return np.asarray(np.add.reduceat(values, starts, axis=0), dtype=float)

    ysum, yq, qsum, qq = per_block(y), per_block(y * q[:, None]), per_block(q), per_block(q * q)
    w = np.bincount(into, weights=cur.n.astype(float), minlength=len(blocks))  # (B,)
    ys_t, qs_t = ysum[into], qsum[into]  # per transition
    cross = cur.xsum.T @ ys_t
    yw = y * np.sqrt(w)[member][:, None]  # sum_b w_b Y_b^T Y_b = yw^T yw, exactly symmetric
    G = cur.xx_weighted + gamma**2 * (yw.T @ yw) - gamma * (cross + cross.T)
    lvec = cur.xrho_weighted + gamma * (w @ yq) - cur.xsum.T @ qs_t - gamma * (ys_t.T @ cur.rho_sum)
    c = cur.rho_sq_weighted + float(w @ qq) - 2.0 * float(cur.rho_sum @ qs_t)
    pairs = int(cur.n @ sizes[into])
    return Gram(G, lvec, c, pairs)


# --------------------------------------------------------------------------- the SDP


@dataclass(frozen=True)
class _EvaluationProblem:
    """The policy-evaluation SDP with its data as cvxpy Parameters (DPP), so cvxpy
    canonicalises it once and later solves only substitute the new data."""

    problem: cp.Problem
    theta: cp.Variable
    root: cp.Parameter
    """R with R^T R = P (the scaled, regularised Gram matrix), shape (p, p)."""
    lin: cp.Parameter
    """The scaled linear term, shape (p,)."""


def fresh_evaluation_problems() -> None:
    """Forget the cached, warm-started evaluation problems, so that the next fit starts from a
    newly canonicalised problem: a training run then gives the same result whatever the
    process solved before it (the solver keeps warm state between solves of one problem).
    `train` calls it at its start; within one run the cache still saves the canonicalisation."""
    _evaluation_problem.cache_clear()


@functools.lru_cache(maxsize=16)
def _evaluation_problem(n: int, actions: tuple[int, int], sdp_eps: float) -> _EvaluationProblem:
    import cvxpy as cp

    p = n * (n + 1) // 2
    theta = cp.Variable(p)
    root = cp.Parameter((p, p))
    lin = cp.Parameter(p)
    S = cp.reshape(lift_matrix(n) @ theta, (n, n), order="C")  # type: ignore[attr-defined]
    a0, a1 = actions
    Saa = S[a0:a1, a0:a1]
    constraints = [(Saa + Saa.T) / 2 - sdp_eps * np.eye(a1 - a0) >> 0]
    objective = cp.Minimize(cp.sum_squares(root @ theta) + 2 * lin @ theta)  # type: ignore[attr-defined]
    return _EvaluationProblem(cp.Problem(objective, constraints), theta, root, lin)


@functools.lru_cache(maxsize=16)
def _psd_constraint(n: int, actions: tuple[int, int]) -> tuple[Any, FloatArray]:
    """Clarabel's A (sparse, -`_psd_rows`) and svec(I) of the action block's PSD cone."""
    from scipy import sparse

    d = actions[1] - actions[0]
    eye = np.array([1.0 if row == col else 0.0 for col in range(d) for row in range(col + 1)])
    return sparse.csc_matrix(-_psd_rows(n, actions)), eye


def _psd_rows(n: int, actions: tuple[int, int]) -> FloatArray:
    """A (m, p) with A theta = Clarabel's scaled svec of S_aa(theta): the upper triangle of
    the action block by columns, off-diagonal entries times sqrt(2) (PSDTriangleConeT)."""
    r, c = np.triu_indices(n)
    a0, a1 = actions
    d = a1 - a0
    rows = []
    for col in range(d):
        for row in range(col + 1):
            i, j = a0 + row, a0 + col
            e = np.zeros(r.size)
            e[int(np.flatnonzero((r == min(i, j)) & (c == max(i, j)))[0])] = (
                1.0 if row == col else np.sqrt(2.0)
            )
            rows.append(e)
    return np.array(rows)


def _solve_clarabel(
    P: FloatArray, lin: FloatArray, n: int, actions: tuple[int, int], sdp_eps: float
) -> tuple[FloatArray | None, str]:
    """The evaluation SDP handed to Clarabel directly (its own conic form, no modelling
    layer): min 1/2 theta^T (2P) theta + (2 l)^T theta  s.t.  svec(S_aa - eps I) in the PSD
    cone, i.e. -A theta + s = -eps svec(I), s in K. cvxpy's canonicalisation of the same
    problem cost more than the solve itself (bench_ablation). Returns theta (None when not
    solved) and the status: "optimal", "inaccurate" or Clarabel's status name."""
    import clarabel
    from scipy import sparse

    A, eye = _psd_constraint(n, actions)
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    for key, value in SOLVER_OPTIONS["CLARABEL"].items():
        setattr(settings, key, value)
    solver = clarabel.DefaultSolver(
        sparse.csc_matrix(np.triu(2.0 * P)),
        2.0 * lin,
        A,
        -sdp_eps * eye,
        [clarabel.PSDTriangleConeT(actions[1] - actions[0])],
        settings,
    )
    solution = solver.solve()
    status = str(solution.status)
    if status == "Solved":
        return np.asarray(solution.x, dtype=float), "optimal"
    if status == "AlmostSolved":
        return np.asarray(solution.x, dtype=float), "inaccurate"
    return None, status


def gram_root(P: FloatArray) -> FloatArray:
    """R (p, p) with R^T R = P for a symmetric PSD P, from its eigendecomposition (a Gram
    matrix can be singular, where Cholesky fails; round-off negatives are set to 0)."""
    w, V = np.linalg.eigh(P)
    return np.asarray(np.sqrt(np.clip(w, 0.0, None))[:, None] * V.T, dtype=float)


def solve_evaluation(
    G: FloatArray,
    lvec: FloatArray,
    n_pairs: int,
    config: OPIConfig,
    solvers: tuple[str, ...] | None = None,
) -> tuple[FloatArray, str]:
    """min theta^T G theta + 2 l^T theta + lambda_reg ||S||_F^2  s.t.  S_aa >= sdp_eps I.

    Everything is divided by n_pairs for conditioning (the minimiser is unchanged); the
    quadratic term is passed as ||R theta||^2 with R^T R = P so that the problem is
    parametrised (DPP) and reused across OPI iterations. Returns S and the name of the solver
    that succeeded, suffixed " (inaccurate)" when it reached only its reduced accuracy
    (cvxpy's OPTIMAL_INACCURATE, accepted); raises SolverError when all fail.
    """
    n = config.n_mu
    scale = 1.0 / max(n_pairs, 1)
    P = (G + config.lambda_reg * np.diag(svec_weights(n))) * scale
    P = (P + P.T) / 2.0
    _, _, aa = mu_layout(config)
    actions = (int(aa.start), int(aa.stop))
    errors = []
    for name in solvers or config.solvers:
        if name == "CLARABEL":  # directly: the modelling layer is the slow part
            theta, status = _solve_clarabel(P, lvec * scale, n, actions, float(config.sdp_eps))
            if theta is not None:
                label = name if status == "optimal" else f"{name} (inaccurate)"
                return theta_to_matrix(theta, n), label
            errors.append(f"{name}: status {status}")
            continue
        import cvxpy as cp

        ev = _evaluation_problem(n, actions, float(config.sdp_eps))
        ev.root.value = gram_root(P)
        ev.lin.value = lvec * scale
        try:
            with warnings.catch_warnings():  # reported through the returned name instead
                warnings.filterwarnings("ignore", message="Solution may be inaccurate")
                ev.problem.solve(solver=name, **SOLVER_OPTIONS.get(name, {}))  # type: ignore[no-untyped-call]
        except (cp.error.SolverError, ValueError) as exc:
            errors.append(f"{name}: {exc}")
            continue
        status, value = ev.problem.status, ev.theta.value
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and value is not None:
            label = name if status == cp.OPTIMAL else f"{name} (inaccurate)"
            return theta_to_matrix(np.asarray(value, float), n), label
        errors.append(f"{name}: status {status}")
    raise SolverError("policy evaluation failed with every solver: " + "; ".join(errors))
