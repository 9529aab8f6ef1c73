"""What preview buys: the quarter car against the clairvoyant bound, and the full car's
wheelbase preview.

    python benchmarks/bench_preview.py quarter [T_END]   # ISO-B, 20 m/s, 28 ms, replace; bound on seeds 100-102
    python benchmarks/bench_preview.py full [T_END]      # ISO-C:harmonic, coherent tracks, 20 m/s, 28 ms
    python benchmarks/bench_preview.py full-estimated [T_END]   # the same with sensors and observers

``quarter``: the preview benchmark of ``reproduce``
(:func:`mrsuspension.experiments.preview_benchmark.run_preview_benchmark`) on
held-out seeds 100-109, then the clairvoyant bound (IPOPT, default starts) on
seeds 100, 101 and 102 and every law's gap to it on those records. ``full``:
``pred_lqr``, ``mpc`` and ``skyhook`` on every corner of
``examples/vehicle_full.toml`` (MR dampers replacing c_s), seeds 100-109,
without preview, with the wheelbase preview (the rear laws' window is the true
front road: a simulation idealisation) and with the lidar of
``examples/preview_lidar.toml`` ahead of the front axle (every corner). Gains are the registered defaults (set
on seeds 0-4, without preview). ``full-estimated``: the same car, road and laws
with the sensors of ``examples/sensors.toml`` and a Kalman observer at every
corner (every law reads its corner's estimates), without preview and with the
wheelbase preview from the front observers' estimated road (no true road
anywhere in the loop). Every number printed is measured here.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SEEDS = tuple(range(100, 110))


def quarter(t_end: float) -> None:
    from mrsuspension.experiments.preview_benchmark import gap_to_bound, run_preview_benchmark
    from mrsuspension.optimal.bound import optimal_bound, replay
    from mrsuspension.params import Actuator
    from mrsuspension.roads import make_road
    from mrsuspension.simulate import Scenario

    t0 = time.perf_counter()
    bench = run_preview_benchmark(seeds=SEEDS, t_end=t_end)
    print(f"preview benchmark: {len(SEEDS)} seeds x {t_end:g} s in {time.perf_counter() - t0:.1f} s")
    ms = [f"{1000 * v:g} ms" for v in bench.lengths_s]
    print(f"passive: a_b RMS {bench.passive['body_acc_rms_m_s2']:.4f}, tyre load {bench.passive['tire_load_rms_N']:.0f} N")
    for law, per in bench.rows.items():
        for variant, rows in per.items():
            cells = ["-" if r is None else f"{r['body_acc_rms_m_s2']:.4f}/{r['tire_load_rms_N']:.0f}" for r in rows]
            print(f"{law:9s} {variant:6s} " + "  ".join(f"{m}: {c}" for m, c in zip(ms, cells)))
    for law, d in bench.delay_cost.items():
        print(f"delay cost of {law} with {1000 * d['preview_s']:g} ms preview: {100 * d['delay_cost_fraction']:+.2f} %")
    gaps = {}
    for seed in SEEDS[:3]:
        sc = Scenario(road=make_road("iso-B", speed=20.0, seed=seed), passive_damping=False,
                      actuator=Actuator(delay=0.028, max_delay=0.1))
        t0 = time.perf_counter()
        res = optimal_bound(sc, t_end=t_end)
        ref = replay(res).metrics["body_acc_rms_m_s2"]
        print(f"bound seed {seed}: a_b RMS {ref:.4f} (replay) in {time.perf_counter() - t0:.1f} s")
        gaps[seed] = gap_to_bound(bench, ref, seed)
    for law in bench.rows:
        for variant in ("clean", "lidar"):
            per_seed = [gaps[s][law][variant] for s in gaps]
            mean = [None if any(g[i] is None for g in per_seed) else sum(g[i] for g in per_seed) / len(per_seed)
                    for i in range(len(ms))]
            print(f"gap {law:9s} {variant:6s} (mean of seeds {list(gaps)}): "
                  + "  ".join(f"{m}: {'-' if g is None else f'{100 * g:+.1f} %'}" for m, g in zip(ms, mean)))
            for s in gaps:
                print(f"    seed {s}: " + "  ".join(f"{'-' if g is None else f'{100 * g:+.1f}'}"
                                              for g in gaps[s][law][variant]))


def full(t_end: float, estimated: bool = False) -> None:
    from mrsuspension.roads import make_road
    from mrsuspension.vehicle import VehicleRoad, VehicleScenario, make_vehicle_controller
    from mrsuspension.vehicle.engine import run_vehicles
    from mrsuspension.vehicle.io import load_vehicle

    from mrsuspension.preview_sensor import load_preview_sensor

    car = load_vehicle(ROOT / "examples" / "vehicle_full.toml").with_delay(0.028)
    lidar = load_preview_sensor(ROOT / "examples" / "preview_lidar.toml")
    laws = ("skyhook", "pred_lqr", "mpc")
    # p: None no preview, "wheelbase" the rear laws read the front road passed, "sensor" the lidar.
    variants = (None, "wheelbase") if estimated else (None, "wheelbase", "sensor")
    cases = [(law, p) for law in laws for p in variants]
    sensors = None
    if estimated:
        from mrsuspension.sensing import load_sensors
        sensors = load_sensors(ROOT / "examples" / "sensors.toml")
    scs = [VehicleScenario(vehicle=car, controller=make_vehicle_controller(law), passive_damping=False,
                           road=VehicleRoad(make_road("iso-C:harmonic", speed=20.0, seed=s), tracks="coherent"),
                           preview=p == "wheelbase", preview_sensor=lidar if p == "sensor" else None)
           for law, p in cases for s in SEEDS]
    t0 = time.perf_counter()
    res = run_vehicles(scs, t_end=t_end, engine="numba", record=False, metrics_start=1.0, sensors=sensors)
    print(f"full car{' (sensors and observers)' if estimated else ''}: {len(scs)} scenarios x {t_end:g} s in "
          f"{time.perf_counter() - t0:.1f} s")
    n = len(SEEDS)
    corners = res.summary["corners"]
    rear = [c for c in corners if c.startswith("rear")]

    def mean(values, c):
        return float(values[c * n:(c + 1) * n].mean())

    rows = {}
    for c, (law, p) in enumerate(cases):
        body = res.summary["body"]
        rows[law, p] = dict(
            heave=mean(body["heave"]["acc_rms"], c), pitch=mean(body["pitch"]["acc_rms"], c),
            front_ab=sum(mean(corners[f]["body_acc_rms"], c) for f in corners if f.startswith("front")) / 2,
            rear_ab=sum(mean(corners[r]["body_acc_rms"], c) for r in rear) / len(rear),
            rear_load=sum(mean(corners[r]["tire_load_rms"], c) for r in rear) / len(rear))
        r = rows[law, p]
        print(f"{law:9s} preview {str(p):9s}: heave {r['heave']:.4f} m/s^2, pitch {r['pitch']:.4f} rad/s^2, "
              f"front a_b {r['front_ab']:.4f}, rear a_b {r['rear_ab']:.4f} m/s^2, rear tyre load "
              f"{r['rear_load']:.1f} N")
    for law in laws:
        a = rows[law, None]
        for p in variants[1:]:
            b = rows[law, p]
            print(f"{law:9s} {p} / none: front a_b {b['front_ab'] / a['front_ab']:.3f}x, rear a_b "
                  f"{b['rear_ab'] / a['rear_ab']:.3f}x, rear tyre load {b['rear_load'] / a['rear_load']:.3f}x, "
                  f"pitch {b['pitch'] / a['pitch']:.3f}x, heave {b['heave'] / a['heave']:.3f}x")


if __name__ == "__main__":
    which = sys.argv[1] if len(sys.argv) > 1 else "quarter"
    t = float(sys.argv[2]) if len(sys.argv) > 2 else (5.0 if which == "quarter" else 10.0)
    {"quarter": quarter, "full": full, "full-estimated": lambda t: full(t, estimated=True)}[which](t)
