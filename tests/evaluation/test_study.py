"""The study runner: results do not depend on the number of Dask workers."""

from __future__ import annotations

import dataclasses

import pandas as pd
import pytest
import yaml

from elsa_hitl.evaluation.strategies import StrategySettings
from elsa_hitl.evaluation.strategies.opi import OPIStrategySettings
from elsa_hitl.evaluation.study import (
    WORKER_CONFIG,
    WORKER_MALLOC,
    WORKER_START,
    ClosedLoopSettings,
    open_client,
    run_dataset_size,
    run_study,
    settings_from_params,
    worker_malloc,
    worker_start,
)
from tests.conftest import ROOT
from tests.evaluation.fakes import FakeWorld

SECTION = yaml.safe_load((ROOT / "params.yaml").read_text())["closed_loop"]

TINY = ClosedLoopSettings(
    participants=2,
    seeds=2,
    budget=10,
    strategies=StrategySettings(
        thesis_opi=OPIStrategySettings(6, 0), iterated_opi=OPIStrategySettings(4, 3)
    ),
    dataset_sizes=(5, 8),
    dataset_deployed=2,
)
NAMES = ["thesis_opi", "iterated_opi", "gp_bo", "cma_es", "random_search", "oracle"]


def _study(workers: int) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    # tasks grouped differently too: one episode per task with 2 workers, all in one without
    settings = dataclasses.replace(TINY, workers=workers, chunk=1 if workers == 2 else 10)
    with open_client("", workers, processes=False) as client:
        episodes, traces = run_study(FakeWorld(), NAMES, settings, client)
        sizes = run_dataset_size(FakeWorld(), settings, client)
    return episodes, traces, sizes


def test_same_numbers_with_one_and_two_workers_and_without_dask() -> None:
    one, two, none = _study(1), _study(2), _study(0)
    for a, b, c in zip(one, two, none, strict=True):
        pd.testing.assert_frame_equal(a, b)
        pd.testing.assert_frame_equal(a, c)
    episodes, _traces, sizes = one
    assert len(episodes) == 2 * 2 * len(NAMES)
    assert list(episodes[["member", "seed"]].drop_duplicates().itertuples(index=False)) == [
        (0, 0),
        (0, 1),
        (1, 0),
        (1, 1),
    ]
    assert len(sizes) == 2 * 2


def test_settings_refuse_an_exploration_that_fills_the_budget() -> None:
    with pytest.raises(ValueError, match="thesis_opi_exploration"):
        settings_from_params(**{**SECTION, "budget": 20, "thesis_opi_exploration": 25})


def test_settings_require_every_field_of_the_section() -> None:
    partial = {k: v for k, v in SECTION.items() if k != "budget"}
    with pytest.raises(TypeError, match="budget"):
        settings_from_params(**partial)


def test_settings_from_params_mirror_the_section() -> None:
    s = settings_from_params(
        **{**SECTION, "participants": 3, "dataset_sizes": "10,20", "thesis_opi_exploration": 12},
        opi={"gamma": 0.8},
    )
    assert s.participants == 3 and s.dataset_sizes == (10, 20)
    assert s.strategies.thesis_opi.exploration == 12
    assert s.strategies.thesis_opi.config.gamma == 0.8
    assert s.strategies.iterated_opi.config.gamma == 0.8


def test_thesis_opi_is_the_thesis_baseline_unchanged() -> None:
    from elsa_hitl.learn.config import OPIConfig

    s = settings_from_params(**SECTION)
    assert s.strategies.thesis_opi.config == OPIConfig()
    assert s.strategies.thesis_opi.every == 0  # trained once, after the protocol blocks
    assert s.strategies.iterated_opi.config == OPIConfig()


def _faults_of_temporaries() -> int:
    """Minor page faults of five 16 MB NumPy temporaries after a first one (a walked block
    makes such temporaries by the dozen)."""
    import resource

    import numpy as np

    def once() -> float:
        return float(np.ones(2_000_000).sum())

    once()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(5):
        once()
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)


def _forked() -> bool:
    """Whether this worker holds the mark its parent set in memory (`_mark_memory`): a forked
    worker starts with a copy of the parent's memory, a spawned one imports afresh."""
    import sys

    return hasattr(sys, "_elsa_hitl_parent_mark")


@pytest.fixture(autouse=True)
def _mark_memory(monkeypatch: pytest.MonkeyPatch) -> None:
    """Mark this process (a forked worker inherits the mark) and run with the default start
    method whatever the caller's environment says."""
    import sys

    monkeypatch.setattr(sys, "_elsa_hitl_parent_mark", True, raising=False)
    monkeypatch.delenv("ELSA_HITL_WORKER_START", raising=False)


def test_local_cluster_workers_reuse_freed_memory() -> None:
    """In a worker, large temporaries come from memory it freed before: no page faults after
    the first (Dask's nanny default, a 64 KiB trim threshold, fixed the mmap threshold at
    128 KiB, and each 16 MB temporary then faulted in ~3,900 pages). Forked on Linux, the
    worker got `WORKER_MALLOC` from mallopt (every parameter set)."""
    with open_client("", 1) as client:
        faults = list(client.run(_faults_of_temporaries).values())
        forked = list(client.run(_forked).values())
        if worker_start() == "fork":
            assert list(client.run(worker_malloc).values()) == [{key: 1 for key in WORKER_MALLOC}]
    assert forked == [worker_start() == "fork"]
    assert faults[0] < 500, faults


def test_workers_fork_on_linux_and_spawn_elsewhere() -> None:
    import sys

    assert WORKER_START == ("fork" if sys.platform == "linux" else "spawn")
    assert worker_start() == WORKER_START


def test_the_environment_chooses_another_start_method(monkeypatch: pytest.MonkeyPatch) -> None:
    """ELSA_HITL_WORKER_START=spawn starts the workers as Dask does by default (the switch
    should forking ever hang); a name that is not a start method is refused by name."""
    monkeypatch.setenv("ELSA_HITL_WORKER_START", "spawn")
    assert worker_start() == "spawn"
    with open_client("", 1) as client:
        assert list(client.run(_forked).values()) == [False]
    monkeypatch.setenv("ELSA_HITL_WORKER_START", "threads")
    with pytest.raises(ValueError, match="ELSA_HITL_WORKER_START='threads': not a start method"):
        worker_start()
    with pytest.raises(ValueError, match="ELSA_HITL_WORKER_START"), open_client("", 1):
        pass


def test_forked_and_spawned_workers_give_the_same_numbers(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Tasks rebuild everything they use, so what a forked worker inherits cannot change a
    number: the same study on a spawned and a forked LocalCluster."""
    settings = dataclasses.replace(TINY, workers=1, chunk=10)
    runs = []
    for method in ("spawn", "fork"):
        monkeypatch.setenv("ELSA_HITL_WORKER_START", method)
        with open_client("", 1) as client:
            assert list(client.run(_forked).values()) == [method == "fork"]
            runs.append(run_study(FakeWorld(), ["thesis_opi", "gp_bo"], settings, client))
    for a, b in zip(*runs, strict=True):
        pd.testing.assert_frame_equal(a, b)


def _worker_config() -> dict[str, object]:
    import dask

    return {key: dask.config.get(key) for key in WORKER_CONFIG}


def test_local_cluster_workers_run_without_the_profiler() -> None:
    """The workers' Dask configuration has the statistical profiler off (Dask's default is
    on, so this fails without `WORKER_CONFIG`), and this process's configuration is left as
    it was."""
    import dask

    before = {key: dask.config.get(key) for key in WORKER_CONFIG}
    with open_client("", 1) as client:
        seen = client.run(_worker_config)
    assert list(seen.values()) == [dict(WORKER_CONFIG)]
    assert before == {"distributed.worker.profile.enabled": True}
    assert {key: dask.config.get(key) for key in WORKER_CONFIG} == before


TRACKER_SCRIPT = """
import os, psutil, sys
from multiprocessing import resource_tracker
from elsa_hitl.evaluation.study import _resource_tracker_running, open_client
os.environ["ELSA_HITL_WORKER_START"] = sys.argv[1]

def children():
    return [p.cmdline()[:3] for p in psutil.Process(os.getpid()).children(recursive=True)]

if __name__ == "__main__":
    assert not _resource_tracker_running()
    with open_client("", 1) as client:
        client.run(os.getpid)
        # spawning the worker started it; a forked worker needs none
        assert _resource_tracker_running() == (sys.argv[1] == "spawn")
    assert not _resource_tracker_running() and children() == [], children()
    try:  # an error inside the `with`: the same, and the error comes through
        with open_client("", 1) as client:
            raise KeyError("inside")
    except KeyError as err:
        assert err.args == ("inside",)
    assert not _resource_tracker_running() and children() == [], children()
    resource_tracker.ensure_running()  # someone else's: left as it is
    pid = resource_tracker._resource_tracker._pid
    with open_client("", 1) as client:
        client.run(os.getpid)
    assert _resource_tracker_running() and resource_tracker._resource_tracker._pid == pid
    print("ok")
"""


@pytest.mark.parametrize("method", ["spawn", "fork"])
def test_local_cluster_leaves_no_child_process_behind(tmp_path, method: str) -> None:
    """A LocalCluster whose nannies spawn the workers starts multiprocessing's resource
    tracker as a child of this process (forked workers need none); it ignores SIGTERM, so a
    Jupyter kernel (a stage's notebook) waited for it at shutdown until jupyter_client
    terminated the kernel. Under either start method, closed, the
    cluster leaves no child process (in a fresh interpreter: the tracker is per process), also
    after an error inside it, the tracker had nothing left to clean up, and a tracker that was
    running before it is left running."""
    import subprocess
    import sys

    script = tmp_path / "tracker.py"
    script.write_text(TRACKER_SCRIPT)
    proc = subprocess.run(
        [sys.executable, str(script), method],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-3000:]
    # the stopped tracker found nothing left to clean up (it warns of "leaked" objects)
    assert "leaked" not in proc.stderr and "resource_tracker" not in proc.stderr, proc.stderr
