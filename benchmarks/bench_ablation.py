"""Benchmark: the whole ablation campaign (22 variants, each validated with 5-fold CV) with
the library alone, no notebooks (target < 60 s). Run after `dvc repro`.
Usage: python benchmarks/bench_ablation.py
"""

from __future__ import annotations

import time

from elsa_hitl.campaign.axes import AXES
from elsa_hitl.campaign.runs import run_axis
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import train
from elsa_hitl.learn.transitions import load_transition_set
from elsa_hitl.learn.validate import ValidationSettings, validate
from elsa_hitl.paths import data_dir


def main() -> None:
    data = load_transition_set(data_dir() / "transitions")
    baseline = OPIConfig()  # the baseline of Table 7.1 (params.yaml mirrors its defaults)
    settings = ValidationSettings(seed=20240601)
    t0 = time.perf_counter()
    model = train(data, baseline)
    base_result = validate(model, data, settings)
    times = {"baseline": time.perf_counter() - t0}
    n = 1
    for axis in AXES:
        t = time.perf_counter()
        run = run_axis(axis, list(axis.thesis_values), model, base_result, data, settings)
        times[axis.name] = time.perf_counter() - t
        n += len(run.variants)
    total = sum(times.values())
    print(" | ".join(f"{k} {v:.1f} s" for k, v in times.items()))
    print(
        f"campaign: {n} configurations in {total:.1f} s (target < 60 s); "
        f"{total / n:.2f} s per configuration incl. 5-fold CV (baseline validated once)"
    )


if __name__ == "__main__":
    main()
