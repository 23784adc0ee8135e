"""The remedies of issue 14 side by side on a few members of the virtual cohort.

Each candidate is an OPI configuration (learn.config.OPIConfig) with an exploration length and
a retraining period, run as the `default_opi` strategy of the closed-loop study on the first
`--participants` members x 1 seed for `--budget` blocks, scored on the truth. The random
streams come from `--seed`, which is deliberately not the study's own root seed: the default
configuration was chosen on these runs and is then scored on the study's streams (the book's
numbers), so the choice is not fitted to the numbers it is judged by.

Run after `dvc repro cohort` (it reads data/closed_loop/cohort/optima.csv); prints one row per
candidate: median and mean final regret, the median regret ten blocks after the first
training, the share of greedy one-step updates that improved the truth, and the wall time.
Usage: python scripts/remedies.py [--participants 8] [--budget 50] [--seed 1]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import yaml

from elsa_hitl.evaluation.strategies.opi import OPIStrategySettings
from elsa_hitl.evaluation.study import run_study, settings_from_params
from elsa_hitl.learn.config import THESIS_OPI, OPIConfig
from elsa_hitl.paths import data_dir, project_root
from elsa_hitl.stages.closed_loop import cohort_world

NO_COST = {"R_a_per_dim_scale": (0.0, 0.0, 0.0)}
POST = THESIS_OPI.replace(state="post_decision", **NO_COST)
CANDIDATES: tuple[tuple[str, int, int, OPIConfig], ...] = (
    ("thesis (gait features), trained once", 25, 0, THESIS_OPI),
    ("features + parameters, trained once", 25, 0, POST.replace(state="features+parameters")),
    ("parameters, trained once", 25, 0, POST.replace(state="parameters")),
    ("features + post-decision, trained once", 25, 0, POST.replace(state="features+post_decision")),
    ("post-decision, trained once", 25, 0, POST),
    ("post-decision, retrained every 5", 25, 5, POST),
    ("post-decision, gamma = 0, every 5", 25, 5, POST.replace(gamma=0.0)),
    ("post-decision, step limit 0.5, every 5", 25, 5, POST.replace(step_limit=0.5)),
    ("post-decision, 10 blocks, every 3", 10, 3, POST),
    ("post-decision, 10 blocks, every 3, step 0.5 (default)", 10, 3, POST.replace(step_limit=0.5)),
    ("post-decision, 10 blocks, every block", 10, 1, POST),
)
"""(label, exploration blocks, retraining period (0: once), configuration)."""


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--participants", type=int, default=8)
    ap.add_argument("--budget", type=int, default=50)
    ap.add_argument(
        "--seed", type=int, default=1, help="root seed of the streams (not the study's)"
    )
    args = ap.parse_args(argv)
    section = yaml.safe_load((project_root() / "params.yaml").read_text())["closed_loop"]
    section.update(
        participants=args.participants, seeds=1, budget=args.budget, seed=args.seed, workers=0
    )
    base = settings_from_params(**section)
    world = cohort_world(data_dir(), base)
    print(
        f"{args.participants} participants x 1 seed x {args.budget} blocks, root seed {args.seed}"
    )
    print(
        f"{'candidate':52s} {'median':>7s} {'mean':>7s} {'+10 blk':>8s} {'1-step':>7s} {'time':>6s}"
    )
    for label, k, every, cfg in CANDIDATES:
        # trained once: a retraining period longer than the episode (the default_opi
        # strategy retrains by definition; the thesis protocol is this with every = 0)
        period = every or args.budget
        strategies = dataclasses.replace(
            base.strategies, default_opi=OPIStrategySettings(k, period, cfg)
        )
        settings = dataclasses.replace(base, strategies=strategies)
        t0 = time.perf_counter()
        episodes, traces = run_study(world, ["default_opi"], settings)
        after = min(k + 10, args.budget)
        at = traces[traces["block"] == after].groupby("member")["regret"].mean().median()
        share = episodes["one_step_improved"].sum() / max(episodes["one_step_total"].sum(), 1)
        print(
            f"{label:52s} {episodes['final_regret'].median():7.3f} "
            f"{episodes['final_regret'].mean():7.3f} {at:8.3f} {share:7.2f} "
            f"{time.perf_counter() - t0:5.0f}s",
            flush=True,
        )


if __name__ == "__main__":
    main()
