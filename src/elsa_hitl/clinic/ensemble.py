"""What a recommendation is checked against: a bootstrap ensemble of the deployed model and
the coverage of its training data.

The ensemble is the model's own configuration retrained on B block-bootstrap resamples of the
real transitions (each resampled transition with all its pseudo-transitions, Eq. 7.1; own
normalisers and cost shift per member, as in the cross-validation of Section 6.5 and failure
check 3 of `learn.validate.failure`). The spread of the members' recommendations at a state is
the data's uncertainty about the recommendation (Efron & Tibshirani 1993, ch. 8: resampling
whole blocks keeps the within-block dependence of the cycles).

The coverage is what the training data saw: every valid cycle's state s = f - f_ref (Eq. 5.2),
every block's parameters and mean state, and the data's own least-squares map from parameters
to the block-mean gait (`failure.block_dynamics`), which predicts how each feature moves with
an update. Both are fitted once by the `clinic` stage and read by `elsa-hitl recommend`.
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linprog
from tqdm import tqdm

from elsa_hitl.clinic.calibration import FILE as CALIBRATION_FILE
from elsa_hitl.clinic.calibration import IntervalCalibration
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import History, OPIModel, train
from elsa_hitl.learn.opi.scaling import Normalisers, fit_normalisers
from elsa_hitl.learn.transitions import TransitionSet
from elsa_hitl.learn.validate.failure import block_dynamics, bootstrap_resamples

FloatArray = NDArray[np.float64]


def model_hash(folder: Path) -> str:
    """sha256 of a saved model's model.json (its identity in the audit trail)."""
    return hashlib.sha256((Path(folder) / "model.json").read_bytes()).hexdigest()


def _member_arrays(members: Sequence[OPIModel]) -> dict[str, Any]:
    """Every member's S, normalisers and cost shift, stacked (the npz layout)."""
    norms = [m.normalisers for m in members]
    return {
        "S": np.stack([m.S for m in members]),
        "state_offset": np.stack([n.state_offset for n in norms]),
        "state_scale": np.stack([n.state_scale for n in norms]),
        "action_scale": np.stack([n.action_scale for n in norms]),
        "c_shift": np.array([m.c_shift for m in members]),
    }


def _members_of(arrays: dict[str, NDArray[Any]], config: OPIConfig) -> tuple[OPIModel, ...]:
    """Inverse of `_member_arrays`."""
    return tuple(
        OPIModel(
            S=arrays["S"][b],
            normalisers=Normalisers(
                arrays["state_offset"][b], arrays["state_scale"][b], arrays["action_scale"][b]
            ),
            c_shift=float(arrays["c_shift"][b]),
            config=config,
            history=History([], [], [], "ensemble member", 0),
        )
        for b in range(arrays["S"].shape[0])
    )


def _read_npz(path: Path) -> dict[str, NDArray[Any]]:
    with np.load(path) as z:
        return {k: np.asarray(z[k]) for k in z.files}  # each array read once


def predicted_reward(
    model: OPIModel, states: FloatArray, params: FloatArray, nxt: FloatArray
) -> FloatArray:
    """r0 = c_shift - Q0 of a gamma = 0 model for states (m, 6) at parameters (m, 3) moving to
    nxt (m, 3): the predicted immediate reward of the next block, reward units (m,). A
    gamma = 0 fit is a model of the immediate cost: Q0(s, a) = c_shift - E[r | s, a]."""
    return np.asarray(model.c_shift - model.q(states, nxt - params, params), dtype=float)


def reward_models(
    data: TransitionSet, config: OPIConfig, resamples: NDArray[np.int64]
) -> tuple[OPIModel, tuple[OPIModel, ...]]:
    """The gamma = 0 fit of `config` on `data` and on each resample (B, T), every one with the
    full data's normalisers (own cost shifts: r0 does not depend on them)."""
    cfg = config.replace(gamma=0.0)
    norm = fit_normalisers(data, cfg)
    return train(data, cfg, norm), tuple(train(data.subset(i), cfg, norm) for i in resamples)


@dataclass(frozen=True)
class Ensemble:
    """B members retrained on bootstrap resamples of the real transitions, the gamma = 0
    reward models of the same resamples, and the interval calibration learnt for them."""

    members: tuple[OPIModel, ...]
    resamples: NDArray[np.int64]
    """Real transitions (indices into the training set's pairs) of each member, (B, T)."""
    model_hash: str
    """`model_hash` of the model the ensemble was fitted for."""
    reward: tuple[OPIModel, ...] = ()
    """The gamma = 0 fit on the full data, then one per resample (1 + B models; empty when
    not fitted): the predicted next-block reward and its interval (`reward_interval`)."""
    calibration: IntervalCalibration | None = None
    """Conformal factors of the intervals (stage `calibration`), when learnt for this
    configuration, level and ensemble size."""

    def updates(self, state: FloatArray, parameters: FloatArray) -> FloatArray:
        """Each member's greedy physical update for one state (6,) at parameters (3,): (B, 3)."""
        return np.stack([m.recommend(state, parameters) for m in self.members])

    def interval(self, state: FloatArray, parameters: FloatArray, level: float) -> FloatArray:
        """The level-interval of the members' next parameters p + a_b for one state (6,) at
        parameters (3,): quantiles (1 - level)/2 and (1 + level)/2, shape (2, 3) [low; high]."""
        members = parameters + self.updates(state, parameters)
        return np.asarray(np.quantile(members, ((1 - level) / 2, (1 + level) / 2), axis=0))

    def parameter_interval(
        self, state: FloatArray, parameters: FloatArray, level: float
    ) -> FloatArray:
        """The interval the clinic shows (2, 3): `interval`, calibrated (`calibrated`) when a
        calibration applies at this level, else raw."""
        raw = self.interval(state, parameters, level)
        cal = self.calibrated(level)
        return raw if cal is None else cal.parameters(raw, parameters, self.members[0].config)

    def calibrated(self, level: float) -> IntervalCalibration | None:
        """The calibration when it applies to this ensemble at this level, else None."""
        cal = self.calibration
        if cal is None or not cal.applies_to(self.members[0].config, level, len(self.members)):
            return None
        return cal

    def reward_interval(
        self, state: FloatArray, parameters: FloatArray, nxt: FloatArray, level: float
    ) -> tuple[float, float, float, float] | None:
        """Predicted reward of the next block (6,) state at (3,) parameters moving to nxt (3,):
        (staying at the parameters, moving to nxt, the members' level-interval low, high) in
        the data's reward units; None without reward models."""
        if not self.reward:
            return None
        s, p, n = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (state, parameters, nxt))
        stay = float(predicted_reward(self.reward[0], s, p, p)[0])
        point = float(predicted_reward(self.reward[0], s, p, n)[0])
        members = np.array([predicted_reward(m, s, p, n)[0] for m in self.reward[1:]])
        lo, hi = np.quantile(members, ((1 - level) / 2, (1 + level) / 2))
        return stay, point, float(lo), float(hi)

    def save(self, folder: Path) -> None:
        """ensemble.npz (every member's S, normalisers and cost shift; the resamples),
        reward.npz (the reward models, when fitted), ensemble.json (configuration, model hash)
        and calibration.json (when calibrated); deterministic, no timestamps."""
        folder.mkdir(parents=True, exist_ok=True)
        arrays = _member_arrays(self.members)
        np.savez_compressed(folder / "ensemble.npz", **arrays, resamples=self.resamples)
        if self.reward:
            np.savez_compressed(folder / "reward.npz", **_member_arrays(self.reward))
        meta = {"config": self.members[0].config.to_dict(), "model_hash": self.model_hash}
        (folder / "ensemble.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
        if self.calibration is not None:
            self.calibration.save(folder / CALIBRATION_FILE)

    @classmethod
    def load(cls, folder: Path) -> Ensemble:
        """Inverse of save."""
        folder = Path(folder)
        meta = json.loads((folder / "ensemble.json").read_text())
        config = OPIConfig.from_dict(meta["config"])
        arrays = _read_npz(folder / "ensemble.npz")
        reward: tuple[OPIModel, ...] = ()
        if (folder / "reward.npz").is_file():
            reward = _members_of(_read_npz(folder / "reward.npz"), config.replace(gamma=0.0))
        cal = None
        if (folder / CALIBRATION_FILE).is_file():
            cal = IntervalCalibration.load(folder / CALIBRATION_FILE)
        resamples = np.asarray(arrays["resamples"], dtype=np.int64)
        members = _members_of(arrays, config)
        return cls(members, resamples, str(meta["model_hash"]), reward, cal)


def fit_ensemble(
    model: OPIModel,
    data: TransitionSet,
    n_resamples: int,
    seed: int,
    model_id: str,
    progress: bool = True,
    reward: bool = False,
    calibration: IntervalCalibration | None = None,
) -> Ensemble:
    """`n_resamples` members of `model.config` on block-bootstrap resamples of `data` (seeded;
    the resamples of `failure.bootstrap_resamples`). Costs n_resamples trainings, twice that
    (plus one) with `reward` (the gamma = 0 reward models of the same resamples). The
    `calibration` is kept as given (`Ensemble.calibrated` checks that it applies)."""
    resamples = bootstrap_resamples(len(data.pairs), n_resamples, seed)
    rows: Iterable[NDArray[np.int64]] = tqdm(
        resamples, desc="bootstrap ensemble", disable=not progress
    )
    members = tuple(train(data.subset(idx), model.config) for idx in rows)
    rewards: tuple[OPIModel, ...] = ()
    if reward:
        central, others = reward_models(data, model.config, resamples)
        rewards = (central, *others)
    return Ensemble(members, resamples, model_id, rewards, calibration)


HULL_TOL = 1e-9
"""Residual of a convex combination below which a state counts as inside the states' hull
(`Coverage.inside_hull`), as a share of max(1, the states' largest magnitude) (1.5e-7 in L1
on the default data, whose largest |s| is about 154 deg/s): about the linear program's own
precision, far below any feature's measurement resolution."""


def hull_tolerance(states: FloatArray) -> float:
    """The residual below which a query counts as inside the hull of the states (n, d):
    HULL_TOL x max(1, the states' largest magnitude), in the states' units."""
    return HULL_TOL * max(1.0, float(np.max(np.abs(states), initial=0.0)))


HULL_START = 64
"""Columns of the first restricted problem of `hull_residual` (extreme states along fixed
directions and the states nearest the query); each further round adds up to this many."""


def _diagonals(d: int) -> FloatArray:
    """The coordinate axes and the diagonals e_i +- e_j of pairs of them, (d + d (d - 1), d)."""
    rows = [np.eye(d)]
    for i in range(d):
        for j in range(i + 1, d):
            for sign in (1.0, -1.0):
                v = np.zeros((1, d))
                v[0, i], v[0, j] = 1.0, sign
                rows.append(v)
    return np.vstack(rows)


class HullIndex(NamedTuple):
    """What the hull queries of one set of states (n, d) share (`hull_index`)."""

    extremes: NDArray[np.int64]
    """The states farthest along each of `_diagonals` and its opposite, standardised (each
    feature by its sd; sorted, unique): the first columns of `hull_residual`."""
    directions: FloatArray
    """Those directions in the states' units, both signs, (2 k, d)."""
    support: FloatArray
    """max over the states of directions @ s, (2 k,)."""

    def lower_bound(self, query: FloatArray) -> float:
        """A lower bound of `hull_residual` at the query (d,): by how far it passes the
        states along the best of the directions, max_k (g_k . q - support_k) / max|g_k|
        (every point h of the hull has g . (q - h) >= that gap, so ||q - h||_1 >= gap /
        max|g|); 0 or less when no direction separates it."""
        gap = self.directions @ np.asarray(query, dtype=float) - self.support
        return float(np.max(gap / np.max(np.abs(self.directions), axis=1), initial=-np.inf))


def hull_index(states: FloatArray) -> HullIndex:
    """`HullIndex` of the states (n, d)."""
    s = np.asarray(states, dtype=float)
    d = s.shape[1]
    if len(s) == 0:
        return HullIndex(np.zeros(0, dtype=np.int64), np.zeros((0, d)), np.zeros(0))
    sd = _sd(s)
    dirs = _diagonals(d)
    raw = np.vstack([dirs, -dirs]) / sd  # z . e = s . (e / sd) - const: the same arg-extremes
    proj = raw @ s.T  # (directions, n): reductions along contiguous rows
    top = proj.argmax(axis=1)
    support = proj[np.arange(len(raw)), top]
    return HullIndex(np.unique(top).astype(np.int64), raw, support)


def _sd(s: FloatArray) -> FloatArray:
    sd = s.std(axis=0)
    return np.where(sd > 0, sd, 1.0)


def hull_residual(
    states: FloatArray,
    query: FloatArray,
    index: HullIndex | None = None,
    settle_below: float = 0.0,
) -> float:
    """min ||states^T lambda - query||_1 over lambda >= 0, sum lambda = 1: zero exactly when
    the query (d,) is a convex combination of the states (n, d), else its L1 distance to
    their hull; the same units as the states. `index`: `hull_index(states)`, when the caller
    keeps it for many queries. A restricted optimum at or below `settle_below` is
    returned at once: it bounds the whole problem's from above, which is all a test against
    that threshold needs (0: the exact residual).

    Column generation (Dantzig & Wolfe; Bertsimas & Tsitsiklis 1997, ch. 6): the problem
    with slacks u, v >= 0 (residual u - v, cost sum u + v) is solved on a subset J of the
    states (HiGHS; J starts as the index's extremes and the HULL_START states nearest the query,
    standardised); its duals (y, y0) price every state, reduced cost -(y . s_j + y0), and the
    states whose reduced cost is below -`hull_tolerance` join J (the most negative
    HULL_START at a time) until none is left, when J's optimum is the whole problem's: a
    7-row program of a few hundred columns instead of all n (about 3,000 cycles of a
    52-block data set), with the same answer. A restricted problem HiGHS does not solve
    (numerical trouble: each one is feasible and bounded) falls back to the feasibility
    program over every state (`_feasibility_residual`)."""
    s = np.asarray(states, dtype=float)
    x = np.asarray(query, dtype=float)
    n, d = s.shape
    if n == 0:
        return float("inf")
    extremes = (hull_index(s) if index is None else index).extremes
    near = np.argsort(np.sum(np.square((s - x) / _sd(s)), axis=1), kind="stable")[:HULL_START]
    cols = np.union1d(extremes, near).astype(np.int64)
    eye = np.eye(d)
    b_eq = np.append(x, 1.0)
    tol = hull_tolerance(s)
    while True:
        m = len(cols)
        a_eq = np.block([[s[cols].T, eye, -eye], [np.ones((1, m)), np.zeros((1, 2 * d))]])
        cost = np.concatenate([np.zeros(m), np.ones(2 * d)])
        res = linprog(cost, A_eq=a_eq, b_eq=b_eq, bounds=(0, None), method="highs")
        if res.status != 0:  # numerical trouble in a program that is always feasible
            return _feasibility_residual(s, x)
        if res.fun <= settle_below or m >= n:
            return max(float(res.fun), 0.0)
        y = np.asarray(res.eqlin.marginals, dtype=float)
        priced = s @ y[:d] + y[d]  # minus the reduced cost of every state's column
        priced[cols] = -np.inf
        worst = np.flatnonzero(priced > tol)
        if worst.size == 0:
            return max(float(res.fun), 0.0)
        pick = worst[np.argsort(-priced[worst], kind="stable")[:HULL_START]]
        cols = np.union1d(cols, pick).astype(np.int64)


def _feasibility_residual(states: FloatArray, query: FloatArray) -> float:
    """The fallback of `hull_residual` when HiGHS does not solve a restricted problem: the
    feasibility program over every state (lambda >= 0, sum lambda = 1, states^T lambda =
    query), 0.0 when it finds a convex combination, inf otherwise (no residual is known, so
    the query counts as outside: what the hull test answered before column generation)."""
    n = states.shape[0]
    a_eq = np.vstack([states.T, np.ones((1, n))])
    res = linprog(
        np.zeros(n), A_eq=a_eq, b_eq=np.append(query, 1.0), bounds=(0, None), method="highs"
    )
    return 0.0 if res.status == 0 else float("inf")


@dataclass(frozen=True)
class Coverage:
    """The training data of a model, as a recommendation is compared with it."""

    states: FloatArray
    """Every valid training cycle's state s = f - f_ref, physical units, (n_states, 6)."""
    block_params: FloatArray
    """Every training block's parameters, physical units, (n_blocks, 3)."""
    block_states: FloatArray
    """Every training block's mean state, physical units, (n_blocks, 6)."""
    dynamics: FloatArray
    """W (4, 6): block-mean state ~= [1, p / action_scale] @ W (`failure.block_dynamics`)."""
    action_scale: FloatArray
    """The model's action normaliser (3,), physical units (half of each parameter's range)."""

    def __post_init__(self) -> None:
        # read-only float copies: the hull index is computed once per coverage and kept
        # (`_hull`), so the states must not change under it; an edit raises instead
        for name in ("states", "block_params", "block_states", "dynamics", "action_scale"):
            value = np.array(getattr(self, name), dtype=float)
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    def __reduce__(self) -> tuple[type[Coverage], tuple[FloatArray, ...]]:
        # rebuilt through __init__ (read-only copies again, no kept hull index): a pickled
        # copy (a worker process's result) would otherwise come back with writable arrays
        # and the index of the originals
        return (
            Coverage,
            (self.states, self.block_params, self.block_states, self.dynamics, self.action_scale),
        )

    @classmethod
    def of(cls, data: TransitionSet, action_scale: FloatArray) -> Coverage:
        """The coverage of a training set for a model with this action normaliser."""
        return cls(
            states=np.vstack(data.states),
            block_params=np.asarray(data.params, dtype=float),
            block_states=np.stack([s.mean(axis=0) for s in data.states]),
            dynamics=block_dynamics(data, action_scale),
            action_scale=np.asarray(action_scale, dtype=float),
        )

    def mahalanobis(self, state: FloatArray) -> float:
        """Mahalanobis distance of a state (6,) from the training states (their mean and
        covariance; pseudo-inverse when a feature never varies)."""
        centre = self.states.mean(axis=0)
        cov = np.atleast_2d(np.cov(self.states, rowvar=False))
        d = np.asarray(state, float) - centre
        return float(np.sqrt(max(d @ np.linalg.pinv(cov) @ d, 0.0)))

    def inside_hull(self, state: FloatArray) -> bool:
        """Whether the state (6,) is a convex combination of the training states: the least
        L1 residual min ||states^T lambda - state||_1 over lambda >= 0, sum lambda = 1 is zero
        (to `HULL_TOL` x the states' largest magnitude), an exact linear program
        (`hull_residual`, solved by column generation)."""
        x = np.asarray(state, float)
        limit = hull_tolerance(self.states)
        if self._hull.lower_bound(x) > limit:  # separated along one of the fixed directions
            return False
        return hull_residual(self.states, x, self._hull, limit) <= limit

    @functools.cached_property
    def _hull(self) -> HullIndex:
        """`hull_index` of the states, kept for every hull query of this coverage."""
        return hull_index(self.states)

    def support_distance(self, parameters: FloatArray) -> float:
        """Distance of parameters (3,) to the nearest block parameters of the data, in units of
        the data's median nearest-neighbour spacing (normalised parameters; as failure check
        2): about 1 or less is where the data walked, several is extrapolation."""
        visited = np.unique(self.block_params / self.action_scale, axis=0)
        p = np.asarray(parameters, float) / self.action_scale
        nearest = float(np.sqrt(np.min(np.sum((visited - p) ** 2, axis=1))))
        if visited.shape[0] < 2:
            return nearest
        d2 = np.sum((visited[:, None, :] - visited[None, :, :]) ** 2, axis=2)
        np.fill_diagonal(d2, np.inf)
        spacing = float(np.median(np.sqrt(d2.min(axis=1))))
        return nearest / spacing if spacing > 0 else nearest

    def predicted_change(self, update: FloatArray) -> FloatArray:
        """Predicted change of the block-mean features (6,) for a physical update (3,), from
        the data's linear map (the change of f equals the change of s = f - f_ref)."""
        return np.asarray((np.asarray(update, float) / self.action_scale) @ self.dynamics[1:])

    def save(self, path: Path) -> None:
        """coverage.npz."""
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(
            path,
            states=self.states,
            block_params=self.block_params,
            block_states=self.block_states,
            dynamics=self.dynamics,
            action_scale=self.action_scale,
        )

    @classmethod
    def load(cls, path: Path) -> Coverage:
        """Inverse of save."""
        with np.load(path) as z:
            return cls(**{k: np.asarray(z[k], dtype=float) for k in z.files})
