"""Offline Policy Iteration with a quadratic Q-function (Sections 5.6, 6.4; Appendices B, E).

Q(s, a) = mu^T S mu with mu = [1; s; a] (Eqs. 5.11-5.12, 6.1), s and a normalised.

Policy evaluation (Eqs. 2.7, 5.13, 6.2) fits S by least squares on the Bellman residual of
every pseudo-transition (i in block k, j in block k+1; Eq. 7.1),

    e_ij = Q(s_i, a_k) - gamma Q(s_j, pi(s_j)) - U_ij,

minimising sum_ij e_ij^2 + lambda_reg ||S||_F^2 subject to S_aa >= sdp_eps I (Eq. 5.14), in
cvxpy (CLARABEL, then SCS). The residual is linear in the 55 unique entries theta of S,
e_ij = x_i . theta + rho_i - (gamma y_j . theta + q_j), so the sum over the n_k n_{k+1} pairs of a
block pair follows exactly from per-block sums of x, x x^T, y, y y^T and their products with
rho and q (design decision 4): the problem handed to the solver is a 55 x 55 Gram matrix and
a vector, whatever the number of pairs.

Policy improvement (Eq. 5.15) is the exact box-constrained QP
min_a a^T S_aa a + 2 a^T (S_as s + S_a1) over the state's own admissible box (Eq. 5.4),
solved for all states at once by enumerating the 27 faces of the 3-D box.

The loop (Section 6.4) starts from the zero policy, records ||S(i) - S(i-1)||_F (Eq. 6.3),
stops on strict convergence or on the plateau / limit-cycle / no-progress detectors
(Appendix B.2), and keeps S_best, the iterate with the smallest ||dS||_F (design decision 8).
"""

from __future__ import annotations

import functools
import itertools
import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cvxpy as cp
import numpy as np
from numpy.typing import ArrayLike, NDArray

from elsa_hitl.gait.features import FEATURES
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.reward import action_penalty, cost_shift, human_reward, state_penalty
from elsa_hitl.learn.transitions import TransitionSet

FloatArray = NDArray[np.float64]


SOLVER_OPTIONS: dict[str, dict[str, Any]] = {
    "CLARABEL": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10},
    "SCS": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 200_000},
}
"""Accuracy settings per solver (SCS is first-order: its defaults are too loose here)."""


class SolverError(RuntimeError):
    """Every configured solver failed on a policy-evaluation problem."""


# --------------------------------------------------------------------------- layout of mu


def mu_layout(config: OPIConfig) -> tuple[int | None, slice, slice]:
    """Indices in mu of the bias (None without), the states and the actions."""
    off = 1 if config.use_bias else 0
    return (
        (0 if config.use_bias else None),
        slice(off, off + config.n_features),
        slice(off + config.n_features, off + config.n_features + config.n_actions),
    )


@functools.lru_cache(maxsize=8)
def _triu(n: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    return np.triu_indices(n)


@functools.lru_cache(maxsize=8)
def _svec_weights(n: int) -> FloatArray:
    r, c = _triu(n)
    return np.where(r == c, 1.0, 2.0)


def svec_weights(n: int) -> FloatArray:
    """1 on the diagonal, 2 off it: <S, M> = sum_(a<=b) w_ab S_ab M_ab for symmetric S, M."""
    return _svec_weights(n).copy()


def features_of(mu: FloatArray) -> FloatArray:
    """x = w * vech(mu mu^T) for rows of mu (m, n) -> (m, n(n+1)/2), so Q = x . theta."""
    n = mu.shape[1]
    r, c = _triu(n)
    return np.asarray(mu[:, r] * mu[:, c] * _svec_weights(n), dtype=float)


def theta_to_matrix(theta: FloatArray, n: int) -> FloatArray:
    """Symmetric S (n, n) from its upper-triangular entries theta."""
    r, c = _triu(n)
    S = np.zeros((n, n))
    S[r, c] = theta
    S[c, r] = theta
    return S


def matrix_to_theta(S: FloatArray) -> FloatArray:
    """Upper-triangular entries of a symmetric matrix."""
    r, c = _triu(S.shape[0])
    return np.asarray(S[r, c], dtype=float)


def build_mu(s: FloatArray, a: FloatArray, config: OPIConfig) -> FloatArray:
    """mu = [1; s; a] per row: s (m, 6), a (m, 3) normalised -> (m, n_mu)."""
    parts = [np.ones((s.shape[0], 1))] if config.use_bias else []
    return np.hstack([*parts, s, a])


# --------------------------------------------------------------------------- normalisers


@dataclass(frozen=True)
class Normalisers:
    """s_tilde = (s - state_offset) / state_scale; a_tilde = a / action_scale."""

    state_offset: FloatArray
    state_scale: FloatArray
    action_scale: FloatArray

    def states(self, s: ArrayLike) -> FloatArray:
        return np.asarray(
            (np.asarray(s, float) - self.state_offset) / self.state_scale, dtype=float
        )

    def actions(self, a: ArrayLike) -> FloatArray:
        return np.asarray(np.asarray(a, float) / self.action_scale, dtype=float)

    def to_dict(self) -> dict[str, list[float]]:
        return {
            k: getattr(self, k).tolist() for k in ("state_offset", "state_scale", "action_scale")
        }


def fit_normalisers(data: TransitionSet, config: OPIConfig) -> Normalisers:
    """From the current and next states of the training transitions (Section 6.4)."""
    used = np.unique(data.pairs.ravel())
    allstates = np.vstack([data.states[b] for b in used])
    if config.state_scaling == "max_abs":
        offset = np.zeros(allstates.shape[1])
        scale = np.abs(allstates).max(axis=0)
    else:
        lo, hi = allstates.min(axis=0), allstates.max(axis=0)
        offset, scale = (hi + lo) / 2.0, (hi - lo) / 2.0
    scale = np.where(scale > 0, scale, 1.0)
    return Normalisers(offset, scale, config.bounds.half_range)


# --------------------------------------------------------------------------- costs


@dataclass(frozen=True)
class CostModel:
    """U_ij = c_shift - g_k - h_i^current - h_j^next (Eqs. 5.6-5.10), block-structured."""

    c_shift: float
    g: FloatArray
    """Per real transition: the block-level part of the reward, shape (T,)."""
    h_current: list[FloatArray]
    """Per block: per-state reward part when the state is the current one."""
    h_next: list[FloatArray]
    """Per block: per-state reward part when the state is the next one."""


def cost_model(
    data: TransitionSet, norm: Normalisers, config: OPIConfig, c_shift: float | None = None
) -> CostModel:
    """Rewards of Eqs. 5.6-5.8 split into block and state parts, and the cost shift (5.10).

    c_shift: a shift fitted elsewhere (validation folds use the training folds' own);
    by default the shift of Eq. 5.10 on `data`."""
    w = np.asarray(config.feature_weights, float)
    lam = config.lambda_h
    R = config.action_cost
    a_t = norm.actions(data.actions)
    hum = human_reward(data.comfort_z, data.assistance_z, config.alpha)
    outcome = data.pairs[:, 1] if config.reward_on == "next" else data.pairs[:, 0]
    human = hum[outcome]
    if np.isnan(human).any() and lam > 0:
        bad = np.flatnonzero(np.isnan(human))
        raise ValueError(
            f"real transitions {bad.tolist()} have an unrated outcome block; drop them first"
        )
    g = -(1 - lam) * action_penalty(a_t, R) + lam * np.nan_to_num(human)
    pen = [-(1 - lam) * state_penalty(norm.states(s), w) for s in data.states]
    zero = [np.zeros(len(s)) for s in data.states]
    h_cur, h_nxt = (zero, pen) if config.reward_on == "next" else (pen, zero)
    best = max(float(g[t] + h_cur[k].max() + h_nxt[j].max()) for t, (k, j) in enumerate(data.pairs))
    shift = cost_shift(best, config.cost_shift_margin) if c_shift is None else float(c_shift)
    return CostModel(shift, g, h_cur, h_nxt)


# --------------------------------------------------------------------------- policy improvement


_FACES = np.array(list(itertools.product((0, 1, 2), repeat=3)))
"""The 27 faces of a 3-D box: per coordinate 0 free, 1 at the lower, 2 at the upper bound."""


def _face_maps(Saa: FloatArray) -> FloatArray:
    """Per face f, M_f (d, d) = -E_F S_FF^-1 E_F^T for its free coordinates F, so that the
    face's stationary point is a = a_fix + M_f (lin + S_aa a_fix); shape (27, d, d)."""
    d = Saa.shape[0]
    maps = np.zeros((len(_FACES), d, d))
    for f, code in enumerate(_FACES):
        free = np.flatnonzero(code == 0)
        if free.size:
            maps[f][np.ix_(free, free)] = -np.linalg.inv(Saa[np.ix_(free, free)])
    return maps


def greedy_actions(
    S: FloatArray,
    s_tilde: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    config: OPIConfig,
    chunk: int = 20_000,
) -> FloatArray:
    """Exact minimiser of Q(s, .) over the box [lo, hi] for every state (Eq. 5.15).

    s_tilde (m, 6), lo/hi (m, 3) in normalised action units -> (m, 3). Enumerates the 27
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
    code = _FACES[:, None, :]
    out = np.empty((s_tilde.shape[0], config.n_actions))
    for start in range(0, s_tilde.shape[0], chunk):
        part = slice(start, start + chunk)
        lin = s_tilde[part] @ S[aa, ss].T
        if bias is not None:
            lin = lin + S[aa, bias][None, :]
        low, high = lo[part], hi[part]
        a_fix = np.where(code == 1, low[None], np.where(code == 2, high[None], 0.0))
        a = a_fix + (lin[None] + a_fix @ Saa) @ maps.transpose(0, 2, 1)
        tol = 1e-12 * (1.0 + np.abs(low) + np.abs(high))
        inside = (a >= low - tol) & (a <= high + tol)
        term = (a @ Saa + 2.0 * lin[None]) * a  # summed over the last axis: Q minus const
        val = np.where(
            inside[..., 0] & inside[..., 1] & inside[..., 2],
            term[..., 0] + term[..., 1] + term[..., 2],
            np.inf,
        )
        best = np.argmin(val, axis=0)  # the all-free face first: ties keep the interior point
        out[part] = a[best, np.arange(lin.shape[0])]
    return np.clip(out, lo, hi)


def action_box(
    params: FloatArray, norm: Normalisers, config: OPIConfig
) -> tuple[FloatArray, FloatArray]:
    """Normalised admissible box (Eq. 5.4) for parameters (m, 3)."""
    lo, hi = config.bounds.action_box(params)
    return norm.actions(lo), norm.actions(hi)


# --------------------------------------------------------------------------- policy evaluation


@dataclass(frozen=True)
class Gram:
    """sum_ij e_ij^2 = theta^T G theta + 2 lin^T theta + c, over every pseudo-transition."""

    G: FloatArray
    lin: FloatArray
    c: float
    n_pairs: int


@dataclass(frozen=True)
class CurrentSums:
    """Per real transition t (current block k): the policy-independent sums over i of
    x_i x_i^T (55, 55), x_i (55,), x_i rho_i (55,), rho_i, rho_i^2, and n_k."""

    xx: list[FloatArray]
    xsum: list[FloatArray]
    xrho: list[FloatArray]
    rho_sum: list[float]
    rho_sq: list[float]
    n: list[int]


def current_sums(
    data: TransitionSet, norm: Normalisers, costs: CostModel, config: OPIConfig
) -> CurrentSums:
    """The current-block half of the Gram sums; computed once per training run."""
    out: CurrentSums = CurrentSums([], [], [], [], [], [])
    a_t = norm.actions(data.actions)
    for t, (k, _) in enumerate(data.pairs):
        sk = norm.states(data.states[k])
        x = features_of(build_mu(sk, np.repeat(a_t[t][None, :], len(sk), 0), config))
        rho = costs.h_current[k] - (costs.c_shift - costs.g[t])
        out.xx.append(x.T @ x)
        out.xsum.append(x.sum(axis=0))
        out.xrho.append(x.T @ rho)
        out.rho_sum.append(float(rho.sum()))
        out.rho_sq.append(float(rho @ rho))
        out.n.append(len(sk))
    return out


def gram(
    data: TransitionSet,
    norm: Normalisers,
    costs: CostModel,
    next_actions: list[FloatArray],
    config: OPIConfig,
    current: CurrentSums | None = None,
) -> Gram:
    """The exact sum of squared Bellman residuals over all pairs from per-block sums.

    next_actions[b] holds pi(s_j) (normalised) for the states of block b, shape (n_b, 3);
    `current` (from current_sums) saves recomputing the policy-independent half.
    """
    cur = current or current_sums(data, norm, costs, config)
    n = config.n_mu
    p = n * (n + 1) // 2
    G = np.zeros((p, p))
    lvec = np.zeros(p)
    c = 0.0
    pairs = 0
    gamma = config.gamma
    y_cache: dict[int, tuple[FloatArray, FloatArray, FloatArray, float, float]] = {}
    for t, (_, j) in enumerate(data.pairs):
        if j not in y_cache:
            sj = norm.states(data.states[j])
            y = features_of(build_mu(sj, next_actions[j], config))
            q = -costs.h_next[j]
            y_cache[j] = (y.T @ y, y.sum(axis=0), y.T @ q, float(q.sum()), float(q @ q))
        yy, ysum, yq, qsum, qq = y_cache[j]
        ni, nj = cur.n[t], len(data.states[j])
        xsum, rsum = cur.xsum[t], cur.rho_sum[t]
        cross = np.outer(xsum, ysum)
        G += nj * cur.xx[t] + ni * gamma**2 * yy - gamma * (cross + cross.T)
        lvec += nj * cur.xrho[t] + ni * gamma * yq - xsum * qsum - gamma * ysum * rsum
        c += nj * cur.rho_sq[t] + ni * qq - 2.0 * rsum * qsum
        pairs += ni * nj
    return Gram(G, lvec, c, pairs)


def residual_rows(
    data: TransitionSet,
    norm: Normalisers,
    costs: CostModel,
    next_actions: list[FloatArray],
    config: OPIConfig,
) -> tuple[FloatArray, FloatArray]:
    """Materialised design: rows r_ij and offsets o_ij with e_ij = r_ij . theta + o_ij.

    Shapes (N_pairs, 55) and (N_pairs,). For tests and the benchmark only: the fit never
    needs it.
    """
    rows, offs = [], []
    a_t = norm.actions(data.actions)
    for t, (k, j) in enumerate(data.pairs):
        sk, sj = norm.states(data.states[k]), norm.states(data.states[j])
        x = features_of(build_mu(sk, np.repeat(a_t[t][None, :], len(sk), 0), config))
        y = features_of(build_mu(sj, next_actions[j], config))
        rho = costs.h_current[k] - (costs.c_shift - costs.g[t])
        q = -costs.h_next[j]
        rows.append((x[:, None, :] - config.gamma * y[None, :, :]).reshape(-1, x.shape[1]))
        offs.append((rho[:, None] - q[None, :]).ravel())
    return np.vstack(rows), np.concatenate(offs)


def bellman_residuals(
    S: FloatArray,
    data: TransitionSet,
    norm: Normalisers,
    costs: CostModel,
    next_actions: list[FloatArray],
    config: OPIConfig,
) -> FloatArray:
    """e_ij for every pseudo-transition (materialised values, for histograms), (N_pairs,)."""
    theta = matrix_to_theta(S)
    out = []
    a_t = norm.actions(data.actions)
    for t, (k, j) in enumerate(data.pairs):
        sk, sj = norm.states(data.states[k]), norm.states(data.states[j])
        qa = features_of(build_mu(sk, np.repeat(a_t[t][None, :], len(sk), 0), config)) @ theta
        qb = features_of(build_mu(sj, next_actions[j], config)) @ theta
        rho = costs.h_current[k] - (costs.c_shift - costs.g[t])
        out.append(((qa + rho)[:, None] - (config.gamma * qb - costs.h_next[j])[None, :]).ravel())
    return np.concatenate(out)


def _lift(n: int) -> FloatArray:
    """M with vec(S) = M theta (row-major vec of the symmetric S)."""
    r, c = _triu(n)
    M = np.zeros((n * n, r.size))
    for m, (a, b) in enumerate(zip(r, c, strict=True)):
        M[a * n + b, m] = 1.0
        M[b * n + a, m] = 1.0
    return M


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


@functools.lru_cache(maxsize=16)
def _evaluation_problem(n: int, actions: tuple[int, int], sdp_eps: float) -> _EvaluationProblem:
    p = n * (n + 1) // 2
    theta = cp.Variable(p)
    root = cp.Parameter((p, p))
    lin = cp.Parameter(p)
    S = cp.reshape(_lift(n) @ theta, (n, n), order="C")  # type: ignore[attr-defined]
    a0, a1 = actions
    Saa = S[a0:a1, a0:a1]
    constraints = [(Saa + Saa.T) / 2 - sdp_eps * np.eye(a1 - a0) >> 0]
    objective = cp.Minimize(cp.sum_squares(root @ theta) + 2 * lin @ theta)  # type: ignore[attr-defined]
    return _EvaluationProblem(cp.Problem(objective, constraints), theta, root, lin)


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
    _, _, aa = mu_layout(config)
    ev = _evaluation_problem(n, (int(aa.start), int(aa.stop)), float(config.sdp_eps))
    ev.root.value = gram_root((P + P.T) / 2.0)
    ev.lin.value = lvec * scale
    errors = []
    for name in solvers or config.solvers:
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


# --------------------------------------------------------------------------- the loop


@dataclass(frozen=True)
class History:
    """Per iteration: ||S(i) - S(i-1)||_F, the solver used, and the iterates."""

    delta: list[float]
    solver: list[str]
    S: list[FloatArray]
    stop_rule: str
    best: int
    """Index (0-based) into delta/S of S_best."""


def _stop_rule(delta: list[float], config: OPIConfig) -> str | None:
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


@dataclass
class OPIModel:
    """A trained policy: S_best, normalisers, cost shift, configuration, history, solvers."""

    S: FloatArray
    normalisers: Normalisers
    c_shift: float
    config: OPIConfig
    history: History
    feature_reference: FloatArray | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def q(self, s: ArrayLike, a: ArrayLike) -> FloatArray:
        """Q(s, a) for physical states (m, 6) and actions (m, 3)."""
        s_t = self.normalisers.states(np.atleast_2d(s))
        a_t = self.normalisers.actions(np.atleast_2d(a))
        mu = build_mu(s_t, a_t, self.config)
        return np.asarray(np.einsum("ni,ij,nj->n", mu, self.S, mu), dtype=float)

    def policy(self, s: ArrayLike, params: ArrayLike) -> FloatArray:
        """Greedy physical updates for physical states (m, 6) at parameters (m, 3)."""
        s_t = self.normalisers.states(np.atleast_2d(s))
        p = np.broadcast_to(np.asarray(params, float), (s_t.shape[0], 3))
        lo, hi = action_box(p, self.normalisers, self.config)
        a_t = greedy_actions(self.S, s_t, lo, hi, self.config)
        return np.asarray(a_t * self.normalisers.action_scale, dtype=float)

    def recommend(self, state: ArrayLike, current_parameters: ArrayLike) -> FloatArray:
        """Bounded physical update (3,) for one state s = f - f_ref (6,) at parameters p (3,)."""
        a = self.policy(
            np.asarray(state, float)[None, :], np.asarray(current_parameters, float)[None, :]
        )[0]
        lo, hi = self.config.bounds.action_box(current_parameters)
        return np.asarray(np.clip(a, lo, hi), dtype=float)

    def to_dict(self) -> dict[str, Any]:
        h = self.history
        return {
            "S": self.S.tolist(),
            "normalisers": self.normalisers.to_dict(),
            "c_shift": self.c_shift,
            "config": self.config.to_dict(),
            "history": {
                "delta": h.delta,
                "solver": h.solver,
                "stop_rule": h.stop_rule,
                "best": h.best,
            },
            "feature_reference": None
            if self.feature_reference is None
            else self.feature_reference.tolist(),
            "features": list(FEATURES),
            "meta": self.meta,
        }

    def save(self, folder: Path) -> None:
        """model.json (deterministic: sorted keys, no timestamps) and iterates.npy."""
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "model.json").write_text(
            json.dumps(self.to_dict(), indent=1, sort_keys=True) + "\n"
        )
        np.save(folder / "iterates.npy", np.array(self.history.S))

    @classmethod
    def load(cls, folder: Path) -> OPIModel:
        d = json.loads((folder / "model.json").read_text())
        iterates = np.load(folder / "iterates.npy")
        n = d["normalisers"]
        h = d["history"]
        return cls(
            S=np.asarray(d["S"], float),
            normalisers=Normalisers(
                *(np.asarray(n[k], float) for k in ("state_offset", "state_scale", "action_scale"))
            ),
            c_shift=float(d["c_shift"]),
            config=OPIConfig.from_dict(d["config"]),
            history=History(
                list(h["delta"]), list(h["solver"]), list(iterates), h["stop_rule"], int(h["best"])
            ),
            feature_reference=None
            if d["feature_reference"] is None
            else np.asarray(d["feature_reference"], float),
            meta=d.get("meta", {}),
        )


def all_greedy(
    S: FloatArray, data: TransitionSet, norm: Normalisers, config: OPIConfig
) -> list[FloatArray]:
    """pi(s) for every state of every block, each in its own block's box (one batched QP)."""
    sizes = [len(s) for s in data.states]
    params = np.repeat(data.params, sizes, axis=0)
    lo, hi = action_box(params, norm, config)
    acts = greedy_actions(S, norm.states(np.vstack(data.states)), lo, hi, config)
    return np.split(acts, np.cumsum(sizes)[:-1])


def train(
    data: TransitionSet,
    config: OPIConfig,
    normalisers: Normalisers | None = None,
    costs: CostModel | None = None,
) -> OPIModel:
    """Offline Policy Iteration (Section 6.4). Normalisers and costs default to ones fitted
    on `data` (cross-validation passes the training folds' own)."""
    norm = normalisers or fit_normalisers(data, config)
    cm = costs or cost_model(data, norm, config)
    actions = [np.zeros((len(s), config.n_actions)) for s in data.states]  # zero policy
    current = current_sums(data, norm, cm, config)
    S_prev = np.zeros((config.n_mu, config.n_mu))
    deltas: list[float] = []
    solvers: list[str] = []
    iterates: list[FloatArray] = []
    stop = "max_iterations"
    for _ in range(config.n_iterations):
        g = gram(data, norm, cm, actions, config, current)
        S, solver = solve_evaluation(g.G, g.lin, g.n_pairs, config)
        deltas.append(float(np.linalg.norm(S - S_prev)))
        solvers.append(solver)
        iterates.append(S)
        actions = all_greedy(S, data, norm, config)
        S_prev = S
        rule = _stop_rule(deltas, config)
        if rule is not None:
            stop = rule
            break
    best = int(np.argmin(deltas))
    history = History(deltas, solvers, iterates, stop, best)
    return OPIModel(
        S=iterates[best],
        normalisers=norm,
        c_shift=cm.c_shift,
        config=config,
        history=history,
        meta={"n_pairs": data.n_pseudo, "n_transitions": len(data.pairs)},
    )


def config_from_params(
    gamma: float = 0.9,
    n_iterations: int = 30,
    tol: float = 1e-4,
    lambda_h: float = 0.5,
    alpha: float = 0.5,
    feature_weights: str = "uniform",
    R_a_per_dim_scale: str = "1,1,1",
    sdp_eps: float = 1e-6,
    lambda_reg: float = 0.0,
    cost_shift_margin: float = 1e-3,
    use_bias: bool = True,
    reward_on: str = "next",
    state_scaling: str = "max_abs",
) -> OPIConfig:
    """OPIConfig from the flat `train` section of params.yaml.

    feature_weights: "uniform" or six comma-separated weights; R_a_per_dim_scale: three
    comma-separated scales on (d_plant, theta_trig, tau_lim).
    """
    if isinstance(use_bias, str):  # DVC renders booleans as "true"/"false" on the command line
        use_bias = use_bias.strip().lower() in ("true", "1", "yes")
    weights = (
        (1.0,) * 6
        if feature_weights == "uniform"
        else tuple(float(x) for x in feature_weights.split(","))
    )
    scales = tuple(float(x) for x in str(R_a_per_dim_scale).split(","))
    if len(weights) != 6 or len(scales) != 3:
        raise ValueError(
            "train.feature_weights needs 6 values and R_a_per_dim_scale 3: "
            f"{feature_weights!r}, {R_a_per_dim_scale!r}"
        )
    if reward_on not in ("next", "current") or state_scaling not in ("max_abs", "minmax"):
        raise ValueError(
            f"train.reward_on {reward_on!r} / state_scaling {state_scaling!r} not recognised"
        )
    return OPIConfig(
        gamma=gamma,
        n_iterations=n_iterations,
        tol=tol,
        lambda_h=lambda_h,
        alpha=alpha,
        feature_weights=weights,
        R_a_per_dim_scale=scales,
        sdp_eps=sdp_eps,
        lambda_reg=lambda_reg,
        cost_shift_margin=cost_shift_margin,
        use_bias=use_bias,
        reward_on=reward_on,  # type: ignore[arg-type]
        state_scaling=state_scaling,  # type: ignore[arg-type]
    )


def appendix_e_identity(model: OPIModel, data: TransitionSet) -> dict[str, float]:
    """S[1,1] against E[U]/(1 - gamma) - E[non-bias terms of Q] over the pseudo-transitions
    (Eqs. E.1-E.3), both as pair-weighted means over the all-to-all set."""
    cfg, norm = model.config, model.normalisers
    costs = cost_model(data, norm, cfg)
    a_t = norm.actions(data.actions)
    total_u = total_q = 0.0
    pairs = 0
    for t, (k, j) in enumerate(data.pairs):
        ni, nj = len(data.states[k]), len(data.states[j])
        u = costs.c_shift - costs.g[t] - costs.h_current[k][:, None] - costs.h_next[j][None, :]
        total_u += float(u.sum())
        mu = build_mu(norm.states(data.states[k]), np.repeat(a_t[t][None, :], ni, 0), cfg)
        q = np.einsum("ni,ij,nj->n", mu, model.S, mu)
        total_q += float(q.sum()) * nj
        pairs += ni * nj
    mean_u, mean_q = total_u / pairs, total_q / pairs
    bias = float(model.S[0, 0]) if cfg.use_bias else 0.0
    return {
        "mean_cost": mean_u,
        "horizon_value": mean_u / (1 - cfg.gamma),
        "mean_quadratic_terms": mean_q - bias,
        "predicted_S11": mean_u / (1 - cfg.gamma) - (mean_q - bias),
        "S11": bias,
    }
