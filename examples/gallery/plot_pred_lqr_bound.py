"""
``pred_lqr`` against the clairvoyant bound
==========================================

The clairvoyant bound is the best commanded-current history found for a
road known in advance (:func:`mrsuspension.optimal.bound.optimal_bound`:
direct multiple shooting with CasADi, solved by IPOPT). No controller can
know the road ahead, so the bound measures how much a real law leaves on the
table. Here: ISO 8608 class B at 20 m/s, 28 ms of actuator delay, the MR
damper replacing c_s, a record of one second (long enough to show the
comparison, far too short to measure it: the report of
``mrsuspension reproduce`` uses 5 s and held-out road seeds). IPOPT starts
from the ``pred_lqr`` history only, which keeps the page quick; the bound
found is a local optimum.
"""
import os

import matplotlib.pyplot as plt

from mrsuspension import Actuator
from mrsuspension.control import make_controller
from mrsuspension.optimal.bound import optimal_bound
from mrsuspension.roads import ISO8608Road
from mrsuspension.simulate import Scenario, simulate

FAST = bool(os.environ.get("MRSUSPENSION_GALLERY_FAST"))
T_END = 0.3 if FAST else 1.0  # record length [s]
road = ISO8608Road(road_class="B", speed=20.0, seed=100)
act = Actuator(delay=0.028)


def scenario(name):
    return Scenario(controller=make_controller(name), road=road, actuator=act, passive_damping=False)


bound = optimal_bound(scenario("passive"), t_end=T_END, dt=5e-4, starts=("pred_lqr",),
                      max_iter=100 if FAST else 300, workers=1)
names = ("passive", "skyhook", "pred_lqr")
res = simulate([scenario(n) for n in names], t_end=T_END, dt=5e-4, control_dt=1e-3)

print(f"bound: {bound.status}, a_b RMS {bound.metrics['body_acc_rms_m_s2']:.3f} m/s²")
for i, n in enumerate(names):
    a = res.metrics(i)["body_acc_rms_m_s2"]
    print(f"{n:8s} a_b RMS {a:.3f} m/s² ({a / bound.metrics['body_acc_rms_m_s2'] - 1:+.0%} from the bound)")

# %%
# The commanded currents of ``pred_lqr`` and of the bound.
fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
ax.step(res.time, res.current_command[2], where="post", label="pred_lqr")
ax.step(bound.time, bound.current, where="post", label="clairvoyant bound")
ax.set_xlabel("time [s]")
ax.set_ylabel("commanded current [A]")
ax.legend()
