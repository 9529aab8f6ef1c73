"""One controller sample of the sensed loop, elementwise per scenario.

Both simulation engines run the loop of :mod:`mrsuspension.sensing.closed_loop`
through these functions: the numpy reference calls :func:`estimate_all`
(compiled) once per controller sample, the compiled kernel calls
:func:`sensed_estimate` lane by lane, and both filter the true signals with
:func:`mrsuspension.estimation.observer.sensor_lowpass_step` at every plant
step, so the two engines cannot disagree about the sensors or the observer.

At controller sample ``j`` of a scenario, :func:`sensed_estimate`

1. (``j`` > 0) predicts with the observer's input over the last sample: the
   current commanded one delay ago (``target``: the engine reads it from its
   command ring at sample ``j - 1 - sp[SP_DELAY]``, 0 before the first) through
   the lag model, the Sigmoid damper at the estimated stroke and rate
   (:func:`~mrsuspension.estimation.observer.applied_force_estimate`);
2. samples the sensors: low-passed true signal + bias + noise, the noise of
   channel ``c`` being draw ``3 j + c`` of the scenario's counter-based
   normal stream ``nbase`` (:mod:`mrsuspension.counter_rng`: a function of
   (sensor seed, road seed, j, c) only, so two laws on one road see one noise
   and chunks, threads and batch do not change it);
3. applies the sensor faults active at ``j``
   (:func:`~mrsuspension.estimation.faults.apply_faults`);
4. corrects with the plausibility check, masked update, health check and
   mode (:func:`~mrsuspension.estimation.health.guarded_correct`).

The estimate is then ``os[0:4]`` (state) and ``os[4]`` (road); in the
fallback mode the law's command is replaced by
:func:`~mrsuspension.estimation.health.fallback_command`'s.

The vehicle engines then call, per corner, :func:`body_velocity` (the body
velocity a half or full car's law reads in place of ``os[2]``) and, for each
rear corner with the wheelbase preview, :func:`track_point` on its front
corner's row (the point ``j`` of the road the rear wheel will meet).

Per-scenario parameters ``sp`` (``SP_*``): delay [controller samples], lag
gains per controller sample (rise, fall), damper flag, then bias (3) and
noise standard deviation (3) per channel. State ``ss`` (``SS_*``): the
applied-current and force estimates, then the three low-passed signals.
"""
from __future__ import annotations

import numpy as np

from ..counter_rng import standard_normal
from .faults import apply_faults
from .health import S_MASK, S_MODE, guarded_correct
from .observer import NX, O_C, O_D, applied_force_estimate, observer_predict

__all__ = ["sensed_estimate", "estimate_all", "record_sample", "track_point", "SP_DELAY", "SP_GR", "SP_GF", "SP_UD", "SP_BIAS", "SP_STD",
           "SP_LEN", "SS_IAPP", "SS_U", "SS_FILT", "SS_LEN",
           "TF_DT", "TF_W2", "TF_2W", "TF_ON", "TF_P", "TF_V", "TF_LEN", "track_settings",
           "body_velocity", "body_velocity_settings", "BV_DT", "BV_W", "BV_ON", "BV_V", "BV_LEN"]

SP_DELAY = 0
SP_GR = 1
SP_GF = 2
SP_UD = 3
SP_BIAS = 4
SP_STD = 7
SP_LEN = 10
SS_IAPP = 0
SS_U = 1
SS_FILT = 2
SS_LEN = 5
# A preview track's reconstruction (track_point ``tf``): settings, then the filter's state.
TF_DT = 0
TF_W2 = 1
TF_2W = 2
TF_ON = 3
TF_P = 4
TF_V = 5
TF_LEN = 6
# A vehicle corner's body velocity (body_velocity ``bv``): settings, then the filter's state.
BV_DT = 0
BV_W = 1
BV_ON = 2
BV_V = 3
BV_LEN = 4


def sensed_estimate(j, target, op, os, fp, fs, sp, ss, pd, nbase, act, kinds, cols, values, held, meas):
    """Controller sample ``j`` of one scenario: predict, measure, fault, correct
    (the module docstring); ``meas`` (3) receives the readings the observer saw."""
    if j > 0:
        i_new, u = applied_force_estimate(ss[SS_IAPP], target, sp[SP_GR], sp[SP_GF], os[1], os[3], pd,
                                          sp[SP_UD])
        ss[SS_IAPP] = i_new
        ss[SS_U] = u
        observer_predict(op, os, u)
    for c in range(3):
        meas[c] = ss[SS_FILT + c] + sp[SP_BIAS + c] + sp[SP_STD + c] * standard_normal(
            nbase, np.uint64(3 * j + c))
    apply_faults(meas, act, kinds, cols, values, held)
    guarded_correct(op, os, meas, ss[SS_U], fp, fs)


def estimate_all(j, targets, op, os, fp, fs, sp, ss, pd, nbase, act, kinds, cols, values, held, meas):
    """:func:`sensed_estimate` for every row (one per row of ``targets``, ``op`` ...
    ``meas``; ``pd`` one damper row each, ``act`` (rows, events) this sample's)."""
    for i in range(op.shape[0]):
        sensed_estimate(j, targets[i], op[i], os[i], fp[i], fs[i], sp[i], ss[i], pd[i], nbase[i], act[i],
                        kinds, cols, values, held[i], meas[i])


def record_sample(j, col, meas, os, fs, meas_rec, est_rec, mode_rec):
    """Keep sample ``j`` of row ``col`` (readings, estimate, mode) in the records
    ``meas_rec`` (n_control, 3, n), ``est_rec`` (n_control, NX, n), ``mode_rec``
    (n_control, n); nothing when ``j`` is past them (the records are empty
    without ``record_sensing``)."""
    if j < meas_rec.shape[0]:
        for c in range(3):
            meas_rec[j, c, col] = meas[c]
        for c in range(NX):
            est_rec[j, c, col] = os[c]
        mode_rec[j, col] = 1 if fs[S_MODE] > 0.5 else 0


def track_point(heights, good, j, op, os, fs, meas, u, tf):
    """Point ``j`` of a preview track taken from an observer (the front corner's
    of a rear corner's wheelbase track): the height and flag 1.0 in the normal
    mode; in the fallback the height of point ``j - 1`` held and flag 0.0
    (point 0: the height).

    ``tf`` (layout ``TF_*``) says which height. ``tf[TF_ON]`` 0.0: the
    observer's road estimate ``os[4]``. 1.0: the road reconstructed from the
    wheel, ``z_r = z_t - (z_t - z_r)``: the wheel height ``z_t`` from a
    second-order complementary filter (state ``tf[TF_P]``, ``tf[TF_V]``)
    whose input is the wheel accelerometer's reading less the observer's bias
    estimate, double integrated above the crossover ``omega`` and tied to the
    observer's wheel height ``os[0] - os[1]`` below it::

        p' = v + 2 omega (z_t_hat - p),   v' = a_t + omega^2 (z_t_hat - p)

    (``p = (s^2 z_t + (2 omega s + omega^2) z_t_hat) / (s + omega)^2``, a
    critically damped crossover), less the observer's tyre deflection
    ``os[0] - os[1] - os[4]``. Semi-implicit Euler over the controller sample
    ``tf[TF_DT]`` (``tf[TF_W2]`` = omega^2 dt, ``tf[TF_2W]`` = 2 omega dt).
    The reading is used only when the observer used it this sample
    (``fs[S_MASK + 1]``); otherwise the input is the observer's model wheel
    acceleration at its estimate (``op``'s ``C``, ``D`` rows and the applied
    force estimate ``u`` [N]). Point 0 starts the filter at the observer's
    wheel height, at rest.
    """
    if tf[TF_ON] > 0.5:
        ref = os[0] - os[1]
        if j == 0:
            tf[TF_P] = ref
            tf[TF_V] = 0.0 * ref
        else:
            a = _acceleration_input(op, os, fs, meas, u, 1)
            e = ref - tf[TF_P]
            tf[TF_V] = tf[TF_V] + tf[TF_DT] * a + tf[TF_W2] * e
            tf[TF_P] = tf[TF_P] + tf[TF_DT] * tf[TF_V] + tf[TF_2W] * e
        h = tf[TF_P] - ref + os[4]
    else:
        h = 1.0 * os[4]
    if j < heights.shape[0]:
        normal = fs[S_MODE] < 0.5
        heights[j] = h if normal or j == 0 else heights[j - 1]
        good[j] = 1.0 if normal else 0.0


def _acceleration_input(op, os, fs, meas, u, c):
    """The input of :func:`track_point`'s (``c`` = 1, the wheel) and :func:`body_velocity`'s
    (``c`` = 0, the body) filters: accelerometer ``c``'s reading less the observer's bias
    estimate ``os[5 + c]``; where the observer did not use the reading this sample
    (``fs[S_MASK + c]``), its model reading at its estimate (``op``'s ``C``, ``D`` rows and
    the applied force estimate ``u`` [N]) less that bias."""
    a = meas[c] - os[5 + c]
    if fs[S_MASK + c] < 0.5:
        a = op[O_D + c] * u - os[5 + c]
        for k in range(NX):
            a = a + op[O_C + c * NX + k] * os[k]
    return a


def track_settings(crossover, sample_time):
    """``tf`` of :func:`track_point` (state zero): the reconstruction with the
    complementary filter's crossover ``crossover`` [Hz] at the controller
    sample time ``sample_time`` [s]; ``crossover`` None: the observer's road
    estimate."""
    tf = np.zeros(TF_LEN)
    if crossover is not None:
        w = 2.0 * np.pi * float(crossover)
        tf[TF_DT] = sample_time
        tf[TF_W2] = w * w * sample_time
        tf[TF_2W] = 2.0 * w * sample_time
        tf[TF_ON] = 1.0
    return tf


def body_velocity(bv, j, op, os, fs, meas, u):
    """The body velocity [m/s] a vehicle corner's law reads at controller sample
    ``j``, after the observer's update; also left in ``bv[BV_V]``.

    ``bv`` (layout ``BV_*``): ``bv[BV_ON]`` 0.0: the observer's estimate
    ``os[2]``. 1.0: a first-order complementary filter, the body
    accelerometer's reading less the observer's bias estimate integrated above
    the crossover ``omega``, the observer's velocity below it::

        v' = a_b + omega (dz_b_hat - v)

    (``v = (s dz_b + omega dz_b_hat) / (s + omega)``), by Euler over the
    controller sample ``bv[BV_DT]`` (``bv[BV_W]`` = omega dt). On a half or
    full car the corner's quarter-car observer models the body's acceleration
    without the other corners' forces, so its design discounts the body
    accelerometer (``body_acc_model_std``) and its body velocity is mostly
    the model's; the accelerometer measures the corner's true acceleration. The
    reading is used only when the observer used it this sample
    (``fs[S_MASK]``); otherwise the input is the observer's model body
    acceleration at its estimate (``op``'s ``C``, ``D`` rows and the applied
    force estimate ``u`` [N]). Sample 0 starts the filter at ``os[2]``.

    A step in the accelerometer's bias (a sensor fault) reaches the velocity
    as ``step / omega`` until the observer's bias estimate, which the
    discounted accelerometer moves slowly, has followed it.
    """
    if bv[BV_ON] > 0.5 and j > 0:
        a = _acceleration_input(op, os, fs, meas, u, 0)
        bv[BV_V] = bv[BV_V] + bv[BV_DT] * a + bv[BV_W] * (os[2] - bv[BV_V])
    else:
        bv[BV_V] = 1.0 * os[2]
    return bv[BV_V]


def body_velocity_settings(crossover, sample_time):
    """``bv`` of :func:`body_velocity` (state zero): the complementary filter with
    the crossover ``crossover`` [Hz] at the controller sample time
    ``sample_time`` [s]; ``crossover`` None: the observer's estimate."""
    bv = np.zeros(BV_LEN)
    if crossover is not None:
        bv[BV_DT] = sample_time
        bv[BV_W] = 2.0 * np.pi * float(crossover) * sample_time
        bv[BV_ON] = 1.0
    return bv
