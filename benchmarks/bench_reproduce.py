"""Wall time and peak memory of the main job and the README's optimal-control commands.

    python benchmarks/bench_reproduce.py [--quick] [--skip-first] [--only reproduce,bound,freq,startup]

* ``reproduce``: ``mrsuspension reproduce --fresh --out DIR`` first with an empty
  compile cache (``NUMBA_CACHE_DIR`` a new directory), then again warm; each
  section's time is read from the run's ``results.json`` (``extra.timings_s``).
* ``bound``, ``freq``: the README's commands, warm.
* ``startup``: ``mrsuspension simulate --controller passive --road bump --t-end 0.01
  --json`` against ``mrsuspension --help`` (best of 5, warm).

Every number is measured here, in child processes started by this script
(wall time and the child's peak RSS from ``os.wait4``); the load average is
printed, since the machine may be shared. Nothing is extrapolated.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGETS = {"first": 60.0, "warm": 20.0, "rss_mb": 500.0, "bound": 15.0, "freq": 5.0, "startup": 0.7}
README_BOUND = ["bound", "--road", "iso-B", "--speed", "20", "--seed", "100", "--t-end", "5", "--layout",
                "replace", "--delay-ms", "28", "--weight", "body_acc=1", "--json"]
README_FREQ = ["freq", "--controller", "passive,skyhook,clipped_lqr,pred_lqr", "--delay-ms", "0,28", "--json"]


def run(args, env=None) -> tuple[float, float, int]:
    """(wall s, peak RSS MB, exit code) of ``mrsuspension ARGS`` in a child process."""
    t = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "mrsuspension", *args], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return time.perf_counter() - t, usage.ru_maxrss / 1024.0, proc.returncode


def verdict(value: float, target: float) -> str:
    return f"target <= {target:g}: {'met' if value <= target else f'missed by {value - target:.1f}'}"


def bench_reproduce(quick: bool, skip_first: bool) -> None:
    env = dict(os.environ)
    runs = [] if skip_first else [("first run, empty compile cache", "first")]
    runs.append(("warm compile cache, every section computed (--fresh)", "warm"))
    for title, key in runs:
        out = tempfile.mkdtemp(prefix="bench_reproduce_")
        if key == "first":
            env = {**env, "NUMBA_CACHE_DIR": tempfile.mkdtemp(prefix="bench_numba_cache_")}
        load = os.getloadavg()[0]
        wall, rss, rc = run(["reproduce", "--fresh", "--out", out] + (["--quick"] if quick else []), env)
        print(f"reproduce{' --quick' if quick else ''}, {title}: wall {wall:.1f} s "
              f"({verdict(wall, TARGETS[key])}), peak RSS {rss:.0f} MB ({verdict(rss, TARGETS['rss_mb'])}), "
              f"exit {rc}, load {load:.1f} -> {os.getloadavg()[0]:.1f}", flush=True)
        try:
            times = json.loads(Path(out, "results.json").read_text())["extra"]["timings_s"]
        except (OSError, KeyError, ValueError):
            continue
        for label, s in times.items():
            print(f"    {s:7.1f} s  {label}")


def bench_command(name: str, args: list, warm_up: bool = False) -> None:
    run(args[:1] + ["--help"])
    if warm_up:
        # The bound keeps its compiled NLP in a cache (like numba's kernels): the first run of
        # an NLP compiles it, the measured run loads it. Both are printed.
        load = os.getloadavg()[0]
        wall, rss, rc = run(args)
        print(f"{name} (README command, its compiled-NLP cache filled by this run): wall {wall:.1f} s, "
              f"peak RSS {rss:.0f} MB, exit {rc}, load {load:.1f}", flush=True)
    load = os.getloadavg()[0]
    wall, rss, rc = run(args)
    print(f"{name} (README command, warm): wall {wall:.1f} s ({verdict(wall, TARGETS[name])}), peak RSS "
          f"{rss:.0f} MB, exit {rc}, load {load:.1f}", flush=True)


def bench_startup() -> None:
    sim = ["simulate", "--controller", "passive", "--road", "bump", "--t-end", "0.01", "--json"]
    run(sim)   # warm the compile cache
    help_ = min(run(["--help"])[0] for _ in range(5))
    one = min(run(sim)[0] for _ in range(5))
    print(f"start-up: `mrsuspension {' '.join(sim)}` {one:.2f} s ({verdict(one, TARGETS['startup'])}) "
          f"against `mrsuspension --help` {help_:.2f} s (best of 5), load {os.getloadavg()[0]:.1f}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="reproduce --quick (a smoke test, not the target)")
    p.add_argument("--skip-first", action="store_true", help="skip the run with an empty compile cache")
    p.add_argument("--only", default="reproduce,bound,freq,startup")
    a = p.parse_args()
    what = a.only.split(",")
    print(f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {os.cpu_count()} CPUs", flush=True)
    if "reproduce" in what:
        bench_reproduce(a.quick, a.skip_first)
    if "bound" in what:
        bench_command("bound", README_BOUND, warm_up=True)
    if "freq" in what:
        bench_command("freq", README_FREQ)
    if "startup" in what:
        bench_startup()


if __name__ == "__main__":
    main()
