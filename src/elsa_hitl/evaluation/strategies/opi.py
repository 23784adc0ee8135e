"""The thesis's Offline Policy Iteration as a tuning strategy, and its iterated variant.

Thesis OPI (Sections 7.1-7.2): `exploration` blocks of the thesis protocol (random admissible
updates from the mid-box setting, `sim.protocol.random_schedule`), one training run of the
baseline configuration (Table 7.1) on the transitions of those blocks, then the greedy policy
deployed from the last walked block for the rest of the budget:
p_{k+1} = clip(p_k + pi(s_k), box), s_k the mean state (f - f_ref) of block k's valid cycles.
Iterated OPI retrains on every block so far each `every` blocks and acts greedily in between.

Both are scored as they are: the configuration is the thesis baseline, not tuned here. The
`default_opi` strategy is the same class with the project's default configuration
(`learn.config.DEFAULT_OPI`: a post-decision Q-function) and iterated retraining.
Until a model exists the recommendation is the starting (mid-box) setting; afterwards it is
the greedy update from the last walked block, i.e. the setting the policy would walk next.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from elsa_hitl.device import TABLE_5_2, TUNED_PARAMETERS, ParameterBounds
from elsa_hitl.evaluation.strategies.base import FloatArray, MeasuredBlock, mid_box
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import OPIModel, SolverError, mu_layout, train
from elsa_hitl.learn.transitions import STATE_COLUMNS, TransitionSet, build_transition_set
from elsa_hitl.sim.protocol import ProtocolConfig, random_schedule

TRAIN_LOCK = threading.Lock()
"""learn.opi caches one parametrised cvxpy problem per shape and solves it in place, which is
not thread-safe: threaded Dask workers (processes=False) take turns through this lock."""


def train_locked(data: TransitionSet, config: OPIConfig) -> OPIModel:
    """`learn.opi.train`, one thread at a time within a process."""
    with TRAIN_LOCK:
        return train(data, config)  # independent of earlier trainings (fresh problem per run)


@dataclass(frozen=True)
class OPIStrategySettings:
    """Thesis and iterated OPI settings."""

    exploration: int = 25
    """Random protocol blocks walked before the first training run (>= 3)."""
    every: int = 0
    """Retrain on all blocks so far every `every` blocks after the first run; 0: train once
    (the thesis protocol)."""
    config: OPIConfig = field(default_factory=OPIConfig)
    """The OPI configuration (default: the thesis baseline of Table 7.1)."""


def smallest_curvature(model: OPIModel) -> float:
    """lambda_min of the action block S_aa of a model's S (normalised units)."""
    _, _, aa = mu_layout(model.config)
    Saa = model.S[aa, aa]
    return float(np.linalg.eigvalsh((Saa + Saa.T) / 2.0)[0])


def transition_set(blocks: list[MeasuredBlock]) -> TransitionSet:
    """The walked blocks, in order, as the pipeline's TransitionSet (consecutive blocks with
    valid cycles form the real transitions; ratings z-scored over these blocks): the states
    and blocks tables of `build_transitions`, with participant "P" and blocks numbered from 0,
    built in one pass, then the pipeline's `build_transition_set`."""
    n_state = len(STATE_COLUMNS)
    states = [np.asarray(b.states, float).reshape(-1, n_state) for b in blocks]
    counts = np.array([len(s) for s in states], dtype=np.int64)
    values = np.vstack(states) if states else np.empty((0, n_state))
    table = pd.DataFrame(
        {
            "participant": np.full(len(values), "P", dtype=object),
            "block": np.repeat(np.arange(len(blocks), dtype=np.int64), counts),
            "cycle": np.concatenate([np.arange(n, dtype=np.int64) for n in counts])
            if len(blocks)
            else np.empty(0, np.int64),
            **{col: values[:, i] for i, col in enumerate(STATE_COLUMNS)},
        }
    )
    params = np.array([np.asarray(b.parameters, float) for b in blocks]).reshape(-1, 3)
    rows = pd.DataFrame(
        {
            "participant": ["P"] * len(blocks),
            "block": np.arange(len(blocks), dtype=np.int64),
            **{name: params[:, i] for i, name in enumerate(TUNED_PARAMETERS)},
            "comfort": [float(b.comfort) for b in blocks],
            "assistance": [float(b.assistance) for b in blocks],
        }
    )
    return build_transition_set(table, rows)


def trainable(data: TransitionSet) -> TransitionSet:
    """Only the real transitions whose outcome block is rated (the human reward needs it)."""
    ok = np.isfinite(data.comfort_z) & np.isfinite(data.assistance_z)
    keep = np.flatnonzero(ok[data.pairs[:, 1]])
    return data.subset(keep.astype(np.int64))


class OPIStrategy:
    """Thesis OPI (`every` = 0) or iterated OPI (`every` > 0) behind the ask/tell interface."""

    observes = True

    def __init__(
        self,
        rng: np.random.Generator,
        settings: OPIStrategySettings = OPIStrategySettings(),
        bounds: ParameterBounds = TABLE_5_2,
        name: str | None = None,
    ) -> None:
        if settings.exploration < 3:
            raise ValueError(f"OPI needs at least 3 exploration blocks, got {settings.exploration}")
        self.name = name or ("iterated_opi" if settings.every > 0 else "thesis_opi")
        self._settings = settings
        self._bounds = bounds
        start = tuple(float(x) for x in mid_box(bounds))
        self._schedule = random_schedule(
            ProtocolConfig(n_blocks=settings.exploration, initial=start),  # type: ignore[arg-type]
            rng,
            bounds,
        )
        self._blocks: list[MeasuredBlock] = []
        self._model: OPIModel | None = None
        self._trained_on = 0
        self.failures = 0
        """Training runs that failed (no usable transitions or every solver failed)."""
        self.greedy_steps: list[tuple[FloatArray, FloatArray]] = []
        """Every greedy step the policy took: (p_k, p_{k+1})."""
        self.curvatures: list[float] = []
        """Smallest eigenvalue of S_aa (normalised units) of every successful training run,
        in order (the curvature-collapse diagnosis: against config.sdp_eps)."""
        self._next: FloatArray | None = None

    @property
    def model(self) -> OPIModel | None:
        """The current policy (None before the first successful training run)."""
        return self._model

    def _greedy(self) -> FloatArray:
        last = self._blocks[-1]
        p = np.asarray(last.parameters, float)
        s = np.asarray(last.states, float)
        if self._model is None or len(s) == 0:
            return p.copy()
        a = self._model.recommend(s.mean(axis=0), p)
        return np.asarray(self._bounds.clip_update(p, a), dtype=float)

    def _train(self) -> None:
        self._trained_on = len(self._blocks)
        try:
            data = trainable(transition_set(self._blocks))
            if len(data.pairs) == 0:
                raise ValueError("no trainable transition")
            self._model = train_locked(data, self._settings.config)
            self.curvatures.append(smallest_curvature(self._model))
        except (ValueError, SolverError, np.linalg.LinAlgError):
            self.failures += 1

    def propose(self) -> FloatArray:
        k = len(self._blocks)
        if k < self._settings.exploration:
            return np.asarray(self._schedule[k], dtype=float).copy()
        if self._next is None:
            self._next = self._greedy()
        p = self._next
        if self._model is not None:
            last = np.asarray(self._blocks[-1].parameters, float)
            self.greedy_steps.append((last.copy(), p.copy()))
        self._next = None
        return p.copy()

    def observe(self, block: MeasuredBlock) -> None:
        self._blocks.append(block)
        k = len(self._blocks)
        every = self._settings.every
        if k == self._settings.exploration or (
            every > 0 and k > self._settings.exploration and (k - self._trained_on) >= every
        ):
            self._train()
        self._next = self._greedy() if self._model is not None else None

    def recommend(self) -> FloatArray:
        if self._model is None or not self._blocks:
            return mid_box(self._bounds)
        if self._next is None:
            self._next = self._greedy()
        return self._next.copy()
