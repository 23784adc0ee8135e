"""Calibration of the clinic's intervals and coverage warning on the virtual cohort (issue 15).

Every member x seed of the cohort in params.yaml's `closed_loop` section (participants,
cohort_seed) walks the deployment protocol of the `default_opi` strategy on the study's own
streams (closed_loop.seed, deployment_exploration random protocol blocks), trains the default
OPI (the `default_opi` section) and its block-bootstrap ensemble, and every walked block is a
query (`elsa_hitl.evaluation.calibration`, whose docstring defines the targets). Prints the
coverage of the 90 % intervals of the recommended parameters and of the predicted next-block
objective, raw and split-conformal calibrated (halves of the cohort), with exact binomial and
participant-bootstrap 95 % intervals; the coverage warning's hit rates; the scale check of
the pipeline's reward against the truth's J; counts and wall times.

Nothing is written unless --out is given (CSV tables there; --tables DIR prints the summary
of such tables again without walking). No DVC stage depends on it: stage `calibration` runs
the same library on the DAG's settings (params.yaml `calibration`), this script other sizes.
Usage: python scripts/calibration_experiment.py [--participants N] [--resamples M]
       [--seeds S] [--workers W] [--out DIR | --tables DIR]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import pandas as pd
import yaml

from elsa_hitl.evaluation.calibration import (
    CalibrationSettings,
    CohortCalibration,
    calibrate_cohort,
    summarise,
)
from elsa_hitl.learn.config import DEFAULT_OPI, config_from_params
from elsa_hitl.paths import project_root

TABLES = ("parameters", "objective", "warnings", "participants")
"""The tables of a `CohortCalibration`, written by --out as <name>.csv."""


def _pct(x: float) -> str:
    return f"{100 * x:5.1f}"


def _line(row: pd.Series) -> str:
    text = (
        f"  {row['subset']:<36s} {row['kind']:<10s} {_pct(row['rate'])} % "
        f"({int(row['covered'])}/{int(row['total'])}; binomial {_pct(row['ci_lo'])}-"
        f"{_pct(row['ci_hi'])}, participants {_pct(row['cluster_lo'])}-{_pct(row['cluster_hi'])})"
    )
    extras = []
    if pd.notna(row.get("width")):
        extras.append(f"median width {row['width']:.3g}")
    if pd.notna(row.get("degenerate")):
        extras.append(f"degenerate {_pct(row['degenerate'])} %, trivial {_pct(row['trivial'])} %")
    if pd.notna(row.get("factor_a")):
        extras.append(f"factors {row['factor_a']:.3g} / {row['factor_b']:.3g}")
    if pd.notna(row.get("rmse")):
        extras.append(f"point RMSE {row['rmse']:.3g}")
    return text + ("\n      " + "; ".join(extras) if extras else "")


def main(argv: list[str] | None = None) -> None:
    params = yaml.safe_load((project_root() / "params.yaml").read_text())
    section = params["closed_loop"]
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--participants", type=int, default=int(section["participants"]))
    ap.add_argument("--resamples", type=int, default=CalibrationSettings().resamples)
    ap.add_argument("--seeds", type=int, default=1, help="seeds per participant (study: 3)")
    ap.add_argument("--workers", type=int, default=2, help="processes (0: this one)")
    ap.add_argument("--out", type=Path, default=None, help="write the tables as CSV here")
    ap.add_argument(
        "--tables", type=Path, default=None, help="summarise tables an earlier --out wrote"
    )
    args = ap.parse_args(argv)

    config = config_from_params(**params["default_opi"])
    if config != DEFAULT_OPI:
        print("note: params.yaml default_opi differs from learn.config.DEFAULT_OPI; using params")
    if (section["lambda_h"], section["alpha"]) != (config.lambda_h, config.alpha):
        print("note: closed_loop's reward differs from default_opi's; the model's is used")
    settings = CalibrationSettings(
        config=config,
        exploration=int(section["deployment_exploration"]),
        session_blocks=int(section["deployment_exploration"]) + int(section["deployment_blocks"]),
        seed=int(section["seed"]),
        resamples=args.resamples,
        ensemble_seed=int(params["clinic"]["seed"]),
        level=float(params["clinic"]["level"]),
    )
    if args.tables is not None:
        print(f"tables of an earlier run in {args.tables} (its settings.yaml says how)")
    else:
        print(
            f"cohort seed {section['cohort_seed']}, {args.participants} participants x "
            f"{args.seeds} seed(s), {settings.exploration} protocol blocks, "
            f"{settings.resamples} bootstrap members, level {settings.level:.0%}, "
            f"workers {args.workers}",
            flush=True,
        )
    t0 = time.perf_counter()
    if args.tables is not None:  # the tables carry every number the summary needs
        par, obj, warn, runs = (pd.read_csv(args.tables / f"{n}.csv") for n in TABLES)
        result = CohortCalibration(par, obj, warn, runs)
    else:
        result = calibrate_cohort(
            args.participants, int(section["cohort_seed"]), settings, args.seeds, args.workers
        )
    wall = time.perf_counter() - t0
    table = summarise(result, settings)

    print("\nRecommended parameters: 90 % ensemble interval vs the truth's best bounded step")
    for quantity, part in table.groupby("quantity", sort=False):
        if quantity in ("next-block objective", "coverage warning fires"):
            continue
        print(f" {quantity}")
        for _, row in part.iterrows():
            print(_line(row))
    print("\nPredicted next-block objective: 90 % interval of the gamma = 0 ensemble")
    for _, row in table[table["quantity"] == "next-block objective"].iterrows():
        print(_line(row))
    print("\nCoverage warning (state outside the training cycles' convex hull): hit rate")
    for _, row in table[table["quantity"] == "coverage warning fires"].iterrows():
        print(_line(row))

    p = result.participants
    print("\nScale check: measured block reward ~ noise-free J (median over participants)")
    for scale in ("pipeline", "truth"):
        cols = [f"{scale}_{k}" for k in ("slope", "intercept", "r", "bias", "sd")]
        med = p[cols].median()
        print(
            f"  {scale + ' scales':<16s} slope {med.iloc[0]:.3f}, intercept {med.iloc[1]:+.3f}, "
            f"r {med.iloc[2]:.3f}, mean(measured - J) {med.iloc[3]:+.3f}, sd {med.iloc[4]:.3f}"
        )
    print(
        "Target diagnostics (grid, share of queries; mean over participants): discounted "
        f"target moved {_pct(p['discounted_target_moved'].mean())} %, pipeline-scale target "
        f"moved {_pct(p['pipeline_scale_target_moved'].mean())} %"
    )
    print(
        f"\nCounts: {len(p)} participant runs, {len(result.objective)} queries, "
        f"{len(result.warnings)} hull queries, failures: {len(result.failures)}"
    )
    for failure in result.failures:
        print(f"  {failure}")
    steps = ("walk", "fit", "intervals", "truth", "hull")
    secs = p[[f"seconds_{k}" for k in steps] + ["seconds"]].mean().to_numpy()
    parts = ", ".join(f"{k} {v:.1f}" for k, v in zip((*steps, "total"), secs, strict=True))
    when = "that run's" if args.tables is not None else f"wall time {wall:.0f} s;"
    print(f"Timing: {when} per participant run (mean, s, one process): {parts}")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        table.to_csv(args.out / "summary.csv", index=False)
        for name in TABLES:
            getattr(result, name).to_csv(args.out / f"{name}.csv", index=False)
        meta = {"settings": {k: str(v) for k, v in dataclasses.asdict(settings).items()}}
        (args.out / "settings.yaml").write_text(yaml.safe_dump(meta))


if __name__ == "__main__":
    main()
