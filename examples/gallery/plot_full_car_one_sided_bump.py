"""
A full car over a one-sided bump
================================

The full car of ``examples/vehicle_full.toml`` (7 degrees of freedom: heave,
pitch, roll and four wheels, an MR damper at each corner) drives at 36 km/h
over a 4 cm cosine bump under its left wheels only. The rear wheels meet the
bump one wheelbase later. A bump on one side excites roll as well as heave
and pitch; the skyhook law runs at each corner on that corner's states.
"""
import os
from pathlib import Path

import matplotlib.pyplot as plt

from mrsuspension.roads import Bump
from mrsuspension.vehicle import VehicleRoad, VehicleScenario, make_vehicle_controller, simulate_vehicles
from mrsuspension.vehicle.io import load_vehicle

FAST = bool(os.environ.get("MRSUSPENSION_GALLERY_FAST"))
T_END = 0.5 if FAST else 1.0  # record length [s]
try:
    here = Path(__file__).resolve().parent
except NameError:  # run by sphinx-gallery, from this folder
    here = Path.cwd()

car = load_vehicle(here.parent / "vehicle_full.toml").vehicle
road = VehicleRoad(Bump(height=0.04, length=1.0, speed=10.0, start=0.1), side="left")
names = ("passive", "skyhook")
scenarios = [VehicleScenario(vehicle=car, controller=make_vehicle_controller(n), road=road, label=n)
             for n in names]
res = simulate_vehicles(scenarios, t_end=T_END, dt=1e-3, control_dt=1e-3)

# %%
# Heave, pitch and roll accelerations of the body.
fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7, 6), layout="constrained")
units = {"heave": "m/s²", "pitch": "rad/s²", "roll": "rad/s²"}
for k, dof in enumerate(res.body_dofs):
    for i, name in enumerate(names):
        axes[k].plot(res.time, res.body_acceleration[i, :, k], label=name)
    axes[k].set_ylabel(f"{dof} [{units.get(dof, '')}]")
axes[0].legend()
axes[0].set_title("Left-side bump, 4 cm, 10 m/s")
axes[-1].set_xlabel("time [s]")

for i, name in enumerate(names):
    body = res.summary["body"]
    print(name, ", ".join(f"{dof} RMS {body[dof]['acc_rms'][i]:.3f}" for dof in res.body_dofs))
