"""The state predictor over the actuator delay, elementwise.

A current commanded now reaches the damper one delay tau later, so a law
that acts on the present state acts on a state that is gone by then. The
predictor integrates the *nonlinear* car and damper (the same RK4 step as the
simulator, :func:`mrsuspension.dynamics.rk4_step`, with the Sigmoid damper and
the semi-active clip at every stage) from the measured state over the delay,
with

* the currents already commanded but not yet applied, which the law keeps in
  a ring buffer of its own in the controller state ``cs`` (they are exactly
  what the actuator's delay line holds),
* the actuator's asymmetric first-order lag, from the law's own estimate of
  the applied current (exact for a held command: see
  :func:`mrsuspension.actuator.lag_step`),
* the road extrapolated linearly from a filtered road-velocity estimate
  (holding the road constant would miss a bump's rise over the delay), or,
  where the engine gives the law a preview window (:mod:`.preview`), the
  window's road (linear between its points, then the velocity estimate
  past its end).

With a model equal to the plant, a delay that is a whole number of
controller samples, predictor substeps equal to the plant steps and a road
whose velocity is constant over the horizon, the prediction equals the
plant's state one delay later to rounding (``tests/test_predict.py``).

Parameter layout (offsets into the law's parameter vector ``p``)
-----------------------------------------------------------------
``mode`` (0: linear force law, 1: mixed skyhook-ADD), ``g`` (4 gains of
the force law), ``imax`` [A], ``n_pred`` (horizon in controller samples),
``n_sub`` (RK4 substeps per sample), ``h`` (substep [s]), ``gr``/``gf``
(lag gains per substep), ``pv`` (the model's plant vector,
:data:`mrsuspension.dynamics.PLANT_FIELDS`: its tyre contact and stops included),
``pd`` (8 damper parameters of the model), ``beta_v`` (road-velocity filter
gain per sample), ``dtc`` (sample time [s]), ``alpha`` (skyhook-ADD
crossover [s]).

Controller-state layout
-----------------------
0 ring position, 1 applied-current estimate [A], 2 road-velocity estimate
[m/s], 3 last road height [m], 4 "last height valid", 5..7 spare, then the
ring of the last ``n_pred`` commanded currents (oldest first from the
position).
"""
from __future__ import annotations

from .._layout import Layout, ring_value
from ..actuator import lag_step
from ..damper import damper_force
from ..dynamics import PLANT_FIELDS, rk4_step
from .preview import window_points, window_road

__all__ = ["PRED_LAYOUT", "PRED_STATE", "PRED_RING", "predict_over_delay", "predict_extrapolated",
           "predict_tabled", "road_ahead",
           "predicted_body_acc", "road_velocity_update", "push_command"]

#: Rows of the model's plant vector in the parameters.
PRED_NPV = len(PLANT_FIELDS)
PRED_LAYOUT = Layout(mode=0, g=1, imax=5, n_pred=6, n_sub=7, h=8, gr=9, gf=10, pv=11, pd=11 + PRED_NPV,
                     beta_v=19 + PRED_NPV, dtc=20 + PRED_NPV, alpha=21 + PRED_NPV)
#: Length of the parameter vector of the predictive laws.
PRED_N_PARAMS = 22 + PRED_NPV
#: Offset of the ring buffer in the controller state.
PRED_STATE = 8
#: Longest horizon in controller samples (120 ms at the default 1 ms sample).
PRED_RING = 120


def predict_over_delay(p, cs, x, zr):
    """State of the car ``n_pred`` controller samples ahead.

    Parameters
    ----------
    p : array
        The law's parameters (layout in the module docstring).
    cs : array
        The law's state: ring of in-flight currents, applied-current and
        road-velocity estimates (read only here).
    x : 4 values
        Measured state [z_b, z_b - z_t, dz_b, dz_b - dz_t] now.
    zr : float
        Road height now [m].

    Returns
    -------
    (x0, x1, x2, x3, current, current_next)
        Predicted state one horizon ahead, the applied current then, and the
        applied current one sample from now (the law's next estimate).
    """
    L = PRED_LAYOUT
    n_pred = int(p[L["n_pred"]])
    n_sub = int(p[L["n_sub"]])
    h = p[L["h"]]
    gr = p[L["gr"]]
    gf = p[L["gf"]]
    pv = p[L["pv"]:L["pd"]]
    pd = p[L["pd"]:L["pd"] + 8]
    vr = cs[2]
    pos = int(cs[0])
    if window_points(cs) == 0:
        return predict_extrapolated(x[0], x[1], x[2], x[3], cs[1], vr, zr, cs[PRED_STATE:], pos, n_pred, n_sub,
                                    h, gr, gf, pv, pd)
    x0 = x[0]
    x1 = x[1]
    x2 = x[2]
    x3 = x[3]
    cur = cs[1]
    cur_next = cur
    t = 0.0
    dtc = p[L["dtc"]]
    for m in range(n_pred):
        target = cs[PRED_STATE + (pos + m) % n_pred]
        for s in range(n_sub):
            z0, zm, z1 = _window_heights(cs, t, h, zr, vr, dtc)
            x0, x1, x2, x3, cur = _substep(x0, x1, x2, x3, cur, target, gr, gf, h, z0, zm, z1, pv, pd)
            t = t + h
        if m == 0:
            cur_next = cur
    return x0, x1, x2, x3, cur, cur_next


def road_ahead(cs, zr, vr, dtc, h, n_pred, n_sub, out):
    """The road :func:`predict_over_delay` meets over its ``n_pred`` samples of
    ``n_sub`` substeps ``h`` [s], as a table for :func:`predict_tabled`: into ``out``
    (3 n_pred n_sub,) the heights [m] at the start, middle and end of each substep,
    in order. With a preview window in ``cs`` the window's road
    (:func:`.preview.window_road`, anchored on the road height now ``zr``); without one
    the road extrapolated from ``zr`` with the velocity estimate ``vr`` [m/s], as
    :func:`predict_extrapolated` computes it. The same values to the bit as the
    predictor's own (the compiled kernel fills it lane by lane for a lane group that
    predicts at once).
    """
    windowed = window_points(cs) > 0
    t = 0.0
    q = 0
    for m in range(n_pred):
        for s in range(n_sub):
            if windowed:
                out[q], out[q + 1], out[q + 2] = _window_heights(cs, t, h, zr, vr, dtc)
            else:
                out[q], out[q + 1], out[q + 2] = _extrapolated_heights(zr, vr, t, h)
            t = t + h
            q = q + 3


def predict_tabled(x0, x1, x2, x3, cur, road, ring, pos, n_pred, n_sub, h, gr, gf, pv, pd):
    """:func:`predict_over_delay` on a road given as a table: entries 3 q, 3 q + 1 and
    3 q + 2 of ``road`` are the heights at the start, middle and end of substep q
    (:func:`road_ahead`). Elementwise: on one scenario (``road`` and ``ring`` 1-D) or
    on a lane group's lanes (both (rows, G) scratches, the rings rotated to ``pos``
    = 0), each lane rounding as :func:`predict_over_delay` does for it, with or
    without a preview window. (The lane group of the compiled kernel uses it for
    groups with a window; :func:`predict_extrapolated` computes the road itself.)
    """
    cur_next = cur
    q = 0
    for m in range(n_pred):
        target = ring_value(ring, (pos + m) % n_pred)
        for s in range(n_sub):
            x0, x1, x2, x3, cur = _substep(x0, x1, x2, x3, cur, target, gr, gf, h, ring_value(road, q),
                                           ring_value(road, q + 1), ring_value(road, q + 2), pv, pd)
            q = q + 3
        if m == 0:
            cur_next = cur
    return x0, x1, x2, x3, cur, cur_next


def predict_extrapolated(x0, x1, x2, x3, cur, vr, zr, ring, pos, n_pred, n_sub, h, gr, gf, pv, pd):
    """:func:`predict_over_delay` without a preview window: the road extrapolated
    from its height ``zr`` and velocity estimate ``vr``, the in-flight currents
    read from ``ring`` (entry ``(pos + m) % n_pred`` is the one applied m samples
    from now), the applied-current estimate ``cur``.

    Elementwise: on one scenario's scalars (``ring`` the law's 1-D ring), or on a
    lane group's lanes (``ring`` a (rows, G) scratch of the group's rings,
    rotated to ``pos`` = 0; :func:`mrsuspension._layout.ring_value`) with
    ``n_pred`` and ``n_sub`` shared by the lanes, in which case each lane rounds
    exactly as its scalar call does.
    """
    cur_next = cur
    t = 0.0 * h
    for m in range(n_pred):
        target = ring_value(ring, (pos + m) % n_pred)
        for s in range(n_sub):
            z0, zm, z1 = _extrapolated_heights(zr, vr, t, h)
            x0, x1, x2, x3, cur = _substep(x0, x1, x2, x3, cur, target, gr, gf, h, z0, zm, z1, pv, pd)
            t = t + h
        if m == 0:
            cur_next = cur
    return x0, x1, x2, x3, cur, cur_next


def _window_heights(cs, t, h, zr, vr, dtc):
    """The preview window's road (:func:`.preview.window_road`) at the start, middle and
    end of the predictor substep that starts ``t`` [s] from now."""
    return (window_road(cs, t / dtc, zr, vr, dtc), window_road(cs, (t + 0.5 * h) / dtc, zr, vr, dtc),
            window_road(cs, (t + h) / dtc, zr, vr, dtc))


def _extrapolated_heights(zr, vr, t, h):
    """The road extrapolated from its height ``zr`` with the velocity estimate ``vr`` at
    the start, middle and end of the predictor substep that starts ``t`` [s] from now
    (elementwise: scalars or a lane group's lanes)."""
    return zr + vr * t, zr + vr * (t + 0.5 * h), zr + vr * (t + h)


def _substep(x0, x1, x2, x3, cur, target, gr, gf, h, z0, zm, z1, pv, pd):
    """One predictor substep: the lag towards ``target``, then RK4 of the model with
    the damper at the lagged current and the road at t, t + h/2, t + h."""
    cur = lag_step(cur, target, gr, gf)
    x0, x1, x2, x3, f = rk4_step((x0, x1, x2, x3), h, cur, 0.0, z0, zm, z1, pv, pd, 1.0, 0.0, 0.0)
    return x0, x1, x2, x3, cur


def predicted_body_acc(p, stroke, rate, current):
    """Body acceleration [m/s^2] of the model at a predicted stroke and rate
    with the damper at ``current`` (Eq. 3 with the model's c_s)."""
    L = PRED_LAYOUT
    pv = p[L["pv"]:L["pv"] + 5]
    pd = p[L["pd"]:L["pd"] + 8]
    f = damper_force(current, stroke, rate, pd)
    return -(pv[2] * stroke + pv[4] * rate + f) / pv[0]


def road_velocity_update(p, cs, zr):
    """Advance the road-velocity estimate by one sample (state in ``cs[2:5]``).

    First-order low-pass (gain ``beta_v`` per sample) of the backward
    difference of the road height; the first sample only stores the height.
    """
    L = PRED_LAYOUT
    raw = (zr - cs[3]) / p[L["dtc"]] * cs[4]
    cs[2] = cs[2] + p[L["beta_v"]] * (raw - cs[2])
    cs[3] = zr + 0.0 * cs[3]
    cs[4] = 1.0 + 0.0 * cs[4]


def push_command(p, cs, current, i_next):
    """Enter a new commanded current into the law's ring of in-flight currents.

    With a delay (``n_pred`` > 0) the current joins the ring and the
    applied-current estimate becomes ``i_next`` (the predictor's value one
    sample on); without one it acts at once and the lag is advanced over one
    sample.
    """
    L = PRED_LAYOUT
    n_pred = int(p[L["n_pred"]])
    if n_pred > 0:
        pos = int(cs[0])
        cs[PRED_STATE + pos] = current
        cs[0] = float((pos + 1) % n_pred)
        cs[1] = i_next
    else:
        c = cs[1]
        for s in range(int(p[L["n_sub"]])):
            c = lag_step(c, current, p[L["gr"]], p[L["gf"]])
        cs[1] = c
