"""The cost of sensor faults for pred_lqr with the Kalman observer (28 ms, MR
damper replacing c_s): a faulted sensor record through the runtime (and the
exported C when a compiler is found), and the sensed simulation with injected
NaN bursts.

    python examples/sensor_faults.py record      # 20 s record, three faults
    python examples/sensor_faults.py simulate    # ISO B 20 m/s, seeds 100-109

Record: a synthetic 20 s record -- the measurements of the sensed simulation
of pred_lqr itself (ISO 8608 class B, 20 m/s, road seed 100, plant step
0.5 ms, sensors of examples/sensors.toml), so the unfaulted replay commands
what the simulation commanded -- with ten NaN body-acceleration samples at 5 s, ten saturated
(1e308) wheel-acceleration samples at 8 s and a 100-sample dropout of every
channel to 0 at 12 s. For each window from 50 ms after a fault's end to the
next fault (or the end), the share of samples with a non-zero current is
compared with the same window of the unfaulted record.

Simulate: ``--sensing estimated`` on ISO 8608 class B at 20 m/s, road seeds
100-109, 10 s, plant step 0.5 ms (the numpy engine runs the sensed loop), with and without one 10-sample NaN burst per second on the body
accelerometer (first at 0.5 s, each delayed by up to 0.4 s, seeded); the body
acceleration RMS of each seed, faulted over unfaulted.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from mrsuspension.control import make_controller
from mrsuspension.params import Actuator
from mrsuspension.runtime import Runtime
from mrsuspension.runtime.replay import write_sensor_csv
from mrsuspension.sensing import load_sensors
from mrsuspension.sensing.faults import FaultEvent, FaultSchedule, inject

ROOT = Path(__file__).resolve().parent
SENSORS = ROOT / "sensors.toml"
ACT = Actuator(delay=0.028)

#: The three faults of the record: (event, end [s]).
RECORD_FAULTS = FaultSchedule((
    FaultEvent("nan", "body_acc", 5.0, 0.010),
    FaultEvent("saturate", "wheel_acc", 8.0, 0.010, value=1e308),
    FaultEvent("dropout", "all", 12.0, 0.100),
))


def record_windows(n: int, dt: float, settle: float = 0.05):
    """[(start, end) sample index] from ``settle`` after each fault's end to the next fault."""
    ev = RECORD_FAULTS.events
    ends = [e.start + e.duration for e in ev]
    nexts = [e.start for e in ev[1:]] + [n * dt]
    return [(int(round((a + settle) / dt)), int(round(b / dt))) for a, b in zip(ends, nexts)]


def closed_loop_record(sens, t_end: float = 20.0, seed: int = 100) -> np.ndarray:
    """(n, 3) measurements of the sensed simulation of pred_lqr on ISO B at 20 m/s."""
    from mrsuspension.roads import make_road
    from mrsuspension.sensing.closed_loop import simulate_sensed
    from mrsuspension.simulate import Scenario

    sc = Scenario(controller=make_controller("pred_lqr"), road=make_road("iso-B", speed=20, seed=seed), actuator=ACT,
                  passive_damping=False)
    se = simulate_sensed([sc], sens, t_end=t_end, dt=5e-4, record=False, record_sensing=True)
    return se.measurements[0]


def run_record(with_c: bool = True) -> dict:
    sens = load_sensors(SENSORS)
    dt = sens.sample_time
    clean = closed_loop_record(sens)
    n = clean.shape[0]
    faulted = inject(clean, RECORD_FAULTS, dt)

    def runtime():
        return Runtime(make_controller("pred_lqr"), sample_time=dt, actuator=ACT, passive_damping=False,
                       sensors=sens)

    rt = runtime()
    i_clean = rt.run(clean)
    status_clean = rt.status()
    rt = runtime()
    i_fault, mode = rt.run(faulted, modes=True)
    status = rt.status()
    rows = []
    for (a, b), ev in zip(record_windows(n, dt), RECORD_FAULTS.events):
        sc, sf = float(np.mean(i_clean[a:b] > 0)), float(np.mean(i_fault[a:b] > 0))
        rows.append({"fault": f"{ev.kind} {ev.channel} at {ev.start:g} s", "window_s": [a * dt, b * dt],
                     "nonzero_share_unfaulted": sc, "nonzero_share_faulted": sf,
                     "relative_difference": abs(sf - sc) / sc})
    out = {"windows": rows, "status": status, "status_unfaulted": status_clean,
           "fallback_samples": int(mode.sum()),
           "nonzero_share_before_first_fault": float(np.mean(i_clean[:5000] > 0))}
    cc = shutil.which("cc") or shutil.which("gcc")
    if with_c and cc:
        from mrsuspension.export import export_c
        with tempfile.TemporaryDirectory() as tmp:
            tmp = Path(tmp)
            export_c(runtime(), tmp)
            csv = write_sensor_csv(tmp / "faulted.csv", np.arange(n) * dt, faulted)
            exe = tmp / "replay"
            subprocess.run([cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic",
                            "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-I", str(tmp),
                            str(tmp / "mrs_controller.c"), str(ROOT / "mrs_replay_main.c"), "-lm", "-o", str(exe)],
                           check=True, capture_output=True, text=True)
            res = subprocess.run([str(exe), str(csv)], check=True, capture_output=True, text=True)
            c = np.loadtxt(res.stdout.splitlines()[1:], delimiter=",", ndmin=2)[:, 1]
            out["c_max_abs_difference_A"] = float(np.max(np.abs(c - i_fault)))
            out["c_status"] = res.stderr.strip().splitlines()[-1] if res.stderr.strip() else ""
    return out


def nan_burst_schedule() -> FaultSchedule:
    """One 10-sample NaN burst per second on the body accelerometer, seeded delays."""
    return FaultSchedule((FaultEvent("nan", "body_acc", 0.5, 0.010, period=1.0, jitter=0.4),), seed=7)


def run_simulation(t_end: float = 10.0, dt: float = 5e-4, seeds=range(100, 110)) -> dict:
    from mrsuspension.roads import make_road
    from mrsuspension.sensing.closed_loop import simulate_sensed
    from mrsuspension.simulate import Scenario

    sens = load_sensors(SENSORS)
    scs = [Scenario(controller=make_controller("pred_lqr"), road=make_road("iso-B", speed=20, seed=s), actuator=ACT,
                    passive_damping=False) for s in seeds]
    out = {}
    for label, s in (("unfaulted", sens), ("faulted", sens.with_(faults=nan_burst_schedule()))):
        res = simulate_sensed(scs, s, t_end=t_end, dt=dt, record=False)
        out[label] = [res.result.metrics(i)["body_acc_rms_m_s2"] for i in range(len(scs))]
        out[f"{label}_status"] = [dict(st) for st in res.status]
    ratio = np.array(out["faulted"]) / np.array(out["unfaulted"])
    out["ratio_per_seed"] = ratio.tolist()
    out["ratio_max"] = float(ratio.max())
    out["ratio_mean"] = float(ratio.mean())
    out["seeds"] = list(seeds)
    return out


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else "record"
    if what not in ("record", "simulate"):
        print("usage: python examples/sensor_faults.py [record|simulate]", file=sys.stderr)
        sys.exit(2)
    print(json.dumps(run_record() if what == "record" else run_simulation(), indent=1))
