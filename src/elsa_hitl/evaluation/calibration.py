"""Calibration of the clinic's uncertainty on the virtual cohort (issue 15).

For each cohort member and seed the deployment protocol is walked exactly as stage
`deployment` walks it for the `default_opi` strategy (the same random streams: the
`exploration` random protocol blocks from the mid-box setting, then one training run of the
default configuration on their transitions), so the model checked here is the deployment
study's first default-OPI model. Its block-bootstrap `clinic.ensemble.Ensemble` is fitted,
and every walked block (its mean state s_b and parameters p_b) is a query.

1. Recommended parameters. The target is the truth's best bounded step: argmax of the
   noise-free J (`sim.truth`, the truth's own fixed scales) over the trust region
   R(p) = {p' in Table 5.2's box : |p'_i - p_i| <= step_limit x half range_i}, the same
   region the model's greedy step is confined to (`best_bounded_step`: a grid aligned with
   R, then a pattern search inside R). It is what a prosthetist wants from one bounded step.
   The model itself estimates a discounted value (gamma = 0.9) on the data's own reward
   scales; how often that moves the target is measured on the grid (`grid_diagnostics`).
   An interval covers when low <= target <= high (to 1e-6 of the half range). When the
   region binds, members and target can sit on the same edge, which covers trivially: rows
   record `degenerate`, `trivial` and `target_interior`, and coverage is also reported over
   the targets interior to R.
2. Predicted next-block objective. A gamma = 0 fit of the same configuration is a model of
   the immediate reward: Q0(s, a) = c_shift - E[r | s, a], so r0 = c_shift - Q0 at the
   recommended next parameters, and its members (the same resamples, the full data's
   normalisers, so every member predicts on one scale) give the interval. The pipeline's
   reward is not on the truth's scale: its states are divided by max |s| over the training
   cycles and its ratings z-scored over the walked blocks, the truth uses fixed grid scales
   (`sim.truth.truth_scales`). The comparable truth is the noise-free J formula on the
   pipeline's scales (`pipeline_objective`: the truth's noise-free states and latent scores,
   the data's normalisers and rating mean / sd); `scale_check` regresses the measured block
   rewards on both. Coverage of the truth-scale J is reported beside it.
3. Coverage warning (`clinic.advice`: state outside the convex hull of the training cycles'
   states, `Coverage.inside_hull`). Queries built independently of the LP: strict convex
   combinations of training states (inside), points 1 % in from a hull vertex (inside),
   points beyond the supporting hyperplane in a random direction by a margin (outside);
   beside them, realistic queries whose side is not known: each block's mean state against
   the hull of the other blocks, and another member's block means.

Calibration (`summarise`): split conformal on the scores of conformalised quantile
regression (Romano et al. 2019) normalised by the interval's half-width plus a floor,
score = max(low - y, y - high) / (half-width + floor); the interval becomes
[low - f (hw + floor), high + f (hw + floor)] (clipped to R for parameters), f the
ceil((n + 1) level)-th smallest score on one half of the cohort, tested on the other half
(and the halves swapped); per parameter, and jointly (`joint_conformal`: one factor for the
largest of a query's three scores). The guarantee is marginal, over participants exchangeable
with the calibration half; it says nothing per participant or for the interior targets alone,
which are reported for that reason. Floors: the dashboard resolution of each parameter (a narrower
interval cannot be set) and `objective_floor` reward units. Coverage carries exact binomial
intervals over queries and a participant-cluster bootstrap interval (queries of one
participant are not independent).

Why one module of about 1,000 lines (the newcomer rule asks for a reason above ~400): the
three checks share one walked protocol, model and ensemble per participant, and the summary
reads all of their tables; it was written as a single new file beside parallel edits, in
reading order (truths, targets, models, hull queries, one participant, the cohort, the
summary), and splits along those sections (a `calibration/` package) without changes.
"""

from __future__ import annotations

import dataclasses
import itertools
import multiprocessing
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import maximum_filter
from scipy.stats import binomtest
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from elsa_hitl.clinic.calibration import IntervalCalibration, inflate, trust_region
from elsa_hitl.clinic.ensemble import Coverage, fit_ensemble, predicted_reward, reward_models
from elsa_hitl.device import TUNED_PARAMETERS, ParameterBounds
from elsa_hitl.evaluation.episodes import (
    ENV_STREAM,
    EpisodeSpec,
    WalkBatch,
    strategy_stream,
    stream,
)
from elsa_hitl.evaluation.strategies import MeasuredBlock, StrategySettings
from elsa_hitl.evaluation.strategies.base import mid_box
from elsa_hitl.evaluation.strategies.opi import trainable, transition_set
from elsa_hitl.learn.config import DEFAULT_OPI, OPIConfig
from elsa_hitl.learn.opi import SolverError, train
from elsa_hitl.learn.opi.scaling import Normalisers
from elsa_hitl.learn.transitions import TransitionSet
from elsa_hitl.sim.protocol import ProtocolConfig, random_schedule
from elsa_hitl.sim.truth import RewardConfig, TruthScales, reward_from

FloatArray = NDArray[np.float64]
Objective = Callable[[FloatArray], FloatArray]
"""A vectorised objective: parameters (n, 3) -> values (n,), higher is better."""


@dataclass(frozen=True)
class CalibrationSettings:
    """What is walked, fitted and queried per participant, and how the summary calibrates."""

    config: OPIConfig = field(default_factory=lambda: DEFAULT_OPI)
    """The deployed OPI configuration (the `default_opi` section; its step_limit is R)."""
    exploration: int = 52
    """Random protocol blocks before training (closed_loop.deployment_exploration)."""
    session_blocks: int = 72
    """Blocks of the deployment session (exploration + deployment_blocks: the drift's clock)."""
    seed: int = 20261214
    """Root of the study's random streams (closed_loop.seed)."""
    resamples: int = 30
    """Block-bootstrap members of each ensemble (the clinic stage uses 100; 30 keeps a
    20-member cohort to a few minutes on two cores)."""
    ensemble_seed: int = 20240601
    """Root of the resamples (clinic.seed), spawned per (member, seed)."""
    level: float = 0.9
    """Nominal coverage of every interval."""
    grid_per_step: int = 3
    """Target grid nodes per trust-region half-width (13 per parameter at step_limit 0.5)."""
    refine_steps: int = 4
    """Pattern-search halvings after the grid (final spacing: grid spacing / 8, 1/24 of
    R's half-width, below the dashboard resolution)."""
    n_inside: int = 30
    """Synthetic inside queries per participant (half mixtures, half next to a vertex)."""
    vertex_shrink: float = 0.99
    """An inside query next to a vertex v: 0.99 v + 0.01 x centroid."""
    n_outside: int = 30
    """Synthetic outside queries per participant, spread over `outside_margins`."""
    outside_margins: tuple[float, ...] = (0.01, 0.05, 0.25)
    """How far beyond the supporting hyperplane, as a share of the hull's width along it."""
    n_other: int = 20
    """Block means of another member queried against each participant's hull."""
    parameter_floor: tuple[float, ...] = ProtocolConfig().resolution
    """Half-width floor of the conformal score per parameter: the dashboard resolution."""
    objective_floor: float = 0.01
    """Half-width floor of the objective's conformal score [reward units]."""
    tol: float = 1e-6
    """Containment and edge tolerance, share of each parameter's half range."""
    ci_level: float = 0.95
    """Level of the binomial and cluster-bootstrap intervals of a coverage."""
    n_boot: int = 2000
    """Cluster-bootstrap resamples."""
    split_seed: int = 0
    """Seed of the split of the participants into the two conformal halves."""

    @property
    def reward(self) -> RewardConfig:
        """The truth's reward configuration matching the model's (no action cost)."""
        c = self.config
        return RewardConfig(lambda_h=c.lambda_h, alpha=c.alpha, weights=c.feature_weights)

    @property
    def half_width(self) -> FloatArray:
        """Half-widths of the trust region R, physical units (3,)."""
        c = self.config
        if c.step_limit <= 0:
            raise ValueError("calibration needs a trust region (config.step_limit > 0)")
        return np.asarray(c.step_limit * c.bounds.half_range, dtype=float)


class Oracle(Protocol):
    """A participant's noise-free truth (the `MemberOracle` of a cohort member in practice)."""

    @property
    def scales(self) -> TruthScales:
        """The truth's fixed normalisation."""
        ...

    def response(self, parameters: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Noise-free states s = f - f_ref (n, 6) and latent comfort, assistance (n,) at
        parameters (n, 3)."""
        ...


@dataclass(frozen=True)
class MemberOracle:
    """`sim.truth` of one cohort member or virtual participant."""

    member: Any

    @property
    def scales(self) -> TruthScales:
        from elsa_hitl.sim.truth import truth_scales

        return truth_scales(self.member)

    def response(self, parameters: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        from elsa_hitl.sim.truth import noise_free_response, reference_features

        f, c, a = noise_free_response(self.member, parameters)
        return f - reference_features(self.member)[None, :], c, a


def truth_objective(oracle: Oracle, reward: RewardConfig) -> Objective:
    """J(p) on the truth's own scales (`sim.truth.objective`'s formula)."""

    def j(p: FloatArray) -> FloatArray:
        s, c, a = oracle.response(np.atleast_2d(p))
        return reward_from(s, c, a, oracle.scales, reward)

    return j


def pipeline_reward(
    states: FloatArray,
    comfort: FloatArray,
    assistance: FloatArray,
    norm: Normalisers,
    ratings: tuple[FloatArray, FloatArray],
    reward: RewardConfig,
) -> FloatArray:
    """J's formula on the pipeline's scales for states (n, 6) and comfort, assistance scores
    (n,): states normalised by the model's `norm` (as `learn.opi.costs`), scores z-scored by
    the mean and population sd of the data's (comfort, assistance) ratings
    (`learn.reward.zscore`; an sd of 0 counts as 1) -> (n,), reward units."""
    w = np.asarray(reward.weights, dtype=float)
    gait = -(np.square(norm.states(states)) @ w)
    z = [
        (np.asarray(x, dtype=float) - np.nanmean(r)) / (float(np.nanstd(r)) or 1.0)
        for x, r in zip((comfort, assistance), ratings, strict=True)
    ]
    human = reward.alpha * z[0] + (1.0 - reward.alpha) * z[1]
    return np.asarray((1 - reward.lambda_h) * gait + reward.lambda_h * human, dtype=float)


def pipeline_objective(
    oracle: Oracle, reward: RewardConfig, norm: Normalisers, ratings: tuple[FloatArray, FloatArray]
) -> Objective:
    """The truth's noise-free J on the pipeline's scales (`pipeline_reward` of the oracle's
    noise-free states and latent scores)."""

    def j(p: FloatArray) -> FloatArray:
        return pipeline_reward(*oracle.response(np.atleast_2d(p)), norm, ratings, reward)

    return j


# --------------------------------------------------------------------------- targets


def aligned_grid(bounds: ParameterBounds, half_width: ArrayLike, per_step: int) -> list[FloatArray]:
    """Per parameter the grid nodes (spacing about half_width / per_step, both bounds
    included): the axes of the target grid."""
    h = np.asarray(half_width, dtype=float)
    n = np.ceil((bounds.upper - bounds.lower) / (h / per_step) - 1e-9).astype(int) + 1
    return [np.linspace(bounds.lower[i], bounds.upper[i], n[i]) for i in range(3)]


def mesh(axes: Sequence[FloatArray]) -> FloatArray:
    """All nodes of a grid with these axes, (n0 n1 n2, 3), C order."""
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


_PATTERN = np.array(list(itertools.product((-1.0, 0.0, 1.0), repeat=3)))


def best_bounded_step(
    objective: Objective,
    params: ArrayLike,
    half_width: ArrayLike,
    bounds: ParameterBounds,
    grid: FloatArray,
    grid_values: FloatArray,
    refine_steps: int = 4,
) -> tuple[FloatArray, FloatArray]:
    """argmax of the objective over R(p) for every query p (m, 3): (targets (m, 3), values
    (m,)). Starts from the best of the grid nodes (n, 3) with their values (n,) inside R and
    R's own 27 corner, edge, face and centre points, then a pattern search of 3 x 3 x 3
    candidates clipped into R, accepting improvements only and halving its spacing (the
    grid's) `refine_steps` times; every step evaluates all queries in one call. The value is
    therefore never below that of any grid node in R."""
    lo, hi = trust_region(params, half_width, bounds)
    m = lo.shape[0]
    tol = 1e-12 * (bounds.upper - bounds.lower)
    inside = np.all((grid[None] >= lo[:, None] - tol) & (grid[None] <= hi[:, None] + tol), axis=2)
    masked = np.where(inside, grid_values[None, :], -np.inf)
    k = np.argmax(masked, axis=1)
    best, value = grid[k].copy(), masked[np.arange(m), k]
    frac = (_PATTERN + 1.0) / 2.0  # 0, 1/2, 1 per coordinate: R's 27 special points
    special = lo[:, None, :] + frac[None] * (hi - lo)[:, None, :]
    vals = objective(special.reshape(-1, 3)).reshape(m, -1)
    j = np.argmax(vals, axis=1)
    better = vals[np.arange(m), j] > value
    best[better], value[better] = special[better, j[better]], vals[better, j[better]]
    step = np.array([np.min(np.diff(np.unique(grid[:, i]))) for i in range(3)])
    for _ in range(refine_steps):
        cand = np.clip(best[:, None, :] + _PATTERN[None] * step, lo[:, None, :], hi[:, None, :])
        vals = objective(cand.reshape(-1, 3)).reshape(m, -1)
        j = np.argmax(vals, axis=1)
        better = vals[np.arange(m), j] > value
        best[better], value[better] = cand[better, j[better]], vals[better, j[better]]
        step = step / 2.0
    return best, value


def grid_diagnostics(
    axes: Sequence[FloatArray],
    values: FloatArray,
    other: FloatArray,
    params: FloatArray,
    per_step: int,
    gamma: float,
) -> dict[str, float]:
    """On the aligned grid (values of the truth-scale J and of `other`, the pipeline-scale J,
    each (n0 n1 n2,)), per query p (m, 3) at its nearest node: the share of queries whose
    myopic target (argmax J over R) differs by more than one grid spacing in some parameter
    from (a) the discounted target, argmax over R of W = J + gamma max_R W (value
    iteration: what OPI with this gamma estimates), and (b) the myopic target of `other`."""
    shape = tuple(len(a) for a in axes)
    J, J_other = values.reshape(shape), other.reshape(shape)
    W = J.copy()
    for _ in range(2000):
        new = J + gamma * maximum_filter(W, size=2 * per_step + 1, mode="nearest")
        done = np.max(np.abs(new - W)) < 1e-10
        W = new
        if done:
            break
    node = np.stack(
        [np.argmin(np.abs(a[None, :] - params[:, i : i + 1]), axis=1) for i, a in enumerate(axes)],
        axis=1,
    )
    moved_w = moved_o = 0
    for g in node:
        sl = tuple(slice(max(0, c - per_step), c + per_step + 1) for c in g)
        arg = [np.array(np.unravel_index(np.argmax(X[sl]), X[sl].shape)) for X in (J, W, J_other)]
        moved_w += int(np.max(np.abs(arg[0] - arg[1])) > 1)
        moved_o += int(np.max(np.abs(arg[0] - arg[2])) > 1)
    m = max(len(node), 1)
    return {"discounted_target_moved": moved_w / m, "pipeline_scale_target_moved": moved_o / m}


# --------------------------------------------------------------------------- the models


def protocol_schedule(member_index: int, seed: int, settings: CalibrationSettings) -> FloatArray:
    """The OPI strategies' exploration schedule in the deployment study for (member, seed):
    `exploration` random protocol updates from the mid-box setting, (K, 3), drawn from the
    stream the `default_opi` episode draws from there (the shared protocol stream,
    `episodes.strategy_stream`) as `strategies.opi.OPIStrategy` draws them."""
    bounds = settings.config.bounds
    rng = strategy_stream(
        settings.seed,
        EpisodeSpec(member_index, seed, "default_opi"),
        StrategySettings(shared_protocol=True),
    )
    initial = tuple(float(x) for x in mid_box(bounds))
    return random_schedule(
        ProtocolConfig(n_blocks=settings.exploration, initial=initial),  # type: ignore[arg-type]
        rng,
        bounds,
    )


def walk_protocol(
    members: Sequence[Any],
    keys: Sequence[tuple[int, int]],
    walk: WalkBatch,
    settings: CalibrationSettings,
) -> list[list[MeasuredBlock]]:
    """The exploration blocks of every (member index, seed) in `keys` (members[i] is the
    participant of keys[i]), walked in lockstep, one batched walk per block, each block on
    the environment stream of the deployment study (`episodes.stream`)."""
    schedules = np.stack([protocol_schedule(m, s, settings) for m, s in keys])
    blocks: list[list[MeasuredBlock]] = [[] for _ in keys]
    previous = np.full((len(keys), 3), np.nan)
    for b in range(settings.exploration):
        envs = [stream(settings.seed, ENV_STREAM, m, s, b) for m, s in keys]
        for mine, block in zip(
            blocks, walk(members, schedules[:, b], envs, previous, b), strict=True
        ):
            mine.append(block)
        previous = schedules[:, b].copy()
    return blocks


# --------------------------------------------------------------------------- hull queries


def hull_queries(
    states: FloatArray, rng: np.random.Generator, settings: CalibrationSettings
) -> tuple[FloatArray, list[str], NDArray[np.bool_]]:
    """Synthetic queries (q, 6) around the training states (n, 6), their kinds and whether
    they lie outside the hull by construction (module docstring, item 3). Directions are
    Gaussian in units of each feature's sd."""
    c = states.mean(axis=0)
    sd = np.where(states.std(axis=0) > 0, states.std(axis=0), 1.0)
    rows, kinds, outside = [], [], []
    for q in range(settings.n_inside):
        if q % 2 == 0:
            idx = rng.choice(len(states), int(rng.integers(2, 7)), replace=False)
            rows.append(rng.dirichlet(np.ones(len(idx))) @ states[idx])
            kinds.append("inside: convex mixture")
        else:
            v = states[np.argmax(states @ (rng.normal(size=6) * sd))]
            rows.append(settings.vertex_shrink * v + (1 - settings.vertex_shrink) * c)
            kinds.append("inside: next to a vertex")
        outside.append(False)
    for q in range(settings.n_outside):
        margin = settings.outside_margins[q % len(settings.outside_margins)]
        d = rng.normal(size=6) * sd
        proj = states @ d
        t = (proj.max() + margin * (proj.max() - proj.min()) - c @ d) / (d @ d)
        rows.append(c + t * d)
        kinds.append(f"outside: {margin:.0%} beyond")
        outside.append(True)
    return np.array(rows).reshape(-1, 6), kinds, np.array(outside, dtype=bool)


# --------------------------------------------------------------------------- one participant


@dataclass(frozen=True)
class ParticipantCalibration:
    """The three checks of one (member, seed), as tables (columns in `calibrate_participant`)."""

    parameters: pd.DataFrame
    """One row per query and parameter."""
    objective: pd.DataFrame
    """One row per query."""
    warnings: pd.DataFrame
    """One row per hull query."""
    summary: dict[str, Any]
    """Scale check, grid diagnostics and wall times [s]."""
    block_states: FloatArray
    """Mean state of every walked block (B, 6), for another member's hull queries."""
    coverage: Coverage
    """The training data's coverage (the warning's hull)."""


def calibrate_participant(
    blocks: Sequence[MeasuredBlock],
    member_index: int,
    seed: int,
    oracle: Oracle,
    settings: CalibrationSettings,
    participant: str = "",
) -> ParticipantCalibration:
    """Train on the walked protocol `blocks` (`walk_protocol`), fit the ensembles and score
    every query against the participant's `oracle` (module docstring). The resamples and
    the synthetic hull queries are seeded from (ensemble_seed, member_index, seed)."""
    t1 = time.perf_counter()
    cfg, lvl = settings.config, settings.level
    full = transition_set(list(blocks))
    data = trainable(full)
    model = train(data, cfg)
    key = np.random.SeedSequence(settings.ensemble_seed, spawn_key=(member_index, seed))
    ens = fit_ensemble(model, data, settings.resamples, int(key.generate_state(1)[0]), "", False)
    r_model, r_members = reward_models(data, cfg, ens.resamples)
    t2 = time.perf_counter()
    P = np.asarray(full.params, dtype=float)
    S = np.stack([s.mean(axis=0) for s in full.states])
    nxt = P + np.stack([model.recommend(s, p) for s, p in zip(S, P, strict=True)])
    iv = np.stack([ens.interval(s, p, lvl) for s, p in zip(S, P, strict=True)])  # (m, 2, 3)
    r_all = np.stack([predicted_reward(r, S, P, nxt) for r in r_members])
    r_iv = np.quantile(r_all, ((1 - lvl) / 2, (1 + lvl) / 2), axis=0)
    t3 = time.perf_counter()
    reward, h = settings.reward, settings.half_width
    j_truth = truth_objective(oracle, reward)
    kept = [b for b in blocks if len(b.states)]  # the blocks transition_set keeps
    ratings = (np.array([b.comfort for b in kept]), np.array([b.assistance for b in kept]))
    j_pipe = pipeline_objective(oracle, reward, r_model.normalisers, ratings)
    axes = aligned_grid(cfg.bounds, h, settings.grid_per_step)
    grid = mesh(axes)
    gs, gc, ga = oracle.response(grid)
    g_truth = reward_from(gs, gc, ga, oracle.scales, reward)
    g_pipe = pipeline_reward(gs, gc, ga, r_model.normalisers, ratings, reward)
    target, _ = best_bounded_step(j_truth, P, h, cfg.bounds, grid, g_truth, settings.refine_steps)
    diag = grid_diagnostics(axes, g_truth, g_pipe, P, settings.grid_per_step, cfg.gamma)
    t4 = time.perf_counter()
    par = parameter_table(P, iv, target, nxt, h, cfg.bounds, settings.tol)
    for col, value in (("seed", seed), ("participant", participant), ("member", member_index)):
        par.insert(0, col, value)
    jp, jt = j_pipe(nxt), j_truth(nxt)
    obj = pd.DataFrame(
        {
            "member": member_index,
            "participant": participant,
            "seed": seed,
            "query": np.arange(len(P)),
            "predicted": predicted_reward(r_model, S, P, nxt),
            "low": r_iv[0],
            "high": r_iv[1],
            "j_pipeline": jp,
            "j_truth": jt,
            "covered": (r_iv[0] <= jp) & (jp <= r_iv[1]),
            "covered_truth_scale": (r_iv[0] <= jt) & (jt <= r_iv[1]),
        }
    )
    cov = Coverage.of(data, model.normalisers.action_scale)
    warn = _warning_rows(cov, full, np.random.default_rng(key.spawn(1)[0]), settings)
    warn.insert(0, "seed", seed)
    warn.insert(0, "participant", participant)
    warn.insert(0, "member", member_index)
    t5 = time.perf_counter()
    summary: dict[str, Any] = {
        "member": member_index,
        "participant": participant,
        "seed": seed,
        **scale_check(full, r_model.normalisers, reward, j_pipe, j_truth),
        **diag,
        "seconds_fit": t2 - t1,
        "seconds_intervals": t3 - t2,
        "seconds_truth": t4 - t3,
        "seconds_hull": t5 - t4,
        "seconds": t5 - t1,
    }
    return ParticipantCalibration(par, obj, warn, summary, S, cov)


def parameter_table(
    params: FloatArray,
    intervals: FloatArray,
    targets: FloatArray,
    recommended: FloatArray,
    half_width: ArrayLike,
    bounds: ParameterBounds,
    tol: float = 1e-6,
) -> pd.DataFrame:
    """One row per query and parameter for queries at params (m, 3) with intervals (m, 2, 3)
    [low; high], targets (m, 3) and recommended next parameters (m, 3): the region R, the
    interval, the target and the flags `covered` (low - t <= y <= high + t), `degenerate`
    (high - low <= t), `target_interior` (y farther than t from both ends of R) and `trivial`
    (a degenerate interval on the same end of R as the target); t = tol x half range."""
    lo, hi = trust_region(params, half_width, bounds)
    t = tol * bounds.half_range
    rows = []
    for i, name in enumerate(TUNED_PARAMETERS):
        low, high, y = intervals[:, 0, i], intervals[:, 1, i], targets[:, i]
        degenerate = high - low <= t[i]
        on_lo, on_hi = np.abs(y - lo[:, i]) <= t[i], np.abs(y - hi[:, i]) <= t[i]
        same_end = (on_lo & (np.abs(low - lo[:, i]) <= t[i])) | (
            on_hi & (np.abs(high - hi[:, i]) <= t[i])
        )
        rows.append(
            pd.DataFrame(
                {
                    "query": np.arange(len(params)),
                    "parameter": name,
                    "index": i,
                    "current": params[:, i],
                    "region_lo": lo[:, i],
                    "region_hi": hi[:, i],
                    "recommended": recommended[:, i],
                    "low": low,
                    "high": high,
                    "target": y,
                    "covered": (low - t[i] <= y) & (y <= high + t[i]),
                    "target_interior": ~(on_lo | on_hi),
                    "degenerate": degenerate,
                    "trivial": degenerate & same_end,
                }
            )
        )
    return pd.concat(rows, ignore_index=True)


def _warning_rows(
    cov: Coverage, data: TransitionSet, rng: np.random.Generator, settings: CalibrationSettings
) -> pd.DataFrame:
    """Synthetic queries and each block's mean state against the other blocks' hull."""
    x, kinds, outside = hull_queries(cov.states, rng, settings)
    warned = [not cov.inside_hull(q) for q in x]
    sizes = np.cumsum([0] + [len(s) for s in data.states])
    for b, s in enumerate(data.states):
        others = np.delete(cov.states, np.s_[sizes[b] : sizes[b + 1]], axis=0)
        held = dataclasses.replace(cov, states=others)
        warned.append(not held.inside_hull(s.mean(axis=0)))
        kinds.append("held-out block (same participant)")
    known = [bool(o) for o in outside] + [None] * len(data.states)
    return pd.DataFrame({"kind": kinds, "outside": known, "warned": warned})


def scale_check(
    data: TransitionSet,
    norm: Normalisers,
    reward: RewardConfig,
    j_pipe: Objective,
    j_truth: Objective,
) -> dict[str, float]:
    """The measured block reward (the pipeline's: mean over the block's cycles of the state
    part, plus the z-scored human part, `norm`'s state scales) of every rated block against
    the truth's noise-free J at its parameters, on the pipeline's and on the truth's scales:
    slope and intercept of measured ~ J, correlation, mean and sd of measured - J."""
    rated = np.isfinite(data.comfort_z) & np.isfinite(data.assistance_z)
    w, lam, al = np.asarray(reward.weights, dtype=float), reward.lambda_h, reward.alpha
    gait = np.array([np.mean(-(np.square(norm.states(s)) @ w)) for s in data.states])
    human = al * data.comfort_z + (1 - al) * data.assistance_z
    measured = ((1 - lam) * gait + lam * human)[rated]
    out: dict[str, float] = {}
    for name, j in (("pipeline", j_pipe), ("truth", j_truth)):
        x = j(np.asarray(data.params, dtype=float)[rated])
        slope, icpt = np.polyfit(x, measured, 1)
        out[f"{name}_slope"], out[f"{name}_intercept"] = float(slope), float(icpt)
        out[f"{name}_r"] = float(np.corrcoef(x, measured)[0, 1])
        out[f"{name}_bias"] = float(np.mean(measured - x))
        out[f"{name}_sd"] = float(np.std(measured - x))
    return out


# --------------------------------------------------------------------------- the cohort


@dataclass(frozen=True)
class CohortCalibration:
    """Every participant's tables, concatenated (rows sorted by member, seed)."""

    parameters: pd.DataFrame
    objective: pd.DataFrame
    warnings: pd.DataFrame
    participants: pd.DataFrame
    """One row per (member, seed): `ParticipantCalibration.summary`."""
    failures: tuple[str, ...] = ()
    """(member, seed) tasks that raised, with the error."""


def _cohort_task(
    keys: tuple[tuple[int, int], ...], n: int, cohort_seed: int, settings: CalibrationSettings
) -> list[ParticipantCalibration | str]:
    """Walk a chunk of (member, seed) in lockstep, then calibrate each (an error string for
    one that raised: a solver failure loses that participant, not the run)."""
    from elsa_hitl.evaluation.environment import walk_many
    from elsa_hitl.sim.cohort import make_cohort

    cohort = make_cohort(max(n, max(m for m, _ in keys) + 1), cohort_seed)
    members = [cohort[m] for m, _ in keys]

    def walk(group: Any, params: FloatArray, rngs: Any, previous: FloatArray, block: Any) -> Any:
        return walk_many(list(group), params, list(rngs), previous, block, settings.session_blocks)

    out: list[ParticipantCalibration | str] = []
    with threadpool_limits(limits=1):
        t0 = time.perf_counter()
        walked = walk_protocol(members, keys, walk, settings)
        per_walk = (time.perf_counter() - t0) / len(keys)
        for member, (m, s), blocks in zip(members, keys, walked, strict=True):
            try:
                res = calibrate_participant(blocks, m, s, MemberOracle(member), settings, member.id)
            except (ValueError, SolverError, np.linalg.LinAlgError) as err:
                out.append(f"member {m}, seed {s}: {err!r}")
                continue
            res.summary["seconds_walk"] = per_walk
            res.summary["seconds"] += per_walk
            out.append(res)
    return out


def calibrate_cohort(
    participants: int,
    cohort_seed: int,
    settings: CalibrationSettings,
    seeds: int = 1,
    workers: int = 2,
    chunk: int = 5,
    progress: bool = True,
) -> CohortCalibration:
    """`calibrate_participant` for every member of `sim.cohort.make_cohort(participants,
    cohort_seed)` x seed: chunks of `chunk` (member, seed) walked in lockstep (the
    environment is vectorised over blocks), on `workers` processes (0: in this process);
    then each participant's first-seed hull is queried with `n_other` block means of the
    next member (kind "other participant's block"). The numbers do not depend on workers or
    chunk: every draw has its own stream."""
    tasks = [(m, s) for m in range(participants) for s in range(seeds)]
    chunks = [tuple(tasks[i : i + max(chunk, 1)]) for i in range(0, len(tasks), max(chunk, 1))]
    results: list[ParticipantCalibration | str] = []
    bar = tqdm(total=len(tasks), desc="calibration (participants)", disable=not progress)
    if workers <= 0:
        for c in chunks:
            results += _cohort_task(c, participants, cohort_seed, settings)
            bar.update(len(c))
    else:
        from elsa_hitl.evaluation.study import worker_malloc, worker_start

        # started as the study's cluster starts its workers, with its allocator settings
        ctx = multiprocessing.get_context(worker_start())
        with ProcessPoolExecutor(
            max_workers=workers, mp_context=ctx, initializer=worker_malloc
        ) as pool:
            futures = {
                pool.submit(_cohort_task, c, participants, cohort_seed, settings): c for c in chunks
            }
            for fut in as_completed(futures):
                results += fut.result()
                bar.update(len(futures[fut]))
    bar.close()
    done = {
        (r.summary["member"], r.summary["seed"]): r
        for r in results
        if isinstance(r, ParticipantCalibration)
    }
    failures = tuple(sorted(r for r in results if isinstance(r, str)))
    keys = sorted(done)
    firsts = [k for k in keys if k[1] == keys[0][1]] if keys else []
    other_rows = []
    for i, k in enumerate(firsts if len(firsts) > 1 else []):
        mine, theirs = done[k], done[firsts[(i + 1) % len(firsts)]]
        for x in theirs.block_states[: settings.n_other]:
            other_rows.append(
                {
                    "member": k[0],
                    "participant": mine.summary["participant"],
                    "seed": k[1],
                    "kind": "other participant's block",
                    "outside": None,
                    "warned": not mine.coverage.inside_hull(x),
                }
            )
    frames = [done[k].warnings for k in keys] + ([pd.DataFrame(other_rows)] if other_rows else [])
    return CohortCalibration(
        pd.concat([done[k].parameters for k in keys], ignore_index=True),
        pd.concat([done[k].objective for k in keys], ignore_index=True),
        pd.concat(frames, ignore_index=True),
        pd.DataFrame([done[k].summary for k in keys]),
        failures,
    )


# --------------------------------------------------------------------------- summary


def cqr_scores(
    low: ArrayLike, high: ArrayLike, target: ArrayLike, floor: float, atol: float = 0.0
) -> FloatArray:
    """Normalised CQR score max(low - y, y - high) / (half-width + floor), (n,): <= 0 inside;
    -inf for a target within atol of the interval's centre, which `inflate` keeps at any
    factor (a degenerate interval on the target: the trivially covered edge case). So y lies
    in the inflated interval exactly when its score is <= the factor, for every factor."""
    lo, hi, y = (np.asarray(x, dtype=float) for x in (low, high, target))
    score = np.maximum(lo - y, y - hi) / ((hi - lo) / 2.0 + floor)
    return np.asarray(np.where(np.abs(y - (lo + hi) / 2.0) <= atol, -np.inf, score), dtype=float)


def conformal_factor(scores: ArrayLike, level: float) -> float:
    """The ceil((n + 1) level)-th smallest score (split conformal; inf when n is too small)."""
    s = np.sort(np.asarray(scores, dtype=float))
    k = int(np.ceil((len(s) + 1) * level))
    return float(s[k - 1]) if k <= len(s) else float("inf")


def coverage_figure(
    covered: ArrayLike,
    clusters: ArrayLike,
    ci_level: float = 0.95,
    n_boot: int = 2000,
    seed: int = 0,
) -> dict[str, float]:
    """Covered count, total, rate, the exact (Clopper-Pearson) binomial interval and the
    percentile interval of a bootstrap over clusters (participants)."""
    c = np.asarray(covered, dtype=bool)
    g = np.asarray(clusters)
    n, k = int(c.size), int(c.sum())
    out = {"covered": float(k), "total": float(n), "rate": k / n if n else float("nan")}
    if n == 0:
        return {**out, "ci_lo": np.nan, "ci_hi": np.nan, "cluster_lo": np.nan, "cluster_hi": np.nan}
    ci = binomtest(k, n).proportion_ci(confidence_level=ci_level, method="exact")
    ids, inv = np.unique(g, return_inverse=True)
    hits, sizes = np.bincount(inv, weights=c.astype(float)), np.bincount(inv).astype(float)
    pick = np.random.default_rng(seed).integers(0, len(ids), (n_boot, len(ids)))
    rates = hits[pick].sum(axis=1) / sizes[pick].sum(axis=1)
    q = np.quantile(rates, ((1 - ci_level) / 2, (1 + ci_level) / 2))
    return {
        **out,
        "ci_lo": ci.low,
        "ci_hi": ci.high,
        "cluster_lo": float(q[0]),
        "cluster_hi": float(q[1]),
    }


def split_halves(members: ArrayLike, seed: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The participants (unique member indices) in two halves, seeded."""
    ids = np.unique(np.asarray(members, dtype=np.int64))
    perm = np.random.default_rng(seed).permutation(ids)
    return np.sort(perm[: len(ids) // 2]), np.sort(perm[len(ids) // 2 :])


def cross_conformal(
    frame: pd.DataFrame,
    target: str,
    floor: float,
    level: float,
    halves: tuple[NDArray[np.int64], ...],
    region: tuple[str, str] | None = None,
    atol: float = 0.0,
) -> tuple[NDArray[np.bool_], FloatArray, list[float]]:
    """Calibrated coverage of every row of `frame` (columns member, low, high, `target`): the
    factor is learnt on the other half's rows and applied to this half's (clipped to the
    `region` columns when given; `atol` as in `cqr_scores`). Returns (covered (n,),
    calibrated width (n,), the factor per half)."""
    covered = np.zeros(len(frame), dtype=bool)
    width = np.zeros(len(frame))
    factors = []
    member = frame["member"].to_numpy()
    for test, cal in ((halves[1], halves[0]), (halves[0], halves[1])):
        c, t = np.isin(member, cal), np.isin(member, test)
        f = conformal_factor(
            cqr_scores(frame["low"][c], frame["high"][c], frame[target][c], floor, atol), level
        )
        lo, hi = inflate(frame["low"][t], frame["high"][t], f, floor)
        if region is not None:
            lo = np.maximum(lo, frame[region[0]][t].to_numpy())
            hi = np.minimum(hi, frame[region[1]][t].to_numpy())
        y = frame[target][t].to_numpy()
        covered[t] = (lo - 1e-12 <= y) & (y <= hi + 1e-12)
        width[t] = hi - lo
        factors.append(f)
    return covered, width, factors


def joint_conformal(
    frames: Sequence[pd.DataFrame],
    floors: Sequence[float],
    level: float,
    halves: tuple[NDArray[np.int64], ...],
    atols: Sequence[float] | None = None,
) -> tuple[NDArray[np.bool_], FloatArray, list[float]]:
    """Joint calibration of the three parameters: one factor per half, the conformal quantile
    of the largest of a query's three scores on the other half, applied to every parameter
    (each clipped to R). `frames` are the parameter tables of each parameter, rows aligned
    by query; `atols` per parameter as in `cqr_scores`. Returns (covered (n, 3), calibrated
    width / R's width (n, 3), the factor per half); a query is jointly covered when its row
    is all True."""
    member = frames[0]["member"].to_numpy()
    scores = np.column_stack(
        [
            cqr_scores(f["low"], f["high"], f["target"], fl, at)
            for f, fl, at in zip(frames, floors, atols or [0.0] * len(frames), strict=True)
        ]
    )
    covered = np.zeros((len(member), len(frames)), dtype=bool)
    share = np.zeros((len(member), len(frames)))
    factors = []
    for test, cal in ((halves[1], halves[0]), (halves[0], halves[1])):
        c, t = np.isin(member, cal), np.isin(member, test)
        factor = conformal_factor(scores[c].max(axis=1), level)
        for i, (f, fl) in enumerate(zip(frames, floors, strict=True)):
            lo, hi = inflate(f["low"][t], f["high"][t], factor, fl)
            r_lo, r_hi = f["region_lo"][t].to_numpy(), f["region_hi"][t].to_numpy()
            lo, hi = np.maximum(lo, r_lo), np.minimum(hi, r_hi)
            y = f["target"][t].to_numpy()
            covered[t, i] = (lo - 1e-12 <= y) & (y <= hi + 1e-12)
            share[t, i] = (hi - lo) / (r_hi - r_lo)
        factors.append(factor)
    return covered, share, factors


def summarise(result: CohortCalibration, settings: CalibrationSettings) -> pd.DataFrame:
    """One row per figure: quantity, subset, raw or calibrated, coverage_figure's columns,
    the median interval width (share of R's width for parameters) and the conformal factors."""
    rows: list[dict[str, Any]] = []
    fig: dict[str, Any] = {"ci_level": settings.ci_level, "n_boot": settings.n_boot}

    def add(
        quantity: str, subset: str, kind: str, covered: ArrayLike, members: ArrayLike, **extra: Any
    ) -> None:
        rows.append(
            {
                "quantity": quantity,
                "subset": subset,
                "kind": kind,
                **coverage_figure(covered, members, **fig),
                **extra,
            }
        )

    par = result.parameters
    atols = settings.tol * settings.config.bounds.half_range
    halves = (
        split_halves(par["member"], settings.split_seed)
        if len(par)
        else (np.array([]), np.array([]))
    )
    joint_raw, joint_cal = [], []
    for i, name in enumerate(TUNED_PARAMETERS):
        f = par[par["index"] == i].reset_index(drop=True)
        region = (f["region_hi"] - f["region_lo"]).to_numpy()
        share = np.median((f["high"] - f["low"]).to_numpy() / region)
        add(
            name,
            "all queries",
            "raw",
            f["covered"],
            f["member"],
            width=share,
            degenerate=float(f["degenerate"].mean()),
            trivial=float(f["trivial"].mean()),
        )
        inner = f["target_interior"].to_numpy()
        add(name, "target interior to R", "raw", f["covered"][inner], f["member"][inner])
        add(
            name,
            "not trivially covered",
            "raw",
            f["covered"][~f["trivial"]],
            f["member"][~f["trivial"]],
        )
        cov, width, factors = cross_conformal(
            f,
            "target",
            settings.parameter_floor[i],
            settings.level,
            halves,
            ("region_lo", "region_hi"),
            float(atols[i]),
        )
        add(
            name,
            "all queries",
            "calibrated",
            cov,
            f["member"],
            width=float(np.median(width / region)),
            factor_a=factors[0],
            factor_b=factors[1],
        )
        add(name, "target interior to R", "calibrated", cov[inner], f["member"][inner])
        joint_raw.append(f["covered"].to_numpy())
        joint_cal.append(cov)
    if joint_raw:
        members = par[par["index"] == 0]["member"]
        add("joint (3 parameters)", "all queries", "raw", np.all(joint_raw, axis=0), members)
        add("joint (3 parameters)", "all queries", "calibrated", np.all(joint_cal, axis=0), members)
        frames = [par[par["index"] == i].reset_index(drop=True) for i in range(3)]
        floors = settings.parameter_floor
        j_cov, j_share, j_factors = joint_conformal(
            frames, floors, settings.level, halves, list(atols)
        )
        both = {"factor_a": j_factors[0], "factor_b": j_factors[1]}
        joint = j_cov.all(axis=1)
        add("joint (3 parameters)", "all queries", "calibrated jointly", joint, members, **both)
        for i, name in enumerate(TUNED_PARAMETERS):
            w_i = float(np.median(j_share[:, i]))
            add(name, "all queries", "calibrated jointly", j_cov[:, i], members, width=w_i, **both)
    obj = result.objective.reset_index(drop=True)
    if len(obj):
        o_width = float(np.median(obj["high"] - obj["low"]))
        rmse = float(np.sqrt(np.mean((obj["predicted"] - obj["j_pipeline"]) ** 2)))
        add(
            "next-block objective",
            "J on the pipeline's scales",
            "raw",
            obj["covered"],
            obj["member"],
            width=o_width,
            rmse=rmse,
        )
        cov, w, factors = cross_conformal(
            obj,
            "j_pipeline",
            settings.objective_floor,
            settings.level,
            split_halves(obj["member"], settings.split_seed),
        )
        add(
            "next-block objective",
            "J on the pipeline's scales",
            "calibrated",
            cov,
            obj["member"],
            width=float(np.median(w)),
            factor_a=factors[0],
            factor_b=factors[1],
        )
        add(
            "next-block objective",
            "J on the truth's scales",
            "raw",
            obj["covered_truth_scale"],
            obj["member"],
        )
    for kind, g in result.warnings.groupby("kind", sort=True):
        add("coverage warning fires", str(kind), "hit rate", g["warned"].astype(bool), g["member"])
    return pd.DataFrame(rows)


def cohort_factors(
    result: CohortCalibration, settings: CalibrationSettings, source: str
) -> IntervalCalibration:
    """The conformal factors learnt on the whole cohort (every query of `result`), for the
    clinic to apply (`clinic.calibration.IntervalCalibration`): per parameter, the conformal
    quantile of its normalised scores against the truth's best bounded step; for the
    predicted next-block reward, of its scores against J on the pipeline's scales. `summarise`
    tests the same construction out of sample (halves of the cohort); these factors use all
    of it, as a deployed calibration does."""
    par, obj = result.parameters, result.objective
    if not len(par) or not len(obj):
        raise ValueError("no calibration queries: every participant run failed")
    atols = settings.tol * settings.config.bounds.half_range
    factors = []
    for i in range(len(TUNED_PARAMETERS)):
        f = par[par["index"] == i]
        scores = cqr_scores(
            f["low"], f["high"], f["target"], settings.parameter_floor[i], float(atols[i])
        )
        factors.append(conformal_factor(scores, settings.level))
    o_scores = cqr_scores(obj["low"], obj["high"], obj["j_pipeline"], settings.objective_floor)
    return IntervalCalibration(
        level=settings.level,
        config=settings.config.to_dict(),
        resamples=settings.resamples,
        parameter_factors=tuple(factors),
        parameter_floors=tuple(float(x) for x in settings.parameter_floor),
        objective_factor=conformal_factor(o_scores, settings.level),
        objective_floor=settings.objective_floor,
        queries=len(obj),
        source=source,
    )


def acceptance(
    summary: pd.DataFrame,
    band: tuple[float, float] = (0.85, 0.95),
    fire: float = 0.9,
    quiet: float = 0.1,
) -> pd.DataFrame:
    """Issue 15's calibration targets against the summary, one row per claim: the calibrated
    (out-of-sample) coverage of each parameter's interval (the factor per parameter, as the
    clinic applies it) and of the next-block objective's in `band`; the coverage warning
    firing on at least `fire` of the queries outside the hull and on at most `quiet` inside.
    Columns: claim, measured (share), interval (participant-bootstrap 95 %, text), target,
    holds."""

    def pick(quantity: str, kind: str, subset: str) -> pd.Series:
        rows = summary[
            (summary["quantity"] == quantity)
            & (summary["kind"] == kind)
            & (summary["subset"] == subset)
        ]
        if rows.empty:
            raise ValueError(f"calibration summary has no row {quantity!r} / {kind} / {subset}")
        return rows.iloc[0]

    out = []

    def add(claim: str, r: pd.Series, target: str, holds: bool) -> None:
        out.append(
            {
                "claim": claim,
                "measured": float(r["rate"]),
                "interval": f"{r['cluster_lo']:.1%} to {r['cluster_hi']:.1%}",
                "target": target,
                "holds": bool(holds),
            }
        )

    in_band = f"{band[0]:.0%} to {band[1]:.0%}"
    for name in TUNED_PARAMETERS:
        r = pick(name, "calibrated", "all queries")
        add(f"{name}: interval covers the truth's best step", r, in_band,
            band[0] <= r["rate"] <= band[1])  # fmt: skip
    r = pick("next-block objective", "calibrated", "J on the pipeline's scales")
    add("next-block reward: interval covers the noise-free objective", r, in_band,
        band[0] <= r["rate"] <= band[1])  # fmt: skip
    hits = summary[summary["quantity"] == "coverage warning fires"]
    for _, r in hits.iterrows():
        subset = str(r["subset"])
        if subset.startswith("outside"):
            add(f"warning fires, {subset}", r, f">= {fire:.0%}", r["rate"] >= fire)
        elif subset.startswith("inside"):
            add(f"warning fires, {subset}", r, f"<= {quiet:.0%}", r["rate"] <= quiet)
    return pd.DataFrame(out)
