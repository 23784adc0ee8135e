"""Benchmark: what a DVC stage costs besides its own work, in the two places this project
changed, each side by side with the way before.

1. dvc.lock. After every stage DVC parses the whole dvc.lock with ruamel's round-trip parser
   (pure Python: it keeps comments and layout) and dumps it again. Timed with DVC's own
   functions (`dvc.utils.serialize` parse_yaml_for_update + dumps_yaml) on the current
   dvc.lock (run `dvc repro` first: it must hold every stage), where each stage's code is one
   fingerprint (`elsa_hitl.codedeps`), and on the same lock with each `data/code/<nb>.md5`
   dependency replaced by the files it lists (path, md5, size): the lock of the per-file
   layout before. Printed: lines, seconds a rewrite, x stages = seconds a full `dvc repro`.
2. The Jupyter kernel's shutdown after a LocalCluster (what papermill waits for at the end of
   every stage that runs one): a kernel runs `open_client("", 2)` once, then is shut down as
   papermill does; with `study._stop_resource_tracker` as it is and disabled (the way
   before), alternating, median of --kernels runs each. Workers are spawned here (with forked
   workers, `study.worker_start()` on Linux, no tracker is started at all).
3. A LocalCluster's start, first tasks and close inside a stage's kernel (after the imports
   of the closed-loop notebook): two workers, each walking one block of a cohort member (the
   simulator and the feature extraction are loaded), with the workers spawned (the way
   before) and forked (`study.worker_start()`, now), alternating, median of --kernels runs
   each; the walked blocks must be the same.
Usage: python benchmarks/bench_stage_overhead.py [--repeats 5] [--kernels 3]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import yaml
from dvc.utils.serialize._yaml import dumps_yaml, parse_yaml_for_update

ROOT = Path(__file__).resolve().parents[1]


def per_file_lock(lock: dict) -> dict:
    """The lock with every code fingerprint dependency expanded into the files it lists."""
    for stage in lock["stages"].values():
        deps = []
        for dep in stage.get("deps", []):
            if not dep["path"].startswith("data/code/"):
                deps.append(dep)
                continue
            for line in (ROOT / dep["path"]).read_text().splitlines():
                md5, path = line.split("  ", 1)
                size = (ROOT / path).stat().st_size
                deps.append({"path": path, "hash": "md5", "md5": md5, "size": size})
        stage["deps"] = deps
    lock["stages"].pop("code", None)  # the per-file layout has no fingerprint stage
    return lock


def rewrite_seconds(text: str, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        dumps_yaml(parse_yaml_for_update(text, "dvc.lock"))
        best = min(best, time.perf_counter() - t)
    return best


KERNEL_CODE = """
import os
import elsa_hitl.evaluation.study as study
os.environ["ELSA_HITL_WORKER_START"] = "spawn"
if {disable}:
    study._stop_resource_tracker = lambda: None
with study.open_client("", 2) as client:
    client.run(lambda: 1)
"""


def kernel_shutdown_seconds(disable_fix: bool) -> float:
    """Seconds papermill's kernel takes to shut down after running a LocalCluster."""
    from jupyter_client.manager import start_new_kernel

    km, kc = start_new_kernel(kernel_name="python3")
    try:
        reply = kc.execute_interactive(KERNEL_CODE.format(disable=disable_fix), timeout=120)
        if reply["content"]["status"] != "ok":
            raise RuntimeError(f"kernel cell failed: {reply['content']}")
    finally:
        t = time.perf_counter()
        km.shutdown_kernel(now=False)  # nbclient's graceful shutdown
        seconds = time.perf_counter() - t
        kc.stop_channels()
    return seconds


CLUSTER_CODE = """
import os
import time
import numpy as np
import elsa_hitl.evaluation.study as study
from elsa_hitl.stages.closed_loop import run_closed_loop  # the closed-loop notebook's imports

def first_task(i):
    from elsa_hitl.evaluation.environment import walk
    from elsa_hitl.sim.cohort import make_cohort
    block = walk(make_cohort(2)[i], [0.25, 7.0, 35.0], np.random.default_rng(i))
    return float(block.measured_reward())

os.environ["ELSA_HITL_WORKER_START"] = "{method}"
t = time.perf_counter()
with study.open_client("", 2) as client:
    up = time.perf_counter() - t
    rewards = client.gather([client.submit(first_task, i, pure=False) for i in range(2)])
    ran = time.perf_counter() - t - up
total = time.perf_counter() - t
print(repr((up, ran, total, rewards)))
"""


def cluster_seconds(method: str) -> tuple[float, float, float, list[float]]:
    """(start, first tasks, whole `with`) seconds and the walked rewards, in a fresh kernel."""
    import ast

    from jupyter_client.manager import start_new_kernel

    km, kc = start_new_kernel(kernel_name="python3")
    out: list[str] = []
    try:
        reply = kc.execute_interactive(
            CLUSTER_CODE.format(method=method),
            timeout=300,
            output_hook=lambda msg: out.append(msg["content"].get("text", "")),
        )
        if reply["content"]["status"] != "ok":
            raise RuntimeError(f"kernel cell failed: {reply['content']}")
    finally:
        km.shutdown_kernel(now=False)
        kc.stop_channels()
    up, ran, total, rewards = ast.literal_eval("".join(out).strip().splitlines()[-1])
    return up, ran, total, rewards


def start_methods(runs: int) -> None:
    out: dict[str, list[tuple[float, float, float, list[float]]]] = {"spawn": [], "fork": []}
    for _ in range(runs):
        for method in out:
            out[method].append(cluster_seconds(method))
    rewards = {m: [r[3] for r in rows] for m, rows in out.items()}
    if len({repr(r) for rs in rewards.values() for r in rs}) != 1:
        raise SystemExit(f"forked and spawned workers walked different blocks: {rewards}")
    med = {}
    for method, rows in out.items():
        up, ran, total = (statistics.median(r[i] for r in rows) for i in range(3))
        med[method] = total
        label = "spawned (before)" if method == "spawn" else "forked (now)"
        print(
            f"LocalCluster in a kernel, workers {label:16s} start {up:5.2f} s, first tasks "
            f"{ran:5.2f} s, start to closed {total:5.2f} s (median of {runs})"
        )
    stages = cluster_stages()
    saved = med["spawn"] - med["fork"]
    print(
        f"saved {saved:.2f} s a stage that runs a LocalCluster; {len(stages)} such stages: "
        f"{saved * len(stages):.0f} s a full dvc repro (same walked blocks)"
    )


def lockfile(repeats: int) -> None:
    current = (ROOT / "dvc.lock").read_text()
    lock = yaml.safe_load(current)
    if "code" not in lock.get("stages", {}):
        raise SystemExit("dvc.lock has no `code` stage: run `dvc repro` first")
    before = yaml.safe_dump(per_file_lock(yaml.safe_load(current)), sort_keys=False)
    n_stages = len(lock["stages"])
    timings: dict[str, list[float]] = {"per-file deps (before)": [], "fingerprints (now)": []}
    for _ in range(2):  # alternate, so drift on a shared machine hits both
        timings["per-file deps (before)"].append(rewrite_seconds(before, repeats))
        timings["fingerprints (now)"].append(rewrite_seconds(current, repeats))
    texts = {"per-file deps (before)": before, "fingerprints (now)": current}
    best = {k: min(v) for k, v in timings.items()}
    for name, seconds in best.items():
        lines = len(texts[name].splitlines())
        print(
            f"{name:24s} {lines:6d} lines  {seconds:6.3f} s a rewrite  "
            f"x {n_stages} stages = {seconds * n_stages:5.1f} s a full dvc repro"
        )
    old, new = best["per-file deps (before)"], best["fingerprints (now)"]
    print(f"ratio {old / new:.1f}x; saved {(old - new) * n_stages:.0f} s a full dvc repro")


def cluster_stages() -> list[str]:
    """The DAG stages (dvc.lock) whose code opens a LocalCluster: their code fingerprint lists
    a stage module that calls `open_client`."""
    modules = {
        path.relative_to(ROOT).as_posix()
        for path in (ROOT / "src" / "elsa_hitl" / "stages").glob("*.py")
        if "open_client(" in path.read_text()
    }
    out = []
    for name, stage in yaml.safe_load((ROOT / "dvc.lock").read_text())["stages"].items():
        for dep in stage.get("deps", []):
            if dep["path"].startswith("data/code/"):
                listed = {
                    line.split("  ", 1)[1] for line in (ROOT / dep["path"]).read_text().splitlines()
                }
                if listed & modules:
                    out.append(name)
    return out


def kernels(runs: int) -> None:
    before, now = "tracker left running (before)", "tracker stopped (now)"
    out: dict[str, list[float]] = {before: [], now: []}
    for _ in range(runs):
        out[before].append(kernel_shutdown_seconds(True))
        out[now].append(kernel_shutdown_seconds(False))
    med = {k: statistics.median(v) for k, v in out.items()}
    for name, seconds in med.items():
        print(
            f"kernel shutdown after a LocalCluster, {name:30s} {seconds:5.2f} s (median of {runs})"
        )
    stages = cluster_stages()
    saved = med[before] - med[now]
    print(
        f"saved {saved:.2f} s a stage that runs a LocalCluster; {len(stages)} such stages: "
        f"{saved * len(stages):.0f} s a full dvc repro"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--kernels", type=int, default=3)
    args = ap.parse_args()
    lockfile(args.repeats)
    kernels(args.kernels)
    start_methods(args.kernels)


if __name__ == "__main__":
    main()
