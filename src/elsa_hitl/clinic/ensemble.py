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

import hashlib
import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linprog
from tqdm import tqdm

from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import History, OPIModel, train
from elsa_hitl.learn.opi.scaling import Normalisers
from elsa_hitl.learn.transitions import TransitionSet
from elsa_hitl.learn.validate.failure import block_dynamics, bootstrap_resamples

FloatArray = NDArray[np.float64]


def model_hash(folder: Path) -> str:
    """sha256 of a saved model's model.json (its identity in the audit trail)."""
    return hashlib.sha256((Path(folder) / "model.json").read_bytes()).hexdigest()


@dataclass(frozen=True)
class Ensemble:
    """B members retrained on bootstrap resamples of the real transitions."""

    members: tuple[OPIModel, ...]
    resamples: NDArray[np.int64]
    """Real transitions (indices into the training set's pairs) of each member, (B, T)."""
    model_hash: str
    """`model_hash` of the model the ensemble was fitted for."""

    def updates(self, state: FloatArray, parameters: FloatArray) -> FloatArray:
        """Each member's greedy physical update for one state (6,) at parameters (3,): (B, 3)."""
        return np.stack([m.recommend(state, parameters) for m in self.members])

    def interval(self, state: FloatArray, parameters: FloatArray, level: float) -> FloatArray:
        """The level-interval of the members' next parameters p + a_b for one state (6,) at
        parameters (3,): quantiles (1 - level)/2 and (1 + level)/2, shape (2, 3) [low; high]."""
        members = parameters + self.updates(state, parameters)
        return np.asarray(np.quantile(members, ((1 - level) / 2, (1 + level) / 2), axis=0))

    def save(self, folder: Path) -> None:
        """ensemble.npz (every member's S, normalisers and cost shift; the resamples) and
        ensemble.json (configuration, model hash); deterministic, no timestamps."""
        folder.mkdir(parents=True, exist_ok=True)
        norms = [m.normalisers for m in self.members]
        np.savez_compressed(
            folder / "ensemble.npz",
            S=np.stack([m.S for m in self.members]),
            state_offset=np.stack([n.state_offset for n in norms]),
            state_scale=np.stack([n.state_scale for n in norms]),
            action_scale=np.stack([n.action_scale for n in norms]),
            c_shift=np.array([m.c_shift for m in self.members]),
            resamples=self.resamples,
        )
        meta = {"config": self.members[0].config.to_dict(), "model_hash": self.model_hash}
        (folder / "ensemble.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")

    @classmethod
    def load(cls, folder: Path) -> Ensemble:
        """Inverse of save."""
        meta = json.loads((Path(folder) / "ensemble.json").read_text())
        config = OPIConfig.from_dict(meta["config"])
        with np.load(Path(folder) / "ensemble.npz") as z:
            arrays = {k: np.asarray(z[k]) for k in z.files}  # each member read once
        members = tuple(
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
        resamples = np.asarray(arrays["resamples"], dtype=np.int64)
        return cls(members, resamples, str(meta["model_hash"]))


def fit_ensemble(
    model: OPIModel,
    data: TransitionSet,
    n_resamples: int,
    seed: int,
    model_id: str,
    progress: bool = True,
) -> Ensemble:
    """`n_resamples` members of `model.config` on block-bootstrap resamples of `data` (seeded;
    the resamples of `failure.bootstrap_resamples`). Costs n_resamples trainings."""
    resamples = bootstrap_resamples(len(data.pairs), n_resamples, seed)
    rows: Iterable[NDArray[np.int64]] = tqdm(
        resamples, desc="bootstrap ensemble", disable=not progress
    )
    members = tuple(train(data.subset(idx), model.config) for idx in rows)
    return Ensemble(members, resamples, model_id)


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
        """Whether the state (6,) is a convex combination of the training states (an exact
        linear-programming feasibility test: lambda >= 0, sum lambda = 1, states^T lambda =
        state)."""
        x = np.asarray(state, float)
        n = self.states.shape[0]
        a_eq = np.vstack([self.states.T, np.ones((1, n))])
        b_eq = np.append(x, 1.0)
        res = linprog(np.zeros(n), A_eq=a_eq, b_eq=b_eq, bounds=(0, None), method="highs")
        return bool(res.status == 0)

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
