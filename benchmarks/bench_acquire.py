"""Benchmark: how long the default virtual participant takes to simulate and write.

Prints the simulation time (target: under 30 s on the 2-core reference machine), the time to
write the raw contract and to read it back with full validation, side by side in one run.
Usage: make bench   (or python benchmarks/bench_acquire.py [repeats])
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from elsa_hitl.rawdata import read_raw, write_raw
from elsa_hitl.sim.participant import simulate_session
from elsa_hitl.sim.recording import virtual_config, write_truth


def main(repeats: int) -> None:
    cfg = virtual_config()
    sims, writes, reads = [], [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        session = simulate_session(cfg, progress=False)
        t1 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp) / cfg.participant_id
            write_raw(folder, session.participant, session.blocks, session.telemetry)
            write_truth(folder / "truth", session)
            t2 = time.perf_counter()
            read_raw(folder)
            t3 = time.perf_counter()
        sims.append(t1 - t0)
        writes.append(t2 - t1)
        reads.append(t3 - t2)
    n_samples = sum(len(t) for t in session.telemetry)
    n_cycles = len(session.truth_cycles)
    print(
        f"default participant: {cfg.protocol.n_blocks} blocks, {n_cycles} cycles, "
        f"{n_samples:,} samples"
    )
    print(
        f"simulate       best {min(sims):6.2f} s  (target < 30 s)  runs: "
        + ", ".join(f"{s:.2f}" for s in sims)
    )
    print(f"write contract best {min(writes):6.2f} s")
    print(f"read+validate  best {min(reads):6.2f} s")
    print(f"simulate / (write + read) = {min(sims) / (min(writes) + min(reads)):.2f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 2)
