"""Simulation throughput: the naive solve_ivp baseline, the numpy batched
reference and the compiled numba kernel, in one process and one run.

Run from the repository root::

    python benchmarks/bench_simulate.py            # full run, a few minutes
    python benchmarks/bench_simulate.py --quick    # smoke run, ~1 min
    python benchmarks/bench_simulate.py --json bench.json

Every throughput is printed as simulated *plant steps per second*: one
plant step is 0.1 ms of one scenario (RK4 with the Sigmoid damper at every
stage: 4 damper evaluations per step). For the adaptive solve_ivp baseline
the count is the simulated time divided by 0.1 ms, so the ratios compare
the same simulated work.

Sections:

0. the reference points of the speed targets, as ratios measured in this
   run: a plain one-core C loop of the same model (``qcar_ref.c``, compiled
   with the system C compiler, ``-O3 -march=native``), the compiled kernel
   alone on 1 and 2 threads, and the project end to end (the CLI command
   ``mrsuspension simulate --controller dd_smc --road eq22 --delay-ms 0:45:5
   --seeds 20 --t-end 20 --json``, 4e7 plant steps, minus the start-up of the
   same command with ``--t-end 0.01 --engine numba``);
1. the naive baseline a user would write (:mod:`baseline_solve_ivp`);
2. the numpy batched reference engine;
3. the compiled kernel, 1 scenario and the 200-scenario batch (delays
   0-45 ms x 20 seeds, 10 s of Eq. 22 random road at 0.1 ms, Controller I,
   metrics only), with its peak RSS;
4. the JIT compile time (fresh cache directory) and the cached start of a
   second process; the peak RSS of a 1000-scenario, 10 s metrics-only run;
5. the wall time of ``mrsuspension reproduce`` (full), warm cache and with a
   fresh compile cache.

Timings depend on the load of the machine: the script prints the load
average next to them.
"""
from __future__ import annotations

import os

# One BLAS thread, as .ci/run: the controllers' small matrix exponentials run
# 100x slower with OpenBLAS threads fighting over 2 cores.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import resource  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import textwrap  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from baseline_solve_ivp import simulate_solve_ivp  # noqa: E402

from mrsuspension.control import make_controller  # noqa: E402
from mrsuspension.params import Actuator  # noqa: E402
from mrsuspension.roads import Eq22Road  # noqa: E402
from mrsuspension.simulate import Scenario, engine, simulate  # noqa: E402

DT = 1e-4


def _load() -> str:
    return "load %.2f" % os.getloadavg()[0]


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _batch(n_delays: int, n_seeds: int, *, max_delay: float = 0.045):
    ctrl = make_controller("dd_smc")
    delays = np.linspace(0.0, max_delay, n_delays)
    return [Scenario(controller=ctrl, road=Eq22Road(seed=s), actuator=Actuator(delay=float(d)),
                     label=f"tau={d * 1e3:.0f}ms seed={s}")
            for d in delays for s in range(n_seeds)]


def _timed_run(scenarios, t_end, engine_name, record=False):
    """Run and split the wall time into stepper (kernel) time and driver time."""
    from mrsuspension.simulate import kernel
    inner = kernel.step_chunk_numba if engine_name == "numba" else engine.step_chunk_numpy
    spent = [0.0]

    def stepper(*args):
        t = time.perf_counter()
        inner(*args)
        spent[0] += time.perf_counter() - t

    # The same road plan as the real stepper (the kernel steps filtered roads itself).
    stepper.steps_filtered_roads = getattr(inner, "steps_filtered_roads", False)

    c0 = time.process_time()
    t0 = time.perf_counter()
    res = engine.run(scenarios, t_end=t_end, dt=DT, record=record, stepper=stepper,
                     engine_name=engine_name)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    steps = len(scenarios) * round(t_end / DT)
    return res, dict(wall_s=wall, stepper_s=spent[0], driver_s=wall - spent[0], cpu_s=cpu,
                     steps=steps, steps_per_s=steps / wall, stepper_steps_per_s=steps / spent[0])


def _c_reference(n: int, t_end: float) -> dict | None:
    """Compile and run ``qcar_ref.c`` (one core); None without a C compiler."""
    cc = shutil.which(os.environ.get("CC", "cc"))
    if cc is None:
        return None
    exe = Path(tempfile.mkdtemp(prefix="mrs-qcar-")) / "qcar_ref"
    subprocess.run([cc, "-O3", "-march=native", "-o", str(exe), str(HERE / "qcar_ref.c"), "-lm"],
                   check=True, capture_output=True)
    best = None
    for _ in range(2):
        cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime
        out = subprocess.run([str(exe), str(n), repr(t_end)], check=True, capture_output=True, text=True)
        cpu = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime - cpu0
        steps, sec, checksum = out.stdout.split()
        rate = int(steps) / float(sec)
        if best is None or rate > best["steps_per_s"]:
            best = dict(steps=int(steps), seconds=float(sec), steps_per_s=rate, checksum=float(checksum),
                        cpu_s=cpu, steps_per_cpu_s=int(steps) / max(cpu, 1e-9))
    shutil.rmtree(exe.parent, ignore_errors=True)
    best["compiler"] = cc
    return best


def _kernel_threads(scenarios, t_end: float, threads: int) -> dict:
    """Wall time of the kernel alone (inside the stepper) on ``threads`` threads."""
    import numba
    before = numba.get_num_threads()
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    try:
        _, r = _timed_run(scenarios, t_end, "numba")
    finally:
        numba.set_num_threads(before)
    r["threads"] = threads
    return r


CLI_COMMAND = ["simulate", "--controller", "dd_smc", "--road", "eq22", "--delay-ms", "0:45:5",
               "--seeds", "20", "--t-end", "20", "--json"]


def _cli_end_to_end() -> dict:
    """The CLI command of the target, minus the start-up of the same command at --t-end 0.01."""
    def run(cmd):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "mrsuspension", *cmd], check=True, capture_output=True)
        return time.perf_counter() - t

    # The short run names the engine the long one gets (auto picks numba for it): left
    # to auto, a 0.01 s run takes the numpy engine and imports scipy.signal for its road,
    # a start-up of 1.9 s the long run never pays, against 1.2 s; subtracting that
    # overstated the rate by about 60 % (2.83x against 1.74x the C loop, 2026-12-17).
    short = CLI_COMMAND[:-3] + ["--t-end", "0.01", "--json", "--engine", "numba"]
    run(short)  # the cache is warm from here on
    startup = min(run(short), run(short))
    wall = run(CLI_COMMAND)
    steps = 200 * round(20.0 / DT)
    return dict(wall_s=wall, startup_s=startup, steps=steps, steps_per_s=steps / (wall - startup),
                command="mrsuspension " + " ".join(CLI_COMMAND))


def _child(code: str, env: dict | None = None, timeout: float = 900) -> dict:
    full_env = dict(os.environ)
    full_env.update(env or {})
    t = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=full_env,
                         timeout=timeout)
    wall = time.perf_counter() - t
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-2000:])
    data = json.loads(out.stdout.strip().splitlines()[-1])
    data["process_wall_s"] = wall
    return data


_WARMUP_CHILD = textwrap.dedent('''
    import json, time
    t0 = time.perf_counter()
    from mrsuspension.simulate import kernel
    t_import = time.perf_counter() - t0
    w = kernel.warmup()
    print(json.dumps({"import_s": t_import, "first_call_s": w.seconds, "status": w.status,
                      "threading_layer": w.threading_layer, "n_threads": w.n_threads}))
''')

_RSS_CHILD = textwrap.dedent('''
    import json, resource, sys, time
    sys.path.insert(0, %r)
    from bench_simulate import _batch
    from mrsuspension.simulate import kernel, simulate
    kernel.warmup()
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    n_d, n_s, t_end, stop_after = %d, %d, %r, %r
    scen = _batch(n_d, n_s)

    class Enough(Exception):
        pass

    def progress(f):
        if stop_after is not None and f >= stop_after:
            raise Enough

    t = time.perf_counter()
    try:
        simulate(scen, t_end=t_end, engine="numba", record=False, progress=progress)
    except Enough:
        pass
    print(json.dumps({"n": len(scen), "t_end": t_end, "peak_rss_mb":
                      resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
                      "rss_after_import_and_warmup_mb": base, "wall_s": time.perf_counter() - t}))
''')


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="smaller runs (smoke test of this script)")
    ap.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    ap.add_argument("--skip-reproduce", action="store_true", help="do not time `mrsuspension reproduce`")
    args = ap.parse_args(argv)
    quick = args.quick
    out: dict = {"machine": {"cpus": os.cpu_count(), "load_at_start": os.getloadavg()[0]}}
    print(f"# mrsuspension simulation benchmark ({'quick' if quick else 'full'}); "
          f"{os.cpu_count()} CPUs, {_load()}")

    # -- warm-up in this process (compile or cache load) -------------------------------
    from mrsuspension.simulate import kernel
    w = kernel.warmup()
    out["warmup_this_process"] = dict(status=w.status, seconds=w.seconds,
                                      threading_layer=w.threading_layer, n_threads=w.n_threads)
    print(f"kernel warm-up in this process: {w.status} in {w.seconds:.2f} s "
          f"({w.threading_layer}, {w.n_threads} threads)")

    # -- 0. the reference points of the targets ----------------------------------------
    n_c, t_c = (200, 2.0) if not quick else (40, 0.5)
    cref = _c_reference(n_c, t_c)
    out["c_reference"] = cref
    ref_batch = _batch(10, 20)
    t_k = 5.0 if not quick else 0.5
    k_one = _kernel_threads(ref_batch, t_k, 1)
    k_two = _kernel_threads(ref_batch, t_k, 2)
    out["kernel_1_thread"], out["kernel_2_threads"] = k_one, k_two
    e2e = _cli_end_to_end() if not quick else None
    out["end_to_end"] = e2e
    print(f"\n[0] reference points, {_load()}")
    if cref is None:
        print("    no C compiler: the C reference is skipped")
    else:
        print(f"    C reference loop (qcar_ref.c, one core, {n_c} scenarios x {t_c:g} s): "
              f"{cref['steps_per_s']:.3g} steps/s")
    print(f"    kernel alone, batch of 200 x {t_k:g} s, 1 thread: {k_one['stepper_steps_per_s']:.3g} steps/s; "
          f"2 threads: {k_two['stepper_steps_per_s']:.3g} steps/s")
    if e2e is not None:
        print(f"    end to end `{e2e['command']}`: {e2e['wall_s']:.2f} s wall, start-up "
              f"{e2e['startup_s']:.2f} s -> {e2e['steps_per_s']:.3g} steps/s")
    if cref is not None:
        c = cref["steps_per_s"]
        print(f"    ratios to the one-core C loop: kernel 1 thread {k_one['stepper_steps_per_s'] / c:.2f}x, "
              f"kernel 2 threads {k_two['stepper_steps_per_s'] / c:.2f}x"
              + (f", end to end {e2e['steps_per_s'] / c:.2f}x" if e2e else ""))
        # CPU time is robust to other processes on the machine; wall time is what the targets name.
        cc_ = cref["steps_per_cpu_s"]
        k1c = k_one["steps"] / k_one["cpu_s"]
        print(f"    per CPU-second: C {cc_:.3g} steps/s, kernel 1 thread {k1c:.3g} steps/s "
              f"({k1c / cc_:.2f}x C); load-independent, not a target")

    # -- 3. compiled kernel: the 200 batch first, so the peak RSS is its own -----------
    n_d, n_s, t_big = (10, 20, 10.0) if not quick else (10, 4, 1.0)
    big = _batch(n_d, n_s)
    rss_before = _rss_mb()
    res, k200 = _timed_run(big, t_big, "numba")
    k200["peak_rss_mb"] = _rss_mb()
    k200["rss_before_mb"] = rss_before
    k200["n"] = len(big)
    k200["ok"] = sum(s == "ok" for s in res.status)
    out["numba_batch"] = k200
    print(f"\n[3] compiled kernel, batch of {len(big)} (delays 0-45 ms x {n_s} seeds, {t_big:g} s, "
          f"Controller I, metrics only), {_load()}")
    print(f"    {k200['steps']:.3g} plant steps in {k200['wall_s']:.2f} s wall "
          f"(in the stepper {k200['stepper_s']:.2f} s, outside it {k200['driver_s']:.2f} s)")
    print(f"    total {k200['steps_per_s']:.3g} steps/s; kernel alone {k200['stepper_steps_per_s']:.3g} "
          f"steps/s; per CPU-second {k200['steps'] / k200['cpu_s']:.3g}")
    print(f"    peak RSS of this process {k200['peak_rss_mb']:.0f} MB "
          f"(before the batch {rss_before:.0f} MB); {k200['ok']}/{len(big)} scenarios ok")

    t_one = 10.0 if not quick else 1.0
    one = _batch(1, 1)[:1]
    one = [Scenario(controller=make_controller("dd_smc"), road=Eq22Road(seed=0),
                    actuator=Actuator(delay=0.028))]
    _, k1 = _timed_run(one, t_one, "numba")
    out["numba_single"] = k1
    print(f"[3] compiled kernel, 1 scenario ({t_one:g} s, tau = 28 ms): {k1['steps_per_s']:.3g} steps/s "
          f"(kernel alone {k1['stepper_steps_per_s']:.3g}), {_load()}")

    # -- 2. numpy batched reference --------------------------------------------------
    t_np = 0.5 if not quick else 0.1
    _, np200 = _timed_run(big, t_np, "numpy")
    _, np1 = _timed_run(one, t_np, "numpy")
    out["numpy_batch"] = np200
    out["numpy_single"] = np1
    print(f"\n[2] numpy reference, batch of {len(big)} ({t_np:g} s): {np200['steps_per_s']:.3g} steps/s; "
          f"1 scenario: {np1['steps_per_s']:.3g} steps/s, {_load()}")

    # -- 1. solve_ivp baseline --------------------------------------------------------
    t_ivp = 1.0 if not quick else 0.2
    ivp = []
    for d in (0.0, 0.02, 0.04):
        sc = Scenario(controller=make_controller("dd_smc"), road=Eq22Road(seed=0), actuator=Actuator(delay=d))
        t0 = time.perf_counter()
        base = simulate_solve_ivp(sc, t_end=t_ivp)
        wall = time.perf_counter() - t0
        ref = simulate(sc, t_end=t_ivp, engine="numba", record=False)
        rel = abs(base.body_acc_rms - ref.summary["body_acc_rms"][0]) / ref.summary["body_acc_rms"][0]
        ivp.append(dict(delay_s=d, wall_s=wall, steps_per_s=round(t_ivp / DT) / wall, nfev=base.nfev,
                        body_acc_rms=base.body_acc_rms, kernel_body_acc_rms=float(ref.summary["body_acc_rms"][0]),
                        rel_diff=rel))
    ivp_rate = float(np.mean([r["steps_per_s"] for r in ivp]))
    out["solve_ivp"] = dict(runs=ivp, steps_per_s=ivp_rate, t_end=t_ivp)
    print(f"\n[1] solve_ivp baseline (RK45, one call per 1 ms control sample, delay from a history "
          f"buffer), {len(ivp)} scenarios x {t_ivp:g} s, {_load()}")
    for r in ivp:
        print(f"    tau = {r['delay_s'] * 1e3:4.0f} ms: {r['steps_per_s']:.3g} steps/s, {r['nfev']} rhs calls; "
              f"body-acc RMS {r['body_acc_rms']:.5g} vs kernel {r['kernel_body_acc_rms']:.5g} "
              f"(rel. diff {r['rel_diff']:.1e})")

    # -- 4. compile time and cached start ---------------------------------------------
    cache = tempfile.mkdtemp(prefix="mrs-numba-cache-")
    try:
        first = _child(_WARMUP_CHILD, {"NUMBA_CACHE_DIR": cache})
        second = _child(_WARMUP_CHILD, {"NUMBA_CACHE_DIR": cache})
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    out["compile"] = dict(first=first, second=second)
    print(f"\n[4] JIT compile (fresh cache dir): first call {first['first_call_s']:.1f} s ({first['status']}), "
          f"import {first['import_s']:.2f} s, process {first['process_wall_s']:.1f} s")
    print(f"    cached start (second process): first call {second['first_call_s']:.2f} s "
          f"({second['status']}), import {second['import_s']:.2f} s, process {second['process_wall_s']:.1f} s, "
          f"{_load()}")

    # -- memory of a 1000-scenario, 10 s metrics-only run (the whole run) ---------------
    big_mem = _child(_RSS_CHILD % (str(HERE), 50, 20, 10.0, None if not quick else 0.01))
    out["rss_1000"] = big_mem
    print(f"    memory, 1000 scenarios x 10 s metrics only: peak RSS {big_mem['peak_rss_mb']:.0f} MB "
          f"(after import + warm-up {big_mem['rss_after_import_and_warmup_mb']:.0f} MB)")

    # -- 5. mrsuspension reproduce ----------------------------------------------------
    rep = None
    if args.skip_reproduce:
        print("\n[5] mrsuspension reproduce: skipped (--skip-reproduce)")
    else:
        def reproduce(env=None):
            tmp = tempfile.mkdtemp(prefix="mrs-reproduce-")
            cmd = [sys.executable, "-m", "mrsuspension", "reproduce", "--out", tmp] + (["--quick"] if quick else [])
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=3600,
                                  env={**os.environ, **(env or {})})
            shutil.rmtree(tmp, ignore_errors=True)
            return time.perf_counter() - t0, proc.returncode
        cache = tempfile.mkdtemp(prefix="mrs-numba-cache-")
        try:
            cold, rc1 = reproduce({"NUMBA_CACHE_DIR": cache})
        finally:
            shutil.rmtree(cache, ignore_errors=True)
        warm, rc2 = reproduce()
        rep = dict(first_run_s=cold, wall_s=warm, quick=quick, exit_codes=[rc1, rc2])
        print(f"\n[5] mrsuspension reproduce{' --quick' if quick else ''}: warm cache {warm:.1f} s, first run "
              f"with a fresh compile cache {cold:.1f} s (exit codes {rc1}, {rc2}), {_load()}")
    out["reproduce"] = rep

    # -- ratios -----------------------------------------------------------------------
    rows = [("solve_ivp baseline, 1 scenario", ivp_rate),
            ("numpy reference, 1 scenario", np1["steps_per_s"]),
            (f"numpy reference, batch of {len(big)}", np200["steps_per_s"]),
            ("compiled kernel, 1 scenario", k1["steps_per_s"]),
            (f"compiled kernel, batch of {len(big)}", k200["steps_per_s"])]
    print("\nplant steps per second, and ratios to the baseline and to the numpy batch")
    print(f"    {'path':40s} {'steps/s':>10s} {'x solve_ivp':>12s} {'x numpy batch':>14s}")
    for name, rate in rows:
        print(f"    {name:40s} {rate:10.3g} {rate / ivp_rate:12.1f} {rate / np200['steps_per_s']:14.2f}")
    per_scen = k200["steps_per_s"] / len(big)
    print(f"    per scenario inside the batch: {per_scen:.3g} steps/s = {per_scen / ivp_rate:.1f} x solve_ivp")

    targets = [
        (">= 100x solve_ivp per scenario (single-scenario kernel)", k1["steps_per_s"] / ivp_rate, 100,
         k1["steps_per_s"] / ivp_rate >= 100),
        ("peak RSS of the 200 batch < 500 MB", k200["peak_rss_mb"], 500, k200["peak_rss_mb"] < 500),
        ("1000 scenarios x 10 s metrics only: peak RSS < 300 MB", big_mem["peak_rss_mb"], 300,
         big_mem["peak_rss_mb"] < 300),
    ]
    if cref is not None:
        c = cref["steps_per_s"]
        targets.append(("kernel alone, 2 threads >= 2.5x the one-core C loop",
                        k_two["stepper_steps_per_s"] / c, 2.5, k_two["stepper_steps_per_s"] / c >= 2.5))
        if e2e is not None:
            targets.append(("end to end (CLI, minus start-up) >= 3.5x the one-core C loop",
                            e2e["steps_per_s"] / c, 3.5, e2e["steps_per_s"] / c >= 3.5))
    if rep is not None and not quick:
        targets.append(("reproduce <= 20 s warm", rep["wall_s"], 20, rep["wall_s"] <= 20))
        targets.append(("reproduce, first run with the compile, <= 60 s", rep["first_run_s"], 60,
                        rep["first_run_s"] <= 60))
    print("\ntargets (measured in this run; nothing extrapolated)")
    for name, value, target, ok in targets:
        print(f"    {'met    ' if ok else 'MISSED '} {name}: {value:.4g} (target {target:g})")
    out["targets"] = [dict(name=n, value=v, target=t, met=bool(o)) for n, v, t, o in targets]
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
