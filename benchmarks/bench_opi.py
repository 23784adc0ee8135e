"""Benchmark of the OPI core on the default data (run after `dvc repro`, reads data/transitions).

Prints, side by side in one run:
1. one policy-evaluation step fitted both ways, materialised residual rows in cvxpy vs the
   exact Gram form: both times, their ratio (target >= 500x) and the relative difference of
   the two S (target < 1e-6);
2. the full training time of the thesis-faithful baseline and of the default configuration
   (learn.config.DEFAULT_OPI, the post-decision Q; target < 2 s each), side by side, and the
   baseline's loop on two BLAS threads against train's one (ratio, and whether S is equal);
3. 100x the default data (blocks replicated with jitter, about 5,300 blocks): training time
   and peak memory (target < 60 s, < 2 GB);
4. the greedy step (`greedy_actions`) and both trainings at GREEDY_BASELINE's src (the NumPy
   face enumeration) and at this tree's (the compiled kernel), each in its own process, twice
   alternating, best of the runs: times, their ratios, and the largest difference of the
   greedy actions.
Usage: python benchmarks/bench_opi.py [--skip-materialised]
"""

from __future__ import annotations

import resource
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import cvxpy as cp
import numpy as np
from threadpoolctl import threadpool_limits

from elsa_hitl.learn.config import DEFAULT_OPI, OPIConfig
from elsa_hitl.learn.opi import (
    SOLVER_OPTIONS,
    cost_model,
    fit_normalisers,
    gram,
    mu_layout,
    residual_rows,
    solve_evaluation,
    train,
)
from elsa_hitl.learn.opi.evaluation import fresh_evaluation_problems
from elsa_hitl.learn.opi.loop import policy_iteration
from elsa_hitl.learn.transitions import TransitionSet, load_transition_set
from elsa_hitl.paths import data_dir

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_environment import run_at

GREEDY_BASELINE = "14162d0"
"""The last commit whose greedy step was NumPy's stacked products over all 27 faces."""
GREEDY_SIZES = (1, 52 * 55, 200 * 55)
"""States per greedy call: one recommendation, a 52-block and a 200-block training set."""
_GREEDY_SCRIPT = """
import time
from pathlib import Path
import numpy as np
from elsa_hitl.learn.config import DEFAULT_OPI, OPIConfig
from elsa_hitl.learn.opi import greedy_actions, train
from elsa_hitl.learn.transitions import load_transition_set
out = []
rng = np.random.default_rng(0)
S = rng.normal(size=(10, 10))
S = S @ S.T + 0.1 * np.eye(10)
for m in {sizes}:
    s = rng.normal(size=(m, 6)) * 3
    lo, hi = -rng.uniform(0.1, 2, (m, 3)), rng.uniform(0.1, 2, (m, 3))
    greedy_actions(S, s, lo, hi, OPIConfig())
    n = max(5, 20000 // m)
    t0 = time.perf_counter()
    for _ in range(n):
        a = greedy_actions(S, s, lo, hi, OPIConfig())
    out.append((time.perf_counter() - t0) / n)
    np.save("{tmp}/greedy_%d.npy" % m, a)
data = load_transition_set(Path("{transitions}"))
for config in (OPIConfig(), DEFAULT_OPI):
    train(data, config)
    t0 = time.perf_counter()
    train(data, config)
    out.append(time.perf_counter() - t0)
print(*out)
"""


def materialised_step(
    data: TransitionSet, config: OPIConfig
) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    norm = fit_normalisers(data, config)
    costs = cost_model(data, norm, config)
    actions = [np.zeros((len(s), 3)) for s in data.states]
    t0 = time.perf_counter()
    R, o = residual_rows(data, norm, costs, actions, config)
    n = config.n_mu
    S = cp.Variable((n, n), symmetric=True)
    r, c = np.triu_indices(n)
    theta = cp.hstack([S[i, j] for i, j in zip(r, c, strict=True)])
    _, _, aa = mu_layout(config)
    k = np.arange(n)[aa]
    Saa = S[k[0] : k[-1] + 1, k[0] : k[-1] + 1]
    prob = cp.Problem(
        cp.Minimize(cp.sum_squares(R @ theta + o)), [Saa - config.sdp_eps * np.eye(3) >> 0]
    )
    prob.solve(solver="CLARABEL", **SOLVER_OPTIONS["CLARABEL"])  # same accuracy as the Gram fit
    assert prob.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE), prob.status
    elapsed = time.perf_counter() - t0
    S_value = np.asarray(S.value)
    return S_value, elapsed, R, o


def gram_step(data: TransitionSet, config: OPIConfig) -> tuple[np.ndarray, float]:
    norm = fit_normalisers(data, config)
    costs = cost_model(data, norm, config)
    actions = [np.zeros((len(s), 3)) for s in data.states]
    t0 = time.perf_counter()
    g = gram(data, norm, costs, actions, config)
    S, _ = solve_evaluation(g.G, g.lin, g.n_pairs, config)
    return S, time.perf_counter() - t0


def replicate(data: TransitionSet, factor: int, rng: np.random.Generator) -> TransitionSet:
    states, params, cz, az = [], [], [], []
    for _ in range(factor):
        for b, s in enumerate(data.states):
            states.append(s * (1 + 0.02 * rng.standard_normal(s.shape)))
            params.append(data.params[b])
            cz.append(data.comfort_z[b])
            az.append(data.assistance_z[b])
    nb = len(data.states)
    pairs = np.vstack([data.pairs + r * nb for r in range(factor)])
    return TransitionSet(
        states,
        np.array(params),
        np.array(cz),
        np.array(az),
        pairs,
        np.repeat(data.participant, factor),
        np.tile(data.block, factor),
    )


# both fits of the comparison run at a tighter accuracy than the library default (1e-10), so
# that the difference measured is the formulation's, not the solver tolerance's
TIGHT = {"tol_gap_abs": 1e-13, "tol_gap_rel": 1e-13, "tol_feas": 1e-13, "max_iter": 500}


def main() -> None:
    data = load_transition_set(data_dir() / "transitions")
    config = OPIConfig()
    print(f"default data: {len(data.pairs)} real transitions, {data.n_pseudo:,} pseudo-transitions")
    default_options = dict(SOLVER_OPTIONS["CLARABEL"])
    SOLVER_OPTIONS["CLARABEL"] = TIGHT
    S_g, t_g = gram_step(data, config)
    if "--skip-materialised" not in sys.argv:
        S_m, t_m, R, o = materialised_step(data, config)
        rel = np.linalg.norm(S_g - S_m) / np.linalg.norm(S_m)
        r, c = np.triu_indices(S_g.shape[0])
        f_g, f_m = (float(np.sum((R @ S[r, c] + o) ** 2)) for S in (S_g, S_m))
        print(
            f"evaluation step: materialised {t_m:8.3f} s | Gram {t_g:8.4f} s | "
            f"ratio {t_m / t_g:7.0f}x (target >= 500x)"
        )
        print(
            f"relative difference of the two S: {rel:.2e} (target < 1e-6); "
            f"of their objectives: {abs(f_g - f_m) / f_m:.1e}"
        )
    SOLVER_OPTIONS["CLARABEL"] = default_options  # training below runs at the library default
    t0 = time.perf_counter()
    model = train(data, config)
    n_it, rule = len(model.history.delta), model.history.stop_rule
    t_train = time.perf_counter() - t0
    print(f"baseline training: {t_train:.2f} s for {n_it} iterations (target < 2 s), stop: {rule}")
    # the same loop with BLAS on two threads (train pins it to one; the matrices are small)
    norm = fit_normalisers(data, config)
    fresh_evaluation_problems()
    t0 = time.perf_counter()
    with threadpool_limits(limits=2, user_api="blas"):
        threaded = policy_iteration(data, norm, cost_model(data, norm, config), config)
    t_threaded = time.perf_counter() - t0
    same = np.array_equal(threaded.S[threaded.best], model.S)
    print(
        f"the same loop on two BLAS threads: {t_threaded:.2f} s; ratio threaded / one thread "
        f"{t_threaded / t_train:.1f}x; S identical bit for bit: {same}"
    )
    t0 = time.perf_counter()
    default = train(data, DEFAULT_OPI)
    t_default = time.perf_counter() - t0
    print(
        f"default training (post-decision Q): {t_default:.2f} s for "
        f"{len(default.history.delta)} iterations (target < 2 s), stop: "
        f"{default.history.stop_rule}; ratio baseline / default {t_train / t_default:.1f}x"
    )
    big = replicate(data, 100, np.random.default_rng(0))
    t0 = time.perf_counter()
    m_big = train(big, config)
    elapsed = time.perf_counter() - t0
    # peak memory in a second, traced run (tracing slows numpy down, so it is not timed)
    tracemalloc.start()
    train(big, config.replace(n_iterations=3))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        f"100x data: {len(big.states):,} blocks, {big.n_pseudo:,} pseudo-transitions: "
        f"{elapsed:.1f} s for {len(m_big.history.delta)} iterations (target < 60 s); "
        f"peak traced memory {peak / 2**20:.0f} MiB, "
        f"process max RSS {rss:.0f} MiB (target < 2 GB)"
    )

    greedy_side_by_side()


def greedy_side_by_side() -> None:
    """Part 4 of the module docstring."""
    names = [f"greedy, {m:,} states" for m in GREEDY_SIZES] + [
        "baseline training",
        "default training",
    ]
    best: dict[str | None, list[float]] = {}
    actions: dict[str | None, list[np.ndarray]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(2):
            for commit in (GREEDY_BASELINE, None):
                here = Path(tmp) / str(commit)
                here.mkdir(exist_ok=True)
                script = _GREEDY_SCRIPT.format(
                    sizes=GREEDY_SIZES, tmp=here, transitions=data_dir() / "transitions"
                )
                found = run_at(commit, script)
                if found is None:
                    print("greedy step side by side: needs git and the baseline commit")
                    return
                seen = best.get(commit, found)
                best[commit] = [min(a, b) for a, b in zip(seen, found, strict=True)]
                actions[commit] = [np.load(here / f"greedy_{m}.npy") for m in GREEDY_SIZES]
    print(f"greedy step and training, {GREEDY_BASELINE} (NumPy) vs this tree (compiled):")
    for i, name in enumerate(names):
        old, new = best[GREEDY_BASELINE][i], best[None][i]
        print(f"  {name:28s} {old * 1e3:9.3f} ms -> {new * 1e3:9.3f} ms  ({old / new:5.1f}x)")
    diff = max(
        float(np.max(np.abs(a - b)))
        for a, b in zip(actions[GREEDY_BASELINE], actions[None], strict=True)
    )
    print(f"  largest difference of the greedy actions: {diff:.1e} (normalised units)")


if __name__ == "__main__":
    main()
