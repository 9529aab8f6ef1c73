"""The Kalman observer's step, elementwise: the one definition the simulator
(numpy, batch on the last axis), the runtime (scalars, numba or Python) and the
exported C (translated from this source by :mod:`mrsuspension.export`) run.

Observer state ``xi = [z_b, z_b - z_t, dz_b, dz_b - dz_t, z_r, b_body, b_wheel]``
(Eq. 4 with the road height and the two accelerometer biases appended; see
:mod:`mrsuspension.sensing.kalman` for the model). Parameter vector ``op`` (layout ``O_*``):
``Phi`` (7 x 7, row-major), ``Gamma`` (7), ``C`` (3 x 7), ``D`` (3) and the
gain ``K`` (7 x 3). State vector ``os``: the estimate (7) and a scratch copy
(7), so no step allocates.

Written with arithmetic, row indexing and ``range`` loops only, like
:mod:`mrsuspension.control.laws`.
"""
from __future__ import annotations

from ..actuator import lag_step
from ..damper import damper_force
from ..dynamics import plant_rhs

__all__ = ["NX", "NY", "O_PHI", "O_GAMMA", "O_C", "O_D", "O_K", "OP_LEN", "OS_LEN",
           "C_P", "C_PCT", "C_S", "C_SINV", "C_T", "COV_LEN", "Q_Q", "Q_R", "CQ_LEN",
           "observer_correct", "observer_predict", "sensor_lowpass_step", "sensor_lowpass_signals", "kalman_gain", "covariance_predict",
           "applied_force_estimate"]

NX = 7   # observer states
NY = 3   # measurements: body acceleration, wheel acceleration, deflection
O_PHI = 0
O_GAMMA = O_PHI + NX * NX
O_C = O_GAMMA + NX
O_D = O_C + NY * NX
O_K = O_D + NY
OP_LEN = O_K + NX * NY
OS_LEN = 2 * NX

# Time-varying filter: covariance and scratch (``cov``) and noise (``cq``) layouts.
C_P = 0
C_PCT = C_P + NX * NX
C_S = C_PCT + NX * NY
C_SINV = C_S + NY * NY
C_T = C_SINV + NY * NY
COV_LEN = C_T + NX * NX
Q_Q = 0
Q_R = NX * NX
CQ_LEN = Q_R + NY


def observer_correct(op, os, meas, u, w):
    """Measurement update ``xi+ = xi- + K (y - C xi- - D u)`` in place, on the
    channels in use; returns the body-acceleration innovation [m/s^2].

    ``meas`` = [body acceleration, wheel acceleration, deflection], ``u`` the
    applied-force estimate [N] at the measurement time. ``w[0:3]`` says which
    channels are used (1.0) or dropped (0.0); a dropped channel's innovation
    is 0 whatever its reading (NaN included), and ``K`` (in ``op``) must be the
    gain of the channels in use (:mod:`.health`). The innovations (0 for a
    dropped channel) are written to ``w[3:6]``.
    """
    e0 = meas[0] - op[O_D] * u
    e1 = meas[1] - op[O_D + 1] * u
    e2 = meas[2] - op[O_D + 2] * u
    for k in range(NX):
        e0 = e0 - op[O_C + k] * os[k]
        e1 = e1 - op[O_C + NX + k] * os[k]
        e2 = e2 - op[O_C + 2 * NX + k] * os[k]
    e0 = e0 if w[0] > 0.5 else 0.0
    e1 = e1 if w[1] > 0.5 else 0.0
    e2 = e2 if w[2] > 0.5 else 0.0
    for i in range(NX):
        os[i] = os[i] + op[O_K + NY * i] * e0 + op[O_K + NY * i + 1] * e1 + op[O_K + NY * i + 2] * e2
    w[3] = e0
    w[4] = e1
    w[5] = e2
    return e0


def observer_predict(op, os, u):
    """Time update ``xi- = Phi xi+ + Gamma u`` over one sample, in place
    (``u`` [N] held over the sample)."""
    for i in range(NX):
        acc = op[O_GAMMA + i] * u
        for k in range(NX):
            acc = acc + op[O_PHI + NX * i + k] * os[k]
        os[NX + i] = acc
    for i in range(NX):
        os[i] = 1.0 * os[NX + i]


def kalman_gain(op, cov, cq, w):
    """Time-varying filter, before :func:`observer_correct`: the gain
    ``K = P- C' (C P- C' + R)^-1`` of the channels in use (``w[0:3]``, 1.0 in
    use) written into ``op`` and the covariance updated to ``P+ = P- - K C P-``
    (symmetrised) in ``cov``.

    A dropped channel's column of ``P- C'`` is zeroed and its row and column
    of ``S = C P- C' + R`` replaced by the identity's, so ``S^-1`` is the
    inverse of the used channels' block and the dropped channel's gain column
    is 0: the update of the remaining channels, exactly."""
    for i in range(NX):
        for m in range(NY):
            acc = 0.0 * cov[C_P]
            for k in range(NX):
                acc = acc + cov[C_P + NX * i + k] * op[O_C + NX * m + k]
            cov[C_PCT + NY * i + m] = acc * (w[m] > 0.5)
    for m in range(NY):
        for n in range(NY):
            acc = 0.0 * cov[C_P]
            for k in range(NX):
                acc = acc + op[O_C + NX * m + k] * cov[C_PCT + NY * k + n]
            cov[C_S + NY * m + n] = acc
        cov[C_S + NY * m + m] = cov[C_S + NY * m + m] + cq[Q_R + m]
    for m in range(NY):
        for n in range(NY):
            keep = (w[m] > 0.5) * (w[n] > 0.5)
            cov[C_S + NY * m + n] = cov[C_S + NY * m + n] * keep + (1.0 - keep) * (m == n)
    # 3 x 3 inverse by cofactors.
    s0 = cov[C_S]
    s1 = cov[C_S + 1]
    s2 = cov[C_S + 2]
    s3 = cov[C_S + 3]
    s4 = cov[C_S + 4]
    s5 = cov[C_S + 5]
    s6 = cov[C_S + 6]
    s7 = cov[C_S + 7]
    s8 = cov[C_S + 8]
    c0 = s4 * s8 - s5 * s7
    c1 = s5 * s6 - s3 * s8
    c2 = s3 * s7 - s4 * s6
    inv_det = 1.0 / (s0 * c0 + s1 * c1 + s2 * c2)
    cov[C_SINV] = c0 * inv_det
    cov[C_SINV + 1] = (s2 * s7 - s1 * s8) * inv_det
    cov[C_SINV + 2] = (s1 * s5 - s2 * s4) * inv_det
    cov[C_SINV + 3] = c1 * inv_det
    cov[C_SINV + 4] = (s0 * s8 - s2 * s6) * inv_det
    cov[C_SINV + 5] = (s2 * s3 - s0 * s5) * inv_det
    cov[C_SINV + 6] = c2 * inv_det
    cov[C_SINV + 7] = (s1 * s6 - s0 * s7) * inv_det
    cov[C_SINV + 8] = (s0 * s4 - s1 * s3) * inv_det
    for i in range(NX):
        for m in range(NY):
            acc = 0.0 * cov[C_P]
            for n in range(NY):
                acc = acc + cov[C_PCT + NY * i + n] * cov[C_SINV + NY * n + m]
            op[O_K + NY * i + m] = acc
    for i in range(NX):
        for j in range(NX):
            acc = 1.0 * cov[C_P + NX * i + j]
            for m in range(NY):
                acc = acc - op[O_K + NY * i + m] * cov[C_PCT + NY * j + m]
            cov[C_T + NX * i + j] = acc
    # Symmetrised: the plain form P - K C P loses symmetry in rounding and
    # diverges within a few thousand samples with the stroke sensor's small R.
    for i in range(NX):
        for j in range(NX):
            cov[C_P + NX * i + j] = 0.5 * (cov[C_T + NX * i + j] + cov[C_T + NX * j + i])


def covariance_predict(op, cov, cq):
    """Time-varying filter, after :func:`observer_predict`: ``P- = Phi P+ Phi' + Q``."""
    for i in range(NX):
        for j in range(NX):
            acc = 0.0 * cov[C_P]
            for k in range(NX):
                acc = acc + op[O_PHI + NX * i + k] * cov[C_P + NX * k + j]
            cov[C_T + NX * i + j] = acc
    for i in range(NX):
        for j in range(NX):
            acc = 1.0 * cq[Q_Q + NX * i + j]
            for k in range(NX):
                acc = acc + cov[C_T + NX * i + k] * op[O_PHI + NX * j + k]
            cov[C_P + NX * i + j] = acc


def applied_force_estimate(i_app, target, gain_rise, gain_fall, stroke, rate, pd, uses_damper):
    """The observer's input over the next sample: the commanded current of one
    delay ago (``target``) through the lag model, then the Sigmoid damper
    (Eq. 1-2, semi-active clip) at the estimated stroke and rate.

    Returns (applied-current estimate [A], force estimate [N])."""
    i_new = lag_step(i_app, target, gain_rise, gain_fall)
    return i_new, uses_damper * damper_force(i_new, stroke, rate, pd)


def sensor_lowpass_signals(f0, f1, f2, g0, g1, g2, acc_b, acc_rel, defl):
    """One plant step of the sensors' first-order low-pass on the body
    acceleration ``acc_b``, the wheel acceleration ``acc_b - acc_rel`` and the
    deflection ``defl`` (true signals); ``g*`` = 1 - exp(-2 pi f_c dt) per
    channel (1: no filter). Returns the three filtered signals (scalars, rows
    or lanes alike). The vehicles call it with each corner's signals."""
    return (f0 + g0 * (acc_b - f0), f1 + g1 * (acc_b - acc_rel - f1), f2 + g2 * (defl - f2))


def sensor_lowpass_step(f0, f1, f2, g0, g1, g2, x, force, zr, zrd, pv):
    """:func:`sensor_lowpass_signals` on the quarter car's signals: the plant's own
    accelerations at the state ``x`` (:func:`mrsuspension.dynamics.plant_rhs`: Eq. 3
    with the applied force ``force``, the tyre contact and damping at the road
    height ``zr`` and velocity ``zrd``, and the travel stops; ``pv`` the rows of
    :data:`mrsuspension.dynamics.PLANT_FIELDS`), as the vehicles' corners sense theirs."""
    _, _, acc_b, acc_rel = plant_rhs(x, force, zr, zrd, pv)
    return sensor_lowpass_signals(f0, f1, f2, g0, g1, g2, acc_b, acc_rel, x[1])

