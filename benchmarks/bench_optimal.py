"""Speed of the optimal-control benchmark: the bound, the frequency benchmark, the tuner.

    python benchmarks/bench_optimal.py bound [bump,2,5]     # bound on the bump, 2 s and 5 s ISO-B
    python benchmarks/bench_optimal.py freq [N_CONTROLLERS]  # 40 frequencies x N controllers, 1 delay
                                                             # (bench_freq.py: the README command)
    python benchmarks/bench_optimal.py tune [GENERATIONS]    # pred_lqr, 32 candidates x 10 roads x 10 s
    python benchmarks/bench_optimal.py solvers [T_END]       # IPOPT and FATROP on ISO-B seeds 100-102
    python benchmarks/bench_optimal.py starts [T_END [all|alone]]  # which start wins, ISO-B seeds 0-9
                                                             # (alone: also reproduce's one start)
    python benchmarks/bench_optimal.py ipopt [SEEDS]         # the README bound (5 s ISO-B, 28 ms):
                                                             # earlier settings against the new ones

Every number printed is measured here, in this process: wall time, this
process's CPU time (the machine may be shared: the load average is printed),
IPOPT iterations, plant steps per second. The baseline of each line is a
plain simulation of the same batch size run in the same process, and the
ratio to it is printed. Nothing is extrapolated: a tuning of fewer
generations than the target's 30 reports its own time and rate only.
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _clock():
    return time.perf_counter(), time.process_time()


def _since(t):
    return time.perf_counter() - t[0], time.process_time() - t[1]


def bench_bound(which: str) -> None:
    from mrsuspension.optimal.bound import gap_table, optimal_bound, replay
    from mrsuspension.params import Actuator
    from mrsuspension.roads import make_road
    from mrsuspension.simulate import Scenario, simulate
    from mrsuspension.control import make_controller

    cases = {"bump": ("bump", None, 0, 2.0), "2": ("iso-B", 20.0, 100, 2.0), "5": ("iso-B", 20.0, 100, 5.0)}
    for key in which.split(","):
        road_spec, speed, seed, t_end = cases[key]
        if key == "bump":
            t_end = 1.5
        road = make_road(road_spec, speed=speed, seed=seed)
        sc = Scenario(road=road, actuator=Actuator(delay=0.028), passive_damping=False)
        t = _clock()
        simulate(Scenario(controller=make_controller("skyhook"), road=road, actuator=Actuator(delay=0.028),
                          passive_damping=False), t_end=t_end, engine="numba")
        base_wall, base_cpu = _since(t)
        t = _clock()
        res = optimal_bound(sc, t_end=t_end, engine="numba")
        wall, cpu = _since(t)
        check = replay(res, engine="numba")
        rows = gap_table(res, reference=check.metrics, engine="numba")
        causal = [r for r in rows if r["car"] != "c_s alone"]
        best = min(causal, key=lambda r: r["body_acc_rms_m_s2"])
        print(f"bound {road_spec} {t_end:g} s (seed {seed}, replace, 28 ms, 1 ms controller, 0.5 ms RK4 "
              f"substeps, JIT {res.settings['jit']}): wall {wall:.1f} s, process CPU {cpu:.1f} s, "
              f"load {os.getloadavg()[0]:.1f}; {len(res.starts)} starts "
              f"({', '.join(f'{s.name} {s.iterations} it {s.status}' for s in res.starts)}); "
              f"ratio to one skyhook simulation of the record {wall / base_wall:.0f} (wall)")
        print(f"  bound a_b RMS {res.metrics['body_acc_rms_m_s2']:.4f} m/s2 (transcription), "
              f"{check.metrics['body_acc_rms_m_s2']:.4f} replayed; {check.message}")
        print(f"  best causal controller {best['controller']}: a_b RMS {best['body_acc_rms_m_s2']:.4f}, "
              f"gap {best['gap_body_acc_rms_m_s2']:+.3f}")
        for r in sorted(causal, key=lambda r: r["body_acc_rms_m_s2"]):
            print(f"    {r['controller']:>14} gap {r['gap_body_acc_rms_m_s2']:+.3f}")


def bench_freq(n_controllers: int) -> None:
    from mrsuspension.optimal.bound import builtin_controllers
    from mrsuspension.optimal.freq import frequency_benchmark
    names = [n for n in builtin_controllers() if n != "passive_mr"][:n_controllers]
    frequency_benchmark(names[:1], [0.028], frequencies=[1.0, 2.0], settle=0.5, window=1.0)  # warm-up
    t = _clock()
    res = frequency_benchmark(names, [0.028])
    wall, cpu = _since(t)
    steps = res.settings["plant_steps"]
    print(f"freq: {len(names)} controllers (+ soft/hard) x {res.frequencies_hz.size} frequencies, "
          f"{res.settings['method']}, records of {res.settings['t_end_s']:g} s: wall {wall:.1f} s, "
          f"process CPU {cpu:.1f} s, {steps / wall:.3g} plant steps/s, load {os.getloadavg()[0]:.1f}")


def bench_tune(generations: int) -> None:
    import tempfile
    from dataclasses import replace
    from mrsuspension.optimal.tune import evaluate_batch, load_tune_file, tune
    spec = load_tune_file(ROOT / "examples" / "tune_pred_lqr.toml")
    spec = replace(spec, generations=generations)
    n_roads = len(spec.training)
    # Baseline: one generation's batch simulated directly (the same batch size).
    cands = [{k: (lo * hi) ** 0.5 if s == "log" else 0.5 * (lo + hi) for k, (lo, hi, s) in spec.bounds.items()}
             ] * spec.population
    evaluate_batch(spec.controller, cands[:1], spec.training[:1], t_end=0.1, dt=spec.dt,
                   control_dt=spec.control_dt, delay=spec.delay, layout=spec.layout, engine="numba",
                   metrics=["body_acc_rms"])  # warm-up (compile cache)
    t = _clock()
    base = evaluate_batch(spec.controller, cands, spec.training, t_end=spec.t_end, dt=spec.dt,
                          control_dt=spec.control_dt, delay=spec.delay, layout=spec.layout,
                          engine="numba", metrics=["body_acc_rms"])
    bwall, _ = _since(t)
    t = _clock()
    res = tune(spec, tempfile.mkdtemp(), progress=sys.stderr)
    wall, cpu = _since(t)
    print(f"tune pred_lqr: {generations} generations x {spec.population} candidates x {n_roads} roads x "
          f"{spec.t_end:g} s + front on {len(spec.test)} test roads: wall {wall:.1f} s, process CPU "
          f"{cpu:.1f} s, {res.plant_steps:.3g} plant steps, {res.plant_steps / wall:.3g} plant steps/s, "
          f"load {os.getloadavg()[0]:.1f}")
    print(f"  baseline: one generation's batch alone {bwall:.1f} s "
          f"({base['plant_steps'] / bwall:.3g} plant steps/s); tuning per generation "
          f"{wall / generations / bwall:.2f} x the baseline")


def _iso_b(seed: int):
    from mrsuspension.params import Actuator
    from mrsuspension.roads import make_road
    from mrsuspension.simulate import Scenario
    return Scenario(road=make_road("iso-B", speed=20.0, seed=seed), actuator=Actuator(delay=0.028),
                    passive_damping=False)


def _bound_line(seed: int, t_end: float, label: str, wall: float, cpu: float, res, ref: float, check) -> str:
    """One printed line of a bound: times, load, cost against the run's reference, starts, replay."""
    starts = ", ".join(f"{s.name} {s.cost:.6g} {s.iterations} it {s.solve_s:.1f} s" for s in res.starts)
    return (f"bound ISO-B seed {seed}, {t_end:g} s, {label}: wall {wall:.1f} s, process CPU {cpu:.1f} s "
            f"(the compiler and worker processes not counted), load {os.getloadavg()[0]:.1f}; cost "
            f"{res.cost!r} ({100 * (res.cost / ref - 1):+.3f} % against the first line of the seed), "
            f"best start {res.best_start}, {starts}; replay {100 * check.relative_error['cost']:+.2f} %")


def bench_solvers(t_end: float) -> None:
    """IPOPT (the reference) and FATROP on the same three records, each from the same starts."""
    from mrsuspension.optimal.bound import optimal_bound, replay
    for seed in (100, 101, 102):
        sc = _iso_b(seed)
        ref = None
        for solver in ("ipopt", "fatrop"):
            t = _clock()
            res = optimal_bound(sc, t_end=t_end, engine="numba", solver=solver)
            wall, cpu = _since(t)
            check = replay(res, engine="numba")
            ref = ref or res.cost
            print(_bound_line(seed, t_end, solver, wall, cpu, res, ref, check), flush=True)


def bench_starts(t_end: float, which: str = "default") -> None:
    """How often each start of the multi-start gives the kept result, on training seeds 0-9
    (``which``: "default" for :data:`DEFAULT_STARTS`, "all" for every registered law;
    "alone": the default starts together, then the first of them alone, as ``reproduce``
    solves it, :data:`mrsuspension.report.optimal.REPRODUCE_STARTS`; a start alone sets
    the cost's scale j_ref itself, so its IPOPT run differs from the same start's in the
    multi-start)."""
    from collections import Counter
    from mrsuspension.optimal.bound import DEFAULT_STARTS, optimal_bound
    from mrsuspension.report.optimal import REPRODUCE_STARTS
    wins = Counter()
    starts = "all" if which == "all" else DEFAULT_STARTS
    worst = 0.0
    for seed in range(10):
        t = _clock()
        res = optimal_bound(_iso_b(seed), t_end=t_end, engine="numba", starts=starts)
        wall, _ = _since(t)
        best = min(res.starts, key=lambda s: s.cost)
        wins[best.name] += 1
        line = (f"seed {seed}: best {best.name} {best.cost:.6g}; "
                + ", ".join(f"{s.name} {100 * (s.cost / best.cost - 1):+.2f} %" for s in res.starts)
                + f" ({wall:.1f} s)")
        if which == "alone":
            t = _clock()
            one = optimal_bound(_iso_b(seed), t_end=t_end, engine="numba", starts=REPRODUCE_STARTS)
            wall1, _ = _since(t)
            rel = one.cost / best.cost - 1
            worst = max(worst, rel)
            line += (f"; {'+'.join(REPRODUCE_STARTS)} alone {one.cost:.6g} ({100 * rel:+.2f} % against the "
                     f"multi-start, {one.iterations} it, {wall1:.1f} s)")
        print(line, flush=True)
    print("wins:", dict(wins))
    if which == "alone":
        print(f"the start alone is at most {100 * worst:+.2f} % above the multi-start's best")


def bench_ipopt(seeds) -> None:
    """The README command's bound (ISO B, 20 m/s, 5 s, 28 ms, layout replace) per seed, in one
    process: first with the earlier settings (IPOPT's default MUMPS work space, 1000 %, and the
    NLP compiled: an empty compiled-NLP cache), then with the new defaults (5 %, the compiled
    NLP loaded from the cache the first run filled). Same starts, same NLP."""
    import tempfile
    from mrsuspension.optimal.bound import optimal_bound, replay
    saved = os.environ.get("XDG_CACHE_HOME")
    try:
        for seed in seeds:
            sc = _iso_b(seed)       # as the CLI builds it (the actuator's max_delay is 0.1 s by default)
            os.environ["XDG_CACHE_HOME"] = tempfile.mkdtemp(prefix="bench_bound_cache_")
            ref = None
            for label, opts in (("earlier (mumps_mem_percent 1000, compiled)", {"mumps_mem_percent": 1000}),
                                ("new (mumps_mem_percent 5, cached NLP)", None)):
                t = _clock()
                res = optimal_bound(sc, t_end=5.0, engine="numba", ipopt_options=opts)
                wall, cpu = _since(t)
                check = replay(res, engine="numba")
                ref = ref or res.cost
                print(_bound_line(seed, 5.0, label, wall, cpu, res, ref, check), flush=True)
    finally:
        if saved is None:
            os.environ.pop("XDG_CACHE_HOME", None)
        else:
            os.environ["XDG_CACHE_HOME"] = saved


def main() -> None:
    what = sys.argv[1] if len(sys.argv) > 1 else "bound"
    arg = sys.argv[2] if len(sys.argv) > 2 else None
    if what == "bound":
        bench_bound(arg or "bump,2,5")
    elif what == "freq":
        bench_freq(int(arg or 10))
    elif what == "tune":
        bench_tune(int(arg or 3))
    elif what == "solvers":
        bench_solvers(float(arg or 5.0))
    elif what == "starts":
        bench_starts(float(arg or 5.0), sys.argv[3] if len(sys.argv) > 3 else "default")
    elif what == "ipopt":
        bench_ipopt([int(x) for x in (arg or "100,101,102").split(",")])
    else:
        raise SystemExit("usage: bench_optimal.py bound|freq|tune|solvers|starts|ipopt [ARG]")


if __name__ == "__main__":
    main()
