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
``A1 = [[-1, 0], [-1, -1]]``, with an exact margin of 6.17258 s there. The
literature's LMI bounds for it: 4.472 s (Jensen) and 6.059 s (Wirtinger),
Seuret and Gouaisbaut, Automatica 2013, Table 1; 6.165 s (Bessel-Legendre,
N = 2), Seuret and Gouaisbaut, Systems & Control Letters 2015, Table 1.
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
# Each criterion's certified delay (bars) against the exact margin (dashed)
# and the values the literature reports for the same system (crosses).
literature = {"jensen": 4.472, "wirtinger": 6.059, "bessel_legendre_2": 6.165}
fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
ax.barh(criteria, [bounds[c].delay for c in criteria], color="C0", label="certified here")
ax.plot([literature[c] for c in criteria], criteria, "x", color="C3", ms=10, mew=2, label="literature")
ax.axvline(exact.margin, color="k", ls="--", label=f"exact margin {exact.margin:.4f} s")
ax.set_xlabel("largest certified delay [s]")
ax.legend(loc="lower left")
