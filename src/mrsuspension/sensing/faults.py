"""Sensor-fault injection: a transformation of the measurement stream.

A :class:`FaultSchedule` (the ``[faults]`` table of a sensor file) lists fault
events; :class:`FaultInjector` applies them to the measurements of every
controller sample, after the sensor model (noise, bias, low-pass) and before
the observer, so it works with any engine that produces measurements and with
recorded streams (:func:`inject`). Kinds:

* ``nan`` -- the reading is NaN;
* ``saturate`` -- the reading is ``value`` (default: the channel's ``range_max``,
  full scale);
* ``stuck`` -- the reading stays at its value at the event's onset;
* ``dropout`` -- the reading is ``value`` (default 0);
* ``bias`` -- ``value`` is added to the reading.

Each event acts on one channel of :data:`~.channels.SENSOR_CHANNELS` or on
``"all"``, from ``start`` [s] for ``duration`` [s]; with ``period`` > 0 it
repeats every ``period`` seconds, each repetition delayed by a random
``[0, jitter]`` seconds drawn from ``SeedSequence([seed, road seed, event,
repetition])`` (so the faults of a scenario depend only on those numbers).
Times are rounded to whole controller samples.

TOML layout::

    [faults]
    seed = 1
    [[faults.event]]
    kind = "nan"
    channel = "body_acc"
    start = 0.5       # [s]
    duration = 0.01   # [s]
    period = 1.0      # [s], 0 = once
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..errors import ParameterError
from ..estimation.faults import ACT_ON, ACT_ONSET, F_ADD, F_HOLD, F_SET, apply_faults
from .channels import SENSOR_CHANNELS

__all__ = ["FaultEvent", "FaultSchedule", "FaultInjector", "parse_faults", "inject",
           "FAULT_KINDS"]

FAULT_KINDS = ("nan", "saturate", "stuck", "dropout", "bias")


def _num(where, key, v, *, nonneg=False, positive=False, finite=True) -> float:
    if isinstance(v, bool):
        raise ParameterError(f"{where}`{key}` must be a number (got {v!r})")
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ParameterError(f"{where}`{key}` must be a number (got {v!r})") from None
    if finite and not math.isfinite(f):
        raise ParameterError(f"{where}`{key}` must be finite (got {f})")
    if nonneg and f < 0:
        raise ParameterError(f"{where}`{key}` must be non-negative (got {f:g})")
    if positive and f <= 0:
        raise ParameterError(f"{where}`{key}` must be positive (got {f:g})")
    return f


@dataclass(frozen=True)
class FaultEvent:
    """One fault: ``kind`` on ``channel`` from ``start`` [s] for ``duration`` [s],
    repeating every ``period`` [s] (0: once) with a random delay up to ``jitter`` [s];
    ``value`` as the kind reads it (None: the kind's default)."""

    kind: str
    channel: str
    start: float
    duration: float
    period: float = 0.0
    jitter: float = 0.0
    value: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ParameterError(f"`kind` must be one of {list(FAULT_KINDS)} (got {self.kind!r})")
        if self.channel not in SENSOR_CHANNELS + ("all",):
            raise ParameterError(f"`channel` must be one of {list(SENSOR_CHANNELS) + ['all']} "
                                 f"(got {self.channel!r})")
        _num("", "start", self.start, nonneg=True)
        _num("", "duration", self.duration, positive=True)
        _num("", "period", self.period, nonneg=True)
        _num("", "jitter", self.jitter, nonneg=True)
        if self.period > 0 and self.duration + self.jitter > self.period:
            raise ParameterError(f"`duration` + `jitter` ({self.duration + self.jitter:g} s) must not exceed "
                                 f"`period` ({self.period:g} s); repetitions would overlap")
        if self.jitter > 0 and self.period <= 0:
            raise ParameterError("`jitter` needs a `period` (it delays each repetition)")
        if self.value is not None:
            # 1e308 (a saturated reading as a raw float) is allowed; inf and NaN are not values.
            _num("", "value", self.value)
        if self.kind == "bias" and self.value is None:
            raise ParameterError("a `bias` fault needs its `value` (the step added to the reading)")

    def describe(self) -> dict:
        return {"kind": self.kind, "channel": self.channel, "start_s": self.start, "duration_s": self.duration,
                "period_s": self.period, "jitter_s": self.jitter, "value": self.value}


@dataclass(frozen=True)
class FaultSchedule:
    """Fault events and the seed of their random delays."""

    events: tuple = ()
    seed: int = 0

    def __post_init__(self) -> None:
        if not all(isinstance(e, FaultEvent) for e in self.events):
            raise ParameterError("`events` must be FaultEvent objects")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ParameterError(f"`seed` must be a non-negative integer (got {self.seed!r})")

    def describe(self) -> dict:
        return {"seed": self.seed, "events": [e.describe() for e in self.events]}


def parse_faults(table, where: str = "[faults]") -> FaultSchedule:
    """A :class:`FaultSchedule` from the ``[faults]`` table of a sensor file;
    every key checked by name."""
    if not isinstance(table, dict):
        raise ParameterError(f"{where} must be a table")
    bad = sorted(set(table) - {"seed", "event"})
    if bad:
        raise ParameterError(f"{where} has unknown key(s) {bad}; known: ['event', 'seed']")
    events = table.get("event", [])
    if not isinstance(events, list):
        raise ParameterError(f"{where} `event` must be an array of tables [[faults.event]]")
    known = {f.name for f in fields(FaultEvent)}
    out = []
    for k, ev in enumerate(events, start=1):
        w = f"{where} event {k}: "
        if not isinstance(ev, dict):
            raise ParameterError(f"{w}must be a table")
        bad = sorted(set(ev) - known)
        if bad:
            raise ParameterError(f"{w}unknown key(s) {bad}; known: {sorted(known)}")
        missing = [key for key in ("kind", "channel", "start", "duration") if key not in ev]
        if missing:
            raise ParameterError(f"{w}missing key(s) {missing}")
        vals = dict(ev)
        for key in ("start", "duration", "period", "jitter", "value"):
            if key in vals:
                vals[key] = _num(w, key, vals[key])
        try:
            out.append(FaultEvent(**vals))
        except ParameterError as exc:
            raise ParameterError(f"{w}{exc}") from None
    try:
        return FaultSchedule(tuple(out), table.get("seed", 0))
    except ParameterError as exc:
        raise ParameterError(f"{where} {exc}") from None


class FaultInjector:
    """Apply a :class:`FaultSchedule` to the measurements of ``n`` scenarios.

    The schedule becomes an event table (:attr:`kinds`, :attr:`cols`,
    :attr:`values`) and, per controller sample, an activity code per event and
    scenario (:meth:`activity`); :func:`mrsuspension.estimation.faults.apply_faults`
    transforms the readings, in both engines and in :meth:`apply`.

    Parameters
    ----------
    schedule : FaultSchedule
    sample_time : float
        Controller sample time [s].
    road_seeds : sequence of int
        One per scenario (the random delays depend on it).
    full_scale : sequence of float
        Per channel, the saturated reading (``range_max``) of ``saturate`` without a value.
    """

    def __init__(self, schedule: FaultSchedule, sample_time: float, road_seeds, full_scale):
        self.schedule = schedule
        self.road_seeds = [int(s) for s in road_seeds]
        self.full_scale = tuple(float(v) for v in full_scale)
        n, n_ev = len(self.road_seeds), len(schedule.events)
        self._ev = []
        self.kinds = np.zeros(n_ev, dtype=np.int64)
        self.cols = np.zeros((n_ev, 3))
        self.values = np.zeros((n_ev, 3))
        for k, e in enumerate(schedule.events):
            cols = list(range(3)) if e.channel == "all" else [SENSOR_CHANNELS.index(e.channel)]
            self.cols[k, cols] = 1.0
            for c in range(3):
                self.values[k, c] = {"nan": np.nan, "saturate": self.full_scale[c] if e.value is None else e.value,
                                     "dropout": 0.0 if e.value is None else e.value,
                                     "bias": e.value, "stuck": 0.0}[e.kind]
            self.kinds[k] = {"bias": F_ADD, "stuck": F_HOLD}.get(e.kind, F_SET)
            self._ev.append((int(round(e.start / sample_time)), max(1, int(round(e.duration / sample_time))),
                             int(round(e.period / sample_time)), int(round(e.jitter / sample_time))))
        self._onsets: dict = {}
        self.held = np.zeros((n, n_ev, 3))

    def _onset(self, k: int, i: int, r: int, s0: int, per: int, jit: int) -> int:
        if jit <= 0:
            return s0 + r * per
        key = (k, i, r)
        if key not in self._onsets:
            g = np.random.Generator(np.random.PCG64(np.random.SeedSequence(
                [self.schedule.seed, self.road_seeds[i], k, r])))
            self._onsets[key] = s0 + r * per + int(g.integers(0, jit + 1))
        return self._onsets[key]

    def activity(self, j0: int, j1: int) -> np.ndarray:
        """(j1 - j0, n, events) int8 codes of samples ``j0 .. j1 - 1``: 0 inactive,
        :data:`~mrsuspension.estimation.faults.ACT_ON` active,
        :data:`~mrsuspension.estimation.faults.ACT_ONSET` active from this sample on."""
        j = np.arange(j0, j1)
        n = len(self.road_seeds)
        out = np.zeros((j.size, n, len(self._ev)), dtype=np.int8)
        for k, (s0, dur, per, jit) in enumerate(self._ev):
            after = j >= s0
            if not after.any():
                continue
            r = np.where(after, (j - s0) // per if per > 0 else 0, -1)
            for i in range(n):
                on = np.full(j.size, -1, dtype=np.int64)
                for rr in np.unique(r[after]):
                    sel = r == rr
                    on[sel] = self._onset(k, i, int(rr), s0, per, jit)
                active = after & (on <= j) & (j < on + dur)
                out[:, i, k] = np.where(active, np.where(j == on, ACT_ONSET, ACT_ON), 0)
        return out

    def apply(self, meas: np.ndarray, j: int) -> np.ndarray:
        """Faults of sample ``j`` applied in place to ``meas`` (n, 3); returns it."""
        act = self.activity(j, j + 1)[0]
        for i in range(meas.shape[0]):
            apply_faults(meas[i], act[i], self.kinds, self.cols, self.values, self.held[i])
        return meas


def inject(measurements, schedule: FaultSchedule, sample_time: float, *, road_seed: int = 0,
           full_scale=(np.inf, np.inf, np.inf)) -> np.ndarray:
    """A copy of a recorded stream (n, 3) with the faults of ``schedule``."""
    out = np.array(measurements, dtype=float)
    inj = FaultInjector(schedule, sample_time, [road_seed], full_scale)
    for j in range(out.shape[0]):
        inj.apply(out[j:j + 1], j)
    return out
