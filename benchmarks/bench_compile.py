"""Cold JIT compile time of each compiled-kernel variant, each in a fresh
process with an empty numba cache directory.

Run from the repository root::

    python benchmarks/bench_compile.py                 # every variant
    python benchmarks/bench_compile.py qcar vehicle_full
    python benchmarks/bench_compile.py qcar --opt 3,1       # at LLVM levels 3 (default) and 1

Printed per variant: the wall and CPU (process) time [s] of the first call of a tiny run (the
JIT compile, since the cache is empty), then of the same call in a second
fresh process that finds the cache (the load), and the load average. On a
shared machine the CPU time is the robust figure (compiling is one thread). The
variants are the ones a first ``mrsuspension reproduce`` and the test suite
use: the quarter car's one variant (built-in laws, ``mpc``, sensing), the
three variants it replaced (each compiled alone, for the comparison: the
built-in laws only, with ``mpc``, with sensing), the vehicle kernel per
structure, and the runtime's compiled step.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import textwrap

VARIANTS = {
    # The one quarter-car variant every batch without a user-registered law runs on
    # (built-in laws, mpc, the sensors and observer where a batch has them).
    "qcar": """
        from mrsuspension.control import make_controller
        from mrsuspension.roads import Eq22Road
        from mrsuspension.simulate import Scenario, simulate
        sc = [Scenario(controller=make_controller("dd_smc"), road=Eq22Road())]
        run = lambda: simulate(sc, t_end=2e-3, record=False, engine="numba")
    """,
    # The three variants it replaced, for the comparison (each compiled alone):
    # the built-in laws, the built-in laws with mpc, the built-in laws with sensing.
    "qcar_builtin_only": """
        from mrsuspension.control import make_controller
        from mrsuspension.roads import Eq22Road
        from mrsuspension.simulate import Scenario, kernel
        from mrsuspension.simulate.engine import run as _run
        sc = [Scenario(controller=make_controller("dd_smc"), road=Eq22Road())]
        run = lambda: _variant_run(kernel, _run, sc, (), False)
    """,
    "qcar_mpc_only": """
        from mrsuspension.control import make_controller
        from mrsuspension.control.mpc import KIND_MPC
        from mrsuspension.roads import Eq22Road
        from mrsuspension.simulate import Scenario, kernel
        from mrsuspension.simulate.engine import run as _run
        sc = [Scenario(controller=make_controller("mpc"), road=Eq22Road())]
        run = lambda: _variant_run(kernel, _run, sc, (KIND_MPC,), False)
    """,
    "qcar_sensing_only": """
        from mrsuspension.control import make_controller
        from mrsuspension.roads import Eq22Road
        from mrsuspension.simulate import Scenario, kernel
        from mrsuspension.simulate.engine import run as _run
        sc = [Scenario(controller=make_controller("dd_smc"), road=Eq22Road())]
        run = lambda: _variant_run(kernel, _run, sc, (), True)
    """,
    "vehicle_full": """
        from mrsuspension.roads import make_road
        from mrsuspension.vehicle import VehicleRoad, VehicleScenario, make_vehicle_controller, run_vehicles
        from mrsuspension.vehicle.io import load_vehicle
        veh = load_vehicle("examples/vehicle_full.toml").with_delay(0.028)
        sc = [VehicleScenario(vehicle=veh, controller=make_vehicle_controller("skyhook"),
                              road=VehicleRoad(make_road("iso-C", speed=20.0, seed=0)))]
        run = lambda: run_vehicles(sc, t_end=2e-3, engine="numba")
    """,
    "vehicle_half": """
        from mrsuspension.roads import make_road
        from mrsuspension.vehicle import VehicleRoad, VehicleScenario, make_vehicle_controller, run_vehicles
        from mrsuspension.vehicle.io import load_vehicle
        veh = load_vehicle("examples/vehicle_half.toml").with_delay(0.028)
        sc = [VehicleScenario(vehicle=veh, controller=make_vehicle_controller("skyhook"),
                              road=VehicleRoad(make_road("iso-C", speed=20.0, seed=0)))]
        run = lambda: run_vehicles(sc, t_end=2e-3, engine="numba")
    """,
    "runtime": """
        import numpy as np
        from mrsuspension.control import make_controller
        from mrsuspension.runtime import Runtime
        rt = Runtime(make_controller("dd_smc"), backend="numba")
        run = lambda: rt.step(np.zeros(3))
    """,
}

PROBE = """
import time


def _variant_run(kernel, run, sc, kinds, sensing):
    # Compile one chosen variant: the kernel's stepper with the variant picked here.
    kern = kernel._variant_kernel(True, True, True, kinds, sensing)
    def stepper(k0, k1, n_steps, Z, grid, ms, b, st, rec_x, rec, sensing=None):
        saved = kernel._variant_kernel
        kernel._variant_kernel = lambda *a: kern
        try:
            kernel.step_chunk_numba(k0, k1, n_steps, Z, grid, ms, b, st, rec_x, rec, sensing)
        finally:
            kernel._variant_kernel = saved
    run(sc, t_end=2e-3, dt=1e-4, control_dt=1e-3, record=False, stepper=stepper, engine_name="numba")
{setup}
t0, c0 = time.perf_counter(), time.process_time()
run()
print(time.perf_counter() - t0, time.process_time() - c0)
"""


def measure(name: str, cache: str, opt: str | None = None) -> tuple[float, float]:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache, OPENBLAS_NUM_THREADS="1")
    if opt is not None:
        env["NUMBA_OPT"] = opt
    code = PROBE.format(setup=textwrap.dedent(VARIANTS[name]))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise RuntimeError(f"{name}: {out.stderr.strip().splitlines()[-1] if out.stderr else out.returncode}")
    wall, cpu = out.stdout.strip().splitlines()[-1].split()
    return float(wall), float(cpu)


def main(argv=None) -> int:
    args = list(argv if argv is not None else sys.argv[1:])
    opts = [None]
    if "--opt" in args:        # --opt 3,1: each variant compiled at each NUMBA_OPT level, in turn
        i = args.index("--opt")
        opts = args[i + 1].split(",")
        del args[i:i + 2]
    names = args or list(VARIANTS)
    rows = {}
    for name, opt in [(n, o) for n in names for o in opts]:
        with tempfile.TemporaryDirectory() as cache:
            load0 = os.getloadavg()[0]
            cold = measure(name, cache, opt)
            warm = measure(name, cache, None)     # loaded by a process at numba's default level
        name = name if opt is None else f"{name}@NUMBA_OPT={opt}"
        rows[name] = {"cold_wall_s": round(cold[0], 2), "cold_cpu_s": round(cold[1], 2),
                      "cached_wall_s": round(warm[0], 2), "cached_cpu_s": round(warm[1], 2),
                      "load_avg_1min": round(load0, 1)}
        print(f"{name:14s} cold {cold[0]:7.2f} s wall {cold[1]:7.2f} s CPU   "
              f"cached {warm[0]:6.2f} s wall {warm[1]:6.2f} s CPU   (load {load0:.1f})", flush=True)
    print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
