"""Failure checks: validation that sees a policy fail, on any saved model, without ground truth.

The checks of Section 6.5 test coherence (Bellman residual Eq. 6.4, policy improvement
Eq. 6.5) and can all pass on a policy that harms the true objective: a Q whose action block
S_aa is flat in one direction (held only by the SDP floor S_aa >= sdp_eps I of Eq. 5.14) is
perfectly self-consistent, and its greedy step (Eq. 5.15) is bang-bang along that direction.
Four checks look for the symptoms of such a failure, each from the saved model and its data
only, each with a threshold of `ValidationSettings` and a `flagged` verdict:

1. `curvature`: the smallest eigenvalue of S_aa (normalised action units, Eq. 5.12) against
   the SDP floor; flagged when lambda_min <= floor_factor sdp_eps (a floored direction makes
   the greedy step bang-bang along its eigenvector);
2. `greedy_support`: the greedy next parameters p + pi(s) of every state against the
   parameters the data visited (per-parameter range, and the distance to the nearest visited
   parameter vector in units of the data's own nearest-neighbour spacing), and the greedy
   actions against the data's actions; flagged when the share of states whose next parameters
   leave the visited range exceeds support_share (the policy extrapolates where the data
   say nothing);
3. `bootstrap_ensemble`: the model's own configuration retrained on B bootstrap resamples of
   the real transitions (each with all its pseudo-transitions, Eq. 7.1); the 5-95 % width of
   the recommended action across the ensemble at each state, as a share of each parameter's
   admissible range; flagged when the median width of some parameter exceeds bootstrap_width
   (the data do not determine the recommendation);
4. `oscillation`: the greedy map iterated on the data's own dynamics, p_{k+1} = p_k +
   pi(s_k, p_k) with s_k the block-mean state a least-squares fit of the data predicts at
   p_k, from every block's start; flagged when the share of steps that reverse the previous
   step's direction with an amplitude above oscillation_amplitude of the range exceeds
   oscillation_share for some parameter (a limit cycle between bounds, not a tuning).

`failure_checks` runs them all; its `metrics()` are the `failure_...` entries of
`Validation.metrics`, with `failure_flags` (the count) and `failure_flagged` (the names).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from elsa_hitl.device import TUNED_PARAMETERS
from elsa_hitl.learn.opi import OPIModel, train
from elsa_hitl.learn.opi.improvement import action_box, greedy_updates
from elsa_hitl.learn.opi.quadratic import mu_layout
from elsa_hitl.learn.opi.scaling import q_states
from elsa_hitl.learn.transitions import TransitionSet
from elsa_hitl.learn.validate.actions import ActionDistribution, action_distribution
from elsa_hitl.learn.validate.settings import ValidationSettings

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

CHECKS = ("curvature", "support", "bootstrap", "oscillation")
"""Names of the four checks, in the order of the module docstring (the `failure_flagged`
entries)."""


def _block_params(data: TransitionSet) -> FloatArray:
    """The block parameters of every state of every block, physical units, (n_states, 3)."""
    return np.repeat(data.params, [len(s) for s in data.states], axis=0)


@dataclass(frozen=True)
class Curvature:
    """Check 1: the spectrum of S_aa against the SDP floor (Eq. 5.14)."""

    eigenvalues: FloatArray
    """Eigenvalues of S_aa, ascending, normalised action units, shape (3,)."""
    eigenvector: FloatArray
    """Unit eigenvector of the smallest eigenvalue, its largest component positive; entries
    in the order of TUNED_PARAMETERS (normalised action units), shape (3,)."""
    sdp_eps: float
    """The model's SDP margin (OPIConfig.sdp_eps)."""
    flagged: bool
    """lambda_min <= floor_factor * sdp_eps."""

    @property
    def lambda_min(self) -> float:
        """Smallest eigenvalue of S_aa."""
        return float(self.eigenvalues[0])

    @property
    def direction(self) -> str:
        """The parameter with the largest component of the flattest direction."""
        return TUNED_PARAMETERS[int(np.argmax(np.abs(self.eigenvector)))]

    def metrics(self) -> dict[str, Any]:
        """The curvature entries of `Validation.metrics`."""
        out: dict[str, Any] = {
            "failure_curvature_lambda_min": self.lambda_min,
            "failure_curvature_floor_ratio": self.lambda_min / self.sdp_eps,
            "failure_curvature_condition": float(self.eigenvalues[-1] / self.eigenvalues[0]),
            "failure_curvature_direction": self.direction,
            "failure_curvature_flagged": self.flagged,
        }
        for i, name in enumerate(TUNED_PARAMETERS):
            out[f"failure_curvature_vector_{name}"] = float(self.eigenvector[i])
        return out


def curvature(model: OPIModel, settings: ValidationSettings) -> Curvature:
    """Check 1 on the model's S (normalised units, as fitted)."""
    _, _, aa = mu_layout(model.config)
    Saa = model.S[aa, aa]
    w, v = np.linalg.eigh((Saa + Saa.T) / 2.0)
    vec = v[:, 0] * np.sign(v[np.argmax(np.abs(v[:, 0])), 0])
    eps = model.config.sdp_eps
    return Curvature(w, vec, eps, bool(w[0] <= settings.floor_factor * eps))


@dataclass(frozen=True)
class Support:
    """Check 2: greedy next parameters and actions against what the data visited."""

    next_params: FloatArray
    """p + pi(s) of every state (its block's p), physical units, shape (n_states, 3)."""
    outside: BoolArray
    """Next parameter outside the visited range [min p, max p] widened by support_tol of the
    admissible range on each side, shape (n_states, 3)."""
    action_outside: BoolArray
    """Greedy action outside the range of the data's actions (same widening), (n_states, 3)."""
    distance: FloatArray
    """Distance of the next parameters to the nearest visited parameter vector (normalised
    units, Eq. 5.3's half ranges), divided by the median nearest-neighbour distance among
    the visited vectors, shape (n_states,)."""
    flagged: bool
    """Share of states with at least one parameter outside > support_share."""

    @property
    def share_outside(self) -> float:
        """Share of states whose next parameters leave the visited range in some parameter."""
        return float(self.outside.any(axis=1).mean())

    def metrics(self) -> dict[str, Any]:
        """The support entries of `Validation.metrics`."""
        out: dict[str, Any] = {
            "failure_support_outside": self.share_outside,
            "failure_support_action_outside": float(self.action_outside.any(axis=1).mean()),
            "failure_support_distance_median": float(np.median(self.distance)),
            "failure_support_distance_p95": float(np.quantile(self.distance, 0.95)),
            "failure_support_flagged": self.flagged,
        }
        for i, name in enumerate(TUNED_PARAMETERS):
            out[f"failure_support_outside_{name}"] = float(self.outside[:, i].mean())
        return out


def _nearest(points: FloatArray, ref: FloatArray, chunk: int = 4096) -> FloatArray:
    """Euclidean distance of each row of points (m, d) to its nearest row of ref (n, d)."""
    out = np.empty(points.shape[0])
    for start in range(0, points.shape[0], chunk):
        part = points[start : start + chunk]
        d2 = np.sum((part[:, None, :] - ref[None, :, :]) ** 2, axis=2)
        out[start : start + chunk] = np.sqrt(d2.min(axis=1))
    return out


def greedy_support(
    model: OPIModel,
    data: TransitionSet,
    actions: ActionDistribution,
    settings: ValidationSettings,
) -> Support:
    """Check 2 for the greedy actions of `actions` (every state of `data`, own boxes)."""
    scale = model.normalisers.action_scale
    width = model.config.bounds.upper - model.config.bounds.lower
    tol = settings.support_tol * width
    nxt = _block_params(data) + actions.greedy * scale
    lo, hi = data.params.min(axis=0) - tol, data.params.max(axis=0) + tol
    outside = (nxt < lo) | (nxt > hi)
    a_phys = actions.greedy * scale
    a_data = data.actions
    action_outside = (a_phys < a_data.min(axis=0) - tol) | (a_phys > a_data.max(axis=0) + tol)
    visited = np.unique(data.params / scale, axis=0)
    if visited.shape[0] > 1:
        d2 = np.sum((visited[:, None, :] - visited[None, :, :]) ** 2, axis=2)
        np.fill_diagonal(d2, np.inf)
        spacing = float(np.median(np.sqrt(d2.min(axis=1))))
    else:
        spacing = 1.0
    distance = _nearest(nxt / scale, visited) / (spacing if spacing > 0 else 1.0)
    flagged = bool(outside.any(axis=1).mean() > settings.support_share)
    return Support(nxt, outside, action_outside, distance, flagged)


@dataclass(frozen=True)
class BootstrapEnsemble:
    """Check 3: the recommendation of models retrained on bootstrap resamples."""

    resamples: NDArray[np.int64]
    """Real transitions (indices into pairs) of each resample, shape (B, T)."""
    actions: FloatArray
    """Greedy action of each ensemble member at every state (own box), physical units,
    shape (B, n_states, 3)."""
    width: FloatArray
    """5-95 % width of the ensemble's action at each state, as a share of each parameter's
    admissible range, shape (n_states, 3)."""
    flagged: bool
    """Median width over states > bootstrap_width for some parameter."""

    @property
    def median_width(self) -> FloatArray:
        """Median over states of `width`, per parameter, shape (3,)."""
        return np.asarray(np.median(self.width, axis=0), dtype=float)

    def metrics(self) -> dict[str, Any]:
        """The bootstrap entries of `Validation.metrics`."""
        med = self.median_width
        out: dict[str, Any] = {
            "failure_bootstrap_resamples": int(self.resamples.shape[0]),
            "failure_bootstrap_width": float(med.max()),
            "failure_bootstrap_flagged": self.flagged,
        }
        for i, name in enumerate(TUNED_PARAMETERS):
            out[f"failure_bootstrap_width_{name}"] = float(med[i])
        return out


def bootstrap_resamples(n_transitions: int, n_resamples: int, seed: int) -> NDArray[np.int64]:
    """B resamples of the real transitions with replacement, shape (B, T), seeded."""
    if n_resamples < 2:
        raise ValueError(f"validate.bootstrap_resamples must be >= 2, got {n_resamples}")
    rng = np.random.default_rng(seed)
    return np.sort(rng.integers(0, n_transitions, (n_resamples, n_transitions)), axis=1)


def bootstrap_ensemble(
    model: OPIModel, data: TransitionSet, settings: ValidationSettings
) -> BootstrapEnsemble:
    """Check 3: `settings.bootstrap_resamples` fits of `model.config` (`opi.train`, own
    normalisers and cost shift per resample, like the cross-validation), each evaluated on
    every state of `data` in its own block's box. Costs B trainings."""
    resamples = bootstrap_resamples(len(data.pairs), settings.bootstrap_resamples, settings.seed)
    acts = []
    for idx in resamples:
        member = train(data.subset(idx), model.config)
        dist = action_distribution(member, data, settings.saturation_tol)
        acts.append(dist.greedy * member.normalisers.action_scale)
    ens = np.stack(acts)
    q05, q95 = np.quantile(ens, [0.05, 0.95], axis=0)
    width = (q95 - q05) / (model.config.bounds.upper - model.config.bounds.lower)
    flagged = bool(np.median(width, axis=0).max() > settings.bootstrap_width)
    return BootstrapEnsemble(resamples, ens, width, flagged)


@dataclass(frozen=True)
class Oscillation:
    """Check 4: the greedy map iterated on the data's dynamics from every block's start."""

    path: FloatArray
    """Parameters p_0..p_K of each start, physical units, shape (n_starts, K + 1, 3)."""
    reversals: BoolArray
    """Step k reverses step k-1's sign with |a_k| > oscillation_amplitude of the range,
    shape (n_starts, K - 1, 3)."""
    settled: BoolArray
    """The last step is below settle_tol of the range in every parameter, (n_starts,)."""
    flagged: bool
    """Reversal share > oscillation_share for some parameter."""

    @property
    def reversal_share(self) -> FloatArray:
        """Share of steps that reverse with a large amplitude, per parameter, shape (3,)."""
        return np.asarray(self.reversals.mean(axis=(0, 1)), dtype=float)

    def metrics(self) -> dict[str, Any]:
        """The oscillation entries of `Validation.metrics`."""
        share = self.reversal_share
        out: dict[str, Any] = {
            "failure_oscillation_reversals": float(share.max()),
            "failure_oscillation_settled": float(self.settled.mean()),
            "failure_oscillation_flagged": self.flagged,
        }
        for i, name in enumerate(TUNED_PARAMETERS):
            out[f"failure_oscillation_reversals_{name}"] = float(share[i])
        return out


def block_dynamics(data: TransitionSet, scale: FloatArray) -> FloatArray:
    """Least-squares map from block parameters to the block-mean state: W (4, 6) with
    mean state ~= [1, p / scale] @ W (physical states, normalised parameters). The data's own
    answer to "which gait follows these parameters" (no simulator, no ground truth)."""
    X = np.column_stack([np.ones(len(data.params)), data.params / scale])
    Y = np.stack([s.mean(axis=0) for s in data.states])
    W, *_ = np.linalg.lstsq(X, Y, rcond=None)
    return np.asarray(W, dtype=float)


def oscillation(model: OPIModel, data: TransitionSet, settings: ValidationSettings) -> Oscillation:
    """Check 4: `settings.oscillation_steps` greedy steps from every block (p_b, mean s_b)."""
    cfg, norm = model.config, model.normalisers
    scale = norm.action_scale
    width = cfg.bounds.upper - cfg.bounds.lower
    W = block_dynamics(data, scale)
    p = np.asarray(data.params, dtype=float).copy()
    s = np.stack([b.mean(axis=0) for b in data.states])
    path, steps = [p.copy()], []
    for _ in range(settings.oscillation_steps):
        lo, hi = action_box(p, norm, cfg)
        a = greedy_updates(model.S, q_states(s, p, norm, cfg), p, lo, hi, norm, cfg) * scale
        p = np.clip(p + a, cfg.bounds.lower, cfg.bounds.upper)
        s = np.column_stack([np.ones(len(p)), p / scale]) @ W
        path.append(p.copy())
        steps.append(a)
    a_k = np.stack(steps, axis=1)  # (n_starts, K, 3)
    big = np.abs(a_k[:, 1:]) > settings.oscillation_amplitude * width
    reversals = big & (a_k[:, 1:] * a_k[:, :-1] < 0)
    settled = np.all(np.abs(a_k[:, -1]) <= settings.settle_tol * width, axis=1)
    flagged = bool(reversals.mean(axis=(0, 1)).max() > settings.oscillation_share)
    return Oscillation(np.stack(path, axis=1), reversals, settled, flagged)


@dataclass(frozen=True)
class FailureChecks:
    """The four checks of one model (bootstrap None when skipped)."""

    curvature: Curvature
    support: Support
    oscillation: Oscillation
    bootstrap: BootstrapEnsemble | None = None

    @property
    def flagged(self) -> list[str]:
        """Names (of CHECKS) of the checks that flag the model, in CHECKS order."""
        verdicts = {
            "curvature": self.curvature.flagged,
            "support": self.support.flagged,
            "bootstrap": self.bootstrap is not None and self.bootstrap.flagged,
            "oscillation": self.oscillation.flagged,
        }
        return [n for n in CHECKS if verdicts[n]]

    def metrics(self) -> dict[str, Any]:
        """Every failure entry of `Validation.metrics`, `failure_flags` and `failure_flagged`."""
        out = {
            **self.curvature.metrics(),
            **self.support.metrics(),
            **(self.bootstrap.metrics() if self.bootstrap else {}),
            **self.oscillation.metrics(),
        }
        names = self.flagged
        return {**out, "failure_flags": len(names), "failure_flagged": names}


def failure_checks(
    model: OPIModel,
    data: TransitionSet,
    settings: ValidationSettings,
    actions: ActionDistribution | None = None,
    bootstrap: bool = True,
) -> FailureChecks:
    """Run the four checks (`actions`: the model's `action_distribution` on `data`, computed
    when not given; `bootstrap=False` skips check 3, the only one that retrains)."""
    acts = actions or action_distribution(model, data, settings.saturation_tol)
    return FailureChecks(
        curvature=curvature(model, settings),
        support=greedy_support(model, data, acts, settings),
        oscillation=oscillation(model, data, settings),
        bootstrap=bootstrap_ensemble(model, data, settings) if bootstrap else None,
    )


def failure_table(metrics: dict[str, Any], settings: ValidationSettings) -> pd.DataFrame:
    """The four checks as a reader's table from a model's `Validation.metrics`: one row per
    check that ran, with what was measured, the threshold that flags it and the verdict."""
    rows: list[tuple[str, str, str, bool]] = []
    if "failure_curvature_lambda_min" in metrics:
        rows.append(
            (
                "curvature of S_aa",
                f"smallest eigenvalue {metrics['failure_curvature_lambda_min']:.3g} = "
                f"{metrics['failure_curvature_floor_ratio']:.3g} x sdp_eps, along "
                f"{metrics['failure_curvature_direction']}",
                f"<= {settings.floor_factor:g} x sdp_eps",
                bool(metrics["failure_curvature_flagged"]),
            )
        )
    if "failure_support_outside" in metrics:
        rows.append(
            (
                "greedy step off the data",
                f"{100 * metrics['failure_support_outside']:.1f} % of states' next parameters "
                "outside the visited range",
                f"> {100 * settings.support_share:g} % of states",
                bool(metrics["failure_support_flagged"]),
            )
        )
    if "failure_bootstrap_width" in metrics:
        widths = ", ".join(
            f"{name} {metrics[f'failure_bootstrap_width_{name}']:.2f}" for name in TUNED_PARAMETERS
        )
        rows.append(
            (
                f"bootstrap ensemble ({metrics['failure_bootstrap_resamples']} refits)",
                f"median 5-95 % width of the recommendation, share of the range: {widths}",
                f"> {settings.bootstrap_width:g} for some parameter",
                bool(metrics["failure_bootstrap_flagged"]),
            )
        )
    if "failure_oscillation_reversals" in metrics:
        rows.append(
            (
                "oscillation of the greedy map",
                f"{100 * metrics['failure_oscillation_reversals']:.0f} % of steps reverse by "
                f"more than {100 * settings.oscillation_amplitude:g} % of the range; "
                f"{100 * metrics['failure_oscillation_settled']:.0f} % of runs settle",
                f"> {100 * settings.oscillation_share:g} % of steps",
                bool(metrics["failure_oscillation_flagged"]),
            )
        )
    table = pd.DataFrame(rows, columns=["check", "this model", "flagged when", "flagged"])
    table["flagged"] = table["flagged"].map({True: "yes", False: "no"})
    return table
