"""Vehicle throughput: full-car (7 DOF, 4 MR dampers) steps per second of the compiled
vehicle kernel on 2 threads, against baselines run in the same process.

Run from the repository root::

    python benchmarks/bench_vehicle.py             # about 1 min on a warm cache
    python benchmarks/bench_vehicle.py --quick     # smoke run
    python benchmarks/bench_vehicle.py --json bench_vehicle.json

One *vehicle step* is 0.1 ms of one full car: one RK4 step of all 7 DOF (plus
the 4 wheel strokes) with the 4 Sigmoid dampers evaluated at every stage
(16 damper evaluations), the per-corner actuator lag every step and the
per-corner law (skyhook, 28 ms delay) every 1 ms. Printed:

1. the kernel alone (``step_chunk_numba`` on pre-generated road chunks), wall
   clock on 2 threads and 1 thread, and its CPU time per step (process time,
   robust to the load of a shared machine); and the kernel alone stepping the
   filtered-noise tracks itself (no road chunk);
2. the whole run (``run_vehicles``: packing, roads, kernel, result) with the
   ISO road's tracks stepped inside the kernel (the default) and, in the same
   run, fed from Python (``kernel_roads=False``: :class:`TrackFeeder` in a
   thread beside the kernel), alternating, best of 5 each, and their ratio;
3. the CLI end to end (``mrsuspension simulate --vehicle examples/vehicle_full.toml
   --controller skyhook --road iso-C --seeds 32 --t-end 20 --json`` in a
   subprocess on a warm kernel cache: process start, imports, packing, run,
   metrics, JSON), vehicle steps per second of wall clock and per CPU second
   of the subprocess (user + system, robust to the load of a shared machine),
   best of ``--cli-repeats``; its ratio to the kernel's rate of item 1 (what
   of the kernel's rate is left end to end), and with ``--baseline-src DIR``
   (another checkout's ``src``, e.g. an earlier commit's worktree) the same
   command on that code, run alternately with this one, and the ratio;
   the start-up alone (the same command with ``--t-end 0.01``);
4. baselines in the same process: the numpy vehicle reference and the quarter
   car's compiled kernel (quarter-car steps per second);
5. the load average before and after.

``--sizes`` instead measures how the rate depends on the batch size (the
kernel's lane groups of four scenarios pad a small batch): ``run_vehicles`` on
one thread, metrics only, for batches of 1, 2, 4, 8 and 16 full cars (ISO C,
20 m/s, 28 ms, every corner on ``--law``, skyhook by default; 24 s of driving in
all for the batches below 8 cars, 3 s per car above), vehicle steps per CPU
second of the process, best of 3, in a subprocess; with ``--baseline-src DIR``
the same on that code, alternating::

    python benchmarks/bench_vehicle.py --sizes --baseline-src <checkout before>/src
    python benchmarks/bench_vehicle.py --sizes --law pred_lqr --baseline-src <checkout before>/src


The targets: 2e6 full-car steps/s of the kernel on 2 cores, 4e6 end to end
through the CLI; the script says whether the measured wall-clock rates reach
them.
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import resource  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numba  # noqa: E402
import numpy as np  # noqa: E402

from mrsuspension.control import make_controller  # noqa: E402
from mrsuspension.params import Actuator  # noqa: E402
from mrsuspension.roads import make_road  # noqa: E402
from mrsuspension.simulate import Scenario, simulate  # noqa: E402
from mrsuspension.simulate.scenario import make_grid  # noqa: E402
from mrsuspension.vehicle import VehicleRoad, VehicleScenario, make_vehicle_controller, run_vehicles  # noqa: E402
from mrsuspension.vehicle import engine as vengine  # noqa: E402
from mrsuspension.vehicle import kernel as vkernel  # noqa: E402
from mrsuspension.vehicle.io import load_vehicle  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TARGET = 2e6
#: End to end through the CLI, full car, 2 threads.
CLI_TARGET = 4e6


def _scenarios(n: int):
    vehicle = load_vehicle(ROOT / "examples" / "vehicle_full.toml").with_delay(0.028)
    return [VehicleScenario(vehicle=vehicle, controller=make_vehicle_controller("skyhook"),
                            road=VehicleRoad(make_road("iso-C", speed=20.0, seed=s), tracks="independent"))
            for s in range(n)]


def kernel_rate(scs, steps: int, threads: int, repeats: int, own_roads: bool = False) -> dict:
    """Kernel-only rate on road chunks generated beforehand, or (``own_roads``) with the
    kernel stepping the filtered-noise tracks itself (best of ``repeats``)."""
    grid = make_grid(steps * 1e-4, 1e-4, 1e-3, 1)
    b = vengine.pack_vehicles(scs, grid)
    plan = vengine._road_plan(scs, b, 0.5e-4, own_roads)
    feeder = vengine._Feeders(scs, b, 0.5e-4, plan.fed)
    chunk = vengine.CHUNK_STEPS
    Z = [feeder.chunk(2 * chunk) for _ in range(steps // chunk)]
    old = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        st = vengine._new_state(b, road=plan)
        vkernel.step_chunk_numba(0, 10, grid.n_steps, Z[0], grid, 0, b, st, None)   # compile / load
        best_wall, best_cpu = np.inf, np.inf
        for _ in range(repeats):
            st = vengine._new_state(b, road=plan)
            w0, c0 = time.perf_counter(), time.process_time()
            for c, z in enumerate(Z):
                vkernel.step_chunk_numba(c * chunk, (c + 1) * chunk, grid.n_steps + 1, z, grid, 0, b, st, None)
            best_wall = min(best_wall, time.perf_counter() - w0)
            best_cpu = min(best_cpu, time.process_time() - c0)
    finally:
        numba.set_num_threads(old)
    work = len(scs) * chunk * len(Z)
    return {"threads": threads, "scenarios": len(scs), "steps": work, "wall_s": best_wall,
            "steps_per_s": work / best_wall, "cpu_s": best_cpu, "cpu_ns_per_step": 1e9 * best_cpu / work,
            "roads": "kernel" if own_roads else "fed chunks"}


def run_rates(scs, t_end: float, repeats: int) -> tuple[dict, dict]:
    """``run_vehicles`` end to end on 2 threads, metrics only, with the road's tracks in
    the kernel and fed from Python, alternating (so both see the same machine load);
    best of ``repeats`` each."""
    best = {True: [np.inf, np.inf], False: [np.inf, np.inf]}
    for _ in range(repeats):
        for kernel_roads in (True, False):
            w0, c0 = time.perf_counter(), time.process_time()
            run_vehicles(scs, t_end=t_end, engine="numba", record=False, kernel_roads=kernel_roads)
            b = best[kernel_roads]
            b[0] = min(b[0], time.perf_counter() - w0)
            b[1] = min(b[1], time.process_time() - c0)
    work = len(scs) * round(t_end / 1e-4)
    return tuple({"roads": "kernel" if kr else "fed (TrackFeeder thread)", "wall_s": best[kr][0],
                  "steps_per_s": work / best[kr][0], "cpu_s": best[kr][1],
                  "cpu_ns_per_step": 1e9 * best[kr][1] / work} for kr in (True, False))


def _cli_once(cmd, src) -> tuple[float, float, float]:
    """(wall [s], CPU of the child [s], its peak RSS [MB]) of one CLI subprocess
    (``src``: the PYTHONPATH of the package, None: this environment's)."""
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = str(src)
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    w0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", _CLI_CHILD, *cmd], check=True, capture_output=True, env=env)
    wall = time.perf_counter() - w0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    json.loads(done.stdout.decode().split("\n", 1)[1])
    rss = float(done.stdout.decode().split("\n", 1)[0])
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime), rss


#: The child: the CLI's own entry point, then its peak RSS [MB] on the first line of stdout.
_CLI_CHILD = ("import io, contextlib, resource, sys\n"
              "from mrsuspension.cli import main\n"
              "buf = io.StringIO()\n"
              "with contextlib.redirect_stdout(buf):\n"
              "    rc = main(sys.argv[1:])\n"
              "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)\n"
              "print(buf.getvalue())\n"
              "sys.exit(rc)\n")


def cli_rate(seeds: int, t_end: float, repeats: int = 1, baseline_src=None) -> dict:
    """The CLI end to end in a subprocess (warm kernel cache: run once before timing),
    best of ``repeats``; with ``baseline_src`` the baseline's run alternates with this one's."""
    args = ["simulate", "--vehicle", str(ROOT / "examples" / "vehicle_full.toml"), "--controller", "skyhook",
            "--road", "iso-C", "--seeds", str(seeds), "--t-end", f"{t_end:g}", "--json"]
    short = args[:-3] + ["--t-end", "0.01", "--json"]
    sides = {"this": None} | ({} if baseline_src is None else {"baseline": baseline_src})
    best = {}
    for name, src in sides.items():
        _cli_once(short, src)                       # compile / load the kernel
        best[name] = {"wall_s": np.inf, "cpu_s": np.inf, "startup_wall_s": np.inf, "peak_rss_MB": 0.0}
    for _ in range(repeats):
        for name, src in sides.items():
            b = best[name]
            wall, cpu, rss = _cli_once(args, src)
            b["wall_s"], b["cpu_s"] = min(b["wall_s"], wall), min(b["cpu_s"], cpu)
            b["peak_rss_MB"] = max(b["peak_rss_MB"], rss)
            b["startup_wall_s"] = min(b["startup_wall_s"], _cli_once(short, src)[0])
    work = seeds * round(t_end / 1e-4)
    out = {"command": " ".join(["mrsuspension"] + args), "repeats": repeats}
    for name, b in best.items():
        b |= {"steps_per_s": work / b["wall_s"], "steps_per_cpu_s": work / b["cpu_s"],
              "cpu_ns_per_step": 1e9 * b["cpu_s"] / work}
        out[name] = b
    if baseline_src is not None:
        out["baseline"]["src"] = str(baseline_src)
        out["this_over_baseline"] = out["baseline"]["wall_s"] / out["this"]["wall_s"]
        out["this_over_baseline_cpu"] = out["baseline"]["cpu_s"] / out["this"]["cpu_s"]
    out |= out["this"]
    return out


#: The child of ``--sizes``: vehicle steps per CPU second of ``run_vehicles`` on one
#: thread, metrics only, per batch size (JSON on stdout).
_SIZES_CHILD = """
import json, sys, time
import numba
numba.set_num_threads(1)
from mrsuspension.roads import make_road
from mrsuspension.vehicle import VehicleRoad, VehicleScenario, make_vehicle_controller, run_vehicles
from mrsuspension.vehicle.io import load_vehicle
vehicle = load_vehicle(sys.argv[1]).with_delay(0.028)
law = sys.argv[2]
def cars(n):
    return [VehicleScenario(vehicle=vehicle, controller=make_vehicle_controller(law),
                            road=VehicleRoad(make_road("iso-C", speed=20.0, seed=s), tracks="independent"))
            for s in range(n)]
run_vehicles(cars(1), t_end=0.01, engine="numba", record=False)      # compile / load
out = {}
for n in (1, 2, 4, 8, 16):
    scs = cars(n)
    t_end = 24.0 / n if n < 8 else 3.0
    best = float("inf")
    for _ in range(3):
        c0 = time.process_time()
        run_vehicles(scs, t_end=t_end, engine="numba", record=False)
        best = min(best, time.process_time() - c0)
    out[str(n)] = n * round(t_end / 1e-4) / best
print(json.dumps(out))
"""


def size_rates(baseline_src=None, law: str = "skyhook") -> dict:
    """Vehicle steps per CPU second by batch size (``--sizes``) with every corner on ``law``,
    this code and, with ``baseline_src``, that checkout's, alternating (two rounds, best of each)."""
    sides = {"this": None} | ({} if baseline_src is None else {"baseline": baseline_src})
    best: dict = {name: {} for name in sides}
    for _ in range(2):
        for name, src in sides.items():
            env = dict(os.environ)
            if src is not None:
                env["PYTHONPATH"] = str(src)
            done = subprocess.run([sys.executable, "-c", _SIZES_CHILD, str(ROOT / "examples" / "vehicle_full.toml"), law],
                                  check=True, capture_output=True, env=env)
            for n, rate in json.loads(done.stdout.decode()).items():
                best[name][n] = max(best[name].get(n, 0.0), rate)
    out = {"law": law, "steps_per_cpu_s": best, "load_average": os.getloadavg()}
    if baseline_src is not None:
        out["this_over_baseline"] = {n: best["this"][n] / best["baseline"][n] for n in best["this"]}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", default=None)
    ap.add_argument("--cli-repeats", type=int, default=3, help="CLI runs of each side (best of)")
    ap.add_argument("--baseline-src", default=None, metavar="DIR",
                    help="the src directory of another checkout: its CLI alternates with this one's")
    ap.add_argument("--cli-only", action="store_true", help="time the CLI alone (and the kernel on 2 threads)")
    ap.add_argument("--sizes", action="store_true",
                    help="vehicle steps per CPU second by batch size (1 thread), against --baseline-src if given")
    ap.add_argument("--law", default="skyhook", help="with --sizes: every corner's law (default skyhook)")
    args = ap.parse_args()
    if args.sizes:
        out = size_rates(args.baseline_src, args.law)
        print(json.dumps(out, indent=2))
        for name, rates in out["steps_per_cpu_s"].items():
            print(f"{name}: " + ", ".join(f"{n} car(s) {r:.3g}" for n, r in rates.items())
                  + " vehicle steps per CPU second (1 thread, best of 3 and of 2 rounds)")
        if "this_over_baseline" in out:
            print("this / baseline: " + ", ".join(f"{n}: {r:.2f}x" for n, r in out["this_over_baseline"].items()))
        if args.json:
            Path(args.json).write_text(json.dumps(out, indent=2))
        return
    n, t_end, repeats = (8, 0.8, 1) if args.quick else (16, 4.0, 3)
    steps = int(round(t_end / 1e-4)) // vengine.CHUNK_STEPS * vengine.CHUNK_STEPS
    load0 = os.getloadavg()
    scs = _scenarios(n)
    out = {"target_steps_per_s": TARGET, "load_average_before": load0,
           "numba_threads_available": numba.config.NUMBA_NUM_THREADS}
    out["kernel_2_threads"] = kernel_rate(scs, steps, 2, repeats)
    if args.cli_only:
        cli = cli_rate(*((8, 2.0) if args.quick else (32, 20.0)), args.cli_repeats, args.baseline_src)
        out["cli_2_threads"] = cli
        out["load_average_after"] = os.getloadavg()
        print(json.dumps(out, indent=2))
        _print_cli(cli, out["kernel_2_threads"]["steps_per_s"])
        return
    out["kernel_1_thread"] = kernel_rate(scs, steps, 1, repeats)
    out["kernel_own_roads_2_threads"] = kernel_rate(scs, steps, 2, repeats, own_roads=True)
    numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
    run_vehicles(scs, t_end=0.01, engine="numba", record=False)      # load both paths once
    out["run_vehicles_2_threads"], out["run_vehicles_fed_roads_2_threads"] = run_rates(
        scs, t_end, 1 if args.quick else 5)
    out["cli_2_threads"] = cli_rate(*((8, 2.0) if args.quick else (32, 20.0)), args.cli_repeats, args.baseline_src)
    # Baselines in the same process.
    w0 = time.perf_counter()
    run_vehicles(scs[:2], t_end=0.05, engine="numpy", record=False)
    wall = time.perf_counter() - w0
    out["numpy_vehicle_reference"] = {"steps_per_s": 2 * 500 / wall}
    q = [Scenario(controller=make_controller("skyhook"), road=make_road("iso-C", speed=20.0, seed=s),
                  actuator=Actuator(delay=0.028)) for s in range(n)]
    simulate(q[:1], t_end=0.01, engine="numba", record=False)
    w0 = time.perf_counter()
    simulate(q, t_end=t_end, engine="numba", record=False)
    wall = time.perf_counter() - w0
    out["quarter_kernel_2_threads"] = {"steps_per_s": n * round(t_end / 1e-4) / wall}
    k2 = out["kernel_2_threads"]["steps_per_s"]
    out["ratios"] = {"cli_over_kernel_2_threads": out["cli_2_threads"]["steps_per_s"] / k2,"kernel_2_over_numpy_reference": k2 / out["numpy_vehicle_reference"]["steps_per_s"],
                     "quarter_steps_per_full_car_step": out["quarter_kernel_2_threads"]["steps_per_s"] / k2,
                     "two_threads_over_one": k2 / out["kernel_1_thread"]["steps_per_s"],
                     "run_kernel_roads_over_fed_roads": (out["run_vehicles_2_threads"]["steps_per_s"]
                                                         / out["run_vehicles_fed_roads_2_threads"]["steps_per_s"]),
                     "run_kernel_roads_over_fed_roads_cpu": (out["run_vehicles_fed_roads_2_threads"]["cpu_s"]
                                                             / out["run_vehicles_2_threads"]["cpu_s"])}
    out["load_average_after"] = os.getloadavg()
    out["meets_target"] = bool(k2 >= TARGET)
    cli = out["cli_2_threads"]["steps_per_s"]
    out["meets_cli_target"] = bool(cli >= CLI_TARGET)
    print(json.dumps(out, indent=2))

    def verdict(rate, target):
        return "meets" if rate >= target else f"misses by {100 * (1 - rate / target):.0f} %"
    own, fed = out["run_vehicles_2_threads"], out["run_vehicles_fed_roads_2_threads"]
    print(f"\nfull car, kernel on 2 threads: {k2:.3g} vehicle steps/s ({verdict(k2, TARGET)} the 2e6 target); "
          f"CPU time {out['kernel_2_threads']['cpu_ns_per_step']:.0f} ns per step; "
          f"load average {load0[0]:.1f} -> {out['load_average_after'][0]:.1f}")
    print(f"run_vehicles on 2 threads, ISO road stepped in the kernel: {own['steps_per_s']:.3g} vehicle steps/s "
          f"({own['cpu_ns_per_step']:.0f} ns CPU per step); fed from Python: {fed['steps_per_s']:.3g} "
          f"({fed['cpu_ns_per_step']:.0f} ns); ratio {out['ratios']['run_kernel_roads_over_fed_roads']:.2f} "
          f"(CPU {out['ratios']['run_kernel_roads_over_fed_roads_cpu']:.2f})")
    _print_cli(out["cli_2_threads"], k2)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))


def _print_cli(c: dict, kernel: float) -> None:
    def verdict(rate, target):
        return "meets" if rate >= target else f"misses by {100 * (1 - rate / target):.0f} %"
    rate = c["steps_per_s"]
    print(f"CLI end to end ({c['command']}): {rate:.3g} vehicle steps/s ({verdict(rate, CLI_TARGET)} the 4e6 "
          f"target), {c['steps_per_cpu_s']:.3g} per CPU second ({c['cpu_ns_per_step']:.0f} ns CPU per step), "
          f"{rate / kernel:.2f} of the kernel's {kernel:.3g} in this run; start-up {c['startup_wall_s']:.2f} s, "
          f"peak RSS {c['peak_rss_MB']:.0f} MB")
    if "baseline" in c:
        b = c["baseline"]
        print(f"  baseline ({b['src']}): {b['steps_per_s']:.3g} vehicle steps/s, {b['steps_per_cpu_s']:.3g} per CPU "
              f"second, start-up {b['startup_wall_s']:.2f} s, peak RSS {b['peak_rss_MB']:.0f} MB; this / baseline "
              f"{c['this_over_baseline']:.2f} (CPU {c['this_over_baseline_cpu']:.2f}), alternating, best of "
              f"{c['repeats']}")


if __name__ == "__main__":
    main()
