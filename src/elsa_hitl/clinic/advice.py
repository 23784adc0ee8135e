"""The next-session recommendation: the model's bounded update with an interval, the predicted
change of the gait, and the warnings a prosthetist needs before trusting it.

`advise` takes a `SessionBlock` (the block just walked), the deployed `OPIModel`, its
bootstrap `Ensemble` and its training `Coverage` (ensemble.py). The recommendation is the
model's greedy update at the block's mean state and parameters (Eq. 5.15, inside the Table
5.2 box of Eq. 5.4 and the model's trust region), the interval the `level` quantiles of the
ensemble members' next parameters p + a_b. Warnings, each with its threshold:

* `coverage`: the state lies outside the convex hull of the training states (the Q-function
  extrapolates; the Mahalanobis distance is reported beside it);
* `support`: the recommended next parameters lie farther than `support_distance` data
  spacings from every block the data walked (`Coverage.support_distance`);
* `few_cycles`: the block has fewer than `min_valid_cycles` valid cycles (its state is noisy;
  the pipeline leaves such a block out of the transitions);
* `unrated`: the block has no comfort or assistance rating;
* `references`: the reference lookup warned (e.g. a far reference speed);
* `interval`: the ensemble was fitted for another model (no interval is given);
* `calibration`: the interval is the ensemble's raw quantiles: no cohort calibration
  (`clinic.calibration`) was learnt for this configuration, level and ensemble size.

With a calibration, the parameters' interval is the raw one widened by the cohort's conformal
factor of each parameter and clipped to the region the step is confined to, and the record
says where the factors come from (the virtual cohort: a guarantee for participants like its
members, not for any lab's). The ensemble's gamma = 0 reward models predict the next block's
reward (the pipeline's objective of Eq. 5.13, on the data's own scales: higher is better) when
staying and after the recommended update, with an interval calibrated the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.clinic.ensemble import Coverage, Ensemble
from elsa_hitl.clinic.session import SessionBlock
from elsa_hitl.device import PARAMETER_UNITS, TUNED_PARAMETERS
from elsa_hitl.gait.features import FEATURE_NAMES, FEATURES
from elsa_hitl.learn.opi import OPIModel

FloatArray = NDArray[np.float64]

REWARD_LABEL = (
    "predicted reward of the next block (the pipeline's objective on the data's scales, "
    "higher is better)"
)
"""How the predicted next-block reward is introduced wherever it is printed."""

WARNING_CODES = (
    "coverage",
    "support",
    "few_cycles",
    "unrated",
    "references",
    "interval",
    "calibration",
)
"""The warnings of the module docstring, in its order."""


_NUMBER = {"type": "number"}
_PARAMETER = {
    "type": "object",
    "required": ["unit", "current", "update", "next"],
    "properties": {
        "unit": {"type": "string"},
        "current": _NUMBER,
        "update": _NUMBER,
        "next": _NUMBER,
        "interval": {"type": "array", "items": _NUMBER, "minItems": 2, "maxItems": 2},
    },
    "additionalProperties": False,
}
_SIX = {
    "type": "object",
    "required": list(FEATURES),
    "properties": {f: _NUMBER for f in FEATURES},
    "additionalProperties": False,
}
RECORD_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "elsa-hitl recommendation (Advice.record)",
    "type": "object",
    "required": [
        "participant",
        "block",
        "cycles",
        "features",
        "parameters",
        "interval_level",
        "state",
        "predicted_feature_change",
        "coverage",
        "warnings",
        "interval_calibration",
        "next_block_reward",
    ],
    "properties": {
        "participant": {"type": "string"},
        "block": {"type": "integer", "minimum": 0},
        "cycles": {
            "type": "object",
            "required": ["valid", "detected"],
            "properties": {
                "valid": {"type": "integer", "minimum": 0},
                "detected": {"type": "integer", "minimum": 0},
            },
        },
        "features": {
            "type": "object",
            "properties": {
                f: {
                    "type": "object",
                    "required": ["value", "reference", "reference_sd", "unit"],
                    "properties": {
                        "value": _NUMBER,
                        "reference": _NUMBER,
                        "reference_sd": {"type": "number", "minimum": 0},
                        "unit": {"type": "string"},
                    },
                }
                for f in FEATURES
            },
            "additionalProperties": False,
        },
        "parameters": {
            "type": "object",
            "required": list(TUNED_PARAMETERS),
            "properties": {name: _PARAMETER for name in TUNED_PARAMETERS},
            "additionalProperties": False,
        },
        "interval_level": {"type": ["number", "null"], "exclusiveMinimum": 0, "maximum": 1},
        "interval_calibration": {
            "oneOf": [
                {"type": "null"},
                {
                    "type": "object",
                    "required": ["source", "level", "queries", "factors"],
                    "properties": {
                        "source": {"type": "string"},
                        "level": {"type": "number", "exclusiveMinimum": 0, "maximum": 1},
                        "queries": {"type": "integer", "minimum": 1},
                        "factors": {
                            "type": "object",
                            "required": [*TUNED_PARAMETERS, "next_block_reward"],
                            "properties": {
                                k: _NUMBER for k in (*TUNED_PARAMETERS, "next_block_reward")
                            },
                            "additionalProperties": False,
                        },
                    },
                    "additionalProperties": False,
                },
            ]
        },
        "next_block_reward": {
            "oneOf": [
                {"type": "null"},
                {
                    "type": "object",
                    "required": ["stay", "next", "interval"],
                    "properties": {
                        "stay": _NUMBER,
                        "next": _NUMBER,
                        "interval": {
                            "type": "array",
                            "items": _NUMBER,
                            "minItems": 2,
                            "maxItems": 2,
                        },
                    },
                    "additionalProperties": False,
                },
            ]
        },
        "state": _SIX,
        "predicted_feature_change": _SIX,
        "coverage": {
            "type": "object",
            "required": ["mahalanobis", "inside_hull", "support_distance"],
            "properties": {
                "mahalanobis": {"type": "number", "minimum": 0},
                "inside_hull": {"type": "boolean"},
                "support_distance": {"type": "number", "minimum": 0},
            },
        },
        "warnings": {
            "type": "array",
            "items": {
                "type": "object",
                "required": ["code", "message"],
                "properties": {
                    "code": {"enum": list(WARNING_CODES)},
                    "message": {"type": "string"},
                },
            },
        },
    },
}
"""JSON Schema of `Advice.record()` (the `recommend --json` output adds `identity` and `log`)."""


@dataclass(frozen=True)
class AdviceSettings:
    """Thresholds of the warnings and the interval's level."""

    level: float = 0.9
    """Coverage probability of the interval (quantiles (1 - level)/2 and (1 + level)/2)."""
    support_distance: float = 2.0
    """Warn when the next parameters lie farther than this many data spacings from every
    walked block."""
    min_valid_cycles: int = 5
    """Warn below this many valid cycles in the block (params.yaml
    build_transitions.min_cycles_per_block)."""


@dataclass(frozen=True)
class Advice:
    """A recommendation for the next block, in physical units."""

    participant: str
    block: int
    current: FloatArray
    """The parameters the block walked, (3,)."""
    update: FloatArray
    """The recommended update a, (3,)."""
    interval: FloatArray | None
    """level-interval of the next parameters p + a over the ensemble, (2, 3) [low; high];
    None when no ensemble matches the model."""
    predicted_change: FloatArray
    """Predicted change of each block-mean feature f1..f6 after the update, (6,)."""
    state: FloatArray
    """s = f - f_ref of the block, (6,)."""
    mahalanobis: float
    inside_hull: bool
    support_distance: float
    warnings: dict[str, str] = field(default_factory=dict)
    """{code: message}, codes of the module docstring."""
    level: float = 0.9
    reference: FloatArray | None = None
    """The six references f_ref in the participant's units, (6,) (the block's features are
    state + reference)."""
    reference_sd: FloatArray | None = None
    """Their healthy sd, (6,)."""
    units: tuple[str, ...] = ()
    """Unit of each feature."""
    n_valid: int = 0
    """Valid gait cycles of the block."""
    n_cycles: int = 0
    """Gait cycles detected in the block."""
    calibration: dict[str, Any] | None = None
    """`IntervalCalibration.summary()` of the factors applied to the intervals; None for raw
    ensemble quantiles."""
    reward: FloatArray | None = None
    """Predicted next-block reward (4,): staying at the current parameters, after the
    update, and the level-interval of the latter [low, high]; None without reward models."""

    @property
    def next_parameters(self) -> FloatArray:
        """p + a, (3,)."""
        return np.asarray(self.current + self.update, dtype=float)

    def interval_text(self, i: int, sep: str = " .. ") -> str:
        """Parameter i's interval as text ("low .. high", 3 significant digits; "-" without
        an interval)."""
        if self.interval is None:
            return "-"
        return f"{self.interval[0, i]:.3g}{sep}{self.interval[1, i]:.3g}"

    def reward_text(self, digits: str = "+.3g", sep: str = " .. ") -> str | None:
        """The predicted next-block reward in words ("-0.29 (90% interval -0.44 .. -0.12)
        after the update, -0.63 staying"), None without reward models."""
        if self.reward is None:
            return None
        stay, nxt, lo, hi = (format(float(x), digits) for x in self.reward)
        return f"{nxt} ({self.level:.0%} interval {lo}{sep}{hi}) after the update, {stay} staying"

    @property
    def interval_origin(self) -> str:
        """Where the interval comes from, in words."""
        if self.interval is None:
            return "none"
        if self.calibration is None:
            return "raw quantiles of the bootstrap ensemble (not calibrated)"
        return f"bootstrap ensemble, calibrated on {self.calibration['source']}"

    def record(self) -> dict[str, Any]:
        """Plain data (the JSON of `elsa-hitl recommend --json`; schema in tests)."""
        nxt = self.next_parameters
        params = {}
        for i, name in enumerate(TUNED_PARAMETERS):
            entry: dict[str, Any] = {
                "unit": PARAMETER_UNITS[name],
                "current": float(self.current[i]),
                "update": float(self.update[i]),
                "next": float(nxt[i]),
            }
            if self.interval is not None:
                entry["interval"] = [float(self.interval[0, i]), float(self.interval[1, i])]
            params[name] = entry
        features: dict[str, Any] = {}
        if self.reference is not None and self.reference_sd is not None:
            for i, f in enumerate(FEATURES):
                features[f] = {
                    "value": float(self.state[i] + self.reference[i]),
                    "reference": float(self.reference[i]),
                    "reference_sd": float(self.reference_sd[i]),
                    "unit": self.units[i] if self.units else "",
                }
        return {
            "participant": self.participant,
            "block": self.block,
            "cycles": {"valid": self.n_valid, "detected": self.n_cycles},
            "features": features,
            "parameters": params,
            "interval_level": self.level if self.interval is not None else None,
            "state": dict(zip(FEATURES, map(float, self.state), strict=True)),
            "predicted_feature_change": dict(
                zip(FEATURES, map(float, self.predicted_change), strict=True)
            ),
            "coverage": {
                "mahalanobis": self.mahalanobis,
                "inside_hull": self.inside_hull,
                "support_distance": self.support_distance,
            },
            "warnings": [{"code": k, "message": v} for k, v in self.warnings.items()],
            "interval_calibration": self.calibration,
            "next_block_reward": None
            if self.reward is None
            else {
                "stay": float(self.reward[0]),
                "next": float(self.reward[1]),
                "interval": [float(self.reward[2]), float(self.reward[3])],
            },
        }

    def summary(self) -> str:
        """A few lines for a prosthetist."""
        lines = [
            f"{self.participant}, block {self.block} ({self.n_valid} of {self.n_cycles} cycles "
            "valid): gait against the healthy reference (mean +- sd)"
        ]
        if self.reference is not None and self.reference_sd is not None:
            width = max(len(name) for name in FEATURE_NAMES.values())
            for i, f in enumerate(FEATURES):
                unit = self.units[i] if self.units else ""
                lines.append(
                    f"  {f} {FEATURE_NAMES[f]:<{width}} {self.state[i] + self.reference[i]:9.3g} "
                    f"{unit:<6} (reference {self.reference[i]:.3g} +- {self.reference_sd[i]:.2g})"
                )
        lines.append(f"{self.participant}, after block {self.block}: next block")
        nxt = self.next_parameters
        for i, name in enumerate(TUNED_PARAMETERS):
            unit = PARAMETER_UNITS[name]
            text = f"  {name:<10} {nxt[i]:8.3g} {unit:<12} (now {self.current[i]:.3g}"
            text += f", change {self.update[i]:+.3g})"
            if self.interval is not None:
                text += f"  {self.level:.0%} interval {self.interval_text(i)}"
            lines.append(text)
        if self.interval is not None:
            lines.append(f"  interval: {self.interval_origin}")
        reward = self.reward_text()
        if reward is not None:
            lines.append(f"  {REWARD_LABEL}: {reward}")
        change = ", ".join(
            f"{f} {d:+.3g}" for f, d in zip(FEATURES, self.predicted_change, strict=True)
        )
        lines.append(f"  predicted feature change: {change}")
        if self.warnings:
            lines += [f"  WARNING ({k}): {v}" for k, v in self.warnings.items()]
        else:
            lines.append("  no warnings")
        return "\n".join(lines)


def landing_markdown(advice: Advice, model_name: str) -> str:
    """The book's landing-page answer to "what does it recommend?" for one session (Markdown:
    one sentence, a table of the three parameters in physical units and one line on the
    interval and the predicted reward; short, so the next answer stays on the first screen)."""
    nxt = advice.next_parameters
    rows = []
    for i, name in enumerate(TUNED_PARAMETERS):
        rows.append(
            f"| {name} [{PARAMETER_UNITS[name]}] | {advice.current[i]:.3g} | "
            f"**{nxt[i]:.3g}** | {advice.interval_text(i, ' to ')} |"
        )
    warned = ", ".join(advice.warnings) if advice.warnings else "none"
    level = f"{advice.level:.0%}"
    kind = "calibrated" if advice.calibration else "raw"
    note = []
    if advice.reward is not None:
        stay, nxt_r, lo, hi = advice.reward
        note.append(
            f"Predicted reward of the next block {nxt_r:+.2f} ({level}: {lo:+.2f} to {hi:+.2f}) "
            f"against {stay:+.2f} staying (the pipeline's objective, higher is better)."
        )
    if advice.calibration:
        note.append("Intervals calibrated on the virtual cohort.")
    return "\n".join(
        [
            f"After block {advice.block} of simulated participant {advice.participant}, the "
            f"deployed model ({model_name}) recommends (warnings: {warned}):",
            "",
            f"| parameter | this block | next block | {level} interval ({kind}) |",
            "|---|---|---|---|",
            *rows,
            "",
            " ".join(note),
            "",
        ]
    )


def advise(
    session: SessionBlock,
    model: OPIModel,
    coverage: Coverage,
    ensemble: Ensemble | None,
    settings: AdviceSettings | None = None,
) -> Advice:
    """The recommendation for the block after `session` (module docstring). Raises ValueError
    when the block has no valid cycle (no state) or its parameters are inadmissible."""
    cfg = settings or AdviceSettings()
    state = session.state
    where = f"{session.folder}, block {session.block}"
    if not np.isfinite(state).all():
        raise ValueError(f"{where}: no valid gait cycle, so no state to recommend from")
    update = model.recommend(state, session.parameters)
    nxt = session.parameters + update
    warn: dict[str, str] = {}
    interval, calibration, reward = None, None, None
    if ensemble is not None:
        interval = ensemble.parameter_interval(state, session.parameters, cfg.level)
        cal = ensemble.calibrated(cfg.level)
        found = ensemble.reward_interval(state, session.parameters, nxt, cfg.level)
        if cal is not None:
            calibration = cal.summary()
            if found is not None:
                found = (found[0], found[1], *cal.objective(found[2], found[3]))
        else:
            warn["calibration"] = (
                "the interval is the bootstrap ensemble's raw quantiles: no cohort calibration "
                f"for this configuration at level {cfg.level:g} with {len(ensemble.members)} "
                "members (on the virtual cohort such raw intervals covered the truth's best "
                "step less often than stated)"
            )
        reward = None if found is None else np.asarray(found, dtype=float)
    else:
        warn["interval"] = "no bootstrap ensemble of this model: no interval"
    inside = coverage.inside_hull(state)
    d_m = coverage.mahalanobis(state)
    if not inside:
        warn["coverage"] = (
            f"the block's state lies outside the training states' convex hull "
            f"(Mahalanobis distance {d_m:.1f}): the model extrapolates"
        )
    support = coverage.support_distance(nxt)
    if support > cfg.support_distance:
        warn["support"] = (
            f"the recommended parameters lie {support:.1f} data spacings from every walked "
            f"block (threshold {cfg.support_distance:g}): the data say little there"
        )
    if session.n_valid < cfg.min_valid_cycles:
        warn["few_cycles"] = (
            f"only {session.n_valid} valid cycles of {session.n_cycles} in block "
            f"{session.block} (threshold {cfg.min_valid_cycles}): a noisy state"
        )
    if not (np.isfinite(session.comfort) and np.isfinite(session.assistance)):
        warn["unrated"] = f"block {session.block} has no comfort or assistance rating"
    if session.reference_warnings:
        warn["references"] = "; ".join(session.reference_warnings)
    ref = session.references.set_index("feature").loc[list(FEATURES)]
    return Advice(
        participant=session.participant,
        block=session.block,
        current=np.asarray(session.parameters, dtype=float),
        update=np.asarray(update, dtype=float),
        interval=interval,
        predicted_change=coverage.predicted_change(update),
        state=state,
        mahalanobis=d_m,
        inside_hull=inside,
        support_distance=support,
        warnings=warn,
        level=cfg.level,
        reference=ref["value"].to_numpy(float),
        reference_sd=ref["sd"].to_numpy(float),
        units=tuple(str(u) for u in ref["unit"]),
        n_valid=session.n_valid,
        n_cycles=session.n_cycles,
        calibration=calibration,
        reward=reward,
    )
