"""Speed of the README's ``mrsuspension freq`` work: the long-record method against whole cycles.

    python benchmarks/bench_freq.py [REPEATS]

The README command is ``mrsuspension freq --controller
passive,skyhook,clipped_lqr,pred_lqr --delay-ms 0,28 --json --plot freq.png``.
Its work, timed here in one process for both methods, alternating, after one
warm-up (kernel load from the compile cache, matplotlib import):

* ``long record``: the earlier method, 40 frequencies snapped to multiples of
  1/20 Hz, 5 s from rest and one shared 20 s window
  (``frequency_benchmark(..., window=20, settle=5, start="rest")``);
* ``whole cycles``: the default, 40 log-spaced frequencies, each started at
  the linear periodic state and measured over its own whole cycles.

Each timing is the benchmark, the JSON document and the figure (the CLI's
start-up, about 0.4 s, is not included). Printed: wall and process CPU time
per run (the machine may be shared: the load average is printed), plant steps,
the ratio of the medians, and both methods' comfort and road-holding indices.
"""
from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

NAMES = ["passive", "skyhook", "clipped_lqr", "pred_lqr"]
DELAYS = [0.0, 0.028]
METHODS = {"long record": dict(window=20.0, settle=5.0, start="rest"), "whole cycles": {}}


def _work(kw: dict, out: Path):
    from mrsuspension._jsonutil import dumps
    from mrsuspension.optimal.freq import frequency_benchmark
    from mrsuspension.report.optimal import frequency_figure
    res = frequency_benchmark(NAMES, DELAYS, **kw)
    dumps(res.to_dict())
    frequency_figure(res, out)
    return res


def main() -> None:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 2
    out = Path(tempfile.mkdtemp()) / "freq.png"
    from mrsuspension.optimal.freq import frequency_benchmark
    from mrsuspension.report.optimal import frequency_figure
    frequency_figure(frequency_benchmark(NAMES[:1], [0.0], frequencies=[1.0, 2.0], settle=0.5, window=1.0),
                     out)  # warm-up: kernel load, matplotlib import
    wall = {m: [] for m in METHODS}
    last = {}
    for r in range(repeats):
        for m, kw in METHODS.items():
            t, c = time.perf_counter(), time.process_time()
            last[m] = _work(kw, out)
            w, cpu = time.perf_counter() - t, time.process_time() - c
            wall[m].append(w)
            steps = last[m].settings["plant_steps"]
            print(f"run {r + 1} {m:>12}: wall {w:.2f} s, process CPU {cpu:.2f} s, {steps:.3g} plant steps, "
                  f"load {os.getloadavg()[0]:.1f}", flush=True)
    old, new = (statistics.median(wall[m]) for m in METHODS)
    print(f"median wall: long record {old:.2f} s, whole cycles {new:.2f} s, ratio {old / new:.2f}")
    a, b = (last[m] for m in METHODS)
    print("indices (long record -> whole cycles):")
    for i, c in enumerate(NAMES):
        for j, d in enumerate(DELAYS):
            print(f"  {c:>12} {1000 * d:4.0f} ms: comfort {a.comfort_index[i, j]:+.4f} -> "
                  f"{b.comfort_index[i, j]:+.4f} ({b.comfort_index[i, j] - a.comfort_index[i, j]:+.4f}), "
                  f"road holding {a.road_holding_index[i, j]:+.4f} -> {b.road_holding_index[i, j]:+.4f} "
                  f"({b.road_holding_index[i, j] - a.road_holding_index[i, j]:+.4f})")


if __name__ == "__main__":
    main()
