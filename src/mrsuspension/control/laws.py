"""Control laws as elementwise step functions: the one definition of every
controller's arithmetic, shared by the numpy reference engine and the
compiled kernel.

Each law has the signature ``law(p, cs, x, zr, u_old) -> y`` where

* ``p``  -- the controller's parameter vector, shape (P,) or (P, n),
* ``cs`` -- its internal state, shape (S,) or (S, n), updated in place,
* ``x``  -- the measured state [z_b, z_b - z_t, dz_b, dz_b - dz_t], (4,) or (4, n),
* ``zr`` -- the road height [m] (the paper's Eq. 11 uses it),
* ``u_old`` -- the law's own output ``window`` samples ago (0 before that);
  the simulator keeps that ring buffer, so laws need no per-step allocation,
* ``y``  -- a desired damper force [N], or a coil current [A] for the laws
  whose :data:`OUTPUTS_CURRENT` entry is true.

Only arithmetic, ``np.minimum``/``np.maximum`` and row indexing are used, so
the same source runs on scalars under numba and on (n,) rows under numpy.
"""
from __future__ import annotations

import numpy as np

from .._layout import Layout
from ..damper import inverse_current
from .preview import PREVIEW_AT
from .predict import (PRED_LAYOUT, PRED_RING, PRED_STATE, predict_over_delay, predicted_body_acc,
                      push_command, road_velocity_update)

__all__ = ["KIND_NONE", "KIND_FIXED_CURRENT", "KIND_SMC", "KIND_LINEAR", "KIND_ONOFF_SKYHOOK",
           "KIND_ADD", "KIND_PREDICTIVE", "KIND_SH_ADD", "KIND_OPEN_LOOP", "KIND_PYTHON",
           "BUILTIN_KINDS", "SCALAR_KINDS", "OUTPUTS_CURRENT", "apply_law", "P_MAX", "S_MAX",
           "SMC_LAYOUT", "smc_law", "sh_add_law", "predictive_law", "predictive_decision", "sh_add_switch"]

KIND_NONE = 0            # no controllable damper (passive c_s alone)
KIND_FIXED_CURRENT = 1   # MR damper at a fixed current
KIND_SMC = 2             # Controller I, Controller II, Smith (one base law)
KIND_LINEAR = 3          # u = g . x: continuous skyhook, groundhook, hybrid, clipped LQR
KIND_ONOFF_SKYHOOK = 4   # I = I_max if dz_b (dz_b - dz_t) > 0
KIND_ADD = 5             # I = I_max if ddz_b (dz_b - dz_t) > 0 (Savaresi et al. 2005)
KIND_PREDICTIVE = 6      # a law on the state predicted over the delay (pred_lqr, pred_skyhook, pred_sh_add)
KIND_SH_ADD = 7          # mixed skyhook-ADD (Savaresi & Spelta 2007)
KIND_OPEN_LOOP = 8       # a commanded-current sequence; the engine reads it from the packed profile
KIND_PYTHON = 9          # a plain-Python callable; the numpy engine calls it

#: Kinds whose law this module defines (user laws registered later get kinds >= 100).
BUILTIN_KINDS = tuple(range(10))

#: Whether a kind's output is a current [A] (True) or a desired force [N].
OUTPUTS_CURRENT = (False, True, False, False, True, True, True, True, True, False)

#: Kinds whose law loops over integers (the predictor): the numpy engine runs
#: them scenario by scenario on scalars instead of on batch rows.
SCALAR_KINDS = (KIND_PREDICTIVE,)

# Padded parameter- and state-vector lengths of a batch. The mpc law's condensed
# QP (control/mpc.py: MPC_N_PARAMS, MPC_N_STATE) sets them; it checks them at import.
P_MAX = 640
# The state ends with the preview channel's window-length slot (control/preview.py;
# batches with a preview source add the window after it).
S_MAX = PREVIEW_AT + 1
if PRED_STATE + PRED_RING > PREVIEW_AT:  # pragma: no cover - layout guard
    raise ImportError("the predictor's ring overlaps the preview slot (control/preview.py)")

# Parameter layout of the sliding-mode family (offsets into p).
SMC_LAYOUT = Layout(H=0, K=4, alpha=8, beta=9, mu=10, hb_inv=11, he=12, hb=13, use_comp=14,
                    use_smith=15, has_window=16, dt=17, hak=18, phin=22, phi=38, gamma=54,
                    phin_gamma=58, gamma_e=62)
# State layout: 0 = P (Eq. 6), 1 = sum of the commands in the window, 2..5 = in-flight
# part of the Smith prediction, 6 = last switching function s (for inspection).


def _dot4(p, off, v):
    return p[off] * v[0] + p[off + 1] * v[1] + p[off + 2] * v[2] + p[off + 3] * v[3]


def smc_law(p, cs, x, zr, u_old):
    """The sliding-mode family of Eq. 5-11 in discrete time (sample ``dt``).

    * Switching function, Eq. 5: s = H xh + HB dt sum(u over the last tau_d) + P
      (the compensator term only for Controller I, ``use_comp`` = 1).
    * Compensator, Eq. 6: dP = -H(A + BK) xh, forward Euler at the sample time.
    * Reaching law, Eq. 7-8, and control law, Eq. 11:
      u = K xh - (HB)^-1 [HE z_r + alpha sat(s/mu) + beta s].
    * Smith (``use_smith`` = 1): xh = Phi^N x + z + Gamma_E z_r, the state
      predicted tau_d = N dt ahead from the model and the commands in flight,
      z_k = sum_{j=k-N}^{k-1} Phi^{k-1-j} Gamma u_j updated recursively
      z_{k+1} = Phi z_k + Gamma u_k - Phi^N Gamma u_{k-N}. Otherwise xh = x.
    """
    L = SMC_LAYOUT
    sm = p[L["use_smith"]]
    ph = L["phin"]
    # Copies, not views: cs[2:6] are overwritten below, and on the numpy path a
    # row cs[2] is a view that would change under the later z updates.
    z0 = 1.0 * cs[2]
    z1 = 1.0 * cs[3]
    z2 = 1.0 * cs[4]
    z3 = 1.0 * cs[5]
    ge = L["gamma_e"]
    xp0 = p[ph] * x[0] + p[ph + 1] * x[1] + p[ph + 2] * x[2] + p[ph + 3] * x[3] + z0 + p[ge] * zr
    xp1 = p[ph + 4] * x[0] + p[ph + 5] * x[1] + p[ph + 6] * x[2] + p[ph + 7] * x[3] + z1 + p[ge + 1] * zr
    xp2 = p[ph + 8] * x[0] + p[ph + 9] * x[1] + p[ph + 10] * x[2] + p[ph + 11] * x[3] + z2 + p[ge + 2] * zr
    xp3 = p[ph + 12] * x[0] + p[ph + 13] * x[1] + p[ph + 14] * x[2] + p[ph + 15] * x[3] + z3 + p[ge + 3] * zr
    xh0 = sm * xp0 + (1.0 - sm) * x[0]
    xh1 = sm * xp1 + (1.0 - sm) * x[1]
    xh2 = sm * xp2 + (1.0 - sm) * x[2]
    xh3 = sm * xp3 + (1.0 - sm) * x[3]
    xh = (xh0, xh1, xh2, xh3)
    dt = p[L["dt"]]
    s = _dot4(p, L["H"], xh) + p[L["use_comp"]] * p[L["hb"]] * dt * cs[1] + cs[0]
    mu = p[L["mu"]]
    sat = np.minimum(np.maximum(s / mu, -1.0), 1.0)
    u = _dot4(p, L["K"], xh) - p[L["hb_inv"]] * (p[L["he"]] * zr + p[L["alpha"]] * sat + p[L["beta"]] * s)
    # Updates for the next sample.
    hw = p[L["has_window"]]
    leaving = hw * u_old + (1.0 - hw) * u      # with no window the command leaves at once
    cs[0] = cs[0] - dt * _dot4(p, L["hak"], xh)
    cs[1] = cs[1] + u - leaving
    phi = L["phi"]
    g = L["gamma"]
    pg = L["phin_gamma"]
    cs[2] = p[phi] * z0 + p[phi + 1] * z1 + p[phi + 2] * z2 + p[phi + 3] * z3 + p[g] * u - p[pg] * leaving
    cs[3] = p[phi + 4] * z0 + p[phi + 5] * z1 + p[phi + 6] * z2 + p[phi + 7] * z3 + p[g + 1] * u - p[pg + 1] * leaving
    cs[4] = p[phi + 8] * z0 + p[phi + 9] * z1 + p[phi + 10] * z2 + p[phi + 11] * z3 + p[g + 2] * u - p[pg + 2] * leaving
    cs[5] = p[phi + 12] * z0 + p[phi + 13] * z1 + p[phi + 14] * z2 + p[phi + 15] * z3 + p[g + 3] * u - p[pg + 3] * leaving
    cs[6] = s
    return u


def linear_law(p, cs, x, zr, u_old):
    """u = g . x (p[0:4] = g): skyhook c dz_b, groundhook -c dz_t, hybrid, clipped LQR -K x."""
    return _dot4(p, 0, x)


def fixed_current_law(p, cs, x, zr, u_old):
    """A constant coil current p[0] [A] (the passive MR damper)."""
    return p[0] + 0.0 * x[0]


def onoff_skyhook_law(p, cs, x, zr, u_old):
    """On-off skyhook: I = p[0] (I_max) when dz_b (dz_b - dz_t) > 0, else 0 A."""
    return p[0] * (x[2] * x[3] > 0.0)


def add_law(p, cs, x, zr, u_old):
    """Acceleration-driven damper (Savaresi, Silani & Bittanti 2005):
    I = I_max when ddz_b (dz_b - dz_t) > 0. The body acceleration is the
    backward difference of dz_b over the sample time p[1]; cs[0] holds the last
    dz_b and cs[1] = 1 once it is valid."""
    acc = (x[2] - cs[0]) / p[1] * cs[1]
    cs[0] = x[2] + 0.0 * cs[0]
    cs[1] = 1.0 + 0.0 * cs[1]
    return p[0] * (acc * x[3] > 0.0)


def sh_add_switch(dzb, ddzb, dv, alpha):
    """The mixed skyhook-ADD rule of Savaresi & Spelta (2007): 1.0 for the
    maximum damping, 0.0 for the minimum.

    Where dz_b^2 <= alpha^2 ddz_b^2 (the high-frequency band, acceleration
    dominant) the ADD rule decides (ddz_b dv > 0); elsewhere the skyhook
    rule (dz_b dv > 0). ``alpha`` [s] sets the crossover (about 1/omega of
    the frequency where the two rules filter alike).
    """
    add_band = (dzb * dzb - alpha * alpha * ddzb * ddzb) <= 0.0
    return add_band * (ddzb * dv > 0.0) + (1.0 - add_band) * (dzb * dv > 0.0)


def sh_add_law(p, cs, x, zr, u_old):
    """Mixed skyhook-ADD (Savaresi & Spelta 2007), on-off: I = p[0] (I_max)
    or 0 A. p[1] = sample time [s], p[2] = alpha [s]. The body acceleration
    is the backward difference of the measured body velocity (cs[0] = last
    dz_b, cs[1] = 1 once valid), as in :func:`add_law`."""
    acc = (x[2] - cs[0]) / p[1] * cs[1]
    cs[0] = x[2] + 0.0 * cs[0]
    cs[1] = 1.0 + 0.0 * cs[1]
    return p[0] * sh_add_switch(x[2], acc, x[3], p[2])


def predictive_law(p, cs, x, zr, u_old):
    """A law acting on the state predicted over the actuator delay.

    :func:`.predict.predict_over_delay` integrates the nonlinear car and
    damper from the measured state over the delay with the currents already
    commanded but not yet applied (this law's own ring buffer in ``cs``) and
    the actuator lag, the road extrapolated from a filtered road-velocity
    estimate. On the predicted state x^ the base law gives the current:

    * ``mode`` 0: the desired force g . x^ (pred_lqr: g = -K; pred_skyhook:
      g = [0, 0, c_sky, 0]) through the inverse damper model at x^;
    * ``mode`` 1: the mixed skyhook-ADD rule on x^ and the predicted body
      acceleration.

    The new current enters the ring buffer; it reaches the damper one delay
    later, when the car is (as predicted) in x^.
    """
    road_velocity_update(p, cs, zr)
    xh0, xh1, xh2, xh3, cur, i_next = predict_over_delay(p, cs, x, zr)
    return predictive_decision(p, cs, xh0, xh1, xh2, xh3, cur, i_next)


def predictive_decision(p, cs, xh0, xh1, xh2, xh3, cur, i_next):
    """The second half of :func:`predictive_law`: the base law's current at the
    predicted state ``xh`` with the applied current ``cur`` then, entered into
    the ring with the next applied-current estimate ``i_next``. (The compiled
    kernel predicts a lane group at once and calls this lane by lane.)"""
    L = PRED_LAYOUT
    pd = p[L["pd"]:L["pd"] + 8]
    f_lin = p[L["g"]] * xh0 + p[L["g"] + 1] * xh1 + p[L["g"] + 2] * xh2 + p[L["g"] + 3] * xh3
    i_lin = inverse_current(f_lin, xh1, xh3, pd)
    acc = predicted_body_acc(p, xh1, xh3, cur)
    i_sw = p[L["imax"]] * sh_add_switch(xh2, acc, xh3, p[L["alpha"]])
    mode = p[L["mode"]]
    current = (mode == 0.0) * i_lin + (mode != 0.0) * i_sw
    push_command(p, cs, current, i_next)
    return current


def none_law(p, cs, x, zr, u_old):
    """No controllable damper: passive suspension with c_s alone."""
    return 0.0 * x[0]


def apply_law(kind, p, cs, x, zr, u_old):
    """Dispatch on the controller kind (an int); the simulator's only entry point."""
    if kind == KIND_SMC:
        return smc_law(p, cs, x, zr, u_old)
    if kind == KIND_LINEAR:
        return linear_law(p, cs, x, zr, u_old)
    if kind == KIND_FIXED_CURRENT:
        return fixed_current_law(p, cs, x, zr, u_old)
    if kind == KIND_ONOFF_SKYHOOK:
        return onoff_skyhook_law(p, cs, x, zr, u_old)
    if kind == KIND_ADD:
        return add_law(p, cs, x, zr, u_old)
    if kind == KIND_PREDICTIVE:
        return predictive_law(p, cs, x, zr, u_old)
    if kind == KIND_SH_ADD:
        return sh_add_law(p, cs, x, zr, u_old)
    # KIND_NONE; KIND_OPEN_LOOP and KIND_PYTHON never reach here (the engine
    # supplies their output); unknown kinds are refused when a batch is packed.
    return none_law(p, cs, x, zr, u_old)
