"""Roads under a vehicle: one stream per wheel track, the rear delayed by the wheelbase.

* **Wheelbase delay.** The rear wheels run on the front wheels' tracks
  L / v later. The rear road is the *same* stream delayed by
  ``d = round(L / (v ds))`` samples of the road step ``ds`` (half a plant
  step): no second random draw. ``d ds`` equals L / v exactly when L / v is
  a whole number of road steps; otherwise the rounding (at most ds / 2) is
  reported with a warning. Before the rear wheel reaches the front wheel's
  starting point (t < L / v) it sees the front road's first height (a car
  standing on the road it starts on).
* **Left and right tracks** (full car): ``"identical"`` (the right track is
  the left one), ``"independent"`` (the same road with another seed:
  ``seed + RIGHT_SEED_OFFSET``), or ``"coherent"``: the ISO 8608 spectrum on
  both tracks with the coherence of an **isotropic road surface** (Dodds &
  Robson 1973): for G_d(n) ~ n^-w the real coherence between tracks B apart is
  ``gamma(n) = 2 / Gamma(w/2) (x/2)^(w/2) K_(w/2)(x)``, x = 2 pi n B
  (``gamma = x K_1(x)`` for the ISO waviness w = 2), with K the modified
  Bessel function of the second kind. The coherent right track is built
  harmonic by harmonic from the left one's cosines,
  ``A (gamma cos(theta) + sqrt(1 - gamma^2) cos(psi))``, psi a fresh phase, so both
  tracks keep the ISO spectrum exactly; it needs
  ``ISO8608Road(method="harmonic")``.
* **One-sided excitation**: ``side = "left"`` or ``"right"`` puts the road on
  that side only (the other track flat), e.g. a bump under the left wheels
  for roll; ``"both"`` (default) puts it on both.
* **Filtered-noise roads in the kernel.** When the base road is a
  filtered-noise road (:func:`mrsuspension.roads.ou_parameters`) and the
  tracks are not ``"coherent"``, :meth:`VehicleRoad.ou_tracks` gives each
  side's recurrence and the compiled vehicle kernel steps the tracks itself
  (the same counter-based draws, the rear delayed by ``d`` road steps through a
  ring of the front heights): the heights are those of :class:`TrackFeeder`,
  bit for bit. The other roads are fed by :class:`TrackFeeder`.

References
----------
Dodds, C. J. & Robson, J. D. (1973). The description of road surface
roughness. Journal of Sound and Vibration 31(2), 175-183.
ISO 8608:2016, Mechanical vibration -- Road surface profiles -- Reporting of
measured data.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np

from .._validate import plausible_speed
from ..errors import ParameterError
from ..roads import ISO8608Road, OUParameters, _HarmonicStream, ou_parameters

__all__ = ["VehicleRoad", "TrackFeeder", "OUTracks", "isotropic_coherence", "TRACK_MODELS", "SIDES",
           "RIGHT_SEED_OFFSET", "CORNER_TRACKS"]

TRACK_MODELS = ("identical", "independent", "coherent")
SIDES = ("both", "left", "right")

#: Seed offset of the independent right track (far from any seed list of a study).
RIGHT_SEED_OFFSET = 1_000_003

#: The wheel track under each corner, by number of corners: (side, rear) with side
#: 0 the left (or only) track, 1 the right one, and rear True for a wheel that runs
#: on its side's track delayed by the wheelbase.
CORNER_TRACKS = {1: ((0, False),), 2: ((0, False), (0, True)),
                 4: ((0, False), (1, False), (0, True), (1, True))}


def isotropic_coherence(n, track_width: float, waviness: float = 2.0) -> np.ndarray:
    """Real coherence of two parallel tracks of an isotropic road (Dodds & Robson 1973).

    Parameters
    ----------
    n : array_like
        Spatial frequency [cycles/m], >= 0.
    track_width : float
        Distance between the tracks B [m].
    waviness : float
        w of the ISO 8608 spectrum G_d(n0) (n / n0)^-w.

    Returns
    -------
    ndarray
        gamma(n) in (0, 1]; 1 at n = 0. Its square is the (squared) coherence
        ``|G_LR|^2 / (G_LL G_RR)``.
    """
    from scipy.special import gamma as gamma_fn, kv   # scipy.special loads here (not at a run's start-up)
    n = np.asarray(n, dtype=float)
    nu = 0.5 * waviness
    x = 2.0 * math.pi * n * track_width
    with np.errstate(invalid="ignore", over="ignore"):
        g = 2.0 / gamma_fn(nu) * (0.5 * x) ** nu * kv(nu, x)
    return np.where(x > 0, np.nan_to_num(g, nan=0.0), 1.0)


class _Zero:
    def __init__(self):
        pass

    def next(self, m: int) -> np.ndarray:
        return np.zeros(m)


class _Copy:
    """The samples another track produced in the same call (identical tracks)."""


class _Delay:
    """A track delayed by ``d`` samples: the front track's own samples, held at the start."""

    def __init__(self, d: int):
        self.d = int(d)
        self.hist = None

    def push(self, front: np.ndarray) -> np.ndarray:
        m = front.size
        if self.d == 0:
            return front.copy()
        if self.hist is None:
            self.hist = np.full(self.d, front[0] if m else 0.0)
        full = np.concatenate((self.hist, front))
        self.hist = full[m:].copy()
        return full[:m]


@dataclass(frozen=True)
class VehicleRoad:
    """A road for a vehicle: a base road on the front-left track and the rules for the others.

    Parameters
    ----------
    base : Road
        Any road of :mod:`mrsuspension.roads` (the front-left track; the
        quarter car's road).
    tracks : {"identical", "independent", "coherent"}
        The right track (module docstring).
    side : {"both", "left", "right"}
        Which side carries the road.
    speed : float, optional
        v [m/s] for the wheelbase delay; default ``base.speed``.
    """

    base: Any
    tracks: Literal["identical", "independent", "coherent"] = "identical"
    side: Literal["both", "left", "right"] = "both"
    speed: float | None = None

    def __post_init__(self) -> None:
        if not hasattr(self.base, "stream"):
            raise ParameterError(f"`base` must be a road from mrsuspension.roads (got {type(self.base).__name__})")
        if self.tracks not in TRACK_MODELS:
            raise ParameterError(f"`tracks` must be one of {', '.join(TRACK_MODELS)} (got {self.tracks!r})")
        if self.side not in SIDES:
            raise ParameterError(f"`side` must be one of {', '.join(SIDES)} (got {self.side!r})")
        if self.tracks == "independent" and not hasattr(self.base, "seed"):
            raise ParameterError(f"`tracks = 'independent'` needs a random road with a seed "
                                 f"(got {type(self.base).__name__})")
        if self.tracks == "coherent" and not (isinstance(self.base, ISO8608Road)
                                              and self.base.method == "harmonic"):
            raise ParameterError("`tracks = 'coherent'` needs an ISO 8608 road by the harmonic method "
                                 "(--road iso-C:harmonic)")
        if self.speed is not None:
            if isinstance(self.speed, bool) or not isinstance(self.speed, (int, float, np.number)):
                raise ParameterError(f"`speed` must be a positive speed in m/s (got {self.speed!r})")
            plausible_speed("speed", float(self.speed))

    @property
    def road_speed(self) -> float | None:
        return self.speed if self.speed is not None else getattr(self.base, "speed", None)

    @property
    def start(self) -> float:
        """Excitation start of the front wheels [s] (the base road's, 0 if it has none)."""
        return float(getattr(self.base, "start", 0.0))

    @property
    def stationary(self) -> bool:
        """The base road is stationary (:attr:`mrsuspension.roads.Road.stationary`): no settling times."""
        return bool(getattr(self.base, "stationary", False))

    def wheelbase_delay_samples(self, wheelbase: float, ds: float) -> tuple[int, float]:
        """(d, L / v): the rear delay in road samples of step ``ds`` and the exact delay [s]."""
        if wheelbase <= 0:
            return 0, 0.0
        v = self.road_speed
        if v is None:
            raise ParameterError(f"the road {type(self.base).__name__} has no speed; give "
                                 "`VehicleRoad(speed=...)` for the wheelbase delay")
        exact = wheelbase / v
        if not exact / ds < 2.0 ** 62:
            raise ParameterError(f"`speed` = {v:g} m/s puts the rear wheels L/v = {exact:.3g} s behind the front "
                                 f"ones, beyond any run; give the speed in m/s (--speed), e.g. 20 for 72 km/h")
        d = int(round(exact / ds))
        return d, exact

    def rear_delay(self, kind: str, wheelbase: float, ds: float) -> tuple[int, float]:
        """(d, L / v) of a ``kind`` car as :meth:`wheelbase_delay_samples` (0 for a
        quarter car), with a warning when L / v is not a whole number of road steps."""
        if kind == "quarter":
            return 0, 0.0
        d, exact = self.wheelbase_delay_samples(wheelbase, ds)
        if abs(d * ds - exact) > 1e-9 * max(exact, 1e-300):
            warnings.warn(f"wheelbase delay L/v = {exact:.6g} s is not a whole number of road steps "
                          f"({ds:g} s); the rear road is delayed by {d * ds:.6g} s", stacklevel=4)
        return d, exact

    def _independent_road(self):
        """The independent right track's road: the base road with ``seed + RIGHT_SEED_OFFSET``."""
        b = self.base
        kw = {"seed": b.seed + RIGHT_SEED_OFFSET}
        if getattr(b, "road_class", None) is not None and getattr(b, "Gd_n0", None) is not None:
            kw["Gd_n0"] = None          # the class fixed Gd_n0; give it once again
        return replace(b, **kw)

    def mutes(self, kind: str) -> tuple[bool, ...]:
        """Per side (one on a half or quarter car, two on a full car): True where the track is flat."""
        if kind != "full":
            return (False,)
        return (self.side == "right", self.side == "left")

    def ou_tracks(self, kind: str, ds: float) -> "OUTracks | None":
        """The recurrences of the tracks of a ``kind`` car at road step ``ds`` when the
        base road is a filtered-noise road (:func:`mrsuspension.roads.ou_parameters`)
        and the tracks are not coherent; else None (the tracks are fed)."""
        left = ou_parameters(self.base, ds)
        if left is None or self.tracks == "coherent":
            return None
        sides = [left]
        if kind == "full":
            sides.append(left if self.tracks == "identical" else ou_parameters(self._independent_road(), ds))
        return OUTracks(tuple(sides), kind == "full" and self.tracks == "identical", self.mutes(kind))

    def _right_stream(self, ds: float, track_width: float):
        b = self.base
        if self.tracks == "independent":
            return self._independent_road().stream(ds)
        # coherent: the left cosines, mixed with fresh phases by the isotropic coherence
        n, amp, phase = b._harmonics()
        rng = np.random.Generator(np.random.PCG64([b.seed, RIGHT_SEED_OFFSET]))
        psi = 2 * np.pi * rng.random(n.size)
        g = isotropic_coherence(n, track_width, b.waviness)
        c = g * np.exp(1j * phase) + np.sqrt(np.maximum(1.0 - g * g, 0.0)) * np.exp(1j * psi)
        return _HarmonicStream(ds, 2 * np.pi * n * b.speed, amp * np.abs(c), np.angle(c))


@dataclass(frozen=True)
class OUTracks:
    """The filtered-noise recurrences of a vehicle's tracks (:meth:`VehicleRoad.ou_tracks`).

    ``sides[k]`` the recurrence of side k's front track (0 the left or only one);
    ``copy``: the right track is the left one (identical tracks: its heights are
    taken, not stepped again); ``mute[k]``: side k is flat (one-sided excitation).
    """

    sides: tuple[OUParameters, ...]
    copy: bool
    mute: tuple[bool, ...]


class TrackFeeder:
    """Road samples of one scenario, track by track, chunk after chunk.

    ``next(m)`` returns (2 n_c, m): rows 0..n_c-1 the road under each corner
    (plant), rows n_c..2 n_c-1 the road each corner's law is given now (its
    own; the wheelbase preview reaches the rear laws as a window,
    :func:`mrsuspension.vehicle.engine.corner_preview`).
    """

    def __init__(self, road: VehicleRoad, kind: str, wheelbase: float, track_width: float, ds: float):
        nc = {"quarter": 1, "half": 2, "full": 4}[kind]
        self.nc = nc
        left = road.base.stream(ds)
        sides = 2 if kind == "full" else 1
        self.front = [left]
        if sides == 2:
            if road.tracks == "identical":
                self.front.append(_Copy())
            else:
                self.front.append(road._right_stream(ds, track_width))
        self.mute = list(road.mutes(kind))
        d, exact = road.rear_delay(kind, wheelbase, ds)
        self.delay_samples = d
        self.delay_exact = exact
        self.rear = [_Delay(d) for _ in range(sides)] if kind != "quarter" else []

    def next(self, m: int) -> np.ndarray:
        front = []
        for k, s in enumerate(self.front):
            if isinstance(s, _Copy):
                front.append(front[0])
            else:
                front.append(s.next(m))
        front = [np.zeros(m) if self.mute[k] else f for k, f in enumerate(front)]
        out = np.empty((2 * self.nc, m))
        for i, (side, rear) in enumerate(CORNER_TRACKS[self.nc]):
            out[i] = self.rear[side].push(front[side]) if rear else front[side]
        out[self.nc:] = out[:self.nc]
        return out
