"""A trained policy (`OPIModel`), `train`, and the Appendix E identity of S[1,1].

`train` fits the normalisers and the costs on the data, runs the policy-iteration loop
(loop.py) and keeps S_best. The model answers Q(s, a) (Eq. 5.12), the greedy policy
(Eq. 5.15) and the bounded recommendation for one state; it saves to model.json (sorted,
no timestamps) plus iterates.npy.
"""

from __future__ import annotations

import functools
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from threadpoolctl import ThreadpoolController

from elsa_hitl.device import TUNED_PARAMETERS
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
        """Bounded physical update (3,) for one state s = f - f_ref (6,) at parameters p (3,).

        Raises ValueError for a state that is not 6 finite numbers, or parameters that are not
        3 finite numbers inside the admissible box (Table 5.2): a recommendation is never NaN
        and never leaves the box."""
        s = np.asarray(state, dtype=float)
        p = np.asarray(current_parameters, dtype=float)
        n_s, names = self.config.n_features, ", ".join(FEATURES)
        if s.shape != (n_s,) or not np.isfinite(s).all():
            raise ValueError(
                f"state: expected {n_s} finite numbers s = f - f_ref ({names}), got {s.tolist()}"
            )
        bounds = self.config.bounds
        if p.shape != (3,) or not np.isfinite(p).all():
            raise ValueError(
                "current parameters: expected 3 finite numbers (d_plant, theta_trig, tau_lim), "
                f"got {p.tolist()}"
            )
        bad = [
            f"{name} = {v:g} outside [{lo:g}, {hi:g}]"
            for name, v, lo, hi in zip(TUNED_PARAMETERS, p, bounds.lower, bounds.upper, strict=True)
            if not lo <= v <= hi
        ]
        if bad:
            raise ValueError("current parameters inadmissible (Table 5.2): " + "; ".join(bad))
        a = self.policy(s[None, :], p[None, :])[0]
        lo, hi = bounds.action_box(p)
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


@functools.lru_cache(maxsize=1)
def _blas(modules: int) -> ThreadpoolController:
    """The process's thread-pool libraries (threadpoolctl's scan of the loaded shared
    libraries, about 2.5 ms: more than a tenth of a small training run, which the
    closed-loop study and the calibration repeat thousands of times). Keyed on the number of
    imported modules, so that an import that loads another BLAS makes a new scan; `train`
    imports the solver stack (cvxpy, which loads SciPy's and SCS's OpenBLAS) before it asks,
    so that the first training of a process limits them too (it did not before: they were
    loaded inside the limit's scope, and a library loaded by other means than an import
    would still be missed)."""
    return ThreadpoolController()


def train(
    data: TransitionSet,
    config: OPIConfig,
    normalisers: Normalisers | None = None,
    costs: CostModel | None = None,
) -> OPIModel:
    """Offline Policy Iteration (Section 6.4). Normalisers and costs default to ones fitted
    on `data` (cross-validation passes the training folds' own). The result does not depend
    on what the process trained before (`evaluation.fresh_evaluation_problems`).

    BLAS runs on one thread while it trains: every matrix of the loop is small (the Gram
    matrix is at most 55 x 55, the greedy step works on (27, n_states, 3) stacks), so threads
    only add synchronisation (the ablation campaign ran about 3x slower with two threads on
    the two cores of the development machine; benchmarks/bench_ablation.py). The caller's
    thread limits are restored on return; the fit is the one a threaded BLAS gives (bit for
    bit on the default data here; tests/learn/opi/test_model.py checks it to 1e-12). The
    BLAS libraries are found once (`_blas`), not at every call."""
    fresh_evaluation_problems()
    norm = normalisers or fit_normalisers(data, config)
    cm = costs or cost_model(data, norm, config)
    import cvxpy  # noqa: F401  (the solvers load SciPy's and SCS's BLAS: before the scan)

    with _blas(len(sys.modules)).limit(limits=1, user_api="blas"):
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
