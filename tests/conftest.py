"""Suite-wide set-up: compile the kernels the suite shares once, before the workers start.

Under pytest-xdist every worker compiles a kernel variant the first time one of
its tests needs it; two workers that need the same variant at the same time
compile it twice. The controller process therefore compiles (or loads from the
disk cache) the quarter car's kernel and the half and full cars' kernels first,
in two processes side by side, so that the workers load them from the cache.
With a warm cache this costs the few seconds of two cache loads; without
pytest-xdist nothing is done here (each kernel compiles on first use).
"""
from __future__ import annotations

import os
import subprocess
import sys

_QUARTER = "from mrsuspension.simulate.kernel import warmup; warmup('dd_smc')"
_VEHICLES = """
from pathlib import Path
from mrsuspension.roads import Bump
from mrsuspension.vehicle import VehicleRoad, VehicleScenario, run_vehicles
from mrsuspension.vehicle.io import load_vehicle
ex = Path({examples!r})
for name in ("vehicle_full.toml", "vehicle_half.toml"):
    car = load_vehicle(ex / name).with_delay(0.028)
    run_vehicles(VehicleScenario(vehicle=car, road=VehicleRoad(Bump())), t_end=0.002, engine="numba")
"""


def pytest_configure(config):
    if hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None):
        return          # a worker (the controller compiled), or no xdist
    examples = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples")
    procs = [subprocess.Popen([sys.executable, "-c", code]) for code in
             (_QUARTER, _VEHICLES.format(examples=examples))]
    for p in procs:
        p.wait()        # a failure shows in the tests that use the kernel
