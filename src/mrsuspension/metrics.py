"""Response metrics: peak and adjustment time, RMS, PSD, ``|a_b/z_r|``, ISO 2631-1
Wk-weighted comfort, tyre-load indices.

Every function is pure and works on arrays whose **last axis is time**; any
leading axes are a batch (``(n_scenarios, n_times)`` as in
:class:`mrsuspension.simulate.SimulationResult`). Scalars come back for 1-D
input, arrays of the batch shape otherwise. Bad input (NaN/inf, mismatched
lengths, records too short, non-positive sampling rates) raises ``ValueError``
naming the argument.

Definitions
-----------
Peak
    ``max |y|`` over the record (or from ``start`` on).
Adjustment (settling) time -- the paper's "adjustment time", which it does not define (docs/errata.md §7)
    Measured **from the excitation start** ``start`` given by the caller (the
    bump's ``Bump.start``; not from t = 0). The band is
    ``max(rel_band * peak, abs_band)`` around ``final_value`` (default 0, the
    equilibrium of every quarter-car output on a flat road), with
    ``peak = max |y - final_value|`` for ``t >= start``; default ``rel_band =
    0.05`` (+-5 % of the response's own peak). The settling time is the time
    after ``start`` from which the response stays inside the band to the end
    of the record, with the last band crossing located by linear interpolation
    between samples. A response still outside the band at its last sample has
    not settled (NaN, ``settled = False``). A record that ends soon after the
    reported time cannot show that the response stays settled: run long
    enough.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .errors import ParameterError, ParameterTypeError
from ._validate import finite, finite_array, nonnegative, positive
from .params import Vehicle

__all__ = [
    "Settling",
    "Spectrum",
    "FrequencyResponse",
    "ModePeak",
    "Comfort",
    "TireLoadIndex",
    "peak",
    "settling",
    "rms",
    "psd",
    "transfer_h1",
    "first_mode_peak",
    "WK_PARAMETERS",
    "wk_analog",
    "wk_response",
    "wk_sos",
    "wk_filter",
    "WE_PARAMETERS",
    "we_filter",
    "weighted_rms",
    "comfort_class",
    "comfort",
    "COMFORT_BANDS",
    "tire_load_index",
]

#: Shortest record any metric accepts [samples].
MIN_SAMPLES = 2


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------
def _signal(name: str, y, min_samples: int = MIN_SAMPLES) -> np.ndarray:
    a = finite_array(name, y)
    if a.ndim == 0:
        raise ParameterError(f"`{name}` must be an array with time on its last axis (got a scalar)")
    if a.shape[-1] < min_samples:
        raise ParameterError(f"`{name}` is too short: {a.shape[-1]} samples on its time axis, "
                         f"need at least {min_samples}")
    return a


def _time(t, n: int, name: str = "t") -> np.ndarray:
    t = finite_array(name, t)
    if t.ndim != 1:
        raise ParameterError(f"`{name}` must be a 1-D time vector (got shape {t.shape})")
    if t.size != n:
        raise ParameterError(f"`{name}` has {t.size} samples but the signal has {n} on its last axis; "
                         "pass the time vector of the same record")
    if np.any(np.diff(t) <= 0):
        raise ParameterError(f"`{name}` must be strictly increasing")
    return t


def _fs(fs) -> float:
    return positive("fs", fs, "Hz")


def _out(x):
    """0-d arrays to Python floats/bools, others unchanged."""
    x = np.asarray(x)
    if x.ndim == 0:
        return x.item()
    return x


def _start_mask(t: np.ndarray, start: float | None) -> np.ndarray:
    if start is None:
        return np.ones(t.size, dtype=bool)
    start = finite("start", start, "s")
    mask = t >= start - 1e-12 * max(1.0, abs(start))
    if mask.sum() < MIN_SAMPLES:
        raise ParameterError(f"`start` = {start:g} s leaves fewer than {MIN_SAMPLES} samples of the "
                         f"record [{t[0]:g}, {t[-1]:g}] s")
    return mask


def _time_axis(n: int, t, fs) -> np.ndarray:
    if t is not None and fs is not None:
        raise ParameterError("give either `t` or `fs`, not both")
    if t is not None:
        return _time(t, n)
    if fs is not None:
        return np.arange(n) / _fs(fs)
    raise ParameterError("`start` needs the record's time: give `t` [s] or `fs` [Hz]")


# ---------------------------------------------------------------------------
# peak and adjustment time
# ---------------------------------------------------------------------------
def _from_start(y: np.ndarray, t, fs, start: float | None) -> np.ndarray:
    """The samples of ``y`` (time last) at ``t >= start``; all of them when ``start`` is None."""
    if start is None:
        return y
    return y[..., _start_mask(_time_axis(y.shape[-1], t, fs), start)]


def peak(y, *, t=None, fs=None, start: float | None = None):
    """Peak absolute value ``max |y|`` over time [unit of y].

    Parameters
    ----------
    y : array_like, shape (..., n)
        Signal, time last.
    t, fs : optional
        Time vector [s] or sampling rate [Hz]; needed only with ``start``.
    start : float, optional
        Only samples at ``t >= start`` [s] count.
    """
    y = _from_start(_signal("y", y), t, fs, start)
    return _out(np.max(np.abs(y), axis=-1))


@dataclass(frozen=True)
class Settling:
    """Peak and adjustment (settling) time of a transient.

    Attributes
    ----------
    peak : float or ndarray
        ``max |y - final_value|`` for ``t >= start``.
    peak_time : float or ndarray
        Time of that peak [s] (absolute).
    time : float or ndarray
        Settling time measured from ``start`` [s]; NaN where not settled.
    settled_at : float or ndarray
        Absolute time the response enters the band for good [s]; NaN where
        not settled.
    band : float or ndarray
        Half-width of the band actually used [unit of y].
    start : float
        The excitation start the time is measured from [s].
    settled : bool or ndarray
        Whether the response ends inside the band.
    rel_band, abs_band, final_value : float
        The band definition used.
    success : bool
        All responses settled.
    status : str
        "ok" or "not_settled".
    message : str
    """

    peak: object
    peak_time: object
    time: object
    settled_at: object
    band: object
    start: float
    settled: object
    rel_band: float
    abs_band: float
    final_value: float
    success: bool
    status: str
    message: str


def settling(t, y, *, start: float, rel_band: float = 0.05, abs_band: float = 0.0,
             final_value: float = 0.0) -> Settling:
    """Peak and adjustment time from the excitation start (module docstring).

    Parameters
    ----------
    t : array_like, shape (n,)
        Strictly increasing times [s].
    y : array_like, shape (..., n)
        Response, time last.
    start : float
        Excitation start [s], e.g. ``Bump.start``. Required, so that a
        settling time is never silently measured from t = 0.
    rel_band : float
        Band as a fraction of the peak, in [0, 1) (default 0.05 = +-5 %).
    abs_band : float
        Absolute floor of the band [unit of y] (default 0), for responses
        whose peak is tiny.
    final_value : float
        Value the response settles to (default 0).

    Returns
    -------
    Settling
    """
    y = _signal("y", y)
    t = _time(t, y.shape[-1])
    rel_band = nonnegative("rel_band", rel_band)
    if rel_band >= 1.0:
        raise ParameterError(f"`rel_band` must be a fraction below 1 (got {rel_band:g}); 0.05 means +-5 %")
    abs_band = nonnegative("abs_band", abs_band)
    final_value = finite("final_value", final_value)
    mask = _start_mask(t, start)
    start = float(start)
    tt = t[mask]
    e = np.abs(y[..., mask] - final_value)
    k_peak = np.argmax(e, axis=-1)
    pk = np.take_along_axis(e, k_peak[..., None], axis=-1)[..., 0]
    band = np.maximum(rel_band * pk, abs_band)
    outside = e > band[..., None]
    n = tt.size
    any_out = outside.any(axis=-1)
    last_out = n - 1 - np.argmax(outside[..., ::-1], axis=-1)
    settled = ~(outside[..., -1])
    # Interpolate |e| = band between the last sample outside and the next one.
    k1 = np.minimum(last_out + 1, n - 1)
    e0 = np.take_along_axis(e, last_out[..., None], axis=-1)[..., 0]
    e1 = np.take_along_axis(e, k1[..., None], axis=-1)[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.clip((e0 - band) / (e0 - e1), 0.0, 1.0)
    at = tt[last_out] + frac * (tt[k1] - tt[last_out])
    at = np.where(any_out, at, tt[0])
    at = np.where(settled, at, np.nan)
    all_ok = bool(np.all(settled))
    n_bad = int(np.size(settled) - np.count_nonzero(settled))
    return Settling(
        peak=_out(pk), peak_time=_out(tt[k_peak]), time=_out(at - start), settled_at=_out(at),
        band=_out(band), start=start, settled=_out(settled), rel_band=rel_band, abs_band=abs_band,
        final_value=final_value, success=all_ok, status="ok" if all_ok else "not_settled",
        message=("settled inside the band" if all_ok else
                 f"{n_bad} response(s) still outside the band at the end of the record; run longer"),
    )


# ---------------------------------------------------------------------------
# RMS and spectra
# ---------------------------------------------------------------------------
def rms(y, *, t=None, fs=None, start: float | None = None):
    """Root mean square over time, optionally from ``start`` on to skip transients.

    Parameters
    ----------
    y : array_like, shape (..., n)
    t, fs : optional
        Time vector [s] or sampling rate [Hz]; needed only with ``start``.
    start : float, optional
        Only samples at ``t >= start`` [s] count.
    """
    y = _from_start(_signal("y", y), t, fs, start)
    return _out(np.sqrt(np.mean(y * y, axis=-1)))


@dataclass(frozen=True)
class Spectrum:
    """One-sided PSD by Welch's method.

    Attributes
    ----------
    f : ndarray (nf,)
        Frequencies [Hz].
    pxx : ndarray (..., nf)
        PSD [unit^2/Hz].
    nperseg : int
        Segment length used [samples].
    """

    f: np.ndarray
    pxx: np.ndarray
    nperseg: int


def _nperseg(n: int, fs: float, nperseg, resolution) -> int:
    if nperseg is not None and resolution is not None:
        raise ParameterError("give either `nperseg` or `resolution`, not both")
    if resolution is not None:
        nperseg = int(round(fs / positive("resolution", resolution, "Hz")))
    if nperseg is None:
        nperseg = min(n, 256)
    if isinstance(nperseg, bool) or not isinstance(nperseg, (int, np.integer)):
        raise ParameterTypeError(f"`nperseg` must be an integer (got {nperseg!r})")
    if not 8 <= nperseg <= n:
        raise ParameterError(f"`nperseg` must be between 8 and the record length {n} (got {nperseg}); "
                         "use a longer record or a coarser resolution")
    return int(nperseg)


def psd(y, fs: float, *, nperseg: int | None = None, resolution: float | None = None,
        window: str = "hann", detrend: str | bool = "constant") -> Spectrum:
    """One-sided PSD by ``scipy.signal.welch`` (Hann, 50 % overlap) [unit^2/Hz].

    Parameters
    ----------
    y : array_like, shape (..., n)
    fs : float
        Sampling rate [Hz].
    nperseg : int, optional
        Segment length (default ``min(n, 256)``).
    resolution : float, optional
        Frequency resolution [Hz] instead of ``nperseg`` (``nperseg = fs/resolution``).
    window, detrend
        As in ``scipy.signal.welch``.
    """
    fs = _fs(fs)
    y = _signal("y", y, 8)
    nps = _nperseg(y.shape[-1], fs, nperseg, resolution)
    from scipy import signal  # scipy.signal loads on first use
    f, p = signal.welch(y, fs=fs, nperseg=nps, window=window, detrend=detrend, axis=-1)
    return Spectrum(f=f, pxx=p, nperseg=nps)


@dataclass(frozen=True)
class FrequencyResponse:
    """H1 estimate of a frequency response ``H = S_xy / S_xx``.

    Attributes
    ----------
    f : ndarray (nf,)
        Frequencies [Hz].
    h : ndarray (..., nf), complex
        H1 estimate [unit of y / unit of x].
    magnitude : ndarray (..., nf)
        ``|h|``; for body acceleration over road height, [1/s^2].
    coherence : ndarray (..., nf)
        ``|S_xy|^2 / (S_xx S_yy)`` in [0, 1]; near 1 where the estimate is
        trustworthy (a linear, noise-free path).
    nperseg : int
    """

    f: np.ndarray
    h: np.ndarray
    magnitude: np.ndarray
    coherence: np.ndarray
    nperseg: int


def transfer_h1(x, y, fs: float, *, nperseg: int | None = None, resolution: float | None = None,
                window: str = "hann", detrend: str | bool = "constant") -> FrequencyResponse:
    """Amplitude-frequency characteristic by the H1 estimator, e.g. ``|a_b / z_r|``.

    ``H1(f) = S_xy(f) / S_xx(f)`` from Welch-averaged cross and auto spectra
    (``scipy.signal.csd`` / ``welch``, same segments). H1 is unbiased by noise
    on the output ``y``; the paper's Fig. 12 is this with x = road height z_r
    and y = body acceleration (docs/errata.md §7).

    Parameters
    ----------
    x : array_like, shape (..., n)
        Input, e.g. road height z_r [m].
    y : array_like, shape (..., n)
        Output, e.g. body acceleration [m/s^2]; broadcast against ``x``.
    fs : float
        Sampling rate [Hz].
    nperseg, resolution, window, detrend
        As in :func:`psd`.
    """
    fs = _fs(fs)
    x = _signal("x", x, 8)
    y = _signal("y", y, 8)
    if x.shape[-1] != y.shape[-1]:
        raise ParameterError(f"`x` and `y` must have the same number of samples on their last axis "
                         f"(got {x.shape[-1]} and {y.shape[-1]})")
    try:
        x, y = np.broadcast_arrays(x, y)
    except ValueError:
        raise ParameterError(f"`x` {x.shape} and `y` {y.shape} batch shapes do not broadcast") from None
    nps = _nperseg(x.shape[-1], fs, nperseg, resolution)
    kw = dict(fs=fs, nperseg=nps, window=window, detrend=detrend, axis=-1)
    from scipy import signal  # scipy.signal loads on first use
    f, pxx = signal.welch(x, **kw)
    _, pyy = signal.welch(y, **kw)
    _, pxy = signal.csd(x, y, **kw)
    if np.any(pxx[..., 1:] <= 0):
        raise ParameterError("`x` has no power at some frequencies; the H1 estimate needs a broadband "
                         "input (e.g. a random road)")
    with np.errstate(divide="ignore", invalid="ignore"):
        h = pxy / pxx
        coh = np.where(pxx * pyy > 0, np.abs(pxy) ** 2 / (pxx * pyy), 0.0)
    return FrequencyResponse(f=f, h=h, magnitude=np.abs(h), coherence=coh, nperseg=nps)


@dataclass(frozen=True)
class ModePeak:
    """Largest value of a magnitude curve in a band (e.g. the body mode).

    Attributes
    ----------
    frequency : float or ndarray
        Frequency of the peak [Hz].
    value : float or ndarray
        Magnitude at the peak.
    band : tuple of float
        Band searched [Hz].
    at_edge : bool or ndarray
        The peak sits on a band edge (the mode may lie outside the band).
    success : bool
        No peak on an edge.
    status : str
        "ok" or "edge".
    message : str
    """

    frequency: object
    value: object
    band: tuple
    at_edge: object
    success: bool
    status: str
    message: str


def first_mode_peak(response, band: tuple[float, float] = (0.5, 3.0), *, f=None) -> ModePeak:
    """First-order (body-mode) peak of an amplitude-frequency characteristic.

    Parameters
    ----------
    response : FrequencyResponse or array_like (..., nf)
        The H1 estimate, or a magnitude array (then give ``f``).
    band : (float, float)
        Search band [Hz]; default 0.5-3 Hz around the body mode (~1.3 Hz for
        Table 3).
    f : array_like (nf,), optional
        Frequencies [Hz] when ``response`` is an array.

    Notes
    -----
    The paper reports the first-order peak of ``|a_b/z_r|`` cut by 56.8 % by
    Controller I at 28 ms (Section VI); compare ``value`` between controllers.
    """
    if isinstance(response, FrequencyResponse):
        if f is not None:
            raise ParameterError("`f` is taken from the FrequencyResponse; do not pass it")
        f, mag = response.f, response.magnitude
    else:
        mag = _signal("response", response)
        if f is None:
            raise ParameterError("`f` [Hz] is needed when `response` is an array")
        f = finite_array("f", f)
        if f.shape != (mag.shape[-1],):
            raise ParameterError(f"`f` must have shape ({mag.shape[-1]},) to match `response` (got {f.shape})")
    try:
        lo, hi = (finite("band", b, "Hz") for b in band)
    except TypeError:
        raise ParameterTypeError(f"`band` must be a pair (low, high) in Hz (got {band!r})") from None
    if not 0 <= lo < hi:
        raise ParameterError(f"`band` must satisfy 0 <= low < high (got {band!r} Hz)")
    idx = np.flatnonzero((f >= lo) & (f <= hi))
    if idx.size < 3:
        raise ParameterError(f"`band` {band!r} Hz holds {idx.size} frequencies of the response; widen it "
                         "or use a finer resolution")
    sub = np.asarray(mag)[..., idx]
    k = np.argmax(sub, axis=-1)
    at_edge = (k == 0) | (k == idx.size - 1)
    ok = not bool(np.any(at_edge))
    return ModePeak(frequency=_out(f[idx][k]), value=_out(np.take_along_axis(sub, k[..., None], -1)[..., 0]),
                    band=(lo, hi), at_edge=_out(at_edge), success=ok, status="ok" if ok else "edge",
                    message="peak inside the band" if ok else
                    "peak on a band edge: the mode may lie outside the band")


# ---------------------------------------------------------------------------
# ISO 2631-1 Wk weighting and comfort
# ---------------------------------------------------------------------------
#: Wk parameters, ISO 2631-1:1997 Table A.2 (= ISO 8041 Table 3.1):
#: band limiting f1 = 0.4 Hz, f2 = 100 Hz (2nd-order Butterworth, Q1 = Q2 = 1/sqrt 2);
#: a-v transition f3 = f4 = 12.5 Hz, Q4 = 0.63; upward step f5 = 2.37 Hz, Q5 = 0.91,
#: f6 = 3.35 Hz, Q6 = 0.91; gain K = 1.
WK_PARAMETERS: dict[str, float] = {
    "f1": 0.4, "Q1": 1 / math.sqrt(2), "f2": 100.0, "Q2": 1 / math.sqrt(2),
    "f3": 12.5, "f4": 12.5, "Q4": 0.63, "f5": 2.37, "Q5": 0.91, "f6": 3.35, "Q6": 0.91, "K": 1.0,
}


#: We parameters (rotational vibration, all directions), ISO 2631-1:1997 Table A.2:
#: band limiting f1 = 0.4 Hz, f2 = 100 Hz; a-v transition f3 = f4 = 1 Hz, Q4 = 0.63;
#: no upward step; gain K = 1. Input in rad/s^2.
WE_PARAMETERS: dict[str, float] = {
    "f1": 0.4, "Q1": 1 / math.sqrt(2), "f2": 100.0, "Q2": 1 / math.sqrt(2),
    "f3": 1.0, "f4": 1.0, "Q4": 0.63, "K": 1.0,
}


def _wk_sections(p: dict | None = None) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Analogue sections (b, a, prewarp frequency [rad/s]) of ISO 2631-1 Annex A
    for the weighting ``p`` (default Wk); the upward step only where ``p`` has f5/f6."""
    p = WK_PARAMETERS if p is None else p
    w1, w2, w3, w4 = (2 * math.pi * p[k] for k in ("f1", "f2", "f3", "f4"))
    sections = [
        # High pass Hh = s^2 / (s^2 + w1 s / Q1 + w1^2)
        (np.array([1.0, 0.0, 0.0]), np.array([1.0, w1 / p["Q1"], w1 ** 2]), w1),
        # Low pass Hl = w2^2 / (s^2 + w2 s / Q2 + w2^2)
        (np.array([0.0, 0.0, w2 ** 2]), np.array([1.0, w2 / p["Q2"], w2 ** 2]), w2),
        # a-v transition Ht = (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2)
        (np.array([0.0, 1 / w3, 1.0]), np.array([1 / w4 ** 2, 1 / (p["Q4"] * w4), 1.0]), w4),
    ]
    if "f5" in p:
        w5, w6 = 2 * math.pi * p["f5"], 2 * math.pi * p["f6"]
        # upward step Hs = (1 + s/(Q5 w5) + s^2/w5^2) / (1 + s/(Q6 w6) + s^2/w6^2) (w5/w6)^2
        sections.append((np.array([1 / w5 ** 2, 1 / (p["Q5"] * w5), 1.0]) * (w5 / w6) ** 2,
                         np.array([1 / w6 ** 2, 1 / (p["Q6"] * w6), 1.0]), math.sqrt(w5 * w6)))
    return sections


def wk_analog() -> tuple[np.ndarray, np.ndarray]:
    """Analogue Wk transfer function ``K Hh Hl Ht Hs`` as (b, a) in s [rad/s].

    From ISO 2631-1:1997 Annex A (Table A.2 parameters, :data:`WK_PARAMETERS`).
    """
    b, a = np.array([WK_PARAMETERS["K"]]), np.array([1.0])
    for bs, as_, _ in _wk_sections():
        b, a = np.polymul(b, bs), np.polymul(a, as_)
    return np.trim_zeros(b, "f"), a


def wk_response(f) -> np.ndarray:
    """Magnitude ``|Wk(j 2 pi f)|`` of the analogue weighting at ``f`` [Hz]."""
    f = finite_array("f", f)
    if np.any(f < 0):
        raise ParameterError("`f` must be non-negative frequencies [Hz]")
    s = 2j * math.pi * f
    h = np.full(f.shape, WK_PARAMETERS["K"], dtype=complex)
    for b, a, _ in _wk_sections():
        h *= np.polyval(b, s) / np.polyval(a, s)
    return np.abs(h)


def wk_sos(fs: float, parameters: dict | None = None) -> np.ndarray:
    """Digital Wk filter at sampling rate ``fs`` [Hz] as second-order sections.

    Each analogue section is mapped by the bilinear transform prewarped at its
    own characteristic frequency (f1, f2, f4 and sqrt(f5 f6)), so those
    frequencies are exact. Elsewhere the warping ``tan(pi f/fs) / (pi f/fs)``
    moves the curve: measured against the analogue Wk from 0.1 to 80 Hz the
    magnitude differs by at most 0.35 % at fs = 2 kHz, 1.4 % at 1 kHz and
    5.7 % at 500 Hz (below 20 Hz: 0.02 %, 0.06 %, 0.26 %).

    ``parameters`` selects another weighting of the same Annex A form, e.g.
    :data:`WE_PARAMETERS` for the rotational We.

    Raises
    ------
    ValueError
        If ``fs <= 2 f2 = 200 Hz``: Wk is defined up to 100 Hz.
    """
    fs = _fs(fs)
    if parameters is None or parameters is WK_PARAMETERS:
        return _wk_sos_cached(fs, "wk").copy()
    if parameters is WE_PARAMETERS:
        return _wk_sos_cached(fs, "we").copy()
    return _sos_design(fs, parameters)


@functools.lru_cache(maxsize=16)
def _wk_sos_cached(fs: float, weighting: str = "wk") -> np.ndarray:
    """The Wk (or We) design of :func:`wk_sos`, once per sample rate (a batch's
    scenarios share it)."""
    return _sos_design(fs, WE_PARAMETERS if weighting == "we" else WK_PARAMETERS)


def _bilinear(b, a, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """``scipy.signal.bilinear(b, a, fs)``: s = 2 fs (z - 1) / (z + 1) in ``b(s) / a(s)``.

    The same substitution as scipy's (coefficients highest power first, both
    divided by the digital denominator's leading one), written out so that a
    simulation, which designs the Wk filter of its running metrics, does not
    load ``scipy.signal`` (about half a second of start-up);
    ``tests/test_startup.py`` checks it against scipy.
    """
    b = np.atleast_1d(np.asarray(b, dtype=float))
    a = np.atleast_1d(np.asarray(a, dtype=float))
    n = max(b.size, a.size) - 1
    k = 2.0 * fs

    def digital(p):
        out = np.zeros(n + 1)
        for i, c in enumerate(p[::-1]):          # c multiplies s**i
            term = np.polymul(np.polynomial.polynomial.polypow([-k, k], i)[::-1],
                              np.polynomial.polynomial.polypow([1.0, 1.0], n - i)[::-1])
            out += c * term
        return out

    bz, az = digital(b), digital(a)
    return bz / az[0], az / az[0]


def _sos_design(fs: float, p: dict) -> np.ndarray:
    if fs <= 2 * WK_PARAMETERS["f2"]:
        raise ParameterError(f"`fs` must exceed 2 f2 = {2 * WK_PARAMETERS['f2']:g} Hz for the Wk "
                         f"weighting (got {fs:g} Hz); record or resample faster")
    sos = []
    for b, a, wp in _wk_sections(p):
        # Prewarped bilinear: analogue wp lands exactly on digital wp.
        fs_w = wp / (2.0 * math.tan(wp / (2.0 * fs)))
        bz, az = _bilinear(b, a, fs_w)
        sos.append(np.concatenate([np.pad(bz, (3 - bz.size, 0)), np.pad(az, (3 - az.size, 0))]) / az[0])
    sos = np.array(sos)
    sos[0, :3] *= p["K"]
    return sos


def wk_filter(a, fs: float) -> np.ndarray:
    """Wk-weighted acceleration (causal IIR, :func:`wk_sos`), time last [m/s^2]."""
    a = _signal("a", a)
    from scipy import signal  # scipy.signal loads on first use
    return signal.sosfilt(wk_sos(fs), a, axis=-1)


def we_filter(a, fs: float) -> np.ndarray:
    """We-weighted rotational acceleration (ISO 2631-1 Table A.2), time last [rad/s^2]."""
    a = _signal("a", a)
    from scipy import signal  # scipy.signal loads on first use
    return signal.sosfilt(wk_sos(fs, WE_PARAMETERS), a, axis=-1)


def weighted_rms(a, fs: float, *, start: float | None = None):
    """ISO 2631-1 frequency-weighted RMS acceleration a_w (Wk, vertical) [m/s^2].

    Parameters
    ----------
    a : array_like, shape (..., n)
        Vertical acceleration [m/s^2] sampled at ``fs``.
    fs : float
        Sampling rate [Hz], above 200 Hz.
    start : float, optional
        Skip the weighted signal before ``start`` [s] (filter and excitation
        transients); the filter always runs over the whole record.
    """
    aw = wk_filter(a, fs)
    return rms(aw, fs=fs if start is not None else None, start=start)


#: ISO 2631-1:1997 Annex C (C.2.3): likely comfort reactions to a_w [m/s^2]. The
#: bands overlap, so an a_w may carry two labels.
COMFORT_BANDS: tuple[tuple[float, float, str], ...] = (
    (0.0, 0.315, "not uncomfortable"),
    (0.315, 0.63, "a little uncomfortable"),
    (0.5, 1.0, "fairly uncomfortable"),
    (0.8, 1.6, "uncomfortable"),
    (1.25, 2.5, "very uncomfortable"),
    (2.0, math.inf, "extremely uncomfortable"),
)


def comfort_class(aw: float) -> tuple[str, ...]:
    """Comfort label(s) of ISO 2631-1 Annex C for a weighted RMS ``aw`` [m/s^2].

    A value belongs to band [low, high) (the first band starts at 0); in the
    overlaps (0.5-0.63, 0.8-1, 1.25-1.6, 2-2.5) two labels are returned, milder
    first.
    """
    aw = nonnegative("aw", aw, "m/s^2")
    return tuple(label for lo, hi, label in COMFORT_BANDS if lo <= aw < hi)


@dataclass(frozen=True)
class Comfort:
    """ISO 2631-1 comfort evaluation of vertical acceleration.

    Attributes
    ----------
    weighted_rms : float or ndarray
        a_w, Wk-weighted RMS [m/s^2].
    unweighted_rms : float or ndarray
        Plain RMS over the same samples [m/s^2], for comparison.
    labels : tuple of str, or tuple of tuples for a batch
        Annex C label(s).
    """

    weighted_rms: object
    unweighted_rms: object
    labels: tuple


def comfort(a, fs: float, *, start: float | None = None) -> Comfort:
    """a_w (Wk), the unweighted RMS and the Annex C comfort label(s)."""
    aw = weighted_rms(a, fs, start=start)
    plain = rms(a, fs=fs if start is not None else None, start=start)
    arr = np.asarray(aw)
    labels = comfort_class(float(arr)) if arr.ndim == 0 else tuple(comfort_class(float(v)) for v in arr.ravel())
    return Comfort(weighted_rms=aw, unweighted_rms=plain, labels=labels)


# ---------------------------------------------------------------------------
# tyre load
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class TireLoadIndex:
    """Tyre dynamic load relative to the static load, and wheel lift-off.

    Attributes
    ----------
    rms : float or ndarray
        RMS of the dynamic load [N].
    relative_rms : float or ndarray
        ``rms / static_load`` (dimensionless).
    static_load : float
        (m_b + m_t) g [N].
    lift_off_fraction : float or ndarray
        Fraction of samples with the wheel off the road.
    first_lift_off : float or ndarray
        Time of the first lift-off sample [s]; NaN if none (or no time given).
    lifted_off : bool or ndarray
    """

    rms: object
    relative_rms: object
    static_load: float
    lift_off_fraction: object
    first_lift_off: object
    lifted_off: object


def tire_load_index(tire_load, static_load: float | Vehicle, *, t=None, fs=None,
                    start: float | None = None, compression_positive: bool = False) -> TireLoadIndex:
    """Tyre dynamic load RMS relative to the static load, and lift-off detection.

    Parameters
    ----------
    tire_load : array_like, shape (..., n)
        Dynamic tyre load [N]. By default the simulator's ``k_t (z_t - z_r)``,
        positive when the tyre extends (unloads); the contact force is then
        ``static_load - tire_load`` and the wheel lifts off when
        ``tire_load >= static_load``. With ``compression_positive=True`` the
        input is the compressive dynamic load (``-k_t (z_t - z_r)``) and
        lift-off is ``tire_load <= -static_load``.
    static_load : float or Vehicle
        Static tyre load [N], or a :class:`~mrsuspension.params.Vehicle`
        giving (m_b + m_t) g.
    t, fs : optional
        Time vector [s] or sampling rate [Hz], for ``start`` and the first
        lift-off time.
    start : float, optional
        Only samples at ``t >= start`` [s] count.
    """
    f = _signal("tire_load", tire_load)
    static = static_load.static_tire_load if isinstance(static_load, Vehicle) else \
        positive("static_load", static_load, "N")
    tt = None if t is None and fs is None else _time_axis(f.shape[-1], t, fs)
    if start is not None:
        if tt is None:
            raise ParameterError("`start` needs the record's time: give `t` [s] or `fs` [Hz]")
        mask = _start_mask(tt, start)
        f, tt = f[..., mask], tt[mask]
    r = np.sqrt(np.mean(f * f, axis=-1))
    off = (f <= -static) if compression_positive else (f >= static)
    frac = off.mean(axis=-1)
    any_off = off.any(axis=-1)
    if tt is None:
        first = np.full(any_off.shape, np.nan)
    else:
        first = np.where(any_off, tt[np.argmax(off, axis=-1)], np.nan)
    return TireLoadIndex(rms=_out(r), relative_rms=_out(r / static), static_load=float(static),
                         lift_off_fraction=_out(frac), first_lift_off=_out(first),
                         lifted_off=_out(any_off))
