"""
``pred_lqr`` under a 28 ms delay
================================

An actuator delay of 28 ms is a quarter of the wheel's period at 10 Hz: a
law acting on the measured state acts on the past. ``pred_lqr`` integrates
the car and the damper over the delay from the measured state, with the
currents already commanded but not yet applied, and applies a clipped LQR
law to the predicted state. Here it runs against skyhook (at 0 and 28 ms)
and the passive car on an ISO 8608 class B road at 20 m/s, the MR damper
replacing c_s. The record is one second, so the numbers illustrate only (the
report of ``mrsuspension reproduce`` measures on 20 s records and held-out
road seeds, and compares with the clairvoyant bound of
:mod:`mrsuspension.optimal.bound`, too slow for this page). Like every law
here it reads the simulator's true state: a simulation idealisation.
"""
import os

import matplotlib.pyplot as plt

from mrsuspension import Actuator
from mrsuspension.control import make_controller
from mrsuspension.roads import ISO8608Road
from mrsuspension.simulate import Scenario, simulate

FAST = bool(os.environ.get("MRSUSPENSION_GALLERY_FAST"))
T_END = 0.15 if FAST else 1.0  # record length [s]
road = ISO8608Road(road_class="B", speed=20.0, seed=100)
cases = [("passive", 0.0), ("skyhook", 0.0), ("skyhook", 0.028), ("pred_lqr", 0.028)]
scenarios = [Scenario(controller=make_controller(n), road=road, passive_damping=(n == "passive"),
                      actuator=Actuator(delay=d), label=f"{n}, {1e3 * d:.0f} ms") for n, d in cases]
# The predictor of pred_lqr is a loop over the delay's samples: on the numpy
# engine it is the slow part of this page (engine="numba" compiles it).
res = simulate(scenarios, t_end=T_END, dt=5e-4, control_dt=1e-3)

# %%
# Body acceleration of each case, and its RMS over the record.
fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
for i, sc in enumerate(scenarios):
    m = res.metrics(i)
    ax.plot(res.time, res.body_acceleration[i], lw=1,
            label=f"{sc.label}: RMS {m['body_acc_rms_m_s2']:.3f} m/s²")
    print(f"{sc.label:16s} a_b RMS {m['body_acc_rms_m_s2']:.3f} m/s², "
          f"tyre load RMS {m['tire_load_rms_N']:.0f} N")
ax.set_xlabel("time [s]")
ax.set_ylabel("body acceleration [m/s²]")
ax.legend(fontsize=8)
