"""Road profiles as time streams: the bump of Eq. 21, the random road of Eq. 22,
ISO 8608 classes A-H, measured records and the flat road.

Every road is a frozen, validated dataclass. The simulator asks each road for
a stream at its sampling step and pulls samples chunk by chunk::

    stream = road.stream(dt)          # fresh, reproducible state
    z_r = stream.next(n)              # z_r(t_j), t_j = j*dt, j = 0, 1, ... [m]

``stream.next`` counts ``j`` on across calls, and the samples do not depend on
how the record is cut into chunks: ``next(3); next(5)`` returns bit for bit the
same eight numbers as ``next(8)`` (``tests/test_roads.py`` checks this). Each
call of :meth:`stream` restarts from ``t = 0`` with the road's seed, so a seed
names one road for every run, chunking, thread count, batch and process:
the filtered-noise roads draw sample j from a counter-based normal stream
keyed by (seed, j) (:mod:`mrsuspension.counter_rng`), the harmonic and IFFT
roads their phases from ``numpy.random.Generator(PCG64(seed))``.

Random roads also give their target one-sided temporal PSD ``psd(f)``
[m^2/Hz] at their speed, so tests and reports can compare a generated record
with what it should be.

White noise and its scaling (docs/errata.md §6)
------------------------------------------------
The filtered-noise roads are Ornstein-Uhlenbeck processes
``dz = -a z dt + b w dt`` driven by white noise ``w`` of **unit one-sided PSD**
(two-sided 1/2). Their one-sided PSD is ``b^2 / ((2 pi f)^2 + a^2)`` and their
variance ``b^2 / (4 a)``. We do not Euler-integrate sampled noise (where
N(0,1)/sqrt(dt) would double the PSD and N(0,1)/sqrt(2 dt) is right); we use the
exact discretisation ``z_{j+1} = exp(-a dt) z_j + sqrt(b^2 (1 - exp(-2 a dt)) / (4 a)) e_j``,
``e_j ~ N(0, 1)``, whose samples have exactly the continuous process's
statistics at every ``dt`` (the sampled PSD is the continuous one plus its
aliases above ``1/(2 dt)``).

Spatial bands
-------------
* Filtered noise (:class:`Eq22Road`, :class:`FilteredNoiseRoad`,
  ``ISO8608Road(method="filtered")``): a first-order spectrum, flat below the
  cut-on (``g0`` [Hz] for Eq. 22, ``n00 v`` for the ISO model) and falling as
  ``f^-2`` above it, with no upper limit but the sampling rate.
* Harmonic superposition and IFFT (``ISO8608Road(method="harmonic"|"ifft")``):
  exactly the ISO 8608 spectrum ``G_d(n0) (n/n0)^-w`` inside
  ``[n_min, n_max]`` (default 0.011-2.83 cycles/m, the classification range of
  ISO 8608), nothing outside.
"""
from __future__ import annotations

import math
import numbers
import sys
import warnings
from dataclasses import dataclass
from typing import ClassVar, Literal, Protocol, runtime_checkable

import numpy as np

from ._validate import finite_array, nonnegative, plausible_speed, positive
from .errors import ParameterError, ParameterTypeError
from .counter_rng import standard_normals, stream_base

__all__ = [
    "RoadStream",
    "Road",
    "Bump",
    "Eq22Road",
    "FilteredNoiseRoad",
    "ISO8608Road",
    "SampledRoad",
    "ZeroRoad",
    "make_road",
    "ISO8608_CLASSES",
    "iso8608_class_psd",
    "iso8608_spatial_psd",
    "unit_white_noise",
    "ROAD_SPECS",
    "ROAD_TYPES",
    "DEFAULT_ISO_METHOD",
    "OUParameters",
    "ou_parameters",
]

#: ISO 8608 roughness classes: G_d(n0) at n0 = 0.1 cycles/m [m^3], the geometric
#: mean of each class (A 16e-6, B 64e-6, C 256e-6, ... x4 per class). Some public
#: code uses the class upper bound (A = 32e-6), which is one class too rough
#: in the middle (docs/errata.md §6).
ISO8608_CLASSES: dict[str, float] = {c: 16e-6 * 4.0 ** i for i, c in enumerate("ABCDEFGH")}

#: Short road names understood by :func:`make_road` (the CLI's ``--road``).
#: ``random`` is a deprecated alias of ``eq22`` (it warns).
ROAD_SPECS = ("bump", "eq22", *(f"iso-{c}" for c in "ABCDEFGH"), "zero")

_ISO_METHODS = ("filtered", "harmonic", "ifft")

#: The one default method of ISO 8608 roads at every door (API, CLI, study
#: files): filtered white noise, stepped inside the compiled kernel; the
#: harmonic sum costs ~n_harmonics operations per sample.
DEFAULT_ISO_METHOD = "filtered"

# Samples per block of the harmonic sum (memory ~ 2 x block x harmonics doubles).
_HARMONIC_BLOCK = 512


# ---------------------------------------------------------------------------
# validation helpers local to roads
# ---------------------------------------------------------------------------
#: Seeds are below 2**64: the counter generator (counter_rng) reduces a seed modulo 2**64, so
#: seed + 2**64 would give seed's road again.
SEED_LIMIT = 2 ** 64


def _seed(value) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterTypeError(f"`seed` must be a non-negative integer (got {value!r})")
    if value < 0:
        raise ParameterError(f"`seed` must be a non-negative integer (got {value})")
    if value >= SEED_LIMIT:
        raise ParameterError(f"`seed` must be below 2**64 (got {value}): the road generator is 64-bit, so it "
                         f"would repeat seed {value % SEED_LIMIT}'s road")
    return int(value)


def _count(name: str, value, minimum: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterTypeError(f"`{name}` must be an integer (got {value!r})")
    if value < minimum:
        raise ParameterError(f"`{name}` must be an integer >= {minimum} (got {value})")
    return int(value)


def _road_class(value) -> str:
    if not isinstance(value, str) or value.upper() not in ISO8608_CLASSES:
        raise ParameterError(f"`road_class` must be one of the ISO 8608 classes "
                         f"{', '.join(ISO8608_CLASSES)} (got {value!r})")
    return value.upper()


def _set(obj, name, value) -> None:
    object.__setattr__(obj, name, value)


def _rng(seed: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(seed))


def _frequency(f) -> np.ndarray:
    f = finite_array("f", f)
    if np.any(f < 0):
        raise ParameterError("`f` must be non-negative frequencies [Hz]")
    return f


# ---------------------------------------------------------------------------
# ISO 8608 spectra and white noise
# ---------------------------------------------------------------------------
def iso8608_class_psd(road_class: str) -> float:
    """G_d(n0) of an ISO 8608 class [m^3] (geometric mean of the class, n0 = 0.1 1/m)."""
    return ISO8608_CLASSES[_road_class(road_class)]


def iso8608_spatial_psd(n, Gd_n0: float, *, waviness: float = 2.0, n0: float = 0.1) -> np.ndarray:
    """ISO 8608 displacement PSD ``G_d(n) = G_d(n0) (n / n0)^-w`` [m^3].

    Parameters
    ----------
    n : array_like
        Spatial frequency [cycles/m], positive.
    Gd_n0 : float
        Roughness at the reference frequency [m^3].
    waviness : float
        Exponent w (ISO 8608: 2).
    n0 : float
        Reference spatial frequency [cycles/m] (ISO 8608: 0.1).
    """
    n = finite_array("n", n)
    if np.any(n <= 0):
        raise ParameterError("`n` must be positive spatial frequencies [cycles/m]")
    positive("Gd_n0", Gd_n0, "m^3")
    positive("waviness", waviness)
    positive("n0", n0, "1/m")
    return Gd_n0 * (n / n0) ** (-waviness)


def unit_white_noise(n: int, dt: float, rng: np.random.Generator) -> np.ndarray:
    """Samples of white noise with unit one-sided PSD at step ``dt``: N(0,1)/sqrt(2 dt).

    Held over one step, these samples have the one-sided PSD 1 [1/Hz] below
    the Nyquist frequency (N(0,1)/sqrt(dt) would give 2; docs/errata.md §6).
    The roads of this module do not need it (they use the exact OU
    discretisation); it is here for callers that drive their own filters.
    """
    n = _count("n", n)
    dt = positive("dt", dt, "s")
    return rng.standard_normal(n) / math.sqrt(2.0 * dt)


# ---------------------------------------------------------------------------
# streams
# ---------------------------------------------------------------------------
@runtime_checkable
class RoadStream(Protocol):
    """A road sampled at a fixed step: ``next(n)`` gives the next n heights [m]."""

    dt: float

    def next(self, n: int) -> np.ndarray:  # pragma: no cover - protocol
        ...


class _TimeFunctionStream:
    """Stream of a deterministic function of time h(t), evaluated at t_j = j dt."""

    def __init__(self, dt: float, func):
        self.dt = positive("dt", dt, "s")
        self._func = func
        self._j = 0

    def next(self, n: int) -> np.ndarray:
        n = _count("n", n)
        t = np.arange(self._j, self._j + n, dtype=float) * self.dt
        self._j += n
        return self._func(t)


#: Stream keys of the counter-based draws of :mod:`mrsuspension.counter_rng`
#: (the same for every scenario: a seed names one road whatever batch it is in).
OU_INCREMENT_KEY = 0
OU_INITIAL_KEY = 1


@dataclass(frozen=True)
class OUParameters:
    """The exact discretisation of a filtered-white-noise road at step ``dt``:
    ``z_{j+1} = phi z_j + sigma e_j``, ``e_j`` draw j of the stream ``base``,
    starting from ``z0``. The compiled kernel steps this recurrence itself."""

    phi: float
    sigma: float
    base: int
    z0: float


def _ou_parameters(dt: float, a: float, b: float, seed: int, initial: str) -> OUParameters:
    dt = positive("dt", dt, "s")
    phi = math.exp(-a * dt)
    variance = b * b / (4.0 * a)
    sigma = math.sqrt(variance * -math.expm1(-2.0 * a * dt))
    z0 = 0.0
    if initial == "stationary":
        z0 = math.sqrt(variance) * float(standard_normals(stream_base(seed, OU_INITIAL_KEY), 0, 1)[0])
    return OUParameters(phi, sigma, int(stream_base(seed, OU_INCREMENT_KEY)), z0)


#: Samples of one :meth:`_OUStream.next` up to which the recurrence runs in a Python
#: loop (about 0.1 ms per thousand) instead of :func:`scipy.signal.lfilter`, whose
#: first use imports scipy.signal (about 1 s).
_OU_LOOP_SAMPLES = 8192


_SEGMENT: list = []   # the compiled counter_rng.ou_segment, or None where it cannot be had


def _compiled_segment():
    """:func:`mrsuspension.counter_rng.ou_segment` compiled, in a process that has loaded
    numba (the kernels' engine: the preview sensor's road ahead, a fed track): the
    recurrence and its draws in one pass, about 10x numpy's on a long read, the same
    bits (tests/test_roads.py). None without numba, or where its code cannot be
    generated or compiled (an unwritable cache directory): the numpy path then."""
    if "numba" not in sys.modules:
        return None
    if not _SEGMENT:
        try:
            from .counter_rng import ou_segment
            from .engine.jit import compiled
            fn = compiled(ou_segment)
            fn(0.0, 0.0, np.uint64(0), np.uint64(0), 0.0, np.empty(1))     # compiled (or loaded) here
        except (OSError, ImportError, RuntimeError):
            fn = None
        _SEGMENT.append(fn)
    return _SEGMENT[0]


class _OUStream:
    """Exact discretisation of dz = -a z dt + b w dt, w of unit one-sided PSD.

    ``z_{j+1} = phi z_j + sigma e_j`` with ``e_j`` draw j of a counter-based
    normal stream (:mod:`mrsuspension.counter_rng`), so sample j is a function
    of (seed, j) alone. ``lfilter`` evaluates exactly ``phi * z_j + (sigma e_j)``,
    the operation the compiled kernel performs, so both give the same bits.
    """

    def __init__(self, dt: float, a: float, b: float, seed: int, initial: str):
        self.dt = positive("dt", dt, "s")
        ou = _ou_parameters(dt, a, b, seed, initial)
        self._phi, self._sigma, self._z = ou.phi, ou.sigma, ou.z0
        self._base = np.uint64(ou.base)
        self._j = 0

    def next(self, n: int) -> np.ndarray:
        n = _count("n", n)
        out = np.empty(n)
        if n == 0:
            return out
        segment = _compiled_segment()
        if segment is not None:
            self._z = float(segment(self._phi, self._sigma, self._base, np.uint64(self._j), self._z, out))
            self._j += n
            return out
        e = self._sigma * standard_normals(self._base, self._j, n)
        self._j += n
        # y_i = phi y_{i-1} + e_i with y_{-1} = z_j, so y_i = z_{j+i+1}.
        if n <= _OU_LOOP_SAMPLES:
            # A short request (a small batch's chunk, the first sample of a feeder) in a
            # Python loop: the same two roundings per sample as lfilter's, without the
            # second of scipy.signal's import (tests/test_roads.py checks the bits).
            phi, z = self._phi, self._z
            y = e.tolist()
            for i, ei in enumerate(y):
                z = phi * z + ei
                y[i] = z
            y = np.asarray(y)
        else:
            from scipy.signal import lfilter  # scipy.signal loads on first use
            y, _ = lfilter([1.0], [1.0, -self._phi], e, zi=[self._phi * self._z])
        out[0] = self._z
        out[1:] = y[:-1]
        self._z = float(y[-1])
        return out


class _HarmonicStream:
    """Exact sum of cosines sum_i A_i cos(omega_i t_j + phi_i), block by block.

    Samples are grouped in fixed global blocks of ``_HARMONIC_BLOCK`` indices
    j. In block b starting at t_b, cos(omega t_b + phi + omega k dt) is expanded
    with the precomputed cos/sin(omega k dt) tables, so no cosine of the full
    (samples x harmonics) matrix is needed. A block is always computed whole
    and kept, so every sample's value is independent of the chunking; the
    reductions are numpy sums along a contiguous axis (no BLAS, whose
    blocking could change the last bit with the thread count).
    """

    def __init__(self, dt: float, omega: np.ndarray, amp: np.ndarray, phase: np.ndarray):
        self.dt = positive("dt", dt, "s")
        self._omega, self._amp, self._phase = omega, amp, phase
        k = np.arange(_HARMONIC_BLOCK, dtype=float) * self.dt
        arg = np.multiply.outer(k, omega)
        self._cos, self._sin = np.cos(arg), np.sin(arg)
        self._j = 0
        self._block = -1
        self._values = np.empty(_HARMONIC_BLOCK)

    def _compute(self, b: int) -> None:
        theta = self._omega * (b * _HARMONIC_BLOCK * self.dt) + self._phase
        ac, as_ = self._amp * np.cos(theta), self._amp * np.sin(theta)
        self._values = (self._cos * ac).sum(axis=1) - (self._sin * as_).sum(axis=1)
        self._block = b

    def next(self, n: int) -> np.ndarray:
        n = _count("n", n)
        out = np.empty(n)
        i = 0
        while i < n:
            b, k = divmod(self._j, _HARMONIC_BLOCK)
            if b != self._block:
                self._compute(b)
            m = min(n - i, _HARMONIC_BLOCK - k)
            out[i:i + m] = self._values[k:k + m]
            i += m
            self._j += m
        return out


# ---------------------------------------------------------------------------
# roads
# ---------------------------------------------------------------------------
class Road:
    """Base of every road: ``stream(dt)`` and the convenience ``sample(n, dt)``.

    ``stationary`` (class attribute): the road is a stationary random or
    periodic process, so the response never settles and no settling time is
    tracked or reported for it (:func:`mrsuspension.summary.scenario_metrics`).
    False here (a bump, the flat road, a measured profile, a user's road); True
    for the filtered-noise and ISO 8608 roads and the frequency benchmark's sines.
    """

    stationary: ClassVar[bool] = False

    def stream(self, dt: float) -> RoadStream:  # pragma: no cover - abstract
        raise NotImplementedError

    def sample(self, n: int, dt: float) -> np.ndarray:
        """The first ``n`` samples at step ``dt`` [s]: ``z_r(j dt)``, j = 0..n-1 [m]."""
        return self.stream(dt).next(n)


@dataclass(frozen=True)
class Bump(Road):
    """Single cosine bump, Eq. 21 of the paper.

    ``z_r(t) = (lambda/2) (1 - cos(2 pi v t / l))`` for ``0 <= t <= l/v`` and 0
    afterwards, with ``t`` counted from ``start``.

    Parameters
    ----------
    height : float
        lambda [m], bump height. Eq. 21: 0.06 m.
    length : float
        l [m], bump length. Eq. 21: 2 m.
    speed : float
        v [m/s]. The paper: 40 km/h.
    start : float
        Time the wheel reaches the bump [s] (>= 0); the road is flat before.
        Settling times are measured from here (see :mod:`mrsuspension.metrics`).
    """

    height: float = 0.06
    length: float = 2.0
    speed: float = 40.0 / 3.6
    start: float = 0.0

    def __post_init__(self) -> None:
        positive("height", self.height, "m")
        positive("length", self.length, "m")
        plausible_speed("speed", self.speed)
        nonnegative("start", self.start, "s")

    @property
    def duration(self) -> float:
        """Time the wheel spends on the bump, l / v [s]."""
        return self.length / self.speed

    @property
    def end(self) -> float:
        """Time the wheel leaves the bump [s]."""
        return self.start + self.duration

    def height_at(self, t) -> np.ndarray:
        """Eq. 21 at times ``t`` [s] (array), in metres."""
        t = np.asarray(t, dtype=float)
        tau = t - self.start
        # Eq. 21, operations in printed order: (lambda/2) (1 - cos(2 pi v / l * t)).
        z = self.height / 2 * (1 - np.cos(2 * np.pi * self.speed / self.length * tau))
        return np.where((tau >= 0) & (tau <= self.length / self.speed), z, 0.0)

    def stream(self, dt: float) -> RoadStream:
        return _TimeFunctionStream(dt, self.height_at)


class _FilteredWhiteNoise(Road):
    """Base of the first-order filtered-white-noise roads dz = -a z dt + b w dt.

    Subclasses give ``_ab`` = (a [1/s], b [m/sqrt(s)]) and the fields ``seed``
    and ``initial``; the stream is the exact discretisation of that process.
    """

    stationary: ClassVar[bool] = True

    @property
    def _ab(self) -> tuple[float, float]:  # pragma: no cover - abstract
        raise NotImplementedError

    @property
    def variance(self) -> float:
        """Stationary variance ``b^2 / (4 a)`` [m^2] (``pi G0 v / (2 g0)`` for Eq. 22)."""
        a, b = self._ab
        return b * b / (4 * a)

    def stream(self, dt: float) -> RoadStream:
        a, b = self._ab
        return _OUStream(dt, a, b, self.seed, self.initial)

    def ou_parameters(self, dt: float) -> OUParameters:
        """The recurrence the compiled kernel steps at ``dt`` (same samples as :meth:`stream`)."""
        a, b = self._ab
        return _ou_parameters(dt, a, b, self.seed, self.initial)


@dataclass(frozen=True)
class Eq22Road(_FilteredWhiteNoise):
    """The random road of Eq. 22 exactly as printed.

    ``dz_r = -2 pi g0 z_r dt + 2 pi sqrt(G0 v) theta dt``, theta white noise of
    unit one-sided PSD. The cut-on ``g0`` is a temporal frequency [Hz] here, as
    printed (not ``n00 v``). One-sided PSD:
    ``S(f) = G0 v / (f^2 + g0^2)`` [m^2/Hz].

    Compared with the ISO-scaled model (:class:`FilteredNoiseRoad`) this lacks the
    factor n0 = 0.1 1/m in front of the square root, so above the cut-on its PSD is
    1/n0^2 = 100 times that of the ISO road with the same G0 (docs/errata.md §6).

    Parameters
    ----------
    G0 : float
        Road roughness coefficient [m^3]. The paper: 64e-6.
    speed : float
        v [m/s]. The paper: 20 m/s.
    g0 : float
        Lower cut-off frequency [Hz]. The paper: 0.1.
    seed : int
        Seed of the counter-based normal draws (:mod:`mrsuspension.counter_rng`).
    initial : {"zero", "stationary"}
        ``"zero"`` starts at z_r(0) = 0 so a car at rest starts in equilibrium
        (the variance then builds up with time constant 1/(2 pi g0) = 1.6 s);
        ``"stationary"`` draws z_r(0) from the stationary law.
    """

    G0: float = 64e-6
    speed: float = 20.0
    g0: float = 0.1
    seed: int = 0
    initial: Literal["zero", "stationary"] = "zero"

    def __post_init__(self) -> None:
        positive("G0", self.G0, "m^3")
        plausible_speed("speed", self.speed)
        positive("g0", self.g0, "Hz")
        _set(self, "seed", _seed(self.seed))
        _check_initial(self.initial)

    @property
    def _ab(self) -> tuple[float, float]:
        return 2 * math.pi * self.g0, 2 * math.pi * math.sqrt(self.G0 * self.speed)

    def psd(self, f) -> np.ndarray:
        """Target one-sided temporal PSD ``G0 v / (f^2 + g0^2)`` [m^2/Hz] at ``f`` [Hz]."""
        f = _frequency(f)
        return self.G0 * self.speed / (f ** 2 + self.g0 ** 2)



def _check_initial(initial) -> None:
    if initial not in ("zero", "stationary"):
        raise ParameterError(f"`initial` must be 'zero' or 'stationary' (got {initial!r})")


def _resolve_gd(obj, default_class: str) -> None:
    """Fill ``road_class``/``Gd_n0`` from each other; both given is ambiguous unless they agree."""
    if (obj.Gd_n0 is not None and obj.road_class is not None
            and not (isinstance(obj.road_class, str) and obj.road_class.upper() in ISO8608_CLASSES
                     and obj.Gd_n0 == ISO8608_CLASSES[obj.road_class.upper()])):
        # Both set and consistent is what a class road holds after construction, so
        # dataclasses.replace(road, seed=...) must accept it; anything else is ambiguous.
        raise ParameterError("give either `road_class` or `Gd_n0`, not both "
                         f"(got road_class={obj.road_class!r}, Gd_n0={obj.Gd_n0!r})")
    if obj.Gd_n0 is None or obj.road_class is not None:
        cls = _road_class(default_class if obj.road_class is None else obj.road_class)
        _set(obj, "road_class", cls)
        _set(obj, "Gd_n0", ISO8608_CLASSES[cls])
    else:
        _set(obj, "Gd_n0", positive("Gd_n0", obj.Gd_n0, "m^3"))


@dataclass(frozen=True)
class FilteredNoiseRoad(_FilteredWhiteNoise):
    """ISO-scaled filtered-white-noise road (the standard form of Eq. 22).

    ``dz_r = -2 pi n00 v z_r dt + 2 pi n0 sqrt(G_d(n0) v) w dt``, w white noise
    of unit one-sided PSD. One-sided temporal PSD
    ``S(f) = n0^2 G_d(n0) v / (f^2 + (n00 v)^2)`` [m^2/Hz]; in spatial terms
    ``G_d(n) = G_d(n0) n0^2 / (n^2 + n00^2)``, i.e. ISO 8608 with w = 2 for
    ``n >> n00``.

    Parameters
    ----------
    road_class : str, optional
        ISO 8608 class "A".."H"; default "B" when ``Gd_n0`` is not given.
    Gd_n0 : float, optional
        G_d(n0) [m^3] directly, instead of a class.
    speed : float
        v [m/s].
    seed : int
        Seed of the counter-based normal draws (:mod:`mrsuspension.counter_rng`).
    n0 : float
        Reference spatial frequency [cycles/m] (ISO 8608: 0.1).
    n00 : float
        Spatial cut-on frequency [cycles/m] that keeps the process stationary
        (0.011, the lower end of the ISO 8608 range).
    initial : {"zero", "stationary"}
        As for :class:`Eq22Road`.
    """

    road_class: str | None = None
    Gd_n0: float | None = None
    speed: float = 20.0
    seed: int = 0
    n0: float = 0.1
    n00: float = 0.011
    initial: Literal["zero", "stationary"] = "zero"

    def __post_init__(self) -> None:
        _resolve_gd(self, "B")
        plausible_speed("speed", self.speed)
        positive("n0", self.n0, "1/m")
        positive("n00", self.n00, "1/m")
        _set(self, "seed", _seed(self.seed))
        _check_initial(self.initial)

    @property
    def _ab(self) -> tuple[float, float]:
        return (2 * math.pi * self.n00 * self.speed,
                2 * math.pi * self.n0 * math.sqrt(self.Gd_n0 * self.speed))

    def psd(self, f) -> np.ndarray:
        """Target one-sided temporal PSD ``n0^2 Gd v / (f^2 + (n00 v)^2)`` [m^2/Hz]."""
        f = _frequency(f)
        return self.n0 ** 2 * self.Gd_n0 * self.speed / (f ** 2 + (self.n00 * self.speed) ** 2)



@dataclass(frozen=True)
class ISO8608Road(Road):
    """An ISO 8608 road class at a given speed, by one of three methods.

    Parameters
    ----------
    road_class : str, optional
        "A".."H"; default "C" when ``Gd_n0`` is not given.
    Gd_n0 : float, optional
        G_d(n0) [m^3] directly, instead of a class.
    speed : float
        v [m/s]; spatial frequency n maps to temporal f = n v.
    seed : int
        Seed: of the counter-based normal draws (``"filtered"``), of
        ``numpy.random.Generator(PCG64(seed))`` for the harmonics' phases.
    method : {"filtered", "harmonic", "ifft"}
        * ``"filtered"`` (default, :data:`DEFAULT_ISO_METHOD`) --
          :class:`FilteredNoiseRoad` (first-order filter, waviness 2 only).
        * ``"harmonic"`` -- a sum of ``n_harmonics`` cosines
          ``sum_i A_i cos(2 pi n_i v t + phi_i)``. The band
          ``[n_min, n_max]`` is cut into equal bins; ``n_i`` is uniform in bin i
          (jitter, so the profile does not repeat), ``A_i^2 / 2`` is the exact
          integral of ``G_d`` over the bin, ``phi_i`` uniform in [0, 2 pi).
          Evaluated exactly at each sample time; cost ~ n_harmonics per sample.
        * ``"ifft"`` -- the harmonics ``k / length`` of a periodic profile of
          ``length`` metres built by one inverse FFT on a grid of at least
          ``32 n_max`` points per metre and read by linear interpolation
          (which lowers the PSD by < 0.7 % at n_max). The profile repeats after
          ``length / speed`` seconds.
    n_min, n_max : float
        Spatial band [cycles/m] of the harmonic and IFFT methods (default the
        ISO 8608 classification range 0.011-2.83).
    n_harmonics : int
        Number of cosines of the harmonic method.
    waviness : float
        w of ``G_d(n0) (n/n0)^-w`` (ISO 8608: 2). Only 2 with ``"filtered"``.
    length : float
        Period of the IFFT profile [m].
    n0, n00 : float
        Reference frequency [cycles/m] and, for ``"filtered"``, the cut-on.
    initial : {"zero", "stationary"}
        For ``"filtered"`` only, as in :class:`Eq22Road`.
    """

    stationary: ClassVar[bool] = True

    road_class: str | None = None
    Gd_n0: float | None = None
    speed: float = 20.0
    seed: int = 0
    method: Literal["filtered", "harmonic", "ifft"] = DEFAULT_ISO_METHOD
    n_min: float = 0.011
    n_max: float = 2.83
    n_harmonics: int = 1000
    waviness: float = 2.0
    length: float = 2000.0
    n0: float = 0.1
    n00: float = 0.011
    initial: Literal["zero", "stationary"] = "zero"

    def __post_init__(self) -> None:
        _resolve_gd(self, "C")
        plausible_speed("speed", self.speed)
        _set(self, "seed", _seed(self.seed))
        if self.method not in _ISO_METHODS:
            raise ParameterError(f"`method` must be one of {', '.join(_ISO_METHODS)} "
                             f"(got {self.method!r})")
        positive("n_min", self.n_min, "1/m")
        positive("n_max", self.n_max, "1/m")
        if not self.n_min < self.n_max:
            raise ParameterError(f"`n_min` must be below `n_max` (got {self.n_min:g} >= {self.n_max:g} 1/m)")
        _set(self, "n_harmonics", _count("n_harmonics", self.n_harmonics, 1))
        positive("waviness", self.waviness)
        positive("length", self.length, "m")
        positive("n0", self.n0, "1/m")
        positive("n00", self.n00, "1/m")
        _check_initial(self.initial)
        if self.method == "filtered" and self.waviness != 2.0:
            raise ParameterError(f"`waviness` must be 2 with method='filtered' (a first-order "
                             f"filter); got {self.waviness:g}; use method='harmonic'")
        if self.method == "ifft" and math.floor(self.n_max * self.length) < math.ceil(self.n_min * self.length):
            raise ParameterError(f"`length` {self.length:g} m holds no harmonic k/length in "
                             f"[{self.n_min:g}, {self.n_max:g}] 1/m; make it longer")

    # -- spectra -----------------------------------------------------------
    def spatial_psd(self, n) -> np.ndarray:
        """Nominal ISO 8608 PSD ``G_d(n0) (n/n0)^-w`` [m^3] (no band limits)."""
        return iso8608_spatial_psd(n, self.Gd_n0, waviness=self.waviness, n0=self.n0)

    def _filtered(self) -> FilteredNoiseRoad:
        return FilteredNoiseRoad(Gd_n0=self.Gd_n0, speed=self.speed, seed=self.seed,
                                 n0=self.n0, n00=self.n00, initial=self.initial)

    def psd(self, f) -> np.ndarray:
        """Target one-sided temporal PSD [m^2/Hz] of the chosen method at ``f`` [Hz].

        ``"filtered"``: that of :class:`FilteredNoiseRoad`. ``"harmonic"`` and
        ``"ifft"``: ``G_d(f/v) / v`` inside ``[n_min v, n_max v]``, 0 outside.
        """
        if self.method == "filtered":
            return self._filtered().psd(f)
        f = _frequency(f)
        n = f / self.speed
        inside = (n >= self.n_min) & (n <= self.n_max)
        out = np.zeros_like(f)
        out[inside] = self.Gd_n0 * (n[inside] / self.n0) ** (-self.waviness) / self.speed
        return out

    def _bin_power(self, lo, hi) -> np.ndarray:
        """Exact integral of G_d(n) = Gd (n/n0)^-w over [lo, hi] [m^2]."""
        w = self.waviness
        c = self.Gd_n0 * self.n0 ** w
        if w == 1.0:
            return c * np.log(hi / lo)
        return c * (lo ** (1 - w) - hi ** (1 - w)) / (w - 1)

    # -- generators ----------------------------------------------------------
    def _harmonics(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Spatial frequencies [1/m], amplitudes [m] and phases [rad]."""
        rng = _rng(self.seed)
        edges = np.linspace(self.n_min, self.n_max, self.n_harmonics + 1)
        lo, hi = edges[:-1], edges[1:]
        n = lo + (hi - lo) * rng.random(self.n_harmonics)
        phase = 2 * np.pi * rng.random(self.n_harmonics)
        amp = np.sqrt(2.0 * self._bin_power(lo, hi))
        return n, amp, phase

    def _ifft_profile(self) -> tuple[np.ndarray, float]:
        """One period of the IFFT profile on its grid, and the grid step [m]."""
        rng = _rng(self.seed)
        m = 1 << max(4, math.ceil(math.log2(32.0 * self.n_max * self.length)))
        dx = self.length / m
        k = np.arange(math.ceil(self.n_min * self.length), math.floor(self.n_max * self.length) + 1)
        k = k[k > 0]
        nk = k / self.length
        # Bin of width 1/length centred on each harmonic, clipped to the band.
        lo = np.maximum(nk - 0.5 / self.length, self.n_min)
        hi = np.minimum(nk + 0.5 / self.length, self.n_max)
        amp = np.sqrt(2.0 * self._bin_power(lo, hi))
        phase = 2 * np.pi * rng.random(k.size)
        spectrum = np.zeros(m // 2 + 1, dtype=complex)
        spectrum[k] = 0.5 * m * amp * np.exp(1j * phase)
        return np.fft.irfft(spectrum, m), dx

    def stream(self, dt: float) -> RoadStream:
        if self.method == "filtered":
            return self._filtered().stream(dt)
        positive("dt", dt, "s")
        v = self.speed
        if self.method == "harmonic":
            n, amp, phase = self._harmonics()
            return _HarmonicStream(dt, 2 * np.pi * n * v, amp, phase)
        profile, dx = self._ifft_profile()
        m = profile.size
        wrapped = np.append(profile, profile[0])

        def height(t: np.ndarray) -> np.ndarray:
            s = (v * t / dx) % m
            i = np.minimum(np.floor(s).astype(np.int64), m - 1)
            frac = s - i
            return wrapped[i] * (1 - frac) + wrapped[i + 1] * frac

        return _TimeFunctionStream(dt, height)


@dataclass(frozen=True, eq=False)
class SampledRoad(Road):
    """Replay of a measured road record by linear interpolation in time.

    Parameters
    ----------
    time : array_like, shape (m,)
        Strictly increasing sample times [s], m >= 2.
    height : array_like, shape (m,)
        Road heights z_r at those times [m].
    extrapolate : {"hold", "zero", "error"}
        Outside the record: hold the first/last value, use 0, or raise
        ``ValueError`` when the stream runs past the end.
    """

    time: np.ndarray
    height: np.ndarray
    extrapolate: Literal["hold", "zero", "error"] = "hold"

    def __post_init__(self) -> None:
        t = finite_array("time", self.time)
        h = finite_array("height", self.height)
        if t.ndim != 1 or t.size < 2:
            raise ParameterError(f"`time` must be a 1-D array of at least 2 samples (got shape {t.shape})")
        if h.shape != t.shape:
            raise ParameterError(f"`height` must have the shape of `time` {t.shape} (got {h.shape})")
        if np.any(np.diff(t) <= 0):
            raise ParameterError("`time` must be strictly increasing")
        if self.extrapolate not in ("hold", "zero", "error"):
            raise ParameterError(f"`extrapolate` must be 'hold', 'zero' or 'error' (got {self.extrapolate!r})")
        t, h = t.copy(), h.copy()
        t.flags.writeable = False
        h.flags.writeable = False
        _set(self, "time", t)
        _set(self, "height", h)

    def height_at(self, t) -> np.ndarray:
        """Linear interpolation of the record at times ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        if self.extrapolate == "error" and t.size and (t.min() < self.time[0] or t.max() > self.time[-1]):
            raise ParameterError(f"`SampledRoad` record covers [{self.time[0]:g}, {self.time[-1]:g}] s; "
                             f"asked for t in [{t.min():g}, {t.max():g}] s; set extrapolate='hold' "
                             "or 'zero', or give a longer record")
        if self.extrapolate == "zero":
            return np.interp(t, self.time, self.height, left=0.0, right=0.0)
        return np.interp(t, self.time, self.height)

    def stream(self, dt: float) -> RoadStream:
        return _TimeFunctionStream(dt, self.height_at)


@dataclass(frozen=True)
class ZeroRoad(Road):
    """A flat road, z_r = 0 (free response from an initial state)."""

    def psd(self, f) -> np.ndarray:
        """Zero PSD [m^2/Hz]."""
        return np.zeros_like(_frequency(f))

    def stream(self, dt: float) -> RoadStream:
        return _TimeFunctionStream(dt, np.zeros_like)


#: Road types by name: the ``type`` of a study file's ``[road]`` table; the
#: same classes :func:`make_road` builds from the short names.
ROAD_TYPES: dict[str, type] = {"bump": Bump, "eq22": Eq22Road, "filtered_noise": FilteredNoiseRoad,
                               "iso8608": ISO8608Road, "zero": ZeroRoad}


def ou_parameters(road, dt: float) -> OUParameters | None:
    """The recurrence of a filtered-white-noise road at step ``dt`` (what the
    compiled kernel steps itself), or None for the other roads."""
    if isinstance(road, _FilteredWhiteNoise):
        return road.ou_parameters(dt)
    if isinstance(road, ISO8608Road) and road.method == "filtered":
        return road._filtered().ou_parameters(dt)
    return None


def make_road(spec: str, *, speed: float | None = None, seed: int = 0) -> Road:
    """Build a road from a short name (the CLI's ``--road``).

    Parameters
    ----------
    spec : str
        ``"bump"`` (Eq. 21), ``"eq22"`` (Eq. 22 as printed; ``"random"`` is a
        deprecated alias that warns), ``"iso-A"`` .. ``"iso-H"`` (ISO 8608 by
        :data:`DEFAULT_ISO_METHOD`, as ``ISO8608Road`` in the API; append
        ``":harmonic"``, ``":ifft"`` or ``":filtered"`` to choose the method,
        e.g. ``"iso-C:harmonic"``), ``"zero"``. Case-insensitive.
    speed : float, optional
        Vehicle speed [m/s]; default that of the paper's experiment (40 km/h on
        the bump, 20 m/s on random roads).
    seed : int
        Seed of the random roads (ignored by ``bump`` and ``zero``).

    Raises
    ------
    ValueError
        For an unknown specification (the message lists the valid ones) or
        invalid speed/seed.
    """
    if not isinstance(spec, str):
        raise ParameterTypeError(f"`road` must be a string such as 'bump' or 'iso-C' (got {spec!r})")
    kw = {} if speed is None else {"speed": plausible_speed("speed", speed)}
    name, _, method = spec.strip().lower().partition(":")
    valid = ", ".join(ROAD_SPECS) + " (iso-X may end in :filtered, :harmonic or :ifft)"
    if name == "bump" and not method:
        return Bump(**kw)
    if name == "random" and not method:
        warnings.warn("road name 'random' is deprecated; it is the Eq. 22 road, now named 'eq22'",
                      DeprecationWarning, stacklevel=2)
        name = "eq22"
    if name == "eq22" and not method:
        return Eq22Road(seed=seed, **kw)
    if name == "zero" and not method:
        return ZeroRoad()
    if name.startswith("iso-") and len(name) == 5 and name[4].upper() in ISO8608_CLASSES:
        method = method or DEFAULT_ISO_METHOD
        if method not in _ISO_METHODS:
            raise ParameterError(f"`road` method {method!r} in {spec!r} is unknown; valid: {valid}")
        return ISO8608Road(road_class=name[4].upper(), seed=seed, method=method, **kw)
    raise ParameterError(f"`road` {spec!r} is unknown; valid: {valid}")
