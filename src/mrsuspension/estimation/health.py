"""Measurement plausibility, observer health and degraded modes, elementwise.

What a chassis controller does with its sensor readings before the observer
sees them, written like :mod:`.observer` (arithmetic, row indexing, ``range``
loops) so one source runs in the sensed simulation (numpy rows), the runtime
(numba or Python scalars) and the exported C.

At every controller sample, :func:`guarded_correct`:

1. **Plausibility** (:func:`measurement_check`): each channel's reading is
   used only if it is finite, strictly inside the channel's physical range
   (``range_min`` < y < ``range_max``: a reading at full scale is saturated),
   within the optional rate-of-change limit from the last used reading, and
   not stuck (equal, to ``stuck_tolerance``, to the previous reading for
   ``stuck_time``). A dropped reading is counted by cause.
2. **Masked update**: the observer's gain is the Kalman gain of the channels in
   use (from the steady-state prior covariance; the time-varying filter
   computes it in :func:`.observer.kalman_gain`), and a dropped channel's
   innovation is 0 -- the observer predicts without that channel's
   correction; no value is substituted.
3. **Observer health** (:func:`observer_health`): a non-finite estimate, or an
   innovation beyond ``innovation_sigma`` standard deviations (of the steady
   innovation, ``sqrt(diag(C P- C' + R))``) on ``innovation_samples``
   consecutive samples, resets the estimate to the filter's steady state for
   the last used reading of every channel held (input force 0):
   ``xi+ = (I - (I - K C) Phi)^-1 K y``.
4. **Degraded mode** (:func:`degraded_mode`): a channel stuck for
   ``stuck_time`` or unused for longer than ``hold_time`` puts the law in its
   fallback (mode 1); after ``recovery_samples`` consecutive samples with every
   channel in use the mode is back to normal (0).
5. **Fallback** (:func:`fallback_command`): in mode 1 the law's command is
   replaced by the fallback's -- the fixed current, or the skyhook force on
   the estimate through the inverse damper model. The runtime's step (and so
   the exported C) and the sensed simulation's controller both call it.

Parameter vector ``fp`` (layout ``G_*``, built by :func:`health_arrays`) and
state vector ``fs`` (layout ``S_*``; per channel ``K_*`` at
``S_CH0 + CH_STRIDE * c``); every counter is a float.
"""
from __future__ import annotations

import numpy as np

from ..control.laws import linear_law
from ..dynamics import command_from_law
from .observer import NX, NY, O_K, observer_correct

__all__ = ["guarded_correct", "measurement_check", "select_gain", "observer_health", "degraded_mode",
           "fallback_command",
           "health_arrays", "status_dict", "STATUS_FIELDS", "FP_LEN", "FS_LEN", "MODE_NAMES"]

# fp: settings.
G_TV = 0          # 1.0: time-varying filter (the caller checks and computes the gain)
G_HOLD = 1        # hold time [samples]: unused longer than this = missing
G_RECOVER = 2     # good samples (all channels in use) back to normal
G_NSIG = 3        # innovation bound [standard deviations]
G_MSAMP = 4       # consecutive samples beyond the bound that reset the observer
G_FALLBACK = 5    # 0.0: fixed current; 1.0: skyhook on the estimate
G_FCURRENT = 6    # fixed fallback current [A]
G_SKY = 7         # skyhook gains (4, linear_law layout)
G_CH0 = 11
L_LO = 0          # range_min
L_HI = 1          # range_max
L_RATE = 2        # largest change per sample (0: no limit)
L_STUCK = 3       # stuck after this many equal readings (0: no check)
L_TOL = 4         # stuck tolerance
L_SIGMA = 5       # steady innovation standard deviation
GC_STRIDE = 6
G_GAINS = G_CH0 + NY * GC_STRIDE        # 8 gains (7 x 3, O_K layout), index = sum of 2^c over used c
G_RESET = G_GAINS + 8 * NX * NY          # (7 x 3) steady estimate per held reading
G_PPOST = G_RESET + NX * NY              # (7 x 7) steady posterior covariance (time-varying reset)
FP_LEN = G_PPOST + NX * NX

# fs: state and counters.
S_MODE = 0        # 0 normal, 1 fallback
S_GOOD_RUN = 1    # consecutive samples with every channel in use (in fallback)
S_INNOV_RUN = 2   # consecutive samples with an innovation beyond the bound
S_N_RESETS = 3    # observer resets
S_N_FALLBACKS = 4  # entries into the fallback
S_N_FALLBACK_SAMPLES = 5
S_FLAGS = 6       # sum over channels c of 4^c (stuck) + 2 * 4^c (missing), this sample
S_RESET_NOW = 7   # 1.0 on a sample that reset the observer
S_MASK = 8        # 3 channel-in-use flags, then 3 innovations (observer_correct's w)
S_CH0 = S_MASK + 2 * NY
K_LAST_RAW = 0
K_LAST_GOOD = 1
K_HAVE_GOOD = 2
K_SAME = 3        # consecutive readings equal to the previous one
K_BAD = 4         # consecutive unused readings
K_N_NONFINITE = 5
K_N_RANGE = 6
K_N_RATE = 7
K_N_STUCK = 8     # readings dropped as stuck
K_N_MISSING = 9   # times the channel went missing (unused past the hold time)
CH_STRIDE = 10
FS_LEN = S_CH0 + NY * CH_STRIDE

MODE_NAMES = ("normal", "fallback")
_CHANNELS = ("body_acc", "wheel_acc", "deflection")
#: (name, fs index) of every reported counter, the order of the C ``mrs_status`` fields.
STATUS_FIELDS = (("mode", S_MODE), ("fault_flags", S_FLAGS), ("observer_resets", S_N_RESETS),
                 ("fallback_entries", S_N_FALLBACKS), ("fallback_samples", S_N_FALLBACK_SAMPLES)) + tuple(
    (f"{ch}_{what}", S_CH0 + CH_STRIDE * c + k) for c, ch in enumerate(_CHANNELS)
    for what, k in (("nonfinite", K_N_NONFINITE), ("out_of_range", K_N_RANGE), ("rate", K_N_RATE),
                    ("stuck", K_N_STUCK), ("missing", K_N_MISSING)))


def measurement_check(fp, fs, meas):
    """Decide which channels of ``meas`` the observer uses this sample; count
    the dropped ones by cause (non-finite, out of range, rate, stuck)."""
    for c in range(NY):
        b = S_CH0 + CH_STRIDE * c
        g = G_CH0 + GC_STRIDE * c
        y = meas[c]
        same = abs(y - fs[b + K_LAST_RAW]) <= fp[g + L_TOL]
        fs[b + K_SAME] = (fs[b + K_SAME] + 1.0) * same
        fs[b + K_LAST_RAW] = y
        ok = 1.0
        if (y - y) != 0.0:
            ok = 0.0
            fs[b + K_N_NONFINITE] = fs[b + K_N_NONFINITE] + 1.0
        elif (y > fp[g + L_LO]) * (y < fp[g + L_HI]) < 0.5:
            ok = 0.0
            fs[b + K_N_RANGE] = fs[b + K_N_RANGE] + 1.0
        elif (fp[g + L_RATE] > 0.0) * fs[b + K_HAVE_GOOD] * (
                abs(y - fs[b + K_LAST_GOOD]) > fp[g + L_RATE] * (fs[b + K_BAD] + 1.0)) > 0.5:
            ok = 0.0
            fs[b + K_N_RATE] = fs[b + K_N_RATE] + 1.0
        elif (fp[g + L_STUCK] > 0.0) * (fs[b + K_SAME] >= fp[g + L_STUCK]) > 0.5:
            ok = 0.0
            fs[b + K_N_STUCK] = fs[b + K_N_STUCK] + 1.0
        if ok > 0.5:
            fs[b + K_LAST_GOOD] = y
            fs[b + K_HAVE_GOOD] = 1.0
            fs[b + K_BAD] = 0.0
        else:
            fs[b + K_BAD] = fs[b + K_BAD] + 1.0
            fs[b + K_N_MISSING] = fs[b + K_N_MISSING] + (fs[b + K_BAD] == fp[G_HOLD] + 1.0)
        fs[S_MASK + c] = ok


def select_gain(op, fp, fs):
    """Steady-state filter: the gain of the channels in use into ``op``."""
    off = G_GAINS + NX * NY * int(fs[S_MASK] + 2.0 * fs[S_MASK + 1] + 4.0 * fs[S_MASK + 2])
    for k in range(NX * NY):
        op[O_K + k] = fp[off + k]


def observer_health(os, fp, fs):
    """After the update: reset the estimate when it is non-finite or its
    innovations stayed beyond the bound; counts resets (``fs[S_RESET_NOW]``
    says whether this sample reset)."""
    bad = 0.0
    for i in range(NX):
        bad = bad + ((os[i] - os[i]) != 0.0)
    big = 0.0
    for c in range(NY):
        big = big + (abs(fs[S_MASK + NY + c]) > fp[G_NSIG] * fp[G_CH0 + GC_STRIDE * c + L_SIGMA])
    fs[S_INNOV_RUN] = (fs[S_INNOV_RUN] + 1.0) * (big > 0.5)
    reset = (bad > 0.5) + (fs[S_INNOV_RUN] >= fp[G_MSAMP])
    fs[S_RESET_NOW] = 0.0
    if reset > 0.5:
        for i in range(NX):
            acc = 0.0
            for c in range(NY):
                acc = acc + fp[G_RESET + NY * i + c] * fs[S_CH0 + CH_STRIDE * c + K_LAST_GOOD]
            os[i] = acc
        fs[S_INNOV_RUN] = 0.0
        fs[S_N_RESETS] = fs[S_N_RESETS] + 1.0
        fs[S_RESET_NOW] = 1.0


def degraded_mode(fp, fs):
    """Enter the fallback when a channel is stuck or missing; back to normal
    after ``fp[G_RECOVER]`` consecutive samples with every channel in use."""
    flags = 0.0
    weight = 1.0
    all_ok = 1.0
    for c in range(NY):
        b = S_CH0 + CH_STRIDE * c
        g = G_CH0 + GC_STRIDE * c
        stuck = (fp[g + L_STUCK] > 0.0) * (fs[b + K_SAME] >= fp[g + L_STUCK])
        missing = fs[b + K_BAD] > fp[G_HOLD]
        flags = flags + weight * stuck + 2.0 * weight * missing
        weight = 4.0 * weight
        all_ok = all_ok * fs[S_MASK + c]
    fs[S_FLAGS] = flags
    if flags > 0.5:
        if fs[S_MODE] < 0.5:
            fs[S_N_FALLBACKS] = fs[S_N_FALLBACKS] + 1.0
        fs[S_MODE] = 1.0
        fs[S_GOOD_RUN] = 0.0
    elif fs[S_MODE] > 0.5:
        fs[S_GOOD_RUN] = (fs[S_GOOD_RUN] + 1.0) * all_ok
        if fs[S_GOOD_RUN] >= fp[G_RECOVER]:
            fs[S_MODE] = 0.0
            fs[S_GOOD_RUN] = 0.0
    fs[S_N_FALLBACK_SAMPLES] = fs[S_N_FALLBACK_SAMPLES] + fs[S_MODE]


def guarded_correct(op, os, meas, u, fp, fs):
    """One sample's measurement side: plausibility (steady-state filter; the
    time-varying caller has done it before its gain), the masked update, the
    observer's health and the mode."""
    if fp[G_TV] < 0.5:
        measurement_check(fp, fs, meas)
        select_gain(op, fp, fs)
    observer_correct(op, os, meas, u, fs[S_MASK:S_MASK + 2 * NY])
    observer_health(os, fp, fs)
    degraded_mode(fp, fs)


def fallback_command(fp, fs, os, pd, cmd):
    """The command of the sample: the law's ``cmd`` in normal mode; in the
    fallback (``fs`` mode 1) the fixed current ``fp[G_FCURRENT]`` [A] or the
    skyhook force (the dot product of ``fp[G_SKY:G_SKY + 4]`` and ``os[0:4]``) on the estimate through the
    inverse damper model (``pd``: :meth:`~mrsuspension.params.SigmoidDamper.plant_array`;
    0 A where the force would need energy input)."""
    sky = command_from_law(linear_law(fp[G_SKY:G_SKY + 4], fs, os, 0.0, 0.0), os, pd,
                           0.0, 0.0)
    fb = sky if fp[G_FALLBACK] > 0.5 else fp[G_FCURRENT]
    return fb if fs[S_MODE] > 0.5 else cmd


# ---------------------------------------------------------------- set-up (Python)
def masked_gains(design) -> np.ndarray:
    """(8, 7, 3) Kalman gains from the steady prior covariance, one per set of
    channels in use (index ``sum(2^c)``; dropped columns 0). Index 7 is the
    design's own gain."""
    P, C, R = design.P_prior, design.C, design.R
    out = np.zeros((8, NX, NY))
    for m in range(8):
        used = [c for c in range(NY) if m >> c & 1]
        if not used:
            continue
        if m == 7:
            out[m] = design.K
            continue
        Cs = C[used]
        S = Cs @ P @ Cs.T + np.diag(np.asarray(R)[used])
        out[m][:, used] = np.linalg.solve(S, Cs @ P).T
    return out


def reset_matrix(design) -> np.ndarray:
    """(7, 3) steady posterior estimate per held reading: ``(I - (I - K C) Phi)^-1 K``."""
    eye = np.eye(NX)
    return np.linalg.solve(eye - (eye - design.K @ design.C) @ design.Phi, design.K)


def innovation_std(design) -> np.ndarray:
    """(3,) steady innovation standard deviations ``sqrt(diag(C P- C' + R))``."""
    return np.sqrt(np.diag(design.C @ design.P_prior @ design.C.T) + np.asarray(design.R))


def health_arrays(design, sensors, sample_time: float, *, time_varying: bool = False,
                  sky_gains=None) -> tuple[np.ndarray, np.ndarray]:
    """(``fp``, initial ``fs``) for an observer ``design`` and a
    :class:`mrsuspension.sensing.SensorSet` (its channel limits and ``health`` settings)."""
    h = sensors.health
    fp = np.zeros(FP_LEN)
    fp[G_TV] = float(time_varying)
    fp[G_HOLD] = round(h.hold_time / sample_time)
    fp[G_RECOVER] = h.recovery_samples
    fp[G_NSIG] = h.innovation_sigma
    fp[G_MSAMP] = h.innovation_samples
    fp[G_FALLBACK] = 1.0 if h.fallback == "skyhook" else 0.0
    fp[G_FCURRENT] = h.fallback_current or 0.0
    fp[G_SKY:G_SKY + 4] = (0.0, 0.0, h.sky_damping, 0.0) if sky_gains is None else sky_gains
    sig = innovation_std(design)
    for c, s in enumerate(sensors.channels):
        g = G_CH0 + GC_STRIDE * c
        fp[g + L_LO] = s.range_min
        fp[g + L_HI] = s.range_max
        fp[g + L_RATE] = s.rate_limit * sample_time
        fp[g + L_STUCK] = round(s.stuck_time / sample_time)
        fp[g + L_TOL] = s.stuck_tolerance
        fp[g + L_SIGMA] = sig[c]
    fp[G_GAINS:G_RESET] = masked_gains(design).ravel()
    fp[G_RESET:G_PPOST] = reset_matrix(design).ravel()
    fp[G_PPOST:FP_LEN] = design.P_post.ravel()
    return fp, np.zeros(FS_LEN)


def status_dict(fs) -> dict:
    """Mode and counters of a state vector ``fs``, by name (JSON-ready)."""
    out = {name: int(fs[i]) for name, i in STATUS_FIELDS}
    out["mode"] = MODE_NAMES[out["mode"]]
    flags = out["fault_flags"]
    out["faults"] = [f"{ch}_{kind}" for c, ch in enumerate(_CHANNELS)
                     for kind, bit in (("stuck", 1), ("missing", 2)) if flags >> (2 * c) & bit]
    return out

