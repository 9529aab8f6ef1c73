"""Damper response time from a force-time record of current steps (Section IV).

Definition (paper, Section IV, after Koo et al. 2006): the response time of a
current step is the time from the command edge until the force has made 95 %
of its steady-state change. 63.2 % times (one time constant of a first-order
lag) are reported as well.

Removing the velocity-dependent part
------------------------------------
On a testing machine the piston keeps moving (the paper: 25 mm, 0.4 Hz
triangular wave), so the force also changes with stroke and velocity while the
current settles. Two methods remove that part before timing:

``"sigmoid"`` (default when the record has a displacement column)
    Eq. 1-2 are affine in the current, F = I S(x, v) + B(x, v). The Sigmoid
    model is fitted (:func:`~mrsuspension.lab.identify.velocity_model`) to the
    record's *steady* samples -- those more than ``settle_window[0]`` after any
    edge -- or taken from ``damper``; then every sample is mapped to the
    *effective current* I_eff = (F - B(x, v)) / S(x, v), which no longer depends
    on the motion. Samples where S is small (near velocity reversals) are
    dropped. The steps are timed on I_eff.
``"baseline"`` (needs force only)
    The force before the edge and after it has settled are each fitted by a
    straight line in time, which absorbs the slow change of force along a
    constant-velocity stroke and baseline drift; the transient is normalised
    between the two lines.

For each step the normalised response r (0 before, 1 after) is timed in two
ways: a fitted first-order lag with dead time,
r = 1 - exp(-(t - t_e - d) / T) for t > t_e + d, giving t63 = d + T and
t95 = d + T ln 20; and the first crossings of 0.632 and 0.95 by linear
interpolation between samples (``t63_crossing``, ``t95_crossing``: model-free).
Both are exact to a sample on clean data. On noisy data the fit scatters far
less (3 N noise on the example record: standard deviation about 0.8 ms against
2.4 ms for the crossing), so ``t63`` / ``t95`` are the fitted times, unless the
fit residual exceeds three times the noise -- the response is then not
first-order-plus-delay and the crossings are reported instead (``timing``).

The recommended actuator model for the simulator
(:class:`~mrsuspension.params.Actuator`) follows from the fitted d and T: an
asymmetric first-order lag (rise and fall time constants), a lag plus a delay
when the dead time is significant, or a pure delay when the lag is not. The
paper's worst-case reading -- a transport delay equal to the longest 95 % time
(28 ms) -- is reported beside it.

References
----------
J.-H. Koo, F. D. Goncalves and M. Ahmadian, "A comprehensive analysis of the
response time of MR dampers", Smart Mater. Struct. 15(2), 351-358, 2006.
"""
from __future__ import annotations

from .._files import save_figure_atomic as _save_figure_atomic

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy.optimize import least_squares

from .._jsonutil import clean
from ..errors import ParameterError
from .._validate import finite_array, nonnegative, positive
from ..damper import sigmoid_force
from ..params import LN20, Actuator, SigmoidDamper
from .identify import velocity_model

__all__ = ["StepResponse", "ResponseAnalysis", "analyze_response", "detect_steps",
           "plot_response"]

Method = Literal["auto", "sigmoid", "baseline"]
_LEVEL63 = 1.0 - math.exp(-1.0)


@dataclass(frozen=True)
class StepResponse:
    """Timing of one current step.

    Attributes
    ----------
    edge_time : float
        Command edge [s]: the first sample at the new command level.
    from_current, to_current : float
        Command before and after [A].
    direction : {"rise", "fall"}
    force_change : float
        Steady-state change of force across the step [N] (at the edge's stroke).
    t63, t95 : float or None
        Times from the edge to 63.2 % and 95 % of the change [s]: from the
        fitted lag (d + T, d + T ln 20) when it describes the response (fit
        residual within 3x the noise), else the first crossings; see ``timing``.
    timing : {"fit", "crossing"}
        Which of the two ``t63`` / ``t95`` are.
    t63_crossing, t95_crossing : float or None
        First crossings of 63.2 % and 95 % by linear interpolation between
        samples (model-free; noisy data make them scatter by about 20 x the
        relative noise times T). None when not reached in the window.
    delay, time_constant : float
        Fitted dead time d and first-order time constant T [s].
    fit_rmse, noise : float
        RMS residual of the fit and RMS noise of the settled response, both in
        units of the normalised step (0 to 1).
    success : bool
    status : {"ok", "not_reached", "too_short", "fit_failed"}
    message : str
    """

    edge_time: float
    from_current: float
    to_current: float
    direction: str
    force_change: float
    t63: float | None
    t95: float | None
    timing: str
    t63_crossing: float | None
    t95_crossing: float | None
    delay: float
    time_constant: float
    fit_rmse: float
    noise: float
    success: bool
    status: str
    message: str

    def to_dict(self) -> dict:
        """Fields under unit-named keys (``t95_s``, ``from_current_A``, ...)."""
        return {f"{k}_{_STEP_UNITS[k]}" if k in _STEP_UNITS else k: _json(getattr(self, k))
                for k in self.__dataclass_fields__}


@dataclass(frozen=True)
class ResponseAnalysis:
    """All steps of a record, their summary, and the recommended actuator model.

    Attributes
    ----------
    steps : tuple of StepResponse
    method : {"sigmoid", "baseline"}
        How the velocity-dependent force was removed (module docstring).
    damper : SigmoidDamper or None
        The model used by the ``"sigmoid"`` method.
    summary : dict
        Per direction ("rise", "fall"): count, means of t63, t95, delay,
        time_constant and the largest t95 [s].
    recommended : Actuator
        Model for the simulator from the fitted delays and time constants.
    recommendation : str
        Which model and why.
    worst_case : Actuator or None
        Transport delay equal to the longest measured t95 (the paper's 28 ms
        reading); None when no step reached its t95 (nothing was timed).
    success, status, message
    time, signal, normalised : ndarray
        Kept for plotting: time [s], the timed signal (effective current [A] or
        force [N]) and the per-sample normalised response (NaN outside steps).
    """

    steps: tuple
    method: str
    damper: SigmoidDamper | None
    summary: dict
    recommended: Actuator
    recommendation: str
    worst_case: Actuator | None
    success: bool
    status: str
    message: str
    time: np.ndarray = field(repr=False)
    signal: np.ndarray = field(repr=False)
    force: np.ndarray = field(repr=False)
    current: np.ndarray = field(repr=False)

    def table(self, direction: str) -> list[StepResponse]:
        """Steps of one direction ("rise" or "fall"), as Tables 1 and 2."""
        return [s for s in self.steps if s.direction == direction]

    def to_dict(self) -> dict:
        act = lambda a: a.to_dict()  # noqa: E731
        summary = {d: {(k if k == "count" else f"{k}_s"): _json(v) for k, v in s.items()}
                   for d, s in self.summary.items()}
        return {"method": self.method,
                "damper": self.damper.to_dict() if self.damper is not None else None,
                "steps": [s.to_dict() for s in self.steps],
                "summary": summary,
                "recommended": act(self.recommended), "recommendation": self.recommendation,
                "worst_case": None if self.worst_case is None else act(self.worst_case),
                "success": self.success,
                "status": self.status, "message": self.message}


#: Unit suffix of each numeric field of StepResponse in JSON (fractions of the normalised step).
_STEP_UNITS = {"edge_time": "s", "from_current": "A", "to_current": "A", "force_change": "N",
               "t63": "s", "t95": "s", "t63_crossing": "s", "t95_crossing": "s", "delay": "s",
               "time_constant": "s", "fit_rmse": "fraction", "noise": "fraction"}


_json = clean   # the package's one JSON cleaner (NaN -> None)


def detect_steps(time, current, *, min_step: float = 0.05, merge: float = 0.005):
    """Command edges of a current record.

    An edge is a change of more than ``min_step`` [A] between consecutive
    samples; changes closer than ``merge`` [s] form one edge (a ramped
    command). The edge time is the first sample that shows the change.

    Returns
    -------
    list of (index, from_current, to_current)
        ``index`` is the edge sample; the levels are medians over up to 20
        samples before and after.
    """
    t = np.asarray(time, dtype=float)
    c = np.asarray(current, dtype=float)
    jumps = np.flatnonzero(np.abs(np.diff(c)) > min_step) + 1
    edges = []
    for k in jumps:
        if edges and t[k] - t[edges[-1][1]] <= merge:
            edges[-1][1] = k
        else:
            edges.append([k, k])
    out = []
    for k0, k1 in edges:
        before = c[max(k0 - 20, 0):k0]
        after = c[k1:k1 + 20]
        out.append((int(k0), float(np.median(before)), float(np.median(after))))
    return out


def _crossing(tt, r, k_edge, level):
    """First time at or after the edge where r reaches ``level`` (linear interpolation)."""
    above = np.flatnonzero(r[k_edge:] >= level)
    if above.size == 0:
        return None
    k = k_edge + int(above[0])
    if k == k_edge:
        return float(tt[k])
    r0, r1 = r[k - 1], r[k]
    frac = (level - r0) / (r1 - r0) if r1 != r0 else 1.0
    return float(tt[k - 1] + frac * (tt[k] - tt[k - 1]))


def _smooth(r, samples):
    if samples <= 1:
        return r
    kernel = np.ones(samples) / samples
    pad = samples // 2
    rp = np.concatenate([np.full(pad, r[0]), r, np.full(samples - 1 - pad, r[-1])])
    return np.convolve(rp, kernel, mode="valid")


def _fit_lag(tt, r, t_edge, horizon, starts):
    """Fit r = r0 + (r1 - r0)(1 - exp(-max(t - t_e - d, 0) / T)); returns (d, T, r0, r1, rms)."""
    s = tt - t_edge

    def model(p):
        d, T, r0, r1 = p
        u = np.maximum(s - d, 0.0)
        return r0 + (r1 - r0) * (-np.expm1(-u / T))

    lb = [0.0, 1e-6, -np.inf, -np.inf]
    ub = [horizon, horizon, np.inf, np.inf]
    best = None
    for d0, T0 in starts:
        p0 = [min(max(d0, 0.0), horizon * 0.99), min(max(T0, 2e-6), horizon * 0.99), 0.0, 1.0]
        sol = least_squares(lambda p: model(p) - r, p0, bounds=(lb, ub), method="trf",
                            x_scale=[1e-2, 1e-2, 1.0, 1.0])
        if best is None or sol.cost < best.cost:
            best = sol
    d, T, r0, r1 = best.x
    rms = float(np.sqrt(np.mean(best.fun ** 2)))
    return float(d), float(T), float(r0), float(r1), rms, bool(best.success)


def analyze_response(time, force, current, displacement=None, velocity=None, *,
                     method: Method = "auto", damper: SigmoidDamper | None = None,
                     min_step: float = 0.05, pre_window: float = 0.08,
                     settle_window: tuple[float, float] = (0.1, 0.25),
                     smooth: float = 0.0) -> ResponseAnalysis:
    """Time every current step of a force record; recommend an actuator model.

    Parameters
    ----------
    time : array (n,)
        Strictly increasing sample times [s].
    force : array (n,)
        Measured damper force [N].
    current : array (n,)
        Commanded coil current [A] (its edges are the timing origin).
    displacement, velocity : array (n,), optional
        Stroke [m] and stroke rate [m/s]; needed by ``method="sigmoid"``. If only
        the displacement is given, the velocity is its numerical derivative.
    method : {"auto", "sigmoid", "baseline"}
        How the velocity-dependent force is removed (module docstring).
        ``"auto"``: ``"sigmoid"`` when a displacement is given, else ``"baseline"``.
    damper : SigmoidDamper, optional
        Sigmoid model for ``"sigmoid"``; fitted to the record's steady samples
        when omitted.
    min_step : float
        Smallest command change taken as a step [A].
    pre_window : float
        Length of the window before each edge that sets the initial level [s].
    settle_window : (float, float)
        Window after each edge, (start, end) [s], that sets the final level;
        the response must have settled by its start. It is cut short at the
        next edge.
    smooth : float
        Width [s] of a centred moving average applied before the crossing times
        (0: none). The fitted times are not affected.

    Returns
    -------
    ResponseAnalysis

    Raises
    ------
    ValueError
        Arrays of different lengths, non-finite values, time not increasing,
        no command step larger than ``min_step``, or ``"sigmoid"`` without a
        displacement.
    """
    t = finite_array("time", time)
    f = finite_array("force", force)
    c = finite_array("current", current)
    if t.ndim != 1 or not (t.shape == f.shape == c.shape):
        raise ParameterError("`time`, `force` and `current` must be 1-D arrays of one length "
                         f"(got {t.shape}, {f.shape}, {c.shape})")
    if t.size < 10:
        raise ParameterError(f"`time` has {t.size} samples; a step record needs many more")
    dts = np.diff(t)
    if np.any(dts <= 0):
        k = int(np.flatnonzero(dts <= 0)[0]) + 1
        raise ParameterError(f"`time` must increase strictly (sample {k}: {t[k]:g} s after {t[k-1]:g} s)")
    if float(np.ptp(f)) == 0.0:
        # Nothing to time: every step would be reported untimed for a wrong reason
        # (too few usable samples) and the "worst case" would read 0 ms.
        raise ParameterError(f"`force` is constant (every sample {f[0]:g} N); the force channel recorded "
                             "no response to time: check the column")
    dt = float(np.median(dts))
    min_step = positive("min_step", min_step, "A")
    pre_window = positive("pre_window", pre_window, "s")
    s0, s1 = (nonnegative("settle_window", w, "s") for w in settle_window)
    if not s0 < s1:
        raise ParameterError(f"`settle_window` must be (start, end) with start < end (got {settle_window})")
    smooth = nonnegative("smooth", smooth, "s")
    if method not in ("auto", "sigmoid", "baseline"):
        raise ParameterError(f"`method` must be 'auto', 'sigmoid' or 'baseline' (got {method!r})")

    x = v = None
    if displacement is not None:
        x = finite_array("displacement", displacement)
        if x.shape != t.shape:
            raise ParameterError("`displacement` must have the shape of `time`")
        v = (finite_array("velocity", velocity) if velocity is not None else np.gradient(x, t))
        if v.shape != t.shape:
            raise ParameterError("`velocity` must have the shape of `time`")
    if method == "auto":
        method = "sigmoid" if x is not None else "baseline"
    if method == "sigmoid" and x is None:
        raise ParameterError("`method='sigmoid'` needs the `displacement` (and ideally `velocity`) "
                         "column; use method='baseline' for force-only records")

    edges = detect_steps(t, c, min_step=min_step)
    if not edges:
        raise ParameterError(f"no command step larger than `min_step` = {min_step:g} A in `current` "
                         f"(it spans {c.min():g} to {c.max():g} A); lower `min_step` or check "
                         "the current column")
    edge_times = [t[k] for k, _, _ in edges]

    # -- the timed signal
    used = None
    if method == "sigmoid":
        if damper is None:
            steady = np.ones(t.size, dtype=bool)
            for te in edge_times:
                steady &= ~((t >= te) & (t < te + s0))
            levels_ok = np.unique(np.round(c[steady], 3)).size >= 2
            if not levels_ok:
                raise ParameterError("`method='sigmoid'` needs steady samples at two or more currents "
                                 "to fit Eq. 1-2; pass `damper` or use method='baseline'")
            used = velocity_model(x[steady], v[steady], f[steady], c[steady],
                                  max_current=max(2.0, float(c.max())))
        else:
            used = damper
        pd = used.as_array()
        base = sigmoid_force(0.0, x, v, pd)
        slope = sigmoid_force(1.0, x, v, pd) - base
        ok = np.abs(slope) > 0.2 * np.median(np.abs(slope))
        signal = np.where(ok, (f - base) / np.where(ok, slope, 1.0), np.nan)
    else:
        signal = f.copy()
        slope = np.ones_like(f)

    smooth_n = max(int(round(smooth / dt)), 1)
    steps = []
    for j, (k, c_from, c_to) in enumerate(edges):
        te = t[k]
        prev_edge = edge_times[j - 1] if j > 0 else -np.inf
        next_edge = edge_times[j + 1] if j + 1 < len(edges) else np.inf
        pre = (t >= max(te - pre_window, prev_edge + s0)) & (t < te) & np.isfinite(signal)
        post = (t >= te + s0) & (t < min(te + s1, next_edge)) & np.isfinite(signal)
        direction = "rise" if c_to > c_from else "fall"
        nan = float("nan")
        if pre.sum() < 5 or post.sum() < 5:
            steps.append(StepResponse(te, c_from, c_to, direction, nan, None, None, "crossing",
                                      None, None, nan, nan, nan, nan, False, "too_short",
                                      f"step at {te:g} s: fewer than 5 usable samples before the "
                                      "edge or in the settle window (edges too close, or the "
                                      "stroke reverses there); shorten `settle_window`"))
            continue
        p0 = np.polyfit(t[pre] - te, signal[pre], 1)
        p1 = np.polyfit(t[post] - te, signal[post], 1)
        win = (t >= te - min(pre_window, te - max(prev_edge + s0, t[0]))) & (t < te + s0)
        idx = np.flatnonzero(win & np.isfinite(signal))
        tt = t[idx]
        l0 = np.polyval(p0, tt - te)
        l1 = np.polyval(p1, tt - te)
        change = float(p1[1] - p0[1])
        if abs(change) < 1e-12:
            steps.append(StepResponse(te, c_from, c_to, direction, 0.0, None, None, "crossing",
                                      None, None, nan, nan, nan, nan, False, "not_reached",
                                      f"step at {te:g} s: the force did not change"))
            continue
        r = (signal[idx] - l0) / (l1 - l0)
        k_edge = int(np.searchsorted(tt, te))
        rs = _smooth(r, smooth_n)
        t63 = _crossing(tt, rs, k_edge, _LEVEL63)
        t95 = _crossing(tt, rs, k_edge, 0.95)
        t10 = _crossing(tt, _smooth(r, max(smooth_n, 5)), k_edge, 0.10)
        t63s = _crossing(tt, _smooth(r, max(smooth_n, 5)), k_edge, _LEVEL63)
        starts = [(0.0, max((t63s or te + 0.01) - te, dt))]
        if t10 is not None and t63s is not None and t63s > t10:
            T0 = (t63s - t10) / (1.0 - math.log(1 / 0.9))
            starts.append((t10 - te - math.log(1 / 0.9) * T0, T0))
        if t95 is not None:
            starts.append((t95 - te - dt, dt))
        d, T, r0, r1, rms, fit_ok = _fit_lag(tt, r, te, s0, starts)
        post_r = (signal[post] - np.polyval(p0, t[post] - te)) / (
            np.polyval(p1, t[post] - te) - np.polyval(p0, t[post] - te))
        noise = float(np.std(post_r - np.mean(post_r)))
        # Force change at the edge: for "sigmoid" the current change times dF/dI there.
        s_edge = float(np.nanmedian(slope[max(k - 5, 0):k + 5])) if method == "sigmoid" else 1.0
        status, msg, ok_step = "ok", f"{direction} {c_from:g} -> {c_to:g} A at {te:g} s", True
        first_order = fit_ok and rms <= 3 * max(noise, 1e-3)
        if not fit_ok:
            msg += "; the first-order fit did not converge"
        elif not first_order:
            msg += (f"; the response is not first-order-plus-delay (fit residual {rms:.3f} vs "
                    f"noise {noise:.3f} of the step): timed by first crossing")
        if first_order:
            timing, t63_out, t95_out = "fit", d + T, d + T * LN20
        else:
            timing = "crossing"
            t63_out = None if t63 is None else t63 - te
            t95_out = None if t95 is None else t95 - te
        if t95_out is None:
            status, ok_step = "not_reached", False
            msg += "; 95 % not reached before the settle window (lengthen it)"
        steps.append(StepResponse(
            te, c_from, c_to, direction, change * s_edge, t63_out, t95_out, timing,
            None if t63 is None else t63 - te, None if t95 is None else t95 - te,
            d, T, rms, noise, ok_step, status, msg))

    summary = _summarize(steps)
    recommended, recommendation = _recommend(summary, dt)
    t95_all = [s.t95 for s in steps if s.t95 is not None]
    # (no t95 measured: no worst case, rather than a 0 ms delay that reads as one)
    worst_case = (Actuator(delay=max(t95_all), max_delay=max(0.1, 1.5 * max(t95_all))) if t95_all else None)
    n_ok = sum(s.success for s in steps)
    success = n_ok > 0
    message = (f"{n_ok} of {len(steps)} steps timed; velocity-dependent force removed by the "
               f"{method!r} method")
    return ResponseAnalysis(tuple(steps), method, used, summary, recommended, recommendation,
                            worst_case, success, "ok" if n_ok == len(steps) else
                            ("partial" if success else "failed"), message, t, signal, f, c)


def _summarize(steps):
    out = {}
    for direction in ("rise", "fall"):
        ok = [s for s in steps if s.direction == direction and s.success]
        mean = lambda name: (float(np.mean([getattr(s, name) for s in ok])) if ok else float("nan"))
        out[direction] = {"count": len(ok), "t63": mean("t63"), "t95": mean("t95"),
                          "delay": mean("delay"),
                          "time_constant": mean("time_constant"),
                          "t95_max": max((s.t95 for s in ok), default=float("nan"))}
    return out


def _recommend(summary, dt):
    rise, fall = summary["rise"], summary["fall"]
    have = [s for s in (rise, fall) if s["count"]]
    if not have:
        return Actuator(), "no step could be timed; no recommendation (zero delay)"
    if not rise["count"]:
        rise = fall
    if not fall["count"]:
        fall = rise
    d = 0.5 * (rise["delay"] + fall["delay"])
    t95 = 0.5 * (rise["t95"] + fall["t95"])
    Tr, Tf = rise["time_constant"], fall["time_constant"]
    dead = d > max(2 * dt, 0.25 * t95)
    lag = max(Tr, Tf) * LN20 > 0.25 * t95
    maxd = max(0.1, 1.5 * max(d, t95))
    if lag and not dead:
        act = Actuator(rise_time_constant=Tr, fall_time_constant=Tf, max_delay=maxd)
        text = (f"asymmetric first-order lag on the current: T_rise = {1e3 * Tr:.2f} ms, "
                f"T_fall = {1e3 * Tf:.2f} ms (t95 = T ln 20 = {1e3 * Tr * LN20:.1f} / "
                f"{1e3 * Tf * LN20:.1f} ms); fitted dead time {1e3 * d:.2f} ms is negligible")
    elif lag and dead:
        act = Actuator(delay=d, rise_time_constant=Tr, fall_time_constant=Tf, max_delay=maxd)
        text = (f"transport delay {1e3 * d:.2f} ms followed by an asymmetric lag T_rise = "
                f"{1e3 * Tr:.2f} ms, T_fall = {1e3 * Tf:.2f} ms")
    else:
        act = Actuator(delay=t95, max_delay=maxd)
        text = (f"pure transport delay {1e3 * t95:.2f} ms (fitted time constants "
                f"{1e3 * Tr:.2f} / {1e3 * Tf:.2f} ms are negligible)")
    return act, text


def plot_response(result: ResponseAnalysis, path, *, window: float = 0.12):
    """Each step's normalised response with its crossings and fitted lag (Agg backend)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [s for s in result.steps if np.isfinite(s.delay)]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True, sharey=True)
    for ax, direction in zip(axes, ("rise", "fall")):
        for s in (s for s in steps if s.direction == direction):
            m = (result.time >= s.edge_time - 0.02) & (result.time < s.edge_time + window)
            tt = result.time[m] - s.edge_time
            sig = result.signal[m]
            pre = sig[tt < 0]
            lo = np.nanmedian(pre) if pre.size else 0.0
            hi = np.nanmedian(sig[tt > 0.8 * window])
            r = (sig - lo) / (hi - lo) if hi != lo else sig * np.nan
            line, = ax.plot(1e3 * tt, r, lw=0.8,
                            label=f"{s.from_current:g}->{s.to_current:g} A: t95 "
                                  f"{'-' if s.t95 is None else f'{1e3 * s.t95:.1f}'} ms")
            u = np.maximum(tt - s.delay, 0.0)
            ax.plot(1e3 * tt, -np.expm1(-u / s.time_constant), "--", lw=1, color=line.get_color())
        ax.axhline(0.95, color="k", lw=0.6, ls=":")
        ax.axhline(_LEVEL63, color="k", lw=0.6, ls=":")
        ax.axvline(0.0, color="k", lw=0.6)
        ax.set_xlabel("time from command edge [ms]")
        ax.set_title(f"current {'increase' if direction == 'rise' else 'decrease'} "
                     f"(Table {1 if direction == 'rise' else 2})")
        ax.legend(fontsize=8, loc="lower right")
    axes[0].set_ylabel("normalised response (0 = before, 1 = settled)")
    fig.suptitle(f"Damper response ({result.method} method); dashed: fitted lag with dead time")
    _save_figure_atomic(fig, path, dpi=110)
    plt.close(fig)
    return path
