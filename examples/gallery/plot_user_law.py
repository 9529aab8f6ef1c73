"""
A user law in 20 lines
======================

A new compiled law is one elementwise function and one frozen dataclass.
:func:`mrsuspension.control.register_law` makes the function a law kind of
both engines; :func:`mrsuspension.control.register_controller` names the
dataclass, so :func:`~mrsuspension.control.make_controller`, study files and
the CLI find it. The law here is a "groundhook plus skyhook" blend that
returns a desired force [N]; the inverse damper model turns it into a
current, and a semi-active damper only delivers the dissipative part.
"""
import os
from dataclasses import dataclass

import matplotlib.pyplot as plt
import numpy as np

from mrsuspension.control import (Controller, PackedLaw, controller_names, make_controller,
                                  register_controller, register_law)
from mrsuspension.roads import Bump
from mrsuspension.simulate import Scenario, simulate


def blend_law(p, cs, x, zr, u_old):  # x = [z_b, z_b - z_t, dz_b, dz_b - dz_t]
    dz_t = x[2] - x[3]
    return p[0] * x[2] - p[1] * dz_t  # desired force [N]


BLEND = register_law("sky_ground_blend", blend_law)


@register_controller("sky_ground_blend")
@dataclass(frozen=True)
class SkyGroundBlend(Controller):
    sky: float = 2500.0     # [N s/m]
    ground: float = 500.0   # [N s/m]

    def pack(self, plant, damper, control_dt, actuator=None):
        return PackedLaw(BLEND, np.array([self.sky, self.ground]))


# %%
# The new name is in the registry beside the built-in laws.
print("sky_ground_blend" in controller_names())

FAST = bool(os.environ.get("MRSUSPENSION_GALLERY_FAST"))
T_END = 0.8 if FAST else 1.5  # record length [s]
names = ("passive", "skyhook", "sky_ground_blend")
res = simulate([Scenario(controller=make_controller(n), road=Bump()) for n in names],
               t_end=T_END, dt=5e-4, control_dt=1e-3)

fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5), layout="constrained")
for i, name in enumerate(names):
    ax1.plot(res.time, res.body_acceleration[i], label=name)
    ax2.plot(res.time, res.tire_load[i], label=name)
ax1.set_ylabel("body acceleration [m/s²]")
ax2.set_ylabel("tyre dynamic load [N]")
ax2.set_xlabel("time [s]")
ax1.legend()
