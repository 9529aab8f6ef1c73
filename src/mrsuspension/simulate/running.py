"""Running metrics, elementwise: what both engines accumulate at every plant
step so that a metrics-only run needs no time series.

* :func:`wk_step` -- one sample of the ISO 2631-1 Wk weighting filter
  (:func:`mrsuspension.metrics.wk_sos` at the plant rate, four second-order
  sections in the transposed direct form II of ``scipy.signal.sosfilt``, in
  its operation order);
* :func:`settling_step` -- the adjustment time of
  :func:`mrsuspension.metrics.settling` (final value 0, band ``rel`` times the
  peak of |y| from the excitation start) in one pass: after the last new peak
  the band is fixed, and every new peak is itself outside the band, so the
  last sample outside the final band is the last sample outside the band of
  the peak so far. The state is (peak, index of the last sample outside,
  |y| there, |y| one sample later, "last sample was outside").

Like the laws, they use arithmetic only (a 0/1 mask ``m`` blends old and new
values: exact for finite values), so the same source runs on (n,) rows in the
numpy reference and on lanes in the compiled kernel.
"""
from __future__ import annotations

import numpy as np

__all__ = ["wk_step", "weighting_sections", "excitation_step", "weighted_rms", "settling_step", "settling_time", "WK_SECTIONS", "ACC_BODY_SQ", "ACC_DEFL_SQ",
           "ACC_TDEFL_SQ", "ACC_LOAD_SQ", "ACC_BODY_PEAK", "ACC_DEFL_PEAK", "ACC_TDEFL_PEAK", "ACC_COUNT",
           "ACC_WK_SUM", "ACC_LOAD_PEAK", "ACC_LIFT", "ACC_WK_STATE", "ACC_SETTLING", "SETTLING_FIELDS",
           "SETTLING_SIGNALS", "N_ACC", "tracks_settling",
           "ACC_CONTACT", "contact_step", "flight_totals", "N_CONTACT", "CORNER_ACC", "CORNER_SQ", "CORNER_PEAK",
           "CORNER_LIFT", "CORNER_CONTACT", "CORNER_WK_SUM", "CORNER_WK", "CORNER_SETTLING", "PLANT_METRICS",
           "corner_metrics", "accumulate_corner"]

#: Second-order sections of the Wk filter (metrics.wk_sos).
WK_SECTIONS = 4

#: Tyre-contact and travel-stop metrics every engine accumulates (unit-named):
#: the wheel's time off the road (flight ends interpolated between plant steps),
#: number of flights, longest flight, the smallest total tyre force (static load
#: included), the time on either stop, the stops' force peak, and the time on the
#: compression and on the rebound stop (:func:`flight_totals`).
PLANT_METRICS = ("lift_off_time_s", "lift_off_count", "longest_flight_s", "tire_force_min_N",
                 "stop_contact_time_s", "stop_force_peak_N", "compression_stop_time_s", "rebound_stop_time_s")
SETTLING_FIELDS = 5
SETTLING_SIGNALS = ("body_acc", "deflection", "tire_deflection", "tire_load")
#: Rows of the contact state of :func:`contact_step`: previous margin, started,
#: flight start [s], flights, flight time [s], longest flight [s], largest
#: dynamic tyre load [N], compression-stop steps, rebound-stop steps, stop-force peak [N].
N_CONTACT = 10
#: The running accumulators of one corner, in row order, for every engine (the
#: quarter car is one corner; the vehicles have these rows per corner): the sums
#: of squares and the peaks of the body acceleration above the corner, the
#: deflection, the tyre deflection and the tyre load; the lift-off sample count;
#: the N_CONTACT rows of the contact state (:func:`contact_step`: flights and
#: stops); the Wk-weighted sum of squares of the body acceleration and the Wk
#: filter's states (:func:`wk_step`); the settling states of the four signals
#: (:func:`settling_step`, SETTLING_FIELDS rows per signal in the order of
#: SETTLING_SIGNALS, fields in the order of its arguments).
CORNER_ACC = (("acc_sq", "defl_sq", "tdefl_sq", "load_sq", "acc_peak", "defl_peak", "tdefl_peak",
               "load_peak", "lift_off") + tuple(f"contact_{r}" for r in range(N_CONTACT))
              + ("wk_sum",) + tuple(f"wk_{r}" for r in range(2 * WK_SECTIONS))
              + tuple(f"settling_{sig}_{f}" for sig in SETTLING_SIGNALS for f in range(SETTLING_FIELDS)))
#: Offsets within :data:`CORNER_ACC` of the sums of squares and of the peaks of the
#: four signals, of the lift-off count, the contact state, the Wk filter's states
#: and the settling states.
CORNER_SQ = tuple(CORNER_ACC.index(k) for k in ("acc_sq", "defl_sq", "tdefl_sq", "load_sq"))
CORNER_PEAK = tuple(CORNER_ACC.index(k) for k in ("acc_peak", "defl_peak", "tdefl_peak", "load_peak"))
CORNER_LIFT = CORNER_ACC.index("lift_off")
CORNER_CONTACT = CORNER_ACC.index("contact_0")
CORNER_WK_SUM = CORNER_ACC.index("wk_sum")
CORNER_WK = CORNER_ACC.index("wk_0")
CORNER_SETTLING = CORNER_ACC.index(f"settling_{SETTLING_SIGNALS[0]}_0")

# Rows of the quarter car's running accumulators (one column per scenario): its
# one corner's (CORNER_ACC), then the sample count.
ACC_BODY_SQ, ACC_DEFL_SQ, ACC_TDEFL_SQ, ACC_LOAD_SQ = CORNER_SQ
ACC_BODY_PEAK, ACC_DEFL_PEAK, ACC_TDEFL_PEAK, ACC_LOAD_PEAK = CORNER_PEAK
ACC_LIFT = CORNER_LIFT
ACC_CONTACT = CORNER_CONTACT
ACC_WK_SUM = CORNER_WK_SUM
ACC_WK_STATE = CORNER_WK
ACC_SETTLING = CORNER_SETTLING
ACC_COUNT = len(CORNER_ACC)
N_ACC = ACC_COUNT + 1


def wk_step(x, z, c):
    """One sample through the Wk sections: (output, new state).

    ``z`` holds 2 states per section (8), ``c`` the flattened sos rows
    (b0, b1, b2, a0, a1, a2) of the 4 sections.
    """
    y0 = c[0] * x + z[0]
    s0 = c[1] * x - c[4] * y0 + z[1]
    s1 = c[2] * x - c[5] * y0
    y1 = c[6] * y0 + z[2]
    s2 = c[7] * y0 - c[10] * y1 + z[3]
    s3 = c[8] * y0 - c[11] * y1
    y2 = c[12] * y1 + z[4]
    s4 = c[13] * y1 - c[16] * y2 + z[5]
    s5 = c[14] * y1 - c[17] * y2
    y3 = c[18] * y2 + z[6]
    s6 = c[19] * y2 - c[22] * y3 + z[7]
    s7 = c[20] * y2 - c[23] * y3
    return y3, (s0, s1, s2, s3, s4, s5, s6, s7)


def weighting_sections(fs: float, weighting: str = "wk") -> tuple[np.ndarray, bool]:
    """(coefficients, defined): the flattened sos rows :func:`wk_step` reads for the
    ISO 2631-1 weighting ``"wk"`` (vertical) or ``"we"`` (rotational) at the plant
    rate ``fs`` [Hz] (:func:`mrsuspension.metrics.wk_sos`).

    We has three sections; a fourth pass-through one (b = a = [1, 0, 0]) fills
    the four of :func:`wk_step`: its output ``1.0 * y + 0.0`` is ``y`` and its
    states stay 0, so the filter is the three sections' to the bit. Zeros and
    False where ``fs`` <= 200 Hz (the weightings are defined to 100 Hz): the
    filter's output is then 0 and the engines report NaN.
    """
    from ..errors import ParameterError
    from ..metrics import WE_PARAMETERS, WK_PARAMETERS, wk_sos
    if weighting not in ("wk", "we"):
        raise ParameterError(f"`weighting` must be 'wk' or 'we' (got {weighting!r})")
    if not fs > 200.0:
        return np.zeros(6 * WK_SECTIONS), False
    sos = wk_sos(fs, WE_PARAMETERS if weighting == "we" else WK_PARAMETERS)
    if sos.shape[0] > WK_SECTIONS:  # pragma: no cover - Wk design changed
        raise RuntimeError(f"the {weighting} filter has more than {WK_SECTIONS} sections; update wk_step")
    pad = np.tile([1.0, 0.0, 0.0, 1.0, 0.0, 0.0], (WK_SECTIONS - sos.shape[0], 1))
    return np.ascontiguousarray(np.concatenate([sos, pad]).ravel()), True


def excitation_step(start, dt: float) -> np.ndarray:
    """The first plant step at t >= ``start`` [s] (with :func:`mrsuspension.metrics`'
    start tolerance), as floats >= 0: where the settling states start."""
    start = np.asarray(start, dtype=float)
    first = np.ceil(start / dt - 1e-12 * np.maximum(1.0, start) / dt)
    return np.maximum(first, 0.0)


def tracks_settling(roads) -> bool:
    """Whether a batch on these roads tracks the settling states: one of them is not
    stationary (:attr:`mrsuspension.roads.Road.stationary`). On stationary roads alone
    (the random and sine roads) the settling trackers, a share of every plant step,
    are left out, and the results have no settling times."""
    return any(not getattr(r, "stationary", False) for r in roads)


def settling_step(peak, last, e_last, e_next, was_out, y, k, m, rel):
    """Update the one-pass settling state with sample ``k`` of ``y`` where
    ``m`` is 1 (0: not started, or the scenario diverged: state unchanged)."""
    e = np.abs(y)
    peak_n = np.maximum(peak, m * e)
    out = m * (e > rel * peak_n)
    keep = 1.0 - out
    first_in = m * was_out * keep
    return (peak_n,
            out * k + keep * last,
            out * e + keep * e_last,
            first_in * e + (1.0 - first_in) * e_next,
            m * out + (1.0 - m) * was_out)


def settling_time(peak, last, e_last, e_next, was_out, rel, dt, start_step, start):
    """Adjustment time [s] from the excitation start (NaN where not settled),
    interpolated as :func:`mrsuspension.metrics.settling` does (numpy)."""
    band = rel * peak
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.clip((e_last - band) / (e_last - e_next), 0.0, 1.0)
    at = (last + frac) * dt
    at = np.where(peak > 0, at, start_step * dt)
    return np.where(was_out > 0, np.nan, at - start)




def contact_step(c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, g, load, f_stop, t, dt, m):
    """Update the contact state with the sample at time ``t`` where ``m`` is 1.

    ``g`` the lift-off margin [N] (airborne where g >= 0), ``load`` the
    dynamic tyre load [N], ``f_stop`` the stops' force [N] (negative:
    compression stop). A flight starts (or ends) at ``t - dt (1 - s)``,
    ``s = -g_prev / (g - g_prev)`` the zero of the margin's linear
    interpolation; a flight under way at the first sample starts there.
    """
    air = 1.0 * (g >= 0.0)
    was = 1.0 * (c0 >= 0.0)
    up = m * c1 * (1.0 - was) * air
    down = m * c1 * was * (1.0 - air)
    first = m * (1.0 - c1) * air
    cross = up + down
    # the zero of the interpolated margin (denominator 1 where no crossing)
    s = -c0 * cross / ((g - c0) * cross + (1.0 - cross))
    tc = t - dt + dt * s
    dur = down * (tc - c2)
    # largest load: the first sample's, then the running maximum (held where m = 0)
    f0 = m * (1.0 - c1)
    mm = m * c1
    return (m * g + (1.0 - m) * c0,
            m + (1.0 - m) * c1,
            up * tc + first * t + (1.0 - up - first) * c2,
            c3 + up + first,
            c4 + dur,
            np.maximum(c5, dur),
            f0 * load + (1.0 - f0) * np.maximum(c6, mm * load + (1.0 - mm) * c6),
            c7 + m * (f_stop < 0.0),
            c8 + m * (f_stop > 0.0),
            np.maximum(c9, m * np.abs(f_stop)))


def weighted_rms(sum_sq, count, defined: bool):
    """sqrt(sum / count) of a running weighted sum of squares (after the run, numpy);
    NaN where the weighting is not defined at the plant rate (``defined`` False,
    :func:`weighting_sections`)."""
    return np.sqrt(sum_sq / count) if defined else np.full(np.shape(sum_sq), np.nan)


def flight_totals(c, t_end, static_load, dt):
    """(lift_off_time_s, lift_off_count, longest_flight_s, tire_force_min_N,
    stop_contact_time_s, stop_force_peak_N, compression_stop_time_s,
    rebound_stop_time_s) from the contact state rows ``c`` (numpy), a flight
    still under way at ``t_end`` ending there."""
    open_ = (c[1] > 0) & (c[0] >= 0)
    tail = np.where(open_, t_end - c[2], 0.0)
    started = c[1] > 0
    return (c[4] + tail, c[3].copy(), np.maximum(c[5], tail),
            np.where(started, static_load - c[6], np.nan),
            (c[7] + c[8]) * dt, c[9].copy(), c[7] * dt, c[8] * dt)


def corner_metrics(rows, count, *, t_end: float, dt: float, static_load, has_wk: bool, settling: bool,
                   rel_band: float, settle_start, start_s) -> dict:
    """Every running metric of one corner from its accumulators, after the run (numpy).

    The one reading of :data:`CORNER_ACC` for every engine: the quarter car's
    result and each corner of a vehicle's.

    Parameters
    ----------
    rows : ndarray (len(CORNER_ACC), n)
        The corner's accumulators, one column per scenario.
    count : ndarray (n,)
        Samples summed (at least 1).
    t_end, dt : float
        Simulated time and plant step [s] (a flight under way at ``t_end`` ends there).
    static_load : ndarray (n,)
        Static tyre load [N].
    has_wk : bool
        Whether the Wk weighting is defined at the plant rate (:func:`weighting_sections`).
    settling : bool
        Whether the settling states were tracked (:func:`tracks_settling`).
    rel_band, settle_start, start_s
        Settling band (fraction of the peak), first plant step and time [s] of
        the excitation (:func:`settling_time`).

    Returns
    -------
    dict of ndarray (n,)
        ``body_acc_rms``, ``deflection_rms``, ``tire_deflection_rms``,
        ``tire_load_rms``, the four ``..._peak``, ``lift_off_fraction``, the
        :data:`PLANT_METRICS`, ``body_acc_weighted_rms`` and, where tracked,
        ``<signal>_settling_time`` for each of :data:`SETTLING_SIGNALS`.
    """
    sq = [np.sqrt(rows[o] / count) for o in CORNER_SQ]
    peak = [rows[o].copy() for o in CORNER_PEAK]
    out = dict(zip(("body_acc_rms", "deflection_rms", "tire_deflection_rms", "tire_load_rms"), sq))
    out |= dict(zip(("body_acc_peak", "deflection_peak", "tire_deflection_peak", "tire_load_peak"), peak))
    out["lift_off_fraction"] = rows[CORNER_LIFT] / count
    out |= dict(zip(PLANT_METRICS, flight_totals(rows[CORNER_CONTACT:CORNER_CONTACT + N_CONTACT], t_end,
                                                 static_load, dt)))
    out["body_acc_weighted_rms"] = weighted_rms(rows[CORNER_WK_SUM], count, has_wk)
    for g, key in enumerate(SETTLING_SIGNALS if settling else ()):
        o = CORNER_SETTLING + SETTLING_FIELDS * g
        out[f"{key}_settling_time"] = settling_time(*rows[o:o + SETTLING_FIELDS], rel_band, dt, settle_start,
                                                    start_s)
    return out


def accumulate_corner(rows, acc_b, defl, tdefl, load, margin, f_stop, k: int, h: float, live, summing: bool, *,
                      wk, settling: bool, settle_start, rel_band: float, static_load) -> None:
    """One plant step of a corner's running accumulators, in place (the numpy
    reference steppers of both engines; the kernels do the same per lane).

    ``rows`` (len(CORNER_ACC), n) is a writable view of the corner's
    accumulators; ``acc_b``, ``defl``, ``tdefl``, ``load`` the body acceleration
    above the corner, the deflection, the tyre deflection and the tyre load at
    t_k, ``margin`` and ``f_stop`` the linear tyre load's margin above the static
    load and the stops' force (:func:`contact_step`), ``live`` 1.0 / 0.0 per
    scenario. The Wk filter and the settling states step at every plant step,
    the sums, peaks, lift-off count and contact state only when ``summing``
    (from ``metrics_start``); the sample count is the caller's.
    """
    w = slice(CORNER_WK, CORNER_WK + 2 * WK_SECTIONS)
    aw, z = wk_step(acc_b, rows[w], wk)
    rows[w] = z
    if settling:
        m = live * (k >= settle_start)
        for g, v in enumerate((acc_b, defl, tdefl, load)):
            o = CORNER_SETTLING + SETTLING_FIELDS * g
            new = settling_step(*rows[o:o + SETTLING_FIELDS], v, float(k), m, rel_band)
            for f in range(SETTLING_FIELDS):
                rows[o + f] = new[f]
    if summing:
        for o, v in zip(CORNER_SQ, (acc_b, defl, tdefl, load)):
            rows[o] += live * v * v
        for o, v in zip(CORNER_PEAK, (acc_b, defl, tdefl, load)):
            rows[o] = np.maximum(rows[o], live * np.abs(v))
        rows[CORNER_WK_SUM] += live * aw * aw
        rows[CORNER_LIFT] += live * (load >= static_load)
        c = slice(CORNER_CONTACT, CORNER_CONTACT + N_CONTACT)
        rows[c] = contact_step(*rows[c], margin, load, f_stop, k * h, h, live)
