"""
A small sweep and its variance shares
=====================================

A study crosses Controller I's actual delay with its design delay and the
sprung mass, on an ISO 8608 class C road. :func:`mrsuspension.sweep.run_sweep`
runs it into a folder (resumable chunk by chunk; a dask cluster runs the
chunks in parallel), and :func:`mrsuspension.sweep.make_report` ranks the
axes by their main-effect index ``S = Var(E[Y|X]) / Var(Y)``: on a full grid,
the share of the variance of a metric that each axis explains alone.
"""
import os
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

from mrsuspension.sweep import make_report, parse_study

FAST = bool(os.environ.get("MRSUSPENSION_GALLERY_FAST"))
study = parse_study(f"""
[study]
name = "gallery"
t_end_s = {0.6 if FAST else 1.2}
dt_ms = 0.5
control_dt_ms = 1.0
metrics_start_s = 0.2
engine = "numpy"

[base.controller]
name = "dd_smc"

[base.road]
type = "iso8608"
road_class = "C"
speed_km_per_h = 72
seed = 2022

[axes]
actuator.delay_ms = [0, 20, 40]
controller.design_delay_ms = [0, 28]
vehicle.sprung_mass_kg = [280, 400]

[metrics]
keep = ["body_acc_rms_m_s2", "tire_load_rms_N"]
""")

from mrsuspension.sweep import run_sweep  # noqa: E402

with tempfile.TemporaryDirectory() as tmp:
    out = Path(tmp) / "sweep"
    run_sweep(study, out, workers=1, progress=None)
    report = make_report(out, plots=False)

print(f"{report.n_scenarios} scenarios, {report.n_diverged} diverged ({report.status})")
for row in report.ranking:
    print(f"{row['axis']:28s} S = {row['S']:.3f}")

# %%
# Main-effect index of each axis, per metric.
metrics = list(report.sensitivity)
axes_keys = list(next(iter(report.sensitivity.values())))
fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
width = 0.8 / len(metrics)
for j, m in enumerate(metrics):
    ax.bar([k + j * width for k in range(len(axes_keys))],
           [report.sensitivity[m][a]["S"] for a in axes_keys], width, label=m)
ax.set_xticks([k + 0.4 - width / 2 for k in range(len(axes_keys))], axes_keys)
ax.set_ylabel("main-effect index S")
ax.set_ylim(0, 1)
ax.legend()
