"""Calibrated intervals: the ensemble's raw quantiles widened (or narrowed) by split-conformal
factors learnt on the virtual cohort.

The `calibration` stage (`evaluation.calibration.cohort_factors`) measures, on every walked
block of every simulated cohort member, how far the truth lies outside the ensemble's raw
interval, in units of the interval's half-width plus a floor (the normalised score of
conformalised quantile regression, Romano, Patterson & Candes 2019):

    score = max(low - y, y - high) / ((high - low) / 2 + floor),

and keeps the ceil((n + 1) level)-th smallest score f. The calibrated interval is then

    [low - f (hw + floor), high + f (hw + floor)],   hw = (high - low) / 2,

clipped, for parameters, to the region R(p) the model's step is confined to (Table 5.2's box
intersected with the trust region |p' - p| <= step_limit x half range). Split conformal
guarantees the level marginally over participants exchangeable with the calibration cohort; a
lab's participant is not known to be one, which is why a record always says where the
factors come from (`source`).

This module holds only what the clinic applies (no simulator, no truth): the factors, their
file, `inflate` and the region.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from elsa_hitl.device import TUNED_PARAMETERS, ParameterBounds
from elsa_hitl.learn.config import OPIConfig

FloatArray = NDArray[np.float64]

FILE = "calibration.json"
"""The factors' file name, in an ensemble's folder and in data/calibration/."""


def inflate(
    low: ArrayLike, high: ArrayLike, factor: float, floor: float
) -> tuple[FloatArray, FloatArray]:
    """[low - f (hw + floor), high + f (hw + floor)] elementwise: y is inside iff its score is
    <= f (a negative f shrinks the interval, never past its centre)."""
    lo, hi = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    mid = (lo + hi) / 2.0
    if factor == -np.inf:  # every calibration target sat on its interval's centre
        return mid, mid.copy()
    pad = factor * ((hi - lo) / 2.0 + floor)
    return np.minimum(lo - pad, mid), np.maximum(hi + pad, mid)


def trust_region(
    params: ArrayLike, half_width: ArrayLike, bounds: ParameterBounds
) -> tuple[FloatArray, FloatArray]:
    """R(p) = box of Table 5.2 intersected with |p' - p| <= half_width: (lo, hi), (m, 3)."""
    p = np.atleast_2d(np.asarray(params, dtype=float))
    h = np.asarray(half_width, dtype=float)
    return np.maximum(bounds.lower, p - h), np.minimum(bounds.upper, p + h)


def step_half_width(config: OPIConfig) -> FloatArray:
    """Half-widths of the region R of a configuration's step, physical units (3,): the trust
    region when step_limit > 0, else the whole box (the full range either way of p)."""
    share = config.step_limit if config.step_limit > 0 else 2.0
    return np.asarray(share * config.bounds.half_range, dtype=float)


@dataclass(frozen=True)
class IntervalCalibration:
    """Split-conformal factors of one configuration's intervals at one level."""

    level: float
    """Coverage the factors were learnt for."""
    config: dict[str, Any]
    """`OPIConfig.to_dict()` of the calibrated configuration (factors apply to it alone)."""
    resamples: int
    """Ensemble members of the calibrated intervals (an ensemble of another size has other
    raw quantiles)."""
    parameter_factors: tuple[float, ...]
    """f per tuned parameter (d_plant, theta_trig, tau_lim)."""
    parameter_floors: tuple[float, ...]
    """Floor per parameter, physical units (the dashboard resolution)."""
    objective_factor: float
    """f of the predicted next-block reward's interval."""
    objective_floor: float
    """Its floor, reward units."""
    queries: int
    """Calibration queries (walked blocks) the factors were learnt on."""
    source: str
    """Where the factors come from, in words (the record and the card print it)."""

    def __post_init__(self) -> None:
        # the configuration as JSON holds it (tuples become lists), so that a loaded
        # calibration equals the saved one and `applies_to` compares like with like
        object.__setattr__(self, "config", json.loads(json.dumps(self.config, sort_keys=True)))

    def applies_to(self, config: OPIConfig, level: float, resamples: int) -> bool:
        """Whether these factors were learnt for this configuration, level and ensemble size."""
        return (
            self.config == json.loads(json.dumps(config.to_dict(), sort_keys=True))
            and abs(self.level - level) < 1e-12
            and self.resamples == resamples
        )

    def parameters(self, interval: FloatArray, params: FloatArray, config: OPIConfig) -> FloatArray:
        """Calibrated interval (2, 3) of the next parameters from a raw one (2, 3) at the
        current parameters (3,), clipped to R(params)."""
        lo_r, hi_r = trust_region(params, step_half_width(config), config.bounds)
        out = np.empty((2, 3))
        for i in range(3):
            lo, hi = inflate(
                interval[0, i], interval[1, i], self.parameter_factors[i], self.parameter_floors[i]
            )
            out[0, i] = max(float(lo), float(lo_r[0, i]))
            out[1, i] = min(float(hi), float(hi_r[0, i]))
        return out

    def objective(self, low: float, high: float) -> tuple[float, float]:
        """Calibrated interval of the predicted next-block reward."""
        lo, hi = inflate(low, high, self.objective_factor, self.objective_floor)
        return float(lo), float(hi)

    def summary(self) -> dict[str, Any]:
        """The factors as plain data (the recommendation record's `interval_calibration`)."""
        return {
            "source": self.source,
            "level": self.level,
            "queries": self.queries,
            "factors": {
                **dict(zip(TUNED_PARAMETERS, self.parameter_factors, strict=True)),
                "next_block_reward": self.objective_factor,
            },
        }

    def save(self, path: Path) -> None:
        """JSON, keys sorted, no timestamps."""
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(asdict(self), indent=1, sort_keys=True) + "\n")

    @classmethod
    def load(cls, path: Path) -> IntervalCalibration:
        """Inverse of save; a clear error naming the file for a malformed one."""
        try:
            raw = json.loads(Path(path).read_text())
            return cls(
                level=float(raw["level"]),
                config=dict(raw["config"]),
                resamples=int(raw["resamples"]),
                parameter_factors=tuple(float(x) for x in raw["parameter_factors"]),
                parameter_floors=tuple(float(x) for x in raw["parameter_floors"]),
                objective_factor=float(raw["objective_factor"]),
                objective_floor=float(raw["objective_floor"]),
                queries=int(raw["queries"]),
                source=str(raw["source"]),
            )
        except (KeyError, TypeError, ValueError) as err:
            raise ValueError(f"{path}: not an interval calibration ({err!r})") from err


def cohort_calibration(folder: Path) -> IntervalCalibration | None:
    """The factors the `calibration` stage wrote to `folder` (data/calibration), or None when
    it has not run (an ensemble fitted without them gives raw intervals and says so)."""
    path = Path(folder) / FILE
    return IntervalCalibration.load(path) if path.is_file() else None
