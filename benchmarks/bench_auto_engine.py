"""Where ``engine="auto"`` should switch from the numpy reference to the compiled kernel.

Run from the repository root (the kernel compiled once, e.g. by a first run)::

    python benchmarks/bench_auto_engine.py

Each case runs in a fresh process (the kernel's cost to start is part of what is
measured): the numpy reference's time per plant step for batches of 1, 16 and 64
skyhook scenarios on ISO B, the kernel's first call in a process (numba's import and
the disk-cache load), the same for the sensed loop (sensors and the Kalman observer),
and then, for one scenario and records of 0.01-2 s, the time of the engine that
``engine="auto"`` picks (``mrsuspension.simulate.numpy_cost`` against
``AUTO_NUMPY_STEPS``) against the other one. Wall times, so a quiet machine matters.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

CHILD = textwrap.dedent("""
    import json, sys, time
    engine, n, t_end, sensed = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), sys.argv[4] == "1"
    from mrsuspension.control import make_controller
    from mrsuspension.roads import make_road
    from mrsuspension.simulate import Scenario, simulate
    scs = [Scenario(controller=make_controller("skyhook"), road=make_road("iso-B", speed=20, seed=s))
           for s in range(n)]
    t0 = time.perf_counter()
    if sensed:
        from mrsuspension.sensing import SensorSet
        from mrsuspension.sensing.closed_loop import simulate_sensed
        r = simulate_sensed(scs, SensorSet(), t_end=t_end, engine=engine, record=False).result
    else:
        r = simulate(scs, t_end=t_end, engine=engine, record=False)
    print(json.dumps({"engine": r.engine, "seconds": time.perf_counter() - t0}))
""")


def run(engine: str, n: int, t_end: float, sensed: bool = False) -> dict:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", CHILD, engine, str(n), repr(t_end), "1" if sensed else "0"],
                         env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    from mrsuspension.sensing.closed_loop import AUTO_NUMPY_STEPS as SENSED_STEPS
    from mrsuspension.simulate import AUTO_NUMPY_STEPS, AUTO_NUMPY_WIDTH
    dt = 1e-4
    print(f"AUTO_NUMPY_STEPS = {AUTO_NUMPY_STEPS} (sensed {SENSED_STEPS}), AUTO_NUMPY_WIDTH = {AUTO_NUMPY_WIDTH}")
    run("numba", 1, 0.01)                        # compile or load once
    for n in (1, 16, 64):
        r = run("numpy", n, 0.05)
        print(f"numpy reference, {n:3d} scenarios: {1e3 * r['seconds'] / (0.05 / dt):.3f} ms per plant step")
    for sensed in (False, True):
        k = run("numba", 1, 0.01, sensed)
        print(f"kernel first call in a process{' (sensed)' if sensed else ''}: {k['seconds']:.3f} s")
    r = run("numpy", 1, 0.2, True)
    print(f"sensed numpy reference, 1 scenario: {1e3 * r['seconds'] / (0.2 / dt):.3f} ms per plant step")
    print("one scenario, engine='auto' against the other engine (wall s):")
    for t_end in (0.01, 0.03, 0.05, 0.2, 2.0):
        for sensed in (False, True):
            a = run("auto", 1, t_end, sensed)
            other = "numba" if a["engine"].startswith("numpy") else "numpy"
            o = run(other, 1, t_end, sensed)
            print(f"  t_end {t_end:5.2f} s{' sensed' if sensed else '       '}: auto ran {a['engine']:13s} "
                  f"{a['seconds']:7.3f} s, {other} {o['seconds']:7.3f} s")


if __name__ == "__main__":
    main()
