"""
The Kalman observer against the truth
=====================================

A car measures its body and wheel accelerations and the damper stroke, with
noise and bias (``examples/sensors.toml``: the ADXL357 data-sheet noise
density). The Kalman observer of :mod:`mrsuspension.sensing` estimates the
state of Eq. 4, the road height (an ISO 8608 shaping-filter state) and both
accelerometer biases; the skyhook law then reads the estimate instead of the
simulator's true state. ``simulate_sensed`` (the function behind
``mrsuspension simulate --sensing estimated``) keeps measurements and
estimates at every controller sample, so both can be set against the truth.
"""
import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from mrsuspension import Actuator
from mrsuspension.control import make_controller
from mrsuspension.roads import ISO8608Road
from mrsuspension.sensing import STATE_NAMES, KalmanObserver, load_sensors
from mrsuspension.sensing.closed_loop import simulate_sensed
from mrsuspension.simulate import Scenario

FAST = bool(os.environ.get("MRSUSPENSION_GALLERY_FAST"))
T_END = 0.5 if FAST else 1.5  # record length [s]
try:
    here = Path(__file__).resolve().parent
except NameError:  # run by sphinx-gallery, from this folder
    here = Path.cwd()

sensors = load_sensors(here.parent / "sensors.toml")
road = ISO8608Road(road_class="B", speed=20.0, seed=100)
sc = Scenario(controller=make_controller("skyhook"), road=road, actuator=Actuator(delay=0.028))
out = simulate_sensed([sc], sensors, KalmanObserver(road_class="B", speed=20.0), t_end=T_END,
                      dt=5e-4, control_dt=1e-3, record_sensing=True)
res = out.result
# the true state and road at the controller samples
k = np.searchsorted(res.time, out.control_time - 1e-9)
truth = {"dz_b": res.states[0, k, 2], "z_b - z_t": res.states[0, k, 1], "z_r": res.road[0, k]}
est = {name: out.estimates[0, :, STATE_NAMES.index(name)] for name in truth}

# %%
# Body velocity, suspension deflection and road height: truth and estimate.
fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7, 6), layout="constrained")
labels = {"dz_b": "body velocity [m/s]", "z_b - z_t": "deflection [m]", "z_r": "road height [m]"}
for ax, name in zip(axes, truth):
    ax.plot(out.control_time, truth[name], label="truth")
    ax.plot(out.control_time, est[name], "--", label="estimate")
    ax.set_ylabel(labels[name])
    err = est[name] - truth[name]
    print(f"{name:10s} RMS error {np.sqrt(np.mean(err[len(err) // 5:] ** 2)):.3g} "
          f"(truth RMS {np.sqrt(np.mean(truth[name] ** 2)):.3g})")
axes[0].legend()
axes[-1].set_xlabel("time [s]")
