"""The truth oracle: each participant's noise-free objective J(p) and its optimum.

J is the thesis's reward (Eqs. 5.6-5.8) without action cost, a function of the parameters p
only (higher is better):

    J(p) = (1 - lambda_h) (-sum_i w_i s~_i(p)^2) + lambda_h (alpha C~(p) + (1 - alpha) A~(p))

* s(p) = f(p) - f_ref: the noise-free features f1..f6 of the participant's nominal cycle at p
  (`participant.nominal_cycle_truth`: mean stride, stance, progression, contact and
  heel-strike angles, unit load, no drift, no adaptation transient, no corruption, no sensor
  noise) minus the participant's references (the bundled Moreira et al. 2021 table at the
  nearest speed, per-cent values times the nominal stride, per-kg values times the mass: the
  conversion of `gait.references.participant_references`, re-stated here because the simulator
  may not import gait/).
* The features are the simulator's own true events on its 1 kHz noise-free trajectories, the
  Table 5.1 definitions of `gait.features.cycle_features`: f1 = drop_deg = theta(t_MPA) -
  theta(t_HS); f2 = delay_s = t_trigger - t_MPA (the pipeline's t_PO,start is the entry into
  the push-off state, i.e. the trigger); f3 = peak plantarflexion velocity over
  [t_trigger, t_PO,end); f4 = push_off_s = t_PO,end - t_trigger; f5 = peak torque over that
  window; f6 = energy_net_j, the integral of power over it (net, as Table 5.1). The pipeline
  measures the same quantities on 500 Hz telemetry with sensor noise, after zero-phase
  low-pass filtering (12 Hz angle, 20 Hz torque), with events found on the filtered signals;
  on a noise-free block the two agree to within the filtering and sampling (test in
  tests/evaluation), and a measured block adds stride-to-stride variability and drift.
* s~_i = s_i / c_i with fixed scales c_i = max |s_i| over the dense grid of the box (the
  thesis divides by max |s| over the training states, design decision 2; a truth needs fixed
  scales). C~ = (C - mean C) / sd C and A~ likewise, with the noise-free latent scores
  (`ratings.noise_free_scores` on the nominal cycle's felt gait) and their mean / population sd
  over the grid, i.e. the uniform distribution on the box (the thesis z-scores ratings over the
  rated blocks, which a random protocol spreads over the box).

Only evaluation code may import this module (import-linter contract in pyproject.toml).

Why one module of about 490 lines (the newcomer rule asks for a reason above ~400): it is one
concept read top to bottom, references and responses -> fixed scales -> J -> search ->
optimum / regret, and its parts share state that a split would scatter. The grid and optimum
caches (`_GRID_CACHE`, `_TRUTH_CACHE`) and the batched response `_responses` are used by the
scales, the objective and the search alike, and tests/sim/test_truth.py swaps all three on
this module to check the search against a known synthetic answer; sibling modules would have
to reach back into this one for them. The import contract names exactly this module
(`forbidden_modules = ["elsa_hitl.sim.truth"]`, pinned by tests/evaluation/test_layering.py),
so any piece of the oracle moved to another module would fall outside it.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize

from elsa_hitl.device import TABLE_5_2
from elsa_hitl.sim.cohort import Member
from elsa_hitl.sim.participant import VirtualParticipantConfig, nominal_cycle_truth_many
from elsa_hitl.sim.ratings import FeltGait, noise_free_scores

FloatArray = NDArray[np.float64]
Participant = Member | VirtualParticipantConfig

FEATURE_KEYS = (
    "drop_deg",
    "delay_s",
    "peak_pf_velocity_dps",
    "push_off_s",
    "peak_torque_nm",
    "energy_net_j",
)
"""`_cycle_truth` keys of f1..f6 (Table 5.1)."""
BUNDLED_REFERENCES = "references_moreira2021_P1.csv"
GRID_SHAPE = (6, 5, 6)
"""Grid of the box for the scales and the search's start: d_plant every 0.1, theta_trig every
2 deg, tau_lim every 10 N m (bounds included); the search refines it (see `_search`)."""


@dataclass(frozen=True)
class RewardConfig:
    """Reward configuration of J (Eqs. 5.6-5.8); defaults are the thesis's baseline."""

    lambda_h: float = 0.5
    """Weight of the human-feedback term (Eq. 5.6)."""
    alpha: float = 0.5
    """Comfort vs perceived assistance (Eq. 5.8)."""
    weights: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    """w_i of the state penalty (Eq. 5.7)."""
    R_a: tuple[tuple[float, ...], ...] = field(
        default=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    )
    """Action cost (Eq. 5.7). J(p) is a function of the parameters and has no action, so R_a
    does not enter it; it is kept so that a configuration reads like the learner's."""

    def __post_init__(self) -> None:
        if len(self.weights) != 6:
            raise ValueError(f"weights needs 6 entries (f1..f6), got {len(self.weights)}")
        if not 0.0 <= self.lambda_h <= 1.0 or not 0.0 <= self.alpha <= 1.0:
            raise ValueError(f"lambda_h and alpha must be in [0, 1], got {self}")


@dataclass(frozen=True)
class TruthScales:
    """The fixed normalisation of one participant (independent of the reward config)."""

    state_scale: tuple[float, ...]
    """c_i = max |s_i| over the dense grid, f1..f6 in participant units."""
    comfort_mean: float
    """Mean noise-free comfort over the box [points]."""
    comfort_sd: float
    """Population sd of noise-free comfort over the box [points]."""
    assistance_mean: float
    """Mean noise-free assistance over the box [points]."""
    assistance_sd: float
    """Population sd of noise-free assistance over the box [points]."""


def _config(participant: Participant) -> VirtualParticipantConfig:
    return participant.config if isinstance(participant, Member) else participant


def reference_features(participant: Participant) -> FloatArray:
    """f_ref (6,) in the participant's units: bundled Moreira P1 at the nearest speed, times the
    nominal stride (f2, f4: % -> s; f3: deg/% -> deg/s) and the mass (f5, f6)."""
    return np.array(_references(_config(participant)))


@functools.lru_cache(maxsize=1024)
def _references(cfg: VirtualParticipantConfig) -> tuple[float, ...]:
    with (resources.files("elsa_hitl") / "resources" / BUNDLED_REFERENCES).open("r") as fh:
        table = pd.read_csv(fh)
    speeds = np.array(sorted(table["speed_kmh"].unique()), dtype=float)
    nearest = float(speeds[np.argmin(np.abs(speeds - cfg.gait.speed_kmh))])
    ref = table[table["speed_kmh"] == nearest].set_index("feature")
    stride, mass = cfg.gait.stride_s, cfg.gait.mass_kg
    scale = {
        "f1": 1.0,
        "f2": stride / 100.0,
        "f3": 100.0 / stride,
        "f4": stride / 100.0,
        "f5": mass,
        "f6": mass,
    }
    values = ref["value"].astype(float)
    return tuple(float(values[f]) * scale[f] for f in scale)


def _as_p(parameters: ArrayLike) -> FloatArray:
    p = np.atleast_2d(np.asarray(parameters, dtype=float))
    if p.shape[-1] != 3:
        raise ValueError(f"parameters need 3 columns (d_plant, theta_trig, tau_lim), got {p.shape}")
    bad = TABLE_5_2.violations(p).any(axis=-1)
    if bad.any():
        raise ValueError(f"parameters outside Table 5.2 bounds: {p[bad][:3].tolist()}")
    return p


def _responses(
    cfgs: list[VirtualParticipantConfig], parameters: list[FloatArray]
) -> list[tuple[FloatArray, FloatArray, FloatArray]]:
    """(f (m_i, 6), C (m_i,), A (m_i,)) per participant, all cycles in one integration."""
    truths = nominal_cycle_truth_many(cfgs, parameters)
    out = []
    for cfg, p, tr in zip(cfgs, parameters, truths, strict=True):
        f = np.column_stack([tr[k] for k in FEATURE_KEYS])
        felt = FeltGait(tr["drop_deg"], tr["onset_pct"], tr["energy_j_per_kg"])
        c, a = noise_free_scores(p, felt, cfg.preference, cfg.scale)
        out.append((f, c, a))
    return out


def noise_free_response(
    participant: Participant, parameters: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Noise-free features f (m, 6) and latent comfort, assistance (m,) at each p (m, 3)."""
    return _responses([_config(participant)], [_as_p(parameters)])[0]


def noise_free_states(participant: Participant, parameters: ArrayLike) -> FloatArray:
    """s = f - f_ref of the nominal cycle at each p, shape (m, 6), participant units."""
    f, _, _ = noise_free_response(participant, parameters)
    return f - reference_features(participant)[None, :]


def box_grid(shape: tuple[int, int, int] = GRID_SHAPE) -> FloatArray:
    """Regular grid of the Table 5.2 box including its bounds, shape (prod(shape), 3)."""
    lo, hi = TABLE_5_2.lower, TABLE_5_2.upper
    axes = [np.linspace(lo[i], hi[i], shape[i]) for i in range(3)]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.column_stack([m.ravel() for m in mesh])


_GRID_CACHE: dict[VirtualParticipantConfig, tuple[FloatArray, FloatArray, FloatArray]] = {}


def _fill_grid(cfgs: list[VirtualParticipantConfig]) -> None:
    """States, comfort and assistance on the box grid of several participants, one integration."""
    todo = list(dict.fromkeys(c for c in cfgs if c not in _GRID_CACHE))
    if not todo:
        return
    grid = box_grid()
    for cfg, (f, c, a) in zip(todo, _responses(todo, [grid] * len(todo)), strict=True):
        _GRID_CACHE[cfg] = (f - reference_features(cfg)[None, :], c, a)


def prepare(participants: Sequence[Participant]) -> None:
    """Compute (and cache) the fixed scales of several participants in one integration."""
    _fill_grid([_config(p) for p in participants])


def _grid_response(cfg: VirtualParticipantConfig) -> tuple[FloatArray, FloatArray, FloatArray]:
    _fill_grid([cfg])
    return _GRID_CACHE[cfg]


def truth_scales(participant: Participant) -> TruthScales:
    """The participant's fixed scales (max |s_i|, rating mean and sd over the box grid)."""
    s, c, a = _grid_response(_config(participant))
    scale = np.max(np.abs(s), axis=0)
    return TruthScales(
        state_scale=tuple(float(x) for x in np.where(scale > 0, scale, 1.0)),
        comfort_mean=float(c.mean()),
        comfort_sd=float(c.std()) or 1.0,
        assistance_mean=float(a.mean()),
        assistance_sd=float(a.std()) or 1.0,
    )


def reward_from(
    states: FloatArray,
    comfort: ArrayLike,
    assistance: ArrayLike,
    scales: TruthScales,
    config: RewardConfig,
) -> FloatArray:
    """J's formula on given states (m, 6) and comfort / assistance scores (m,) -> (m,)."""
    st = np.asarray(states, dtype=float) / np.asarray(scales.state_scale)[None, :]
    prosthesis = -(np.square(st) @ np.asarray(config.weights, dtype=float))
    cz = (np.asarray(comfort, dtype=float) - scales.comfort_mean) / scales.comfort_sd
    az = (np.asarray(assistance, dtype=float) - scales.assistance_mean) / scales.assistance_sd
    human = config.alpha * cz + (1.0 - config.alpha) * az
    return np.asarray((1.0 - config.lambda_h) * prosthesis + config.lambda_h * human, dtype=float)


def objective(participant: Participant, config: RewardConfig, parameters: ArrayLike) -> FloatArray:
    """J(p) at each p (m, 3) -> (m,), higher is better (module docstring)."""
    f, c, a = noise_free_response(participant, parameters)
    s = f - reference_features(participant)[None, :]
    return reward_from(s, c, a, truth_scales(participant), config)


@functools.lru_cache(maxsize=1024)
def _grid_objective(cfg: VirtualParticipantConfig, config: RewardConfig) -> FloatArray:
    s, c, a = _grid_response(cfg)
    return reward_from(s, c, a, truth_scales(cfg), config)


def _unit(p: FloatArray) -> FloatArray:
    lo, hi = TABLE_5_2.lower, TABLE_5_2.upper
    return np.asarray((p - lo) / (hi - lo), dtype=float)


def _box(u: FloatArray) -> FloatArray:
    lo, hi = TABLE_5_2.lower, TABLE_5_2.upper
    return np.asarray(lo + np.clip(u, 0.0, 1.0) * (hi - lo), dtype=float)


def _pattern(n: int) -> FloatArray:
    axis = np.linspace(-1.0, 1.0, n)
    return np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)


def _search(
    cfgs: list[VirtualParticipantConfig],
    config: RewardConfig,
    n_starts: int = 2,
    zoom_steps: int = 8,
    polish_evals: int = 0,
) -> list[tuple[tuple[float, ...], float, tuple[float, ...], float]]:
    """(p*, J*, p_min, J_min) per participant: grid, then a vectorised zoom, then optionally a
    bounded scipy polish.

    From the best `n_starts` grid points (of J for the maximum, of -J for the minimum) a
    pattern search contracts around its best point: first a 5 x 5 x 5 pattern spanning one
    grid step either way, then 3 x 3 x 3 patterns halving their spacing each step
    (`zoom_steps` in all; final spacing 1/128 of the grid step), clipped to the box.
    Every participant's, start's and extremum's candidates of one step go into one vectorised
    integration, which is what makes a cohort's truth cheap. `polish_evals` > 0 adds a bounded
    scipy Nelder-Mead polish per extremum (one integration per evaluation, so slow); the best
    value seen anywhere is kept.
    """
    grid = box_grid()
    u_grid = _unit(grid)
    step = 1.0 / (np.array(GRID_SHAPE, dtype=float) - 1.0)
    # state: per (participant, sign) the current centres (n_starts, 3) and best so far
    jobs: list[tuple[int, float]] = [(i, sg) for i in range(len(cfgs)) for sg in (1.0, -1.0)]
    centres: dict[tuple[int, float], FloatArray] = {}
    best: dict[tuple[int, float], tuple[FloatArray, float]] = {}
    for i, sg in jobs:
        vals = sg * _grid_objective(cfgs[i], config)
        order = np.argsort(-vals, kind="stable")[:n_starts]
        centres[(i, sg)] = u_grid[order]
        best[(i, sg)] = (grid[order[0]], float(vals[order[0]]))
    for z in range(zoom_steps):
        offs, h = (_pattern(5), step) if z == 0 else (_pattern(3), step / 2.0**z)
        cand_u = {
            job: np.clip(c[:, None, :] + offs[None, :, :] * h, 0.0, 1.0)
            for job, c in centres.items()
        }
        # one integration for every participant: both extrema share the candidates' cycles
        per_member = [
            np.concatenate([_box(cand_u[(i, sg)].reshape(-1, 3)) for sg in (1.0, -1.0)])
            for i in range(len(cfgs))
        ]
        resp = _responses(cfgs, per_member)
        for i, (f, c, a) in enumerate(resp):
            j_all = reward_from(
                f - reference_features(cfgs[i])[None, :], c, a, truth_scales(cfgs[i]), config
            )
            n_half = j_all.shape[0] // 2
            for half, sg in enumerate((1.0, -1.0)):
                v = (sg * j_all[half * n_half : (half + 1) * n_half]).reshape(n_starts, -1)
                pts = per_member[i][half * n_half : (half + 1) * n_half].reshape(n_starts, -1, 3)
                k = np.argmax(v, axis=1)
                centres[(i, sg)] = _unit(pts[np.arange(n_starts), k])
                r = int(np.argmax(v[np.arange(n_starts), k]))
                if v[r, k[r]] > best[(i, sg)][1]:
                    best[(i, sg)] = (pts[r, k[r]].copy(), float(v[r, k[r]]))
    if polish_evals > 0:
        for i, sg in jobs:
            best[(i, sg)] = _polish(cfgs[i], config, sg, *best[(i, sg)], polish_evals, step)
    return [
        (
            tuple(float(x) for x in best[(i, 1.0)][0]),
            best[(i, 1.0)][1],
            tuple(float(x) for x in best[(i, -1.0)][0]),
            -best[(i, -1.0)][1],
        )
        for i in range(len(cfgs))
    ]


def _polish(
    cfg: VirtualParticipantConfig,
    config: RewardConfig,
    sign: float,
    p0: FloatArray,
    v0: float,
    max_evals: int,
    step: FloatArray,
) -> tuple[FloatArray, float]:
    """Bounded scipy Nelder-Mead from p0 (value sign * J = v0); keeps the better point."""

    def neg(u: FloatArray) -> float:
        return -float(sign * objective(cfg, config, _box(u)[None, :])[0])

    u0 = _unit(p0)
    simplex = u0[None, :] + np.vstack([np.zeros(3), np.diag(np.where(u0 > 0.5, -1, 1) * step / 8)])
    res = minimize(
        neg,
        u0,
        method="Nelder-Mead",
        bounds=[(0.0, 1.0)] * 3,
        options={"maxfev": max_evals, "xatol": 1e-4, "fatol": 1e-7, "initial_simplex": simplex},
    )
    if -float(res.fun) > v0:
        return _box(np.asarray(res.x, dtype=float)), -float(res.fun)
    return p0, v0


_TRUTH_CACHE: dict[
    tuple[VirtualParticipantConfig, RewardConfig],
    tuple[tuple[float, ...], float, tuple[float, ...], float],
] = {}


def solve(participants: Sequence[Participant], config: RewardConfig) -> None:
    """Find (and cache) the optimum and worst point of several participants at once; later
    `optimum` / `worst` / `regret` calls for them are free. One vectorised search for all."""
    cfgs = [_config(p) for p in participants]
    todo = list(dict.fromkeys(c for c in cfgs if (c, config) not in _TRUTH_CACHE))
    if not todo:
        return
    _fill_grid(todo)
    for cfg, res in zip(todo, _search(todo, config), strict=True):
        _TRUTH_CACHE[(cfg, config)] = res


def _solved(
    participant: Participant, config: RewardConfig
) -> tuple[tuple[float, ...], float, tuple[float, ...], float]:
    cfg = _config(participant)
    if (cfg, config) not in _TRUTH_CACHE:
        solve([cfg], config)
    return _TRUTH_CACHE[(cfg, config)]


def optimum(participant: Participant, config: RewardConfig) -> tuple[FloatArray, float]:
    """(p*, J*): the maximiser of J over the box and its value (cached; `solve` batches)."""
    p, v, _, _ = _solved(participant, config)
    return np.array(p), v


def worst(participant: Participant, config: RewardConfig) -> tuple[FloatArray, float]:
    """(p_min, J_min): the minimiser of J over the box and its value (cached)."""
    _, _, p, v = _solved(participant, config)
    return np.array(p), v


def regret(participant: Participant, config: RewardConfig, parameters: ArrayLike) -> FloatArray:
    """Normalised regret (J* - J(p)) / (J* - J_min) at each p (m, 3) -> (m,), in [0, 1].

    0 at the optimum, 1 at the worst point; clipped to [0, 1] (a point that beats the oracle's
    search by rounding gets 0).
    """
    _, j_star = optimum(participant, config)
    _, j_min = worst(participant, config)
    j = objective(participant, config, parameters)
    span = j_star - j_min
    if span <= 0:
        return np.zeros(j.shape)
    return np.asarray(np.clip((j_star - j) / span, 0.0, 1.0), dtype=float)


def truth_summary(participant: Participant, config: RewardConfig) -> dict[str, Any]:
    """p*, J*, J_min, J's range, which bounds p* sits on, and how flat the optimum is
    (near_share: the share of the start grid within 10 % regret of it)."""
    p_star, j_star = optimum(participant, config)
    _, j_min = worst(participant, config)
    lo, hi = TABLE_5_2.lower, TABLE_5_2.upper
    tol = 1e-6 * (hi - lo)
    on = [
        f"{name}={'min' if p_star[i] <= lo[i] + tol[i] else 'max'}"
        for i, name in enumerate(("d_plant", "theta_trig", "tau_lim"))
        if p_star[i] <= lo[i] + tol[i] or p_star[i] >= hi[i] - tol[i]
    ]
    cfg = _config(participant)
    span = j_star - j_min
    grid_regret = (j_star - _grid_objective(cfg, config)) / span if span > 0 else np.zeros(1)
    return {
        "participant": cfg.participant_id,
        "d_plant_star": float(p_star[0]),
        "theta_trig_star": float(p_star[1]),
        "tau_lim_star": float(p_star[2]),
        "J_star": j_star,
        "J_min": j_min,
        "J_range": j_star - j_min,
        "on_bounds": ",".join(on),
        "interior": not on,
        "near_share": float(np.mean(grid_regret <= 0.1)),
    }


def optima_table(participants: Sequence[Participant], config: RewardConfig) -> pd.DataFrame:
    """`truth_summary` of every participant (one batched search), one row each (for the book)."""
    solve(participants, config)
    return pd.DataFrame([truth_summary(p, config) for p in participants])


def objective_many(
    participants: Sequence[Participant], config: RewardConfig, parameters: ArrayLike
) -> FloatArray:
    """J of row r's participant at row r's p: participants (R,), parameters (R, 3) -> (R,).

    All rows go through one vectorised integration (use it to score every run of a study at
    once: one call per block instead of one per run)."""
    p = _as_p(parameters)
    cfgs = [_config(q) for q in participants]
    if len(cfgs) != p.shape[0]:
        raise ValueError(f"{len(cfgs)} participants for {p.shape[0]} parameter rows")
    order = list(dict.fromkeys(cfgs))
    rows = {c: [r for r, q in enumerate(cfgs) if q == c] for c in order}
    prepare(order)
    resp = _responses(order, [p[rows[c]] for c in order])
    out = np.empty(p.shape[0])
    for c, (f, comfort, assist) in zip(order, resp, strict=True):
        s = f - reference_features(c)[None, :]
        out[rows[c]] = reward_from(s, comfort, assist, truth_scales(c), config)
    return out


def regret_many(
    participants: Sequence[Participant], config: RewardConfig, parameters: ArrayLike
) -> FloatArray:
    """Normalised regret of row r's participant at row r's p, (R,) in [0, 1], in one
    integration (`objective_many`); solves the participants' optima first if needed."""
    solve(participants, config)
    j = objective_many(participants, config, parameters)
    out = np.empty(j.shape[0])
    for r, q in enumerate(participants):
        _, j_star, _, j_min = _solved(q, config)
        span = j_star - j_min
        out[r] = 0.0 if span <= 0 else float(np.clip((j_star - j[r]) / span, 0.0, 1.0))
    return out
