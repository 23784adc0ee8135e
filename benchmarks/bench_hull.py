"""Benchmark: the coverage warning's hull test (`Coverage.inside_hull`) against the linear
program it replaced (feasibility over every training state as one column, scipy's HiGHS).
Run after `dvc repro` (reads data/transitions: the default participant's 52-block data set,
about 3,000 cycle states).

Prints, measured side by side in one run, milliseconds per query of both on the queries the
calibration stage asks (`evaluation.calibration.hull_queries`: convex mixtures, points next
to a vertex, points 1-25 % beyond a supporting hyperplane; and each block's mean state against
the hull of the other blocks' states), and how many answers agree.
Usage: python benchmarks/bench_hull.py [n_synthetic]
"""

from __future__ import annotations

import sys
import time

import numpy as np
from scipy.optimize import linprog

from elsa_hitl.clinic import Coverage
from elsa_hitl.evaluation.calibration import CalibrationSettings, hull_queries
from elsa_hitl.learn.transitions import load_transition_set
from elsa_hitl.paths import data_dir


def feasible(states: np.ndarray, query: np.ndarray) -> bool:
    """The replaced test: lambda >= 0, sum lambda = 1, states^T lambda = query, all columns."""
    n = states.shape[0]
    a_eq = np.vstack([states.T, np.ones((1, n))])
    res = linprog(
        np.zeros(n), A_eq=a_eq, b_eq=np.append(query, 1.0), bounds=(0, None), method="highs"
    )
    return bool(res.status == 0)


def coverage(states: np.ndarray) -> Coverage:
    return Coverage(states, np.zeros((1, 3)), states[:1], np.zeros((4, 6)), np.ones(3))


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 60
    data = load_transition_set(data_dir() / "transitions")
    states = np.vstack(data.states)
    settings = CalibrationSettings(n_inside=n, n_outside=n)
    x, _, _ = hull_queries(states, np.random.default_rng(1), settings)
    sizes = np.cumsum([0] + [len(s) for s in data.states])
    held = [
        (np.delete(states, np.s_[sizes[b] : sizes[b + 1]], axis=0), s.mean(axis=0))
        for b, s in enumerate(data.states)
    ]
    # as the calibration asks them: one coverage for the synthetic queries, a new one (the
    # other blocks' states) per held-out block
    groups = {"synthetic": [(states, q) for q in x], "held-out block means": held}
    shared = coverage(states)
    print(f"{states.shape[0]} training states, {len(x)} synthetic queries, {len(held)} held out")
    for name, queries in groups.items():
        t0 = time.perf_counter()
        old = [feasible(s, q) for s, q in queries]
        t1 = time.perf_counter()
        new = [(shared if s is states else coverage(s)).inside_hull(q) for s, q in queries]
        t2 = time.perf_counter()
        agree = sum(a == b for a, b in zip(old, new, strict=True))
        print(
            f"{name:<22} {len(queries):4d} queries ({sum(old)} inside): feasibility LP "
            f"{1e3 * (t1 - t0) / len(queries):6.2f} ms, hull test "
            f"{1e3 * (t2 - t1) / len(queries):6.2f} ms a query ({(t1 - t0) / (t2 - t1):.1f}x); "
            f"answers agree {agree} of {len(queries)}"
        )


if __name__ == "__main__":
    main()
