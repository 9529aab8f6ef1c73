"""
The delay sweep of Controller I
===============================

Controller I of the paper (``dd_smc``, the delay-dependent sliding mode
law designed for 28 ms) against an actuator delay growing from 0 to 60 ms,
on the bump of Eq. 21. All delays run as one batch; the passive car is the
reference.
"""
import os

import matplotlib.pyplot as plt
import numpy as np

from mrsuspension import Actuator
from mrsuspension.control import make_controller
from mrsuspension.roads import Bump
from mrsuspension.simulate import Scenario, simulate

FAST = bool(os.environ.get("MRSUSPENSION_GALLERY_FAST"))
T_END = 0.8 if FAST else 1.5  # record length [s]
delays_ms = np.array([0, 10, 20, 28, 40, 60] if not FAST else [0, 28, 60])

scenarios = [Scenario(controller=make_controller("dd_smc", design_delay=0.028), road=Bump(),
                      actuator=Actuator(delay=d / 1e3, max_delay=0.1)) for d in delays_ms]
scenarios.append(Scenario(road=Bump(), label="passive"))
res = simulate(scenarios, t_end=T_END, dt=5e-4, control_dt=1e-3)

peak = np.array([res.metrics(i)["body_acc_peak_m_s2"] for i in range(len(scenarios))])
rms = np.array([res.metrics(i)["body_acc_rms_m_s2"] for i in range(len(scenarios))])

# %%
# Peak and RMS body acceleration against the delay; the dashed lines are the
# passive car.
fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
ax.plot(delays_ms, peak[:-1], "o-", label="dd_smc: peak")
ax.plot(delays_ms, rms[:-1], "s-", label="dd_smc: RMS")
ax.axhline(peak[-1], ls="--", color="C0", lw=1, label="passive: peak")
ax.axhline(rms[-1], ls="--", color="C1", lw=1, label="passive: RMS")
ax.set_xlabel("actuator delay [ms]")
ax.set_ylabel("body acceleration [m/s²]")
ax.legend()
ax.set_title("Controller I (designed for 28 ms) on the bump")

for d, p, r, s in zip(delays_ms, peak, rms, res.status):
    print(f"{d:3d} ms: peak {p:.2f} m/s², RMS {r:.3f} m/s² ({s})")
