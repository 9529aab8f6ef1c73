"""Predictor laws on the compiled quarter-car kernel: plant steps per second, and
the lane-group prediction against the lane-by-lane one in the same run.

Run from the repository root::

    python benchmarks/bench_predictor.py            # a few minutes
    python benchmarks/bench_predictor.py --t-end 2  # shorter records
    python benchmarks/bench_predictor.py --cases mpc,mpc+preview

The batch is the control benchmark's cell (ISO B at 20 m/s, 28 ms, the MR
damper replacing c_s, metrics only): 56 scenarios of one law (seeds 100-155):
``pred_lqr`` and ``mpc``, each without and with the noise-free 250 ms preview
sensor of ``examples/preview_250ms.toml``. The kernel predicts a lane group
of eight predictor scenarios with one horizon at once (one vector
instruction per operation; with a preview window each lane's road over the
delay is tabled first); each law then decides lane by lane. The baseline is
the same 56 scenarios with a skyhook scenario after every seventh, so that no
group is made of predictor laws alone and every prediction runs lane by lane
(8 groups instead of 7: the baseline also steps one more group of plants,
about 1/8 of the plant work, a bias of a few per cent against it). Both give
the same numbers bit for bit (``tests/test_predict.py``).
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from mrsuspension.control import make_controller  # noqa: E402
from mrsuspension.params import Actuator  # noqa: E402
from mrsuspension.roads import make_road  # noqa: E402
from mrsuspension.preview_sensor import load_preview_sensor  # noqa: E402
from mrsuspension.simulate import Scenario, simulate  # noqa: E402

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

DT = 1e-4


def _best(scs, t_end, reps=2):
    best = None
    for _ in range(reps):
        t = time.perf_counter()
        res = simulate(scs, t_end=t_end, dt=DT, control_dt=1e-3, metrics_start=1.0, engine="numba", record=False)
        wall = time.perf_counter() - t
        best = wall if best is None else min(best, wall)
    return best, res


CASES = {
    "pred_lqr": ("pred_lqr", None),
    "mpc": ("mpc", None),
    "pred_lqr+preview": ("pred_lqr", "preview_250ms.toml"),
    "mpc+preview": ("mpc", "preview_250ms.toml"),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--t-end", type=float, default=10.0, help="record length [s] (default 10)")
    ap.add_argument("--cases", default=",".join(CASES),
                    help=f"comma-separated, of {', '.join(CASES)} (default all; +preview: the noise-free "
                         "250 ms preview sensor of examples/preview_250ms.toml)")
    args = ap.parse_args(argv)
    cases = args.cases.split(",")
    unknown = [c for c in cases if c not in CASES]
    if unknown:
        ap.error(f"--cases: unknown {', '.join(unknown)} (choose from {', '.join(CASES)})")
    act = Actuator(delay=0.028)
    print(f"# predictor laws on the kernel; {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}")
    for case in cases:
        law, sensor = CASES[case]
        preview = None if sensor is None else load_preview_sensor(EXAMPLES / sensor)
        pred = [Scenario(controller=make_controller(law), road=make_road("iso-B", speed=20.0, seed=s),
                         actuator=act, passive_damping=False, preview=preview) for s in range(100, 156)]
        sky = Scenario(controller=make_controller("skyhook"), road=make_road("iso-B", speed=20.0, seed=99),
                       actuator=act, passive_damping=False)
        mixed = []
        for k, sc in enumerate(pred):
            mixed.append(sc)
            if k % 7 == 6:
                mixed.append(sky)
        simulate(pred[:1], t_end=0.01, engine="numba")          # kernel load (or compile)
        steps = len(pred) * round(args.t_end / DT)
        t_lanes, r1 = _best(pred, args.t_end)
        t_scalar, r2 = _best(mixed, args.t_end)
        keep = [i for i, sc in enumerate(mixed) if sc is not sky]
        same = all((r1.summary[k] == r2.summary[k][keep]).all() for k in r1.summary)
        print(f"{case}, {len(pred)} scenarios x {args.t_end:g} s, lane-group prediction: {t_lanes:.2f} s, "
              f"{steps / t_lanes:.3g} plant steps/s (target >= 2e6: {'met' if steps / t_lanes >= 2e6 else 'missed'})")
        print(f"{case}, same scenarios, every prediction lane by lane: {t_scalar:.2f} s, "
              f"{steps / t_scalar:.3g} plant steps/s of the predictor scenarios")
        print(f"{case}: lane-group / lane-by-lane speed {t_scalar / t_lanes:.2f}x; summaries identical: {same}; "
              f"load {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
