"""Frequency-domain benchmark of nonlinear suspension controllers.

A nonlinear controller has no transfer function, but it has a gain per
frequency: the procedure of Savaresi et al. ("Semi-active suspension
control design for vehicles", Elsevier 2010, ch. 3) and Poussot-Vassal et al.
("Survey and performance evaluation on some automotive semi-active
suspension control methods", Annual Reviews in Control 2012, Section 4)
drives the car with sine roads of one *velocity* amplitude ``V``
(``z_r = V / (2 pi f) sin(2 pi f t)``), waits for the response to settle,
and reads the gain from the output's RMS over whole settled cycles:

    G_a(f) = rms(a_b) / rms(z_r)  [1/s^2],   G_F(f) = rms(F_t) / rms(z_r)  [N/m],

with F_t = k_t (z_t - z_r) the tyre dynamic load. For the linear passive car
the gains are ``|H(j 2 pi f)|`` of Eq. 4 exactly (``tests/test_optimal_freq.py``
checks it). The comfort and road-holding indices integrate the squared
gains over a band, and are normalised so that the MR damper held at 0 A
(soft) reads 0 and at I_max (hard) reads 1.

Every (controller, delay, frequency) is one scenario on the compiled kernel
(the laws in one batch, the soft and hard references in a second one with a
longer settle), and every scenario gets only the record it needs: it starts
at the linear passive car's periodic response (:func:`periodic_start`), so the
settle only has to remove the difference the damper, the law and the delay
make, and it is measured over its own whole cycles (:func:`cycle_windows`, at
least one second), all windows ending together at the end of the batch. The
running sums of the simulator are read at each scenario's window start, so
the frequencies need no common period: the default grid is plain log-spaced.
The earlier long-record method (frequencies snapped to multiples of
``1 / window``, one shared 20 s window after 5 s from rest) stays available
with ``window=20, settle=5, start="rest"``; ``tests/test_optimal_freq.py``
compares the two at every grid point.
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field, replace
from typing import ClassVar, Sequence

import numpy as np

from .._validate import nonnegative, positive
from ..errors import ParameterError
from ..roads import Road
from ..simulate import Scenario, kernel_available, simulate

__all__ = ["SineRoad", "frequency_grid", "cycle_windows", "periodic_start", "FrequencyBenchmark",
           "frequency_benchmark", "frequency_bound", "COMFORT_BAND_HZ", "ROAD_HOLDING_BAND_HZ", "band_index",
           "WHOLE_CYCLE_DEFAULTS", "resolve_timing"]

#: Bands of the indices [Hz]: comfort up to 20 Hz, road holding up to 30 Hz (Poussot-Vassal
#: et al. 2012, Section 4.1), each clipped to the frequency grid.
COMFORT_BAND_HZ = (0.0, 20.0)
ROAD_HOLDING_BAND_HZ = (0.0, 30.0)


class _SineStream:
    def __init__(self, dt: float, amplitude: float, omega: float):
        self._dt, self._a, self._w, self._j = dt, amplitude, omega, 0

    def next(self, n: int) -> np.ndarray:
        t = (self._j + np.arange(n)) * self._dt
        self._j += n
        return self._a * np.sin(self._w * t)

    @staticmethod
    def next_batch(streams, n: int) -> np.ndarray:
        """(n, k): ``next(n)`` of each of the k streams, as columns, in one numpy
        evaluation (the same arithmetic per element, so the same bits). Streams in
        the same position on the same sine (every controller and delay of one
        frequency) share one column of sines, copied to each."""
        cols: dict = {}
        which = [cols.setdefault((s._j, s._dt, s._a, s._w), len(cols)) for s in streams]
        j, dt, a, w = (np.array(v) for v in zip(*cols))
        t = (j + np.arange(n)[:, None]) * dt
        for s in streams:
            s._j += n
        out = a * np.sin(w * t)
        return out if len(cols) == len(streams) else out[:, which]


@dataclass(frozen=True)
class SineRoad(Road):
    """A sine road ``z_r(t) = amplitude sin(2 pi frequency t)`` [m].

    Parameters
    ----------
    amplitude : float
        [m], > 0.
    frequency : float
        [Hz], > 0.
    """

    stationary: ClassVar[bool] = True

    amplitude: float
    frequency: float

    def __post_init__(self) -> None:
        for name, unit in (("amplitude", "m"), ("frequency", "Hz")):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ParameterError(f"`{name}` must be a positive number in {unit} (got {v!r})")

    @property
    def rms(self) -> float:
        """RMS over whole cycles, amplitude / sqrt(2) [m]."""
        return self.amplitude / math.sqrt(2.0)

    def stream(self, dt: float):
        return _SineStream(dt, self.amplitude, 2.0 * math.pi * self.frequency)


def frequency_grid(f_min: float = 0.5, f_max: float = 25.0, n: int = 40, *,
                   window: float | None = 20.0) -> np.ndarray:
    """``n`` log-spaced frequencies [Hz], snapped to whole multiples of ``1 / window``.

    Parameters
    ----------
    f_min, f_max : float
        Band [Hz], 0 < f_min < f_max.
    n : int
        Number of frequencies, >= 2.
    window : float or None
        Shared measured window [s] the frequencies are snapped to (the
        shared-window method of :func:`frequency_benchmark`). None: the plain
        log-spaced points, unsnapped (the default method gives every
        frequency its own window of whole cycles).

    Raises
    ------
    ParameterError
        If the band is empty or the snapping merges frequencies (lengthen
        ``window`` or ask for fewer).
    """
    if not (math.isfinite(f_min) and math.isfinite(f_max) and 0 < f_min < f_max):
        raise ParameterError(f"`frequencies` band must satisfy 0 < f_min < f_max (got {f_min!r}, {f_max!r})")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise ParameterError(f"`n_frequencies` must be an integer >= 2 (got {n!r})")
    raw = np.geomspace(f_min, f_max, int(n))
    if window is None:
        return raw
    if not (isinstance(window, (int, float)) and math.isfinite(window) and window > 0):
        raise ParameterError(f"`window` must be a positive duration in s or None (got {window!r})")
    k = np.maximum(1, np.rint(raw * window))
    snapped = np.unique(k) / window
    if snapped.size < n:
        need = math.ceil(1.0 / (f_min * (raw[1] / raw[0] - 1.0)))
        raise ParameterError(f"`window` = {window:g} s resolves {1 / window:g} Hz and merges "
                             f"{n - snapped.size} of the {n} frequencies near {f_min:g} Hz; "
                             f"use a window of at least {need} s or fewer frequencies")
    return snapped


def cycle_windows(frequencies, min_window: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Each frequency's measured window of whole cycles, all fitting one common span.

    The span is the longest of the frequencies' shortest windows (the fewest
    whole cycles lasting at least ``min_window``); each frequency is then
    measured over the most whole cycles that fit in the span, so none is
    shorter than ``min_window`` and the higher ones average over more cycles
    at no extra cost (the batch runs for the span anyway).

    Parameters
    ----------
    frequencies : array [Hz], positive.
    min_window : float
        Shortest window [s], > 0.

    Returns
    -------
    cycles : ndarray of int
        Whole cycles per frequency (>= 1).
    windows : ndarray
        ``cycles / frequencies`` [s], between ``min_window`` and the span.
    """
    f = np.asarray(frequencies, dtype=float)
    if isinstance(min_window, bool) or not (isinstance(min_window, (int, float)) and math.isfinite(min_window)
                                            and min_window > 0):
        raise ParameterError(f"`min_window` must be a positive duration in s, e.g. 1.0 (got {min_window!r})")
    span = float(np.max(np.maximum(1, np.ceil(min_window * f - 1e-9)) / f))
    cycles = np.floor(span * f + 1e-9).astype(int)
    return cycles, cycles / f


def periodic_start(vehicle, amplitude: float, frequency: float) -> tuple:
    """State at t = 0 of the linear passive car's periodic response to ``amplitude sin(2 pi f t)``.

    The car of Eq. 4 with c_s (``model.state_space``) and no control force:
    ``x(t) = Im(X e^{j w t})`` with ``X = amplitude (j w I - A)^-1 E``, so
    ``x(0) = Im(X)``. Started there, the linear passive car has no transient
    at all; a nonlinear or controlled car only the difference of its own
    periodic response from this one.

    Parameters
    ----------
    vehicle : Vehicle
        The quarter car (Table 3 by default in :class:`Scenario`).
    amplitude : float
        Road amplitude [m].
    frequency : float
        Road frequency [Hz].

    Returns
    -------
    tuple of 4 floats
        The state of Eq. 4 [m, m, m/s, m/s], for ``Scenario(x0=...)``.
    """
    from ..model import state_space
    ss = state_space(vehicle)
    w = 2.0 * math.pi * frequency
    X = amplitude * np.linalg.solve(1j * w * np.eye(4) - ss.A, ss.E[:, 0])
    return tuple(float(v) for v in X.imag)


def _window_rms(scenarios, t_end: float, window_steps: np.ndarray, *, dt: float, control_dt: float,
                engine: str):
    """Run one batch to ``t_end`` and return (result, rms(a_b), rms(F_t)) of each scenario over its
    own last ``window_steps[i]`` plant samples (the running sums read at the window starts)."""
    from ..simulate.engine import run
    from ..simulate.running import ACC_BODY_SQ, ACC_COUNT, ACC_LOAD_SQ
    from ..simulate.scenario import make_grid
    stepper = None
    if engine == "numba":
        from ..simulate.kernel import step_chunk_numba as stepper
    total = make_grid(t_end, dt, control_dt, 1).n_steps + 1
    begin = total - np.asarray(window_steps, dtype=int)
    snaps: dict = {0: np.zeros((3, len(scenarios)))}

    def keep(k, st):
        snaps[k] = st.acc[[ACC_BODY_SQ, ACC_LOAD_SQ, ACC_COUNT]].copy()

    res = run(scenarios, t_end=t_end, dt=dt, control_dt=control_dt, record=False, metrics_start=0.0,
              stepper=stepper, engine_name=engine, checkpoints=sorted(set(begin.tolist())),
              on_checkpoint=keep)
    cols = np.arange(len(scenarios))
    start = np.stack([snaps[int(k)][:, i] for i, k in zip(cols, begin)], axis=1)
    sums = snaps[total] - start
    count = np.maximum(sums[2], 1.0)
    return res, np.sqrt(np.maximum(sums[0], 0.0) / count), np.sqrt(np.maximum(sums[1], 0.0) / count)


def band_index(f: np.ndarray, gain: np.ndarray, band: tuple[float, float]) -> float:
    """``int_band gain(f)^2 df`` by the trapezoid rule on the grid points inside ``band``."""
    sel = (f >= band[0]) & (f <= band[1])
    if sel.sum() < 2:
        return math.nan
    return float(np.trapezoid(gain[..., sel] ** 2, f[sel], axis=-1))


@dataclass(frozen=True)
class FrequencyBenchmark:
    """Gains per frequency of several controllers at several delays.

    Attributes
    ----------
    frequencies_hz : ndarray (n_f,)
    controllers : tuple of str
    delays_s : tuple of float
    body_acc_gain : ndarray (n_c, n_d, n_f)
        rms(a_b) / rms(z_r) [1/s^2].
    tire_load_gain : ndarray (n_c, n_d, n_f)
        rms(F_t) / rms(z_r) [N/m].
    comfort_index, road_holding_index : ndarray (n_c, n_d)
        Band integrals of the squared gains, normalised to soft 0 / hard 1
        at the same delay.
    comfort_raw, road_holding_raw : ndarray (n_c, n_d)
        The integrals before normalisation [1/s^4 Hz], [N^2/m^2 Hz].
    status : ndarray (n_c, n_d, n_f) of str
        The simulator's status per scenario ("ok" or "diverged").
    settings : dict
    """

    frequencies_hz: np.ndarray
    controllers: tuple
    delays_s: tuple
    body_acc_gain: np.ndarray
    tire_load_gain: np.ndarray
    comfort_index: np.ndarray
    road_holding_index: np.ndarray
    comfort_raw: np.ndarray
    road_holding_raw: np.ndarray
    status: np.ndarray
    settings: dict
    elapsed_s: float = 0.0
    bound: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return bool(np.all(self.status == "ok"))

    def to_dict(self) -> dict:
        """JSON document: ``frequencies_hz`` and, per controller and delay, the gains and indices."""
        results = {}
        for i, c in enumerate(self.controllers):
            per = {}
            for j, d in enumerate(self.delays_s):
                per[f"{1000 * d:g}ms"] = {
                    "delay_s": d,
                    "body_acc_gain_1_s2": self.body_acc_gain[i, j].tolist(),
                    "tire_load_gain_N_m": self.tire_load_gain[i, j].tolist(),
                    "comfort_index": float(self.comfort_index[i, j]),
                    "road_holding_index": float(self.road_holding_index[i, j]),
                    "comfort_integral_1_s4_Hz": float(self.comfort_raw[i, j]),
                    "road_holding_integral_N2_m2_Hz": float(self.road_holding_raw[i, j]),
                    "status": "ok" if np.all(self.status[i, j] == "ok") else "diverged",
                }
            results[c] = per
        return {"frequencies_hz": self.frequencies_hz.tolist(), "controllers": results,
                "settings": self.settings, "elapsed_s": self.elapsed_s, "success": self.success,
                **({"bound": self.bound} if self.bound else {})}


def _controller(name: str, delay: float):
    from .bound import controller_for
    if name == "soft" or name == "hard":
        raise ParameterError(f"`controller` {name!r} is reserved for the normalisation")
    return controller_for(name, delay)


#: Defaults of the whole-cycle method per layout [s]: the settle of the controllers'
#: scenarios, of the soft / hard references and the shortest window. Parallel layout
#: (c_s beside the MR damper): the laws' gains settle within 0.1 % by 3 s from the
#: periodic start, the hard damper's (held in pre-yield, a 0.47 /s creep mode of
#: the k0 term) within 0.02 % by 8 s. Replace layout: the soft car's body mode
#: decays at about 0.2 /s (c2 alone) and the laws' responses are not periodic
#: (their RMS over 2 s windows scatters by 5-20 %), so the defaults there are long.
WHOLE_CYCLE_DEFAULTS = {"parallel": {"settle": 3.0, "reference_settle": 8.0, "min_window": 1.0},
                        "replace": {"settle": 20.0, "reference_settle": 20.0, "min_window": 20.0}}
#: Settle [s] of the shared-window method when none is given.
SHARED_WINDOW_SETTLE_S = 5.0
STARTS = ("periodic", "rest")


def _positive(name: str, v, hint: str) -> float:
    if isinstance(v, bool) or not (isinstance(v, (int, float, np.floating)) and math.isfinite(v) and v > 0):
        raise ParameterError(f"`{name}` must be a positive {hint} (got {v!r})")
    return float(v)


def resolve_timing(passive_damping: bool = True, window: float | None = None, settle: float | None = None,
                   reference_settle: float | None = None, min_window: float | None = None) -> dict:
    """The settle and window durations :func:`frequency_benchmark` uses, defaults filled in.

    Parameters
    ----------
    passive_damping : bool
        Layout (True: parallel, the defaults of :data:`WHOLE_CYCLE_DEFAULTS` per layout).
    window, settle, reference_settle, min_window : float or None
        As for :func:`frequency_benchmark` [s]; None for the default.

    Returns
    -------
    dict
        ``settle``, ``reference_settle``, ``window`` (None for whole cycles per
        frequency) and ``min_window`` [s] (None with a shared window).

    Raises
    ------
    ParameterError
        If a given duration is not positive, or ``min_window`` / ``reference_settle``
        come with a shared ``window``.
    """
    if window is not None:
        window = _positive("window", window, "duration in s, or None for whole cycles per frequency")
        if min_window is not None or reference_settle is not None:
            raise ParameterError("`min_window` and `reference_settle` belong to the whole-cycle method; "
                                 "drop them or set `window=None`")
        s = SHARED_WINDOW_SETTLE_S if settle is None else _positive("settle", settle, "duration in s")
        return {"settle": s, "reference_settle": s, "window": window, "min_window": None}
    d = WHOLE_CYCLE_DEFAULTS["parallel" if passive_damping else "replace"]
    s = d["settle"] if settle is None else _positive("settle", settle, "duration in s")
    r = d["reference_settle"] if reference_settle is None else _positive(
        "reference_settle", reference_settle, "duration in s")
    m = d["min_window"] if min_window is None else _positive("min_window", min_window, "duration in s, e.g. 1.0")
    return {"settle": s, "reference_settle": r, "window": None, "min_window": m}


def frequency_benchmark(controllers: Sequence[str], delays: Sequence[float] = (0.0,), *,
                        frequencies: np.ndarray | None = None, velocity_amplitude: float = 0.05,
                        settle: float | None = None, window: float | None = None,
                        min_window: float | None = None, reference_settle: float | None = None,
                        start: str = "periodic", passive_damping: bool = True,
                        dt: float = 1e-4, control_dt: float = 1e-3, engine: str | None = None,
                        comfort_band: tuple = COMFORT_BAND_HZ,
                        road_holding_band: tuple = ROAD_HOLDING_BAND_HZ,
                        scenario: Scenario | None = None, progress=None) -> FrequencyBenchmark:
    """Sine-road gains of ``controllers`` at ``delays`` on the compiled kernel.

    Two ways to choose the measured cycles:

    * ``window=None`` (default), whole cycles per frequency: every frequency
      is measured over the most whole cycles that fit the span of
      :func:`cycle_windows` (none shorter than ``min_window``), all windows
      ending together, so every scenario has at least ``settle`` before its
      window. The frequencies may be any (default: 40 log-spaced in
      0.5-25 Hz, unsnapped). The soft / hard references (the MR damper at a
      constant 0 A and I_max, on which the delay of a current command does not
      act) run once, in a second batch, with ``reference_settle``.
    * ``window`` a duration, the shared window: one window after ``settle``
      for all, one batch; the frequencies must be whole multiples of
      ``1 / window`` (default :func:`frequency_grid` snapped to it). With
      ``window=20, settle=5, start="rest"`` this is the long-record method.

    Parameters
    ----------
    controllers : sequence of str
        Registered controller names.
    delays : sequence of float
        Actuator delays [s].
    frequencies : array, optional
        [Hz]; see above.
    velocity_amplitude : float
        V [m/s]: ``z_r = V / (2 pi f) sin(2 pi f t)``.
    settle : float, optional
        Time [s] left out before the measured windows. Default: 5 s with a
        shared window, else :data:`WHOLE_CYCLE_DEFAULTS` for the layout.
    window : float, optional
        Shared measured window [s] after ``settle``; None (default) for
        whole cycles per frequency.
    min_window : float, optional
        Shortest per-frequency window [s] (whole cycles only; default
        :data:`WHOLE_CYCLE_DEFAULTS`).
    reference_settle : float, optional
        Settle [s] of the soft / hard references (whole cycles only; default
        :data:`WHOLE_CYCLE_DEFAULTS`).
    start : {"periodic", "rest"}
        Initial state: the linear passive car's periodic response at t = 0
        (:func:`periodic_start`; the settle then only has to remove the
        difference made by the damper, the law and the delay), or rest.
    passive_damping : bool
        Layout: the MR damper beside c_s (True, Eq. 3) or replacing it.
    dt, control_dt : plant step and controller sample [s].
    engine : {"numba", "numpy"}, optional
        Default numba when available.
    scenario : Scenario, optional
        Template for the vehicle, damper and actuator lag (its road,
        controller, delay and initial state are replaced).

    Returns
    -------
    FrequencyBenchmark

    Raises
    ------
    ParameterError
        On any invalid argument, before anything is simulated.
    """
    t0 = time.perf_counter()
    names = [str(c).strip() for c in controllers if str(c).strip()]
    if not names:
        raise ParameterError("`controllers` is empty; give e.g. passive,skyhook")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:   # the results are keyed by name: a second copy would overwrite the first
        raise ParameterError(f"`controllers` names {twice[0]!r} twice; give each controller once")
    try:
        delays = [float(d) for d in delays]
    except (TypeError, ValueError):
        raise ParameterError(f"`delays` must be non-negative seconds (got {delays!r})") from None
    if not delays or any(not math.isfinite(d) or d < 0 for d in delays):
        raise ParameterError(f"`delays` must be non-negative seconds (got {delays!r})")
    keys = [f"{1000 * d:g}ms" for d in delays]
    if len(set(keys)) < len(keys):   # the results are keyed by the delay in ms
        raise ParameterError(f"`delays` {delays!r} repeat a delay; give each delay once")
    _positive("dt", dt, "plant step in s, e.g. 1e-4")
    _positive("control_dt", control_dt, "controller sample in s, e.g. 1e-3")
    _positive("velocity_amplitude", velocity_amplitude, "number in m/s")
    tm = resolve_timing(passive_damping, window, settle, reference_settle, min_window)
    settle, window = tm["settle"], tm["window"]
    if start not in STARTS:
        raise ParameterError(f"`start` must be one of {STARTS} (got {start!r})")
    if engine not in (None, "numba", "numpy"):
        raise ParameterError(f"`engine` must be 'numba' or 'numpy' (got {engine!r})")
    f = frequency_grid(window=window) if frequencies is None else np.asarray(frequencies, dtype=float)
    if f.ndim != 1 or f.size < 2 or np.any(~np.isfinite(f)) or np.any(f <= 0):
        raise ParameterError("`frequencies` must be a 1-D array of at least 2 positive values [Hz]")
    if np.any(np.diff(f) <= 0):   # the band indices integrate over the grid in its order
        raise ParameterError("`frequencies` must be strictly increasing [Hz]; sort them and drop duplicates")
    if window is None:
        cycles, windows = cycle_windows(f, tm["min_window"])
    else:
        cycles = f * window
        if np.any(np.abs(cycles - np.rint(cycles)) > 1e-6):
            raise ParameterError(f"`frequencies` must be whole multiples of 1 / window = {1 / window:g} Hz "
                                 "(each needs a whole number of cycles in the window); use frequency_grid "
                                 "or window=None")
        cycles, windows = np.rint(cycles).astype(int), np.full(f.size, window)
    if np.any(f >= 0.25 / control_dt):
        raise ParameterError(f"`frequencies` must stay below a quarter of the controller rate "
                             f"({0.25 / control_dt:g} Hz)")
    engine = engine or ("numba" if kernel_available() else "numpy")
    base = scenario or Scenario()
    from ..control import Passive, PassiveMR
    i_max = base.damper.max_current
    max_delay = max(0.1, max(delays) + 0.01, base.actuator.max_delay)
    amp = velocity_amplitude / (2 * math.pi * f)
    x0 = [periodic_start(base.vehicle, float(a), float(fk)) if start == "periodic" else None
          for a, fk in zip(amp, f)]

    def cases(ctrl_of, at_delays):
        out = []
        for d in at_delays:
            ctrl = ctrl_of(d)
            act = replace(base.actuator, delay=d, max_delay=max_delay)
            for k, fk in enumerate(f):
                road = SineRoad(amplitude=float(amp[k]), frequency=float(fk))
                out.append(replace(base, controller=ctrl, road=road, actuator=act, x0=x0[k],
                                   passive_damping=passive_damping, delay_profile=None))
        return out

    def delay_free(ctrl) -> bool:
        """No MR damper (passive), or a constant current read as a current: a delay changes nothing."""
        return isinstance(ctrl, Passive) or (isinstance(ctrl, PassiveMR) and base.actuator.reading == "current")

    # (controller at delay d, batch): the laws, then the soft and hard references.
    entries = ([(lambda d, n=n: _controller(n, d), 0) for n in names]
               + [(lambda d, c=c: PassiveMR(current=c), 1) for c in (0.0, i_max)])
    nd, nf = len(delays), f.size
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # design-delay rounding notes of the SMC family
        if window is not None:
            # One batch, every entry at every delay (the long-record method as it was).
            scs = [s for make, _ in entries for s in cases(make, delays)]
            t_end = settle + window
            if progress:
                progress(f"freq: {len(scs)} scenarios x {t_end:g} s on the {engine} engine")
            res = simulate(scs, t_end=t_end, dt=dt, control_dt=control_dt, record=False,
                           metrics_start=settle, engine=engine)
            acc_rms, load_rms = res.summary["body_acc_rms"], res.summary["tire_load_rms"]
            status = np.asarray(res.status, dtype=object)
            plant_steps, n_sim = len(scs) * int(round(t_end / dt)), len(scs)
            ends = {"t_end_s": t_end}
            shared_refs = False
        else:
            # An entry the delay cannot change runs at the first delay only and serves every delay.
            batches: tuple = ([], [])
            where = []
            for make, g in entries:
                at = delays[:1] if delay_free(make(delays[0])) else delays
                where.append((g, len(batches[g]), len(at)))
                batches[g].extend(cases(make, at))
            shared_refs = where[-1][2] < nd
            span = float(windows.max())
            steps = np.rint(windows / dt).astype(int)
            out, plant_steps, n_sim = [], 0, sum(len(b) for b in batches)
            for group, s_g in zip(batches, (settle, tm["reference_settle"])):
                t_g = s_g + span
                if progress:
                    progress(f"freq: {len(group)} scenarios x {t_g:g} s on the {engine} engine")
                res, a_g, l_g = _window_rms(group, t_g, np.tile(steps, len(group) // nf), dt=dt,
                                            control_dt=control_dt, engine=engine)
                out.append((a_g, l_g, np.asarray(res.status, dtype=object)))
                plant_steps += len(group) * int(round(t_g / dt))

            def gather(q):
                return np.concatenate([np.repeat(out[g][q][o:o + m * nf].reshape(m, nf), nd // m, axis=0).ravel()
                                       for g, o, m in where])

            acc_rms, load_rms, status = gather(0), gather(1), gather(2)
            ends = {"t_end_s": settle + span, "reference_t_end_s": tm["reference_settle"] + span}
    shape = (len(names) + 2, nd, nf)
    zr_rms = amp / math.sqrt(2.0)
    acc = np.asarray(acc_rms).reshape(shape) / zr_rms
    load = np.asarray(load_rms).reshape(shape) / zr_rms
    status = status.reshape(shape)
    acc = np.where(status == "ok", acc, np.nan)
    load = np.where(status == "ok", load, np.nan)
    comfort = np.array([[band_index(f, acc[i, j], comfort_band) for j in range(nd)] for i in range(shape[0])])
    holding = np.array([[band_index(f, load[i, j], road_holding_band) for j in range(nd)]
                        for i in range(shape[0])])

    def normalise(raw):
        soft, hard = raw[-2], raw[-1]
        return (raw[:-2] - soft) / (hard - soft)

    used = lambda band: [float(max(band[0], f[0])), float(min(band[1], f[-1]))]  # noqa: E731
    settings = {"velocity_amplitude_m_s": velocity_amplitude, "settle_s": settle, "window_s": window,
                "method": "shared window" if window is not None else "whole cycles per frequency",
                "min_window_s": tm["min_window"],
                "reference_settle_s": tm["reference_settle"],
                "windows_s": windows.tolist(), "cycles": cycles.tolist(), **ends, "start": start,
                "layout": "parallel" if passive_damping else "replace", "dt_s": dt,
                "control_dt_s": control_dt, "engine": engine,
                "comfort_band_hz": used(comfort_band), "road_holding_band_hz": used(road_holding_band),
                "normalisation": f"MR damper at 0 A (soft) reads 0, at {i_max:g} A (hard) reads 1, "
                                 + ("held constant (a delay does not change a constant current)"
                                    if shared_refs else "at the same delay"),
                "n_scenarios": n_sim, "plant_steps": plant_steps}
    return FrequencyBenchmark(
        frequencies_hz=f, controllers=tuple(names), delays_s=tuple(delays),
        body_acc_gain=acc[:-2], tire_load_gain=load[:-2],
        comfort_index=normalise(comfort), road_holding_index=normalise(holding),
        comfort_raw=comfort[:-2], road_holding_raw=holding[:-2], status=status[:-2],
        settings=settings, elapsed_s=time.perf_counter() - t0)


def frequency_bound(frequencies: Sequence[float], delay: float = 0.0, *, velocity_amplitude: float = 0.05,
                    settle: float = 0.5, window: float = 2.0, passive_damping: bool = True,
                    weights: str = "body_acc=1", starts: Sequence[str] = ("constant", "skyhook"),
                    scenario: Scenario | None = None, dt: float = 1e-4, control_dt: float = 1e-3,
                    substep: float = 2e-4, engine: str | None = None, progress=None) -> dict:
    """The clairvoyant optimal bound's sine-road gains (:func:`mrsuspension.optimal.bound.optimal_bound`).

    For each frequency the bound minimises the cost over the ``window``'s
    settled cycles (``cost_start = settle``) with the whole sine known; its
    commanded history is replayed through the simulator and the gains are read
    from the replay's RMS over the same window, as for the controllers.

    The default RK4 substep is finer (0.2 ms) than :func:`optimal_bound`'s: a
    sine of small velocity keeps the damper near its pre-yield slope
    a/2 (b1 I + c1) (about 1.2e5 N s/m at 2 A, Eq. 1-2), a stiff mode that 0.5 ms
    substeps resolve poorly (a 1 Hz replay then misses by 6 %; at 0.2 ms it
    agrees within 0.05 %).

    Returns
    -------
    dict
        ``frequencies_hz``, ``bound_body_acc_gain_1_s2``, ``bound_tire_load_gain_N_m``,
        ``status`` (IPOPT), ``replay_ok``, ``delay_s``, ``weights``, ``label`` ("best found").
    """
    from .bound import optimal_bound, replay
    positive("window", window, "s")
    nonnegative("settle", settle, "s")
    nonnegative("delay", delay, "s")
    positive("velocity_amplitude", velocity_amplitude, "m/s")
    f = np.asarray(frequencies, dtype=float)
    if f.ndim != 1 or f.size < 1 or np.any(~np.isfinite(f)) or np.any(f <= 0):
        raise ParameterError("`bound frequencies` must be positive values [Hz]")
    cycles = f * window
    if np.any(np.abs(cycles - np.rint(cycles)) > 1e-6):
        raise ParameterError(f"`bound frequencies` must be whole multiples of 1 / window = {1 / window:g} Hz")
    base = scenario or Scenario()
    act = replace(base.actuator, delay=float(delay), max_delay=max(0.1, delay + 0.01, base.actuator.max_delay))
    acc, load, status, ok = [], [], [], []
    for fk in f:
        amp = velocity_amplitude / (2 * math.pi * fk)
        sc = replace(base, road=SineRoad(amplitude=amp, frequency=float(fk)), actuator=act,
                     passive_damping=passive_damping, delay_profile=None)
        res = optimal_bound(sc, t_end=settle + window, dt=dt, control_dt=control_dt, substep=substep,
                            weights=weights, starts=list(starts), cost_start=settle, engine=engine)
        check = replay(res, engine=engine)
        zr = amp / math.sqrt(2.0)
        acc.append(check.metrics["body_acc_rms_m_s2"] / zr)
        load.append(check.metrics["tire_load_rms_N"] / zr)
        status.append(res.status)
        ok.append(bool(check.success))
        if progress:
            progress(f"freq bound: {fk:g} Hz, delay {1000 * delay:g} ms: {res.status}, {check.message}")
    return {"frequencies_hz": f.tolist(), "bound_body_acc_gain_1_s2": acc, "bound_tire_load_gain_N_m": load,
            "status": status, "replay_ok": ok, "delay_s": float(delay), "weights": weights,
            "label": "best found", "settle_s": settle, "window_s": window}
