"""
The exact delay margin against the LMI bounds
=============================================

For a linear delay system ``dx/dt = A0 x(t) + A1 x(t - h)``,
:func:`mrsuspension.design.delay_margin` finds the exact delay margin from
the imaginary-axis crossings of the characteristic roots, and
:func:`mrsuspension.design.max_certified_delay` finds the largest delay that
a Lyapunov-Krasovskii LMI certifies (Jensen, Wirtinger, Bessel-Legendre of
order 2), solved with cvxpy and Clarabel. An LMI can only be conservative:
each bound lies below the exact margin.

The system is the benchmark of Gu, Kharitonov and Chen (*Stability of
Time-Delay Systems*, Birkhäuser 2003), ``A0 = [[-2, 0], [0, -0.9]]``,
``A1 = [[-1, 0], [-1, -1]]``. The literature gives an exact margin of
6.1725 s and bounds of 4.472 s (Jensen), 6.059 s (Wirtinger, Seuret and
Gouaisbaut 2013) and 6.165 s (Bessel-Legendre N = 2, Seuret and Gouaisbaut
2015).
"""
import matplotlib.pyplot as plt
import numpy as np

from mrsuspension.design import delay_margin, max_certified_delay

A0 = np.array([[-2.0, 0.0], [0.0, -0.9]])
A1 = np.array([[-1.0, 0.0], [-1.0, -1.0]])
criteria = ("jensen", "wirtinger", "bessel_legendre_2")

exact = delay_margin(A0, A1)
bounds = {c: max_certified_delay(A0, A1, criterion=c) for c in criteria}
print(f"exact margin {exact.margin:.5g} s ({exact.status})")
for c, b in bounds.items():
    print(f"{c:18s} {b.delay:.5g} s = {100 * b.delay / exact.margin:.1f} % of the margin ({b.status})")

# %%
# Left: each criterion's certified delay against the exact margin. Right: the
# LMI's normalised feasibility margin at the scan points (positive:
# certified); each curve leaves the positive side before the exact margin.
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8), layout="constrained")
ax1.barh(criteria, [bounds[c].delay for c in criteria], color="C0")
ax1.axvline(exact.margin, color="k", ls="--", label=f"exact margin {exact.margin:.4f} s")
ax1.set_xlabel("largest certified delay [s]")
ax1.legend(loc="lower left")
for j, c in enumerate(criteria):
    h, m = np.array(bounds[c].scan, dtype=float).T
    ax2.plot(h, m, "o-", color=f"C{j}", label=c)
ax2.axhline(0.0, color="grey", lw=0.8)
ax2.axvline(exact.margin, color="k", ls="--")
ax2.set_xlabel("delay h [s]")
ax2.set_ylabel("LMI margin (normalised)")
ax2.legend()
