"""Benchmark: validation of the saved baseline, cross-validation included (target < 10 s).

Run after `dvc repro` (reads data/models/baseline and data/transitions). Prints the time of
each part side by side in one run.
Usage: python benchmarks/bench_validate.py
"""

from __future__ import annotations

import time

from elsa_hitl.learn.opi import OPIModel
from elsa_hitl.learn.transitions import load_transition_set
from elsa_hitl.learn.validate import ValidationSettings, cross_validate, validate
from elsa_hitl.paths import data_dir


def main() -> None:
    model = OPIModel.load(data_dir() / "models" / "baseline")
    data = load_transition_set(data_dir() / "transitions")
    settings = ValidationSettings()
    t0 = time.perf_counter()
    validate(model, data, settings, cv=False)
    t1 = time.perf_counter()
    cross_validate(data, model.config, settings)
    t2 = time.perf_counter()
    full = validate(model, data, settings)
    t3 = time.perf_counter()
    print(
        f"checks without CV {t1 - t0:.2f} s | {settings.cv_folds}-fold CV {t2 - t1:.2f} s | "
        f"full validation {t3 - t2:.2f} s (target < 10 s)"
    )
    m = full.metrics
    print(
        f"bellman rmse {m['bellman_rmse']:.4f}, overfit ratio {m['cv_overfit_ratio']:.2f}, "
        f"sensitivity p95 {m['sensitivity_p95']:.2f}"
    )


if __name__ == "__main__":
    main()
