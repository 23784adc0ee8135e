"""Tuning strategies behind one ask/tell interface (`base.Strategy`), and their registry.

| name              | strategy                                                        |
|-------------------|-----------------------------------------------------------------|
| thesis_opi        | K protocol blocks, one OPI training run, greedy policy after    |
| iterated_opi      | the same, retrained on every block so far each k blocks         |
| gp_bo             | GP Bayesian optimisation of the measured reward (bayes_opt)     |
| cma_es            | CMA-ES of the measured reward (pycma), Zhang et al. 2017        |
| random_search     | uniform random settings, recommends the best measured block     |
| clinician_default | the mid-box setting, every block                                |
| oracle            | the true optimum p*, every block (the upper bound)              |
| default_opi       | OPI with the project's default configuration (`default_opi`)    |

No strategy module imports the truth oracle (a layering contract enforces it); the oracle is
handed p* as an array.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from elsa_hitl.device import TABLE_5_2, ParameterBounds
from elsa_hitl.evaluation.strategies.base import MeasuredBlock, Strategy, mid_box
from elsa_hitl.evaluation.strategies.bo import GPBO, GPBOSettings
from elsa_hitl.evaluation.strategies.cmaes import CMAES, CMAESSettings
from elsa_hitl.evaluation.strategies.opi import OPIStrategy, OPIStrategySettings
from elsa_hitl.evaluation.strategies.simple import FixedStrategy, RandomSearch, oracle
from elsa_hitl.learn.config import DEFAULT_OPI

STRATEGIES: tuple[str, ...] = (
    "thesis_opi",
    "iterated_opi",
    "gp_bo",
    "cma_es",
    "random_search",
    "clinician_default",
    "oracle",
    "default_opi",
)
"""Every strategy, in a fixed order (its index keys its random stream: never reorder, append)."""

OPI_STRATEGIES: tuple[str, ...] = ("thesis_opi", "iterated_opi", "default_opi")
"""Strategies whose one-step recommendations are scored."""

FIXED_STRATEGIES: tuple[str, ...] = ("clinician_default", "oracle")
"""Strategies that walk one fixed setting and observe nothing (`FixedStrategy`, observes =
False): their episodes walk no block, only the truth scores them."""


@dataclass(frozen=True)
class StrategySettings:
    """Settings of every strategy (the `closed_loop` section of params.yaml)."""

    thesis_opi: OPIStrategySettings = field(default_factory=lambda: OPIStrategySettings(25, 0))
    """Thesis OPI: exploration blocks, trained once."""
    iterated_opi: OPIStrategySettings = field(default_factory=lambda: OPIStrategySettings(10, 10))
    """Iterated OPI: first training after `exploration` blocks, then every `every` blocks."""
    gp_bo: GPBOSettings = field(default_factory=GPBOSettings)
    """GP Bayesian optimisation."""
    cma_es: CMAESSettings = field(default_factory=CMAESSettings)
    """CMA-ES."""
    default_opi: OPIStrategySettings = field(
        default_factory=lambda: OPIStrategySettings(10, 3, DEFAULT_OPI)
    )
    """OPI with the project's default configuration (`learn.config.DEFAULT_OPI`, which the
    default_opi stage trains): `exploration` protocol blocks, then retrained on every block
    so far each `every` blocks."""
    shared_protocol: bool = False
    """True: the OPI strategies of one (participant, seed) explore with the same random
    protocol (the protocol stream, `episodes.strategy_stream`), so they learn from the same
    exploration blocks, walked once (the deployment study: one data set, two learners);
    False: each strategy draws its own."""


def make_strategy(
    name: str,
    rng: np.random.Generator,
    reward: object,
    p_star: ArrayLike | None = None,
    settings: StrategySettings = StrategySettings(),
    bounds: ParameterBounds = TABLE_5_2,
) -> Strategy:
    """A fresh strategy by registry name. `reward` is the reward configuration handed to
    `MeasuredBlock.measured_reward`; `p_star` is read by the oracle only."""
    if name == "thesis_opi":
        return OPIStrategy(rng, settings.thesis_opi, bounds, name=name)
    if name == "iterated_opi":
        if settings.iterated_opi.every <= 0:
            raise ValueError("iterated_opi needs every > 0")
        return OPIStrategy(rng, settings.iterated_opi, bounds, name=name)
    if name == "default_opi":
        if settings.default_opi.every <= 0:
            raise ValueError("default_opi needs every > 0")
        return OPIStrategy(rng, settings.default_opi, bounds, name=name)
    if name == "gp_bo":
        return GPBO(rng, reward, settings.gp_bo, bounds)
    if name == "cma_es":
        return CMAES(rng, reward, settings.cma_es, bounds)
    if name == "random_search":
        return RandomSearch(rng, reward, bounds)
    if name == "clinician_default":
        return FixedStrategy(mid_box(bounds), name=name, bounds=bounds)
    if name == "oracle":
        if p_star is None:
            raise ValueError("the oracle strategy needs p_star")
        return oracle(p_star, bounds)
    raise ValueError(f"unknown strategy {name!r}; known: {', '.join(STRATEGIES)}")


__all__ = [
    "FIXED_STRATEGIES",
    "OPI_STRATEGIES",
    "STRATEGIES",
    "MeasuredBlock",
    "Strategy",
    "StrategySettings",
    "make_strategy",
]
