"""Benchmark: `elsa-hitl recommend` on the default model (target < 1 s, interval included).
Run after `dvc repro` (reads data/raw/VP01, data/models/default_opi, data/clinic).

Prints, measured side by side in one run:
1. the answer in-process, split into its steps (the session's block read and extracted, the
   model, ensemble and coverage loaded, the recommendation with interval and warnings), the
   median of 5 calls;
2. the command as a user runs it (a new process: Python start, imports, answer), the median of
   5 runs, and the import alone (`python -c "import elsa_hitl.cli"`), so that the share of
   the interpreter's start-up is visible.
Usage: python benchmarks/bench_clinic.py
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

from elsa_hitl.clinic import Coverage, Ensemble, advise, session_block
from elsa_hitl.learn.opi import OPIModel
from elsa_hitl.learn.transitions import load_transition_set
from elsa_hitl.paths import data_dir

RUNS = 5


def in_process() -> dict[str, float]:
    base = data_dir()
    t0 = time.perf_counter()
    refs = pd.read_csv(base / "references" / "references.csv")
    session = session_block(base / "raw" / "VP01", references=refs)
    t1 = time.perf_counter()
    model = OPIModel.load(base / "models" / "default_opi")
    ensemble = Ensemble.load(base / "clinic")
    coverage = Coverage.of(
        load_transition_set(base / "transitions"), model.normalisers.action_scale
    )
    t2 = time.perf_counter()
    advice = advise(session, model, coverage, ensemble)
    t3 = time.perf_counter()
    assert advice.interval is not None
    return {"read + extract": t1 - t0, "load": t2 - t1, "advise": t3 - t2, "total": t3 - t0}


def wall(args: list[str]) -> float:
    times = []
    for _ in range(RUNS):
        t0 = time.perf_counter()
        subprocess.run(args, check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    in_process()  # warm the file cache
    rows = [in_process() for _ in range(RUNS)]
    med = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
    print("in-process, median of 5: " + " | ".join(f"{k} {v:.3f} s" for k, v in med.items()))
    command = Path(sys.executable).parent / "elsa-hitl"
    t_cmd = wall([str(command), "recommend", str(data_dir() / "raw" / "VP01"), "--no-log"])
    t_imp = wall([sys.executable, "-c", "import elsa_hitl.cli"])
    t_py = wall([sys.executable, "-c", "pass"])
    print(
        f"command (new process), median of 5: {t_cmd:.2f} s (target < 1 s); of which Python "
        f"start {t_py:.2f} s and imports {t_imp - t_py:.2f} s; the answer in-process "
        f"{med['total']:.2f} s ({med['total'] / t_cmd:.0%} of the command)"
    )


if __name__ == "__main__":
    main()
