"""Estimated sensing in the loop: the sensed kernel against the numpy reference.

One process. The batch of ``reproduce``'s estimated-state section (``pred_lqr``
with the production sensors of ``reproduce`` and the Kalman observer, ISO B at
20 m/s, 28 ms, MR damper replacing c_s, seeds 100-109, metrics only) is run
on three paths, after one untimed warm-up of each (compile or disk-cache load):

* the numpy reference with the sensing hook (``engine="numpy"``), on a short
  record (its cost is per plant step, so its rate is record-independent);
* the compiled kernel with its sensing code on (``engine="numba"``);
* the true-state kernel on the same scenarios (``simulate(engine="numba")``),
  the cost without sensors and observer.

It prints plant steps per second of each and the ratios sensed kernel / numpy
reference and sensed kernel / true-state kernel.

    python benchmarks/bench_sensing.py [--t-end 8] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import time

from mrsuspension.control import make_controller
from mrsuspension.params import Actuator
from mrsuspension.roads import make_road
from mrsuspension.sensing import ADXL357_NOISE_DENSITY, Sensor, SensorSet
from mrsuspension.sensing.closed_loop import simulate_sensed
from mrsuspension.simulate import Scenario, simulate

SENSORS = SensorSet(   # reproduce's production sensor set (cli/reproduce.py)
    body_acc=Sensor(ADXL357_NOISE_DENSITY, 0.07, 1000.0, source="ADXL357 data sheet Rev. A"),
    wheel_acc=Sensor(ADXL357_NOISE_DENSITY, -0.05, 1000.0, source="ADXL357 data sheet Rev. A"),
    deflection=Sensor(5e-7, 0.0, 1000.0, source="12-bit stroke sensor over 150 mm (ours)"))
DT = 1e-4


def _batch():
    act = Actuator(delay=0.028, max_delay=0.1)
    return [Scenario(controller=make_controller("pred_lqr"), road=make_road("iso-B", speed=20.0, seed=s),
                     actuator=act, passive_damping=False) for s in range(100, 110)]


def _rate(fn, scs, t_end) -> float:
    t = time.perf_counter()
    fn(scs, t_end)
    return len(scs) * round(t_end / DT) / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=8.0, help="record of the compiled paths [s] (reproduce: 8)")
    ap.add_argument("--numpy-t-end", type=float, default=0.5, help="record of the numpy reference [s]")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    scs = _batch()
    kw = dict(dt=DT, control_dt=1e-3, record=False)
    paths = {
        "sensed_numpy": (lambda s, t: simulate_sensed(s, SENSORS, t_end=t, engine="numpy", **kw), args.numpy_t_end),
        "sensed_kernel": (lambda s, t: simulate_sensed(s, SENSORS, t_end=t, engine="numba", **kw), args.t_end),
        "true_state_kernel": (lambda s, t: simulate(s, t_end=t, engine="numba", **kw), args.t_end),
    }
    rates = {}
    for name, (fn, t_end) in paths.items():
        fn(scs[:1], 0.01)                          # warm-up: compile or load
        rates[name] = _rate(fn, scs, t_end)
        print(f"{name:>18}: {rates[name]:.3g} plant steps/s ({len(scs)} scenarios x {t_end:g} s)")
    out = {"plant_steps_per_s": rates,
           "sensed_kernel_over_sensed_numpy": rates["sensed_kernel"] / rates["sensed_numpy"],
           "sensed_kernel_over_true_state_kernel": rates["sensed_kernel"] / rates["true_state_kernel"]}
    print(f"sensed kernel / numpy reference: {out['sensed_kernel_over_sensed_numpy']:.1f}x; "
          f"sensed kernel / true-state kernel: {out['sensed_kernel_over_true_state_kernel']:.2f}x")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
