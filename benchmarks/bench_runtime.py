"""Benchmark of the controller runtime and the exported C: prints numbers, no assertion.

    python benchmarks/bench_runtime.py [--steps 20000] [--json out.json]

Measures, in one process:

1. ``Runtime.step`` (numba backend: the step compiled from its Python source)
   per call: median and 99th percentile of ``time.perf_counter_ns`` around each
   call over ``--steps`` steps of a recorded-like sensor stream, for a simple law
   (skyhook), the paper's Controller I (dd_smc), the predictor-based LQR (pred_lqr), Smith with the time-varying
   Kalman gain and the receding-horizon box-QP law (mpc, defaults); targets 50 us median and 200 us p99
   (mpc: 300 us);
2. the same with the pure-Python backend (the source run by the interpreter, 500 steps;
   50 for mpc), for scale;
3. the baseline in the same process: a compiled function of eight array
   arguments that does nothing (numba's dispatch cost), so the ratio says how
   much of a step is the call itself;
4. the exported C ``mrs_step`` compiled with ``cc -O2``: the mean over 10^6
   calls timed as one loop (``clock_gettime``), and the median and p99 of
   blocks of 100 calls, and the fastest block (a bound that other processes on
   the machine cannot inflate), and the loop's mean CPU time per call (``CLOCK_PROCESS_CPUTIME_ID``:
   time the process ran, not time it waited for a core); target 2 us (mpc: 100 us). Skipped when
   no ``cc`` is found.
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from mrsuspension.control import make_controller
from mrsuspension.export import export_c
from mrsuspension.params import Actuator
from mrsuspension.runtime import Runtime
from mrsuspension.sensing import KalmanObserver, SensorSet

CASES = (("skyhook", "steady"), ("dd_smc", "steady"), ("pred_lqr", "steady"), ("smith", "time_varying"),
         ("mpc", "steady"))
#: Steps of the pure-Python backend per case (the mpc law's QP is slow in the interpreter).
PYTHON_STEPS = {"mpc": 50}

C_BENCH = r"""
#include <stdio.h>
#include <time.h>
#include "mrs_controller.h"
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
static double cpu(void) { struct timespec t; clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
static int cmp(const void *a, const void *b) { double x = *(const double *)a, y = *(const double *)b; return (x > y) - (x < y); }
#include <stdlib.h>
int main(int argc, char **argv) {
    int n = atoi(argv[1]), i, b;
    static double meas[4096][3];
    FILE *f = fopen(argv[2], "r");
    for (i = 0; i < 4096; ++i) if (fscanf(f, "%lf %lf %lf", &meas[i][0], &meas[i][1], &meas[i][2]) != 3) return 1;
    fclose(f);
    mrs_state s; mrs_init(&s);
    volatile double sink = 0.0;
    double t0 = now(), c0 = cpu();
    for (i = 0; i < n; ++i) sink += mrs_step(&s, meas[i & 4095]);
    double loop = (now() - t0) / n, loop_cpu = (cpu() - c0) / n;
    int nb = n / 100; double *blk = malloc(sizeof(double) * nb);
    for (b = 0; b < nb; ++b) { double t = now(); for (i = 0; i < 100; ++i) sink += mrs_step(&s, meas[(b * 100 + i) & 4095]); blk[b] = (now() - t) / 100; }
    qsort(blk, nb, sizeof(double), cmp);
    printf("%.6e %.6e %.6e %.6e %.6e %g\n", loop, blk[nb / 2], blk[(int)(0.99 * nb)], blk[0], loop_cpu,
           (double)sink);
    return 0;
}
"""


def _stream(n: int, rng) -> np.ndarray:
    t = np.arange(n) * 1e-3
    m = np.column_stack([0.8 * np.sin(2 * np.pi * 1.3 * t), 4.0 * np.sin(2 * np.pi * 11.0 * t),
                         0.01 * np.sin(2 * np.pi * 1.3 * t + 0.4)])
    return m + rng.normal(0.0, [0.016, 0.016, 1.1e-5], (n, 3))


def _time_steps(rt: Runtime, meas: np.ndarray) -> np.ndarray:
    out = np.empty(meas.shape[0])
    step = rt.step
    clock = time.perf_counter_ns
    for i in range(meas.shape[0]):
        row = meas[i]
        t0 = clock()
        step(row)
        out[i] = clock() - t0
    return out * 1e-9


def _runtime(name: str, kind: str, backend: str) -> Runtime:
    kw = {"design_delay": 0.028} if name in ("dd_smc", "smith") else {}
    return Runtime(make_controller(name, **kw), KalmanObserver(kind=kind), 1e-3, actuator=Actuator(delay=0.028),
                   passive_damping=False, sensors=SensorSet(), backend=backend)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--json", default=None)
    ap.add_argument("--cases", default=None, help="comma list of controllers to run (default all)")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    meas = _stream(args.steps, rng)
    results: dict = {"steps": args.steps, "cases": []}

    import numba

    @numba.njit
    def _noop(a, b, c, d, e, f, g, h):
        return 0.0

    arrs = [np.zeros(10) for _ in range(8)]
    _noop(*arrs)
    base = np.empty(args.steps)
    for i in range(args.steps):
        t0 = time.perf_counter_ns()
        _noop(*arrs)
        base[i] = time.perf_counter_ns() - t0
    base *= 1e-9
    results["baseline_noop_dispatch_median_s"] = float(np.median(base))
    print(f"baseline: compiled no-op with 8 array arguments: median {np.median(base) * 1e6:.2f} us")

    cc = shutil.which("cc")
    wanted = None if args.cases is None else set(args.cases.split(","))
    for name, kind in CASES:
        if wanted is not None and name not in wanted:
            continue
        row: dict = {"controller": name, "observer": kind}
        rt = _runtime(name, kind, "numba")
        rt.step(meas[0])
        rt.reset()
        t = _time_steps(rt, meas)
        row.update(numba_median_s=float(np.median(t)), numba_p99_s=float(np.percentile(t, 99)),
                   numba_ratio_to_noop=float(np.median(t) / np.median(base)))
        rp = _runtime(name, kind, "python")
        tp = _time_steps(rp, meas[: min(PYTHON_STEPS.get(name, 500), args.steps)])
        row.update(python_median_s=float(np.median(tp)), python_p99_s=float(np.percentile(tp, 99)))
        line = (f"{name:>8} {kind:>12}: Runtime.step numba median {row['numba_median_s'] * 1e6:6.2f} us, "
                f"p99 {row['numba_p99_s'] * 1e6:6.2f} us ({row['numba_ratio_to_noop']:.2f} x no-op); "
                f"python median {row['python_median_s'] * 1e6:7.1f} us, p99 {row['python_p99_s'] * 1e6:7.1f} us")
        if cc:
            with tempfile.TemporaryDirectory() as tmp:
                d = Path(tmp)
                export_c(rt, d)
                (d / "bench.c").write_text(C_BENCH)
                np.savetxt(d / "meas.txt", _stream(4096, rng), fmt="%.17g")
                subprocess.run([cc, "-std=c99", "-O2", "-D_POSIX_C_SOURCE=199309L", "-I", str(d),
                                str(d / "mrs_controller.c"), str(d / "bench.c"), "-lm", "-o", str(d / "bench")],
                               check=True)
                out = subprocess.run([str(d / "bench"), "1000000", str(d / "meas.txt")], check=True,
                                     capture_output=True, text=True).stdout.split()
            loop, med, p99, fastest, loop_cpu = (float(v) for v in out[:5])
            row.update(c_mean_s=loop, c_block_median_s=med, c_block_p99_s=p99, c_block_min_s=fastest,
                       c_mean_cpu_s=loop_cpu)
            line += (f"; C mrs_step mean {loop * 1e9:.0f} ns (CPU time {loop_cpu * 1e9:.0f} ns), "
                     f"median {med * 1e9:.0f} ns, p99 {p99 * 1e9:.0f} ns, fastest block {fastest * 1e9:.0f} ns")
        print(line)
        results["cases"].append(row)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
