"""Configuration of Offline Policy Iteration, mirroring Table 6.2 of the thesis."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.device import TABLE_5_2, ParameterBounds


@dataclass(frozen=True)
class OPIConfig:
    """OPI settings (Table 6.2); defaults are the baseline of Table 7.1."""

    n_features: int = 6
    """State dimension (features f1-f6, Table 5.1)."""
    n_actions: int = 3
    """Action dimension (d_plant, theta_trig, tau_lim updates, Eq. 5.3)."""
    gamma: float = 0.9
    """Discount factor of the Bellman cost-to-go (Eq. 5.13)."""
    n_iterations: int = 30
    """Largest number of policy-iteration steps."""
    tol: float = 1e-4
    """Strict convergence tolerance on ||S(i) - S(i-1)||_F (Eq. 6.3)."""
    lambda_h: float = 0.5
    """Weight of the human-feedback reward (Eq. 5.6)."""
    alpha: float = 0.5
    """Comfort vs perceived-assistance balance (Eq. 5.8)."""
    feature_weights: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    """w_i of the prosthesis reward (Eq. 5.7); uniform in the baseline."""
    R_a: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    """Action-cost matrix of Eq. 5.7, on normalised actions."""
    R_a_per_dim_scale: tuple[float, ...] = (1.0, 1.0, 1.0)
    """Per-parameter scale s of the action cost: R = diag(sqrt s) R_a diag(sqrt s)."""
    sdp_eps: float = 1e-6
    """Margin of the SDP constraint S_aa >= sdp_eps I (Eq. 5.14)."""
    lambda_reg: float = 0.0
    """Tikhonov weight on ||S||_F^2 added to the summed squared residuals (Eq. 6.2)."""
    cost_shift_margin: float = 1e-3
    """epsilon of the cost shift c = max r + epsilon (Eq. 5.10)."""
    use_bias: bool = True
    """Include the constant 1 in mu = [1; s; a] (Eq. 6.1)."""
    reward_on: Literal["next", "current"] = "next"
    """'next': reward of transition k from block k+1's cycle state and ratings (the outcome of
    the update; design decision 1); 'current': U(x_k, u_k) of block k."""
    state_scaling: Literal["max_abs", "minmax"] = "max_abs"
    """'max_abs': s / max|s| per feature (zero-preserving; design decision 2); 'minmax': to
    [-1, 1] by the training range (Section 6.4)."""
    cycle_max_period: int = 4
    """Limit-cycle detector: longest period searched in the ||dS||_F history."""
    cycle_rtol: float = 0.02
    """Limit-cycle detector: relative tolerance for two levels to count as equal."""
    cycle_repeats: int = 2
    """Limit-cycle detector: full periods that must repeat."""
    stagnation_window: int = 6
    """Plateau detector: window over which the oscillation amplitude is measured."""
    stagnation_atol: float = 1e-6
    """Plateau detector: amplitude (max - min of ||dS||_F in the window) below which it fires."""
    stagnation_patience: int = 10
    """No-progress detector: iterations without a new minimum of ||dS||_F before it fires."""
    state: Literal[
        "features", "features+parameters", "parameters", "post_decision", "features+post_decision"
    ] = "features"
    """What the Q-function sees (mu of Eq. 6.1 and its variants; docs/decisions.md decision 14):
    'features': mu = [1; s; a], the thesis (s = f - f_ref of the cycle);
    'features+parameters': mu = [1; s; p; a], the block's parameters p added to the state;
    'parameters': mu = [1; p; a];
    'post_decision': mu = [1; p + a], the post-decision state of approximate dynamic
    programming (Powell 2011, Section 4.6; Van Roy et al. 1997): the parameters evolve by the
    known p_{k+1} = p_k + a_k, so Q depends on (p, a) only through p + a;
    'features+post_decision': mu = [1; s; p + a].
    p is normalised to [-1, 1] over Table 5.2's box, a as in design decision 2. The reward
    (Eqs. 5.6-5.8) always uses the gait features, whatever the Q-function sees."""
    step_limit: float = 0.0
    """Trust region of the greedy step: |a_i| <= step_limit x half the range of parameter i
    (normalised units), intersected with Eq. 5.4's box; 0 switches it off (the thesis). A
    per-session step limit keeps the policy near the data it was learnt from (behaviour-
    regularised offline RL, Wu et al. 2019; trust-region policy updates, Schulman et al. 2015)."""
    solvers: tuple[str, ...] = ("CLARABEL", "SCS")
    """Solvers tried in order for policy evaluation."""
    bounds: ParameterBounds = field(default_factory=lambda: TABLE_5_2)
    """Admissible parameter bounds (Table 5.2)."""

    def __post_init__(self) -> None:
        if self.post_decision and np.any(self.action_cost != 0):
            raise ValueError(
                f"state = {self.state!r}: a post-decision Q-function depends on (p, a) through "
                "p + a only and cannot represent the action cost a^T R a of Eq. 5.7; set "
                "R_a_per_dim_scale to 0,0,0 (the step is bounded by step_limit instead)"
            )

    @property
    def n_state(self) -> int:
        """Length of the state part of mu: 6 ('features'), 9, 3 or 0 ('post_decision')."""
        return {
            "features": self.n_features,
            "features+parameters": self.n_features + self.n_actions,
            "parameters": self.n_actions,
            "post_decision": 0,
            "features+post_decision": self.n_features,
        }[self.state]

    @property
    def post_decision(self) -> bool:
        """True when the action part of mu is the post-decision parameters p + a."""
        return self.state.endswith("post_decision")

    @property
    def sees_features(self) -> bool:
        """True when the state part of mu holds the gait features s."""
        return self.state.startswith("features")

    @property
    def sees_parameters(self) -> bool:
        """True when the state part of mu holds the block's parameters p."""
        return self.state in ("features+parameters", "parameters")

    @property
    def n_mu(self) -> int:
        """Length of mu (10 for the thesis's [1; s; a] with the bias, 9 without)."""
        return self.n_state + self.n_actions + (1 if self.use_bias else 0)

    @property
    def action_cost(self) -> NDArray[np.float64]:
        """R of Eq. 5.7 with the per-dimension scale applied, shape (3, 3)."""
        base = np.asarray(self.R_a, dtype=float)
        root = np.sqrt(np.asarray(self.R_a_per_dim_scale, dtype=float))
        return np.asarray(root[:, None] * base * root[None, :], dtype=float)

    def replace(self, **changes: Any) -> OPIConfig:
        """A copy with some fields changed (one factor at a time)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (for saved models and metrics)."""
        d = dataclasses.asdict(self)
        d["bounds"] = {"lower": self.bounds.lower.tolist(), "upper": self.bounds.upper.tolist()}
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> OPIConfig:
        """Inverse of to_dict."""
        d = dict(d)
        b = d.pop("bounds", None)
        for key in ("feature_weights", "R_a_per_dim_scale", "solvers"):
            if key in d:
                d[key] = tuple(d[key])
        if "R_a" in d:
            d["R_a"] = tuple(tuple(row) for row in d["R_a"])
        cfg = cls(**d)
        if b is not None:
            lo, hi = b["lower"], b["upper"]
            cfg = dataclasses.replace(
                cfg,
                bounds=ParameterBounds((lo[0], hi[0]), (lo[1], hi[1]), (lo[2], hi[2])),
            )
        return cfg


def config_from_params(
    *,
    gamma: float,
    n_iterations: int,
    tol: float,
    lambda_h: float,
    alpha: float,
    feature_weights: str,
    R_a_per_dim_scale: str,
    sdp_eps: float,
    lambda_reg: float,
    cost_shift_margin: float,
    use_bias: bool | str,
    reward_on: str,
    state_scaling: str,
    state: str,
    step_limit: float,
) -> OPIConfig:
    """OPIConfig from the flat `train` section of params.yaml (every field required: the
    defaults live in OPIConfig, and params.yaml mirrors them).

    feature_weights: "uniform" or six comma-separated weights w_1..w_6 (Eq. 5.7);
    R_a_per_dim_scale: three comma-separated scales on (d_plant, theta_trig, tau_lim);
    use_bias: a bool or DVC's command-line rendering "true" / "false";
    state: what the Q-function sees (OPIConfig.state); step_limit: the trust region (share of
    each parameter's half range, 0 = off).
    Raises ValueError naming the field when a list has the wrong length or a choice is unknown.
    """
    if isinstance(use_bias, str):  # DVC renders booleans as "true"/"false" on the command line
        use_bias = use_bias.strip().lower() in ("true", "1", "yes")
    weights = (
        (1.0,) * 6
        if feature_weights == "uniform"
        else tuple(float(x) for x in feature_weights.split(","))
    )
    scales = tuple(float(x) for x in str(R_a_per_dim_scale).split(","))
    if len(weights) != 6:
        raise ValueError(
            f"train.feature_weights needs 6 values (or 'uniform'), got {feature_weights!r}"
        )
    if len(scales) != 3:
        raise ValueError(f"train.R_a_per_dim_scale needs 3 values, got {R_a_per_dim_scale!r}")
    if reward_on not in ("next", "current"):
        raise ValueError(f"train.reward_on must be 'next' or 'current', got {reward_on!r}")
    if state_scaling not in ("max_abs", "minmax"):
        raise ValueError(
            f"train.state_scaling must be 'max_abs' or 'minmax', got {state_scaling!r}"
        )
    known = (
        "features",
        "features+parameters",
        "parameters",
        "post_decision",
        "features+post_decision",
    )
    if state not in known:
        raise ValueError(f"train.state must be one of {', '.join(known)}; got {state!r}")
    if not 0.0 <= float(step_limit) <= 2.0:
        raise ValueError(
            f"train.step_limit must lie in [0, 2] (0: off; 2 = the whole range), got {step_limit}"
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
        state=state,  # type: ignore[arg-type]
        step_limit=float(step_limit),
    )


THESIS_OPI = OPIConfig()
"""The thesis-faithful configuration: the baseline of Table 7.1 (the `train` section)."""

DEFAULT_OPI = OPIConfig(
    R_a_per_dim_scale=(0.0, 0.0, 0.0),
    state="post_decision",
    step_limit=0.5,
)
"""The project's default configuration (the `default_opi` section), chosen on the virtual
cohort against the truth (docs/decisions.md, "Making OPI tune"): the Q-function of the
post-decision parameters p + a instead of the gait features, no action cost (which a
post-decision Q cannot represent; the truth's J has none) and a trust region of half of each
parameter's half range per block (a quarter of its range). Everything else is the thesis's."""
