"""
Passive against skyhook on a bump
=================================

The quarter car of Table 3 drives over the cosine bump of Eq. 21 (6 cm high,
2 m long, 40 km/h) with the passive damper c_s and with a skyhook law on the
MR damper. One call to :func:`mrsuspension.simulate.simulate` runs both
scenarios as one batch.
"""
import os

import matplotlib.pyplot as plt

from mrsuspension.control import make_controller
from mrsuspension.roads import Bump
from mrsuspension.simulate import Scenario, simulate

FAST = bool(os.environ.get("MRSUSPENSION_GALLERY_FAST"))
T_END = 0.8 if FAST else 1.5  # record length [s]

names = ("passive", "skyhook")
scenarios = [Scenario(controller=make_controller(n), road=Bump(), label=n) for n in names]
# A plant step of 0.5 ms (the default is 0.1 ms) keeps the page quick; the
# bump peaks move by less than 0.5 %.
res = simulate(scenarios, t_end=T_END, dt=5e-4, control_dt=1e-3)

# %%
# Body acceleration and suspension deflection of both scenarios.
fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5), layout="constrained")
for i, name in enumerate(names):
    ax1.plot(res.time, res.body_acceleration[i], label=name)
    ax2.plot(res.time, 1e3 * res.suspension_deflection[i], label=name)
ax1.set_ylabel("body acceleration [m/s²]")
ax2.set_ylabel("deflection [mm]")
ax2.set_xlabel("time [s]")
ax1.legend()
ax1.set_title("Bump of Eq. 21 at 40 km/h")

# %%
# The running metrics of each scenario (SI units in every key).
for i, name in enumerate(names):
    m = res.metrics(i)
    print(f"{name:8s} peak a_b {m['body_acc_peak_m_s2']:.2f} m/s², "
          f"deflection peak {1e3 * m['deflection_peak_m']:.1f} mm, status {m['status']}")
