"""Sweep throughput: the example study in process against a warm dask LocalCluster.

    python benchmarks/bench_sweep.py [numba|numpy]

Prints scenarios per second of the in-process run (the baseline) and the dask
path's time as a ratio to it, measured in the same process, min of 3 runs.
"""
from __future__ import annotations

import os
import sys
import tempfile
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    from distributed import LocalCluster

    from mrsuspension.sweep import parse_study, run_sweep

    engine = sys.argv[1] if len(sys.argv) > 1 else "numba"
    data = tomllib.loads((ROOT / "examples" / "study_robustness.toml").read_text())
    data["study"]["engine"] = engine
    study = parse_study(data)
    tmp = Path(tempfile.mkdtemp())
    count = [0]

    def run(**kw):
        count[0] += 1
        return run_sweep(study, tmp / str(count[0]), progress=None, **kw)

    run(workers=1)  # warm-up: imports and the numba cache
    local = min(run(workers=1).elapsed_s for _ in range(3))
    t0 = time.perf_counter()
    with LocalCluster(n_workers=1, processes=True, threads_per_worker=1, dashboard_address=None) as c:
        start = time.perf_counter() - t0
        run(scheduler=c.scheduler_address)  # warm the worker
        dask = min(run(scheduler=c.scheduler_address).elapsed_s for _ in range(3))
    n = study.n_scenarios
    print(f"engine {engine}, {n} scenarios, load {os.getloadavg()[0]:.1f}")
    print(f"in process (baseline):   {local:7.3f} s  {n / local:8.1f} scenarios/s  ratio 1.00")
    print(f"dask, 1 warm worker:     {dask:7.3f} s  {n / dask:8.1f} scenarios/s  ratio {dask / local:.2f}")
    print(f"LocalCluster start-up:   {start:7.3f} s")


if __name__ == "__main__":
    main()
