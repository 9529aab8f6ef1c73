"""Predictor laws on the compiled quarter-car kernel: plant steps per second, and
the lane-group prediction against the lane-by-lane one in the same run.

Run from the repository root::

    python benchmarks/bench_predictor.py            # about a minute
    python benchmarks/bench_predictor.py --t-end 2  # shorter records

The batch is the control benchmark's cell (ISO B at 20 m/s, 28 ms, the MR
damper replacing c_s, metrics only): 56 scenarios of ``pred_lqr`` (seeds
100-155). The kernel predicts a lane group of eight predictor scenarios with
one horizon at once (one vector instruction per operation). The baseline is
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

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from mrsuspension.control import make_controller  # noqa: E402
from mrsuspension.params import Actuator  # noqa: E402
from mrsuspension.roads import make_road  # noqa: E402
from mrsuspension.simulate import Scenario, simulate  # noqa: E402

DT = 1e-4


def _best(scs, t_end, reps=2):
    best = None
    for _ in range(reps):
        t = time.perf_counter()
        res = simulate(scs, t_end=t_end, dt=DT, control_dt=1e-3, metrics_start=1.0, engine="numba", record=False)
        wall = time.perf_counter() - t
        best = wall if best is None else min(best, wall)
    return best, res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--t-end", type=float, default=10.0, help="record length [s] (default 10)")
    args = ap.parse_args(argv)
    act = Actuator(delay=0.028)
    pred = [Scenario(controller=make_controller("pred_lqr"), road=make_road("iso-B", speed=20.0, seed=s),
                     actuator=act, passive_damping=False) for s in range(100, 156)]
    sky = Scenario(controller=make_controller("skyhook"), road=make_road("iso-B", speed=20.0, seed=99),
                   actuator=act, passive_damping=False)
    mixed = []
    for k, sc in enumerate(pred):
        mixed.append(sc)
        if k % 7 == 6:
            mixed.append(sky)
    simulate(pred[:1], t_end=0.01, engine="numba")          # kernel load (or compile)
    print(f"# predictor laws on the kernel; {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}")
    steps = len(pred) * round(args.t_end / DT)
    t_lanes, r1 = _best(pred, args.t_end)
    t_scalar, r2 = _best(mixed, args.t_end)
    keep = [i for i, sc in enumerate(mixed) if sc is not sky]
    same = all((r1.summary[k] == r2.summary[k][keep]).all() for k in r1.summary)
    print(f"pred_lqr, {len(pred)} scenarios x {args.t_end:g} s, lane-group prediction: {t_lanes:.2f} s, "
          f"{steps / t_lanes:.3g} plant steps/s (target >= 2e6)")
    print(f"same scenarios, every prediction lane by lane:    {t_scalar:.2f} s, "
          f"{steps / t_scalar:.3g} plant steps/s of the predictor scenarios")
    print(f"lane-group / lane-by-lane speed: {t_scalar / t_lanes:.2f}x; summaries identical: {same}; "
          f"load {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
