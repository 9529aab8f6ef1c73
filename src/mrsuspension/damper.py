"""Sigmoid MR damper (Eq. 1-2): force, inverse model, semi-active constraint.

All functions are elementwise: they take scalars (inside the compiled kernel)
or arrays over a batch (the numpy reference path), and ``pd`` is the damper's
parameter vector in :data:`DAMPER_FIELDS` order (``SigmoidDamper.as_array``),
shape (8,) or (8, n). One definition serves both paths.

Sign convention: ``x`` is the damper stroke z_b - z_t [m], ``v`` its rate
dz_b - dz_t [m/s]; a positive force resists extension (see :mod:`.model`).
"""
from __future__ import annotations

import numpy as np

from .errors import ParameterError
from .mathfn import tanh
from .params import SIGMOID_FIELDS, SigmoidDamper

__all__ = ["DAMPER_FIELDS", "sigmoid_force", "sigmoid_force_exp", "passive_force",
           "damper_force", "inverse_current", "force", "inverse"]

#: Row order of the damper parameter vector.
DAMPER_FIELDS = SIGMOID_FIELDS

#: Below this |dF/dI| [N/A] the current has no authority and the inverse returns 0 A.
_MIN_AUTHORITY = 1e-9


def sigmoid_force(current, x, v, pd):
    """Eq. 1 with Eq. 2, in the overflow-free tanh form [N].

    ``F = (b1 I + c1) tanh(a w / 2) + (b2 I + c2) w + f0``, ``w = v + k0 x``.
    (1 - e^{-aw}) / (1 + e^{-aw}) = tanh(a w / 2) exactly (docs/errata.md §2);
    the tanh is the package's (:func:`mrsuspension.mathfn.tanh`, within 3 ulp),
    so every engine rounds it the same way.
    """
    w = v + pd[1] * x
    return (pd[3] * current + pd[5]) * tanh(0.5 * pd[0] * w) + (pd[4] * current + pd[6]) * w + pd[2]


def sigmoid_force_exp(current, x, v, pd):
    """Eq. 1 exactly as printed, with exponentials. Overflows to NaN for
    ``|w|`` beyond about 0.84 m/s; kept only to test the tanh form against it."""
    w = v + pd[1] * x
    e = np.exp(-pd[0] * w)
    return (pd[3] * current + pd[5]) * (1.0 - e) / (1.0 + e) + (pd[4] * current + pd[6]) * w + pd[2]


def passive_force(force_, v):
    """Semi-active constraint: a damper only dissipates, ``F * v >= 0``.

    Where the Sigmoid model (through its offset f0 or its hysteresis term
    k0 x) would push with the motion, the damper gives no force.
    """
    return force_ * (force_ * v >= 0.0)


def damper_force(current, x, v, pd):
    """Force the damper applies at coil current ``current`` [A]: Eq. 1-2
    followed by the semi-active constraint [N]."""
    return passive_force(sigmoid_force(current, x, v, pd), v)


def inverse_current(desired, x, v, pd):
    """Current [A] that makes the Sigmoid force equal ``desired`` [N], clipped
    to ``[0, max_current]``.

    Eq. 1-2 are affine in I: F = I (b1 th + b2 w) + (c1 th + c2 w + f0), with
    th = tanh(a w / 2). Where the desired force asks for energy input
    (``desired * v < 0``) the best a semi-active damper can do is its
    minimum-current force, so the current is 0 A (docs/errata.md §2).
    """
    w = v + pd[1] * x
    th = tanh(0.5 * pd[0] * w)
    slope = pd[3] * th + pd[4] * w
    base = pd[5] * th + pd[6] * w + pd[2]
    has_authority = np.abs(slope) > _MIN_AUTHORITY
    safe = slope + (1.0 - has_authority)         # avoids 0/0 where there is no authority
    current = (desired - base) / safe
    current = np.minimum(np.maximum(current, 0.0), pd[7])
    return current * has_authority * (desired * v >= 0.0)


def _pd(damper: SigmoidDamper | None) -> np.ndarray:
    return (damper or SigmoidDamper()).as_array()


def force(current, x, v, damper: SigmoidDamper | None = None, *, passive: bool = True):
    """Damper force [N] for arrays of current [A], stroke [m] and stroke rate [m/s].

    Convenience wrapper of :func:`damper_force` taking a :class:`SigmoidDamper`
    (Table 3 when omitted). ``passive=False`` returns Eq. 1 without the
    semi-active constraint.
    """
    pd = _pd(damper)
    c, xx, vv = (np.asarray(a, dtype=float) for a in (current, x, v))
    if np.any(c < 0) or np.any(c > pd[7]):
        raise ParameterError(f"`current` must lie in [0, {pd[7]:g}] A; clip it or raise `max_current`")
    f = sigmoid_force(c, xx, vv, pd)
    return passive_force(f, vv) if passive else f


def inverse(desired, x, v, damper: SigmoidDamper | None = None):
    """Current [A] for a desired force [N]; wrapper of :func:`inverse_current`."""
    pd = _pd(damper)
    return inverse_current(*(np.asarray(a, dtype=float) for a in (desired, x, v)), pd)
