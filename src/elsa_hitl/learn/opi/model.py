"""A trained policy (`OPIModel`), `train`, and the Appendix E identity of S[1,1].

`train` fits the normalisers and the costs on the data, runs the policy-iteration loop
(loop.py) and keeps S_best. The model answers Q(s, a) (Eq. 5.12), the greedy policy
(Eq. 5.15) and the bounded recommendation for one state; it saves to model.json (sorted,
no timestamps) plus iterates.npy.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from elsa_hitl.gait.features import FEATURES
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi.costs import CostModel, cost_model, mean_pair_cost
from elsa_hitl.learn.opi.evaluation import fresh_evaluation_problems
from elsa_hitl.learn.opi.improvement import action_box, greedy_updates
from elsa_hitl.learn.opi.loop import History, policy_iteration
from elsa_hitl.learn.opi.quadratic import q_value
from elsa_hitl.learn.opi.scaling import Normalisers, block_mu, fit_normalisers, q_mu, q_states
from elsa_hitl.learn.transitions import TransitionSet

FloatArray = NDArray[np.float64]


@dataclass
class OPIModel:
    """A trained policy: S_best, normalisers, cost shift, configuration, history, solvers."""

    S: FloatArray
    """S_best (n_mu, n_mu), on normalised states and actions."""
    normalisers: Normalisers
    c_shift: float
    config: OPIConfig
    history: History
    feature_reference: FloatArray | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def q(self, s: ArrayLike, a: ArrayLike, params: ArrayLike | None = None) -> FloatArray:
        """Q(s, a) for physical states (m, 6) and actions (m, 3) -> (m,); `params` (m, 3) or
        (3,), the block parameters, is needed when the Q-function sees them (config.state)."""
        if params is None and (self.config.sees_parameters or self.config.post_decision):
            raise ValueError(f"a Q-function on state {self.config.state!r} needs params")
        s2 = np.atleast_2d(np.asarray(s, float))
        p = np.zeros(3) if params is None else params
        a_t = self.normalisers.actions(np.atleast_2d(a))
        return q_value(self.S, q_mu(s2, p, a_t, self.normalisers, self.config))

    def policy(self, s: ArrayLike, params: ArrayLike) -> FloatArray:
        """Greedy physical updates for physical states (m, 6) at parameters (m, 3)."""
        s2 = np.atleast_2d(np.asarray(s, float))
        p = np.broadcast_to(np.asarray(params, float), (s2.shape[0], 3))
        lo, hi = action_box(p, self.normalisers, self.config)
        s_q = q_states(s2, p, self.normalisers, self.config)
        a_t = greedy_updates(self.S, s_q, p, lo, hi, self.normalisers, self.config)
        return np.asarray(a_t * self.normalisers.action_scale, dtype=float)

    def recommend(self, state: ArrayLike, current_parameters: ArrayLike) -> FloatArray:
        """Bounded physical update (3,) for one state s = f - f_ref (6,) at parameters p (3,)."""
        a = self.policy(
            np.asarray(state, float)[None, :], np.asarray(current_parameters, float)[None, :]
        )[0]
        lo, hi = self.config.bounds.action_box(current_parameters)
        return np.asarray(np.clip(a, lo, hi), dtype=float)

    def to_dict(self) -> dict[str, Any]:
        """Plain data, as in model.json (the iterates go to iterates.npy)."""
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
        """Inverse of save."""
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


def train(
    data: TransitionSet,
    config: OPIConfig,
    normalisers: Normalisers | None = None,
    costs: CostModel | None = None,
) -> OPIModel:
    """Offline Policy Iteration (Section 6.4). Normalisers and costs default to ones fitted
    on `data` (cross-validation passes the training folds' own). The result does not depend
    on what the process trained before (`evaluation.fresh_evaluation_problems`)."""
    fresh_evaluation_problems()
    norm = normalisers or fit_normalisers(data, config)
    cm = costs or cost_model(data, norm, config)
    history = policy_iteration(data, norm, cm, config)
    return OPIModel(
        S=history.S[history.best],
        normalisers=norm,
        c_shift=cm.c_shift,
        config=config,
        history=history,
        meta={"n_pairs": data.n_pseudo, "n_transitions": len(data.pairs)},
    )


def appendix_e_identity(model: OPIModel, data: TransitionSet) -> dict[str, float]:
    """S[1,1] against E[U]/(1 - gamma) - E[non-bias terms of Q] over the pseudo-transitions
    (Eqs. E.1-E.3), both as pair-weighted means over the all-to-all set."""
    cfg, norm = model.config, model.normalisers
    a_t = norm.actions(data.actions)
    total_q = 0.0
    pairs = 0
    for t, (k, j) in enumerate(data.pairs):
        ni, nj = len(data.states[k]), len(data.states[j])
        mu = block_mu(data, k, a_t[t], norm, cfg)
        total_q += float(q_value(model.S, mu).sum()) * nj
        pairs += ni * nj
    mean_u = mean_pair_cost(cost_model(data, norm, cfg), data)
    mean_q = total_q / pairs
    bias = float(model.S[0, 0]) if cfg.use_bias else 0.0
    return {
        "mean_cost": mean_u,
        "horizon_value": mean_u / (1 - cfg.gamma),
        "mean_quadratic_terms": mean_q - bias,
        "predicted_S11": mean_u / (1 - cfg.gamma) - (mean_q - bias),
        "S11": bias,
    }
