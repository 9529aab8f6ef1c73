"""What the control benchmark's faulted row adds to ``reproduce``.

``reproduce`` runs ``pred_lqr`` with estimated states (the sensed loop) on ISO B at 20 m/s, 28 ms, MR damper replacing c_s, seeds 100-109, 8 s at a
0.1 ms plant step. The faulted row puts the same scenarios with one 10-sample NaN
burst per second on the body accelerometer into that batch. This script times, in
one process and alternately, the sensed batch without the faulted copies (10
scenarios) and with them (20), after one untimed warm-up run (the observer
functions compile on first use), and prints wall and CPU seconds and the ratios.

    python benchmarks/bench_fault_row.py              # reproduce's 8 s records, about 8 minutes
    python benchmarks/bench_fault_row.py --t-end 2    # shorter records
"""
from __future__ import annotations

import argparse
import json
import time

from mrsuspension.control import make_controller
from mrsuspension.experiments.control_benchmark import BENCHMARK_FAULTS
from mrsuspension.params import Actuator
from mrsuspension.roads import make_road
from mrsuspension.sensing import ADXL357_NOISE_DENSITY, Sensor, SensorSet
from mrsuspension.sensing.closed_loop import simulate_sensed
from mrsuspension.simulate import Scenario

# reproduce's production sensor set (cli/reproduce.py)
SENSORS = SensorSet(
    body_acc=Sensor(ADXL357_NOISE_DENSITY, 0.07, 1000.0, source="ADXL357 data sheet Rev. A"),
    wheel_acc=Sensor(ADXL357_NOISE_DENSITY, -0.05, 1000.0, source="ADXL357 data sheet Rev. A"),
    deflection=Sensor(5e-7, 0.0, 1000.0, source="12-bit stroke sensor over 150 mm (ours)"))


def _batch(seeds):
    act = Actuator(delay=0.028, max_delay=0.1)
    return [Scenario(controller=make_controller("pred_lqr"), road=make_road("iso-B", speed=20.0, seed=s),
                     actuator=act, passive_damping=False) for s in seeds]


def _timed(scs, faults, t_end, engine="numba"):
    w, c = time.perf_counter(), time.process_time()
    simulate_sensed(scs, SENSORS, t_end=t_end, dt=1e-4, control_dt=1e-3, record=False, metrics_start=min(2.0, t_end / 2),
                    faults=faults, engine=engine)
    return time.perf_counter() - w, time.process_time() - c


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=8.0, help="record length [s] (reproduce: 8)")
    ap.add_argument("--repeat", type=int, default=2, help="timed runs of each batch (alternating)")
    ap.add_argument("--json", default=None, help="also write the numbers to this file")
    args = ap.parse_args()
    clean = _batch(range(100, 110))
    both = clean + _batch(range(100, 110))
    faults = [None] * len(clean) + [BENCHMARK_FAULTS] * len(clean)
    _timed(clean[:1], None, 0.05)                      # warm-up: compile (or load) the sensed kernel
    runs = {"without_faulted_row": [], "with_faulted_row": []}
    for _ in range(args.repeat):
        runs["without_faulted_row"].append(_timed(clean, [None] * len(clean), args.t_end))
        runs["with_faulted_row"].append(_timed(both, faults, args.t_end))
    out = {"t_end_s": args.t_end, "dt_s": 1e-4, "seeds": list(range(100, 110))}
    for k, v in runs.items():
        out[f"{k}_wall_s"] = min(w for w, _ in v)
        out[f"{k}_cpu_s"] = min(c for _, c in v)
    out["added_wall_s"] = out["with_faulted_row_wall_s"] - out["without_faulted_row_wall_s"]
    out["added_cpu_s"] = out["with_faulted_row_cpu_s"] - out["without_faulted_row_cpu_s"]
    out["cpu_with_over_without"] = out["with_faulted_row_cpu_s"] / out["without_faulted_row_cpu_s"]
    print(json.dumps(out, indent=1))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
