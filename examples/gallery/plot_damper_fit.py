"""
Identify a damper from rig loops
================================

``examples/damper_loops.csv`` holds force-displacement loops of a damper
driven at 1 Hz, 25 mm, at several constant currents (synthetic: Eq. 1-2 with
Table 3's parameters and 5 N of noise, so the truth is known).
:func:`mrsuspension.lab.fit_sigmoid` fits the sigmoid model of Eq. 1-2 to all
loops at once and per current, and keeps the better fit.
"""
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from mrsuspension import damper
from mrsuspension.lab import fit_sigmoid, read_record

try:
    here = Path(__file__).resolve().parent
except NameError:  # run by sphinx-gallery, from this folder
    here = Path.cwd()
rec = read_record(here.parent / "damper_loops.csv",
                  required=("time", "displacement", "velocity", "current", "force"))
c = rec.columns
res = fit_sigmoid(c["displacement"], c["velocity"], c["force"], c["current"])
print(res.reason)
for name, est in res.fit.estimates.items():
    print(f"{name:3s} = {est.value:10.4g}  [{est.ci_low:.4g}, {est.ci_high:.4g}] {est.unit}")

# %%
# Measured points and the fitted model, force against velocity, per current.
fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
for j, level in enumerate(res.groups):
    m = np.abs(res.current - level) < 0.02
    model = damper.force(res.current[m], res.displacement[m], res.velocity[m], res.damper,
                         passive=False)
    order = np.argsort(res.velocity[m])
    ax.plot(res.velocity[m], res.force[m], ".", ms=2, color=f"C{j}", alpha=0.4)
    ax.plot(res.velocity[m][order], model[order], "-", color=f"C{j}", label=f"{level:.2f} A")
ax.set_xlabel("stroke rate [m/s]")
ax.set_ylabel("damper force [N]")
ax.legend(title="current")
ax.set_title(f"Eq. 1-2 fitted ({res.best}): RMSE {res.fit.rmse:.1f} N")
