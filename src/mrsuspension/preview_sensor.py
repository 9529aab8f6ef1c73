"""A preview sensor: the road heights ahead that a camera or lidar reports.

The sensor scans the road ``lookahead_s`` ahead of the wheel (in time: the
distance over the speed) once every ``sample_time_s``. Scan j, taken at
t_j = j T_s, reads the height of the road point the wheel reaches at
t_j + lookahead_s,

    h_j = z_r(t_j + lookahead_s) + bias_m + v_j,    v_j ~ N(0, height_noise_rms_m^2),

and reaches the controller ``latency_s`` later. A scan is lost (a dropout)
with probability 1 - exp(-dropout_rate_per_s T_s), independently.

At controller sample k the law sees a *window* of road heights on the
controller grid, for the points the wheel reaches at k, k + 1, ..., k +
n_ahead (n_ahead = lookahead_s / control_dt): each point takes the scan that
covers it (spatial sample-and-hold over T_s) when that scan has arrived and
was not lost; otherwise it holds the nearest earlier good scan that has
arrived (0 m before the first one), and its flag says so. With latency the
last latency_s of the window is therefore always held.

Seeded like the other sensors (:mod:`mrsuspension.sensing.sensors`): the noise and the dropouts
are two streams of ``numpy.random.default_rng(SeedSequence([seed, road
seed]))``'s children, drawn scan by scan, so a scan's noise depends only on
(sensor seed, road seed, scan index).

Simulation idealisation: the sensor reads the very road the wheel will meet
(no lateral offset, no tyre envelope, a constant speed).
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from ._validate import plausible
from .errors import ParameterError

__all__ = ["PreviewSensor", "PreviewWindows", "PreviewTrack", "load_preview_sensor", "preview_windows",
           "preview_track", "stack_tracks", "road_seed", "read_ahead", "parse_preview_sensor"]

#: Longest look-ahead [s] (15 m at 20 m/s is 0.75 s; production systems preview about 15 m).
MAX_LOOKAHEAD_S = 2.0


def _number(name: str, value, *, positive: bool = False) -> float:
    if isinstance(value, (bool, str, bytes)):
        # float("0.25") would succeed and leave a string in the frozen dataclass
        raise ParameterError(f"`{name}` must be a number (got {value!r})")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"`{name}` must be a number (got {value!r})") from None
    if not math.isfinite(v):
        raise ParameterError(f"`{name}` must be finite (got {v})")
    if v < 0 or (positive and v == 0):
        raise ParameterError(f"`{name}` must be {'positive' if positive else 'non-negative'} (got {v:g})")
    return v


@dataclass(frozen=True)
class PreviewSensor:
    """Settings of a preview sensor (SI units; names carry them).

    Parameters
    ----------
    lookahead_s : float
        How far ahead the sensor reads the road, as time [s] (distance / speed);
        0 < lookahead_s <= 2 s.
    height_noise_rms_m : float
        RMS of the white height noise of one scan [m] (0: noise-free).
    bias_m : float
        Constant height offset of every scan [m] (any sign).
    latency_s : float
        Time from a scan to its arrival at the controller [s], below ``lookahead_s``.
    sample_time_s : float
        Time between scans [s] (> 0).
    dropout_rate_per_s : float
        Rate of lost scans [1/s] (0: none).
    seed : int
        Seed of the noise and dropout streams (combined with the road's seed).
    """

    lookahead_s: float = 0.25
    height_noise_rms_m: float = 0.0
    bias_m: float = 0.0
    latency_s: float = 0.0
    sample_time_s: float = 1e-3
    dropout_rate_per_s: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        look = _number("lookahead_s", self.lookahead_s, positive=True)
        if look > MAX_LOOKAHEAD_S:
            raise ParameterError(f"`lookahead_s` = {look:g} s exceeds {MAX_LOOKAHEAD_S:g} s; give seconds "
                                 "(distance / speed), e.g. 0.25")
        plausible("height_noise_rms_m", _number("height_noise_rms_m", self.height_noise_rms_m), "road_height")
        if isinstance(self.bias_m, bool) or not isinstance(self.bias_m, (int, float)) \
                or not math.isfinite(self.bias_m):
            raise ParameterError(f"`bias_m` must be a finite number of metres (got {self.bias_m!r})")
        plausible("bias_m", self.bias_m, "road_height")
        lat = _number("latency_s", self.latency_s)
        if lat >= look:
            raise ParameterError(f"`latency_s` = {lat:g} s must be below `lookahead_s` = {look:g} s "
                                 "(a scan would arrive after the wheel has passed)")
        plausible("sample_time_s", _number("sample_time_s", self.sample_time_s, positive=True), "scan_period")
        _number("dropout_rate_per_s", self.dropout_rate_per_s)
        if not isinstance(self.seed, (int, np.integer)) or isinstance(self.seed, bool) or self.seed < 0:
            raise ParameterError(f"`seed` must be a non-negative integer (got {self.seed!r})")

    @property
    def dropout_probability(self) -> float:
        """Probability that one scan is lost: 1 - exp(-rate T_s)."""
        return -math.expm1(-self.dropout_rate_per_s * self.sample_time_s)

    def samples(self, control_dt: float) -> tuple[int, int, int]:
        """(look-ahead, latency, scan period) in controller samples.

        Raises
        ------
        ParameterError
            When a time is not a whole number of controller samples (to 1e-6).
        """
        if not (isinstance(control_dt, (int, float)) and math.isfinite(control_dt) and control_dt > 0):
            raise ParameterError(f"`control_dt` must be a positive number of seconds (got {control_dt!r})")
        out = []
        for name in ("lookahead_s", "latency_s", "sample_time_s"):
            v = getattr(self, name) / control_dt
            n = int(round(v))
            if abs(n - v) > 1e-6 * max(1.0, v):
                raise ParameterError(f"`{name}` = {getattr(self, name):g} s is not a whole number of controller "
                                     f"samples of {control_dt:g} s; round it")
            out.append(n)
        if out[2] < 1:
            raise ParameterError(f"`sample_time_s` must be at least the controller sample {control_dt:g} s")
        return out[0], out[1], out[2]

    def describe(self) -> dict:
        """The settings, JSON-ready (keys as in the TOML table)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class PreviewWindows:
    """What the law sees at every controller sample.

    Attributes
    ----------
    heights_m : ndarray, (K, n_ahead + 1)
        ``heights_m[k, i]``: the height the law is given at sample k for the road
        point the wheel reaches at sample k + i [m].
    fresh : ndarray of bool, (K, n_ahead + 1)
        True where that value is the scan covering the point (arrived, not
        lost); False where it is held from an earlier scan (or 0 m before any).
    scan_lost : ndarray of bool, (J,)
        Which scans were dropped, or read past the end of the road given.
    control_dt : float
        Controller sample [s].
    """

    heights_m: np.ndarray
    fresh: np.ndarray
    scan_lost: np.ndarray
    control_dt: float

    @property
    def n_ahead(self) -> int:
        """Window length minus one, in controller samples."""
        return self.heights_m.shape[1] - 1


@dataclass(frozen=True)
class PreviewTrack:
    """The scans of one record, as the simulator keeps them.

    Attributes
    ----------
    heights_m : ndarray, (J,)
        Height the controller holds for scan j [m]: the scan itself when it was
        not lost, else the newest earlier good scan (0 m before the first).
    good : ndarray, (J,)
        1.0 where scan j arrived intact, 0.0 where it was lost.
    n_look, n_lat, n_ts : int
        Look-ahead, latency and scan period in controller samples.
    """

    heights_m: np.ndarray
    good: np.ndarray
    n_look: int
    n_lat: int
    n_ts: int


def preview_track(road_m, control_dt: float, sensor: PreviewSensor, road_seed: int = 0, *,
                  n_samples: int | None = None) -> PreviewTrack:
    """The scans a preview sensor takes of a road-height record.

    Parameters
    ----------
    road_m : array, (K,)
        Road height under the wheel at controller samples 0 .. K-1 [m]: the
        record, and past its end as far as the road goes on (the engines give
        the record plus the look-ahead, so that the last scans read the road
        the wheel would meet next).
    control_dt : float
        Controller sample time [s]; the sensor's times must be whole multiples.
    sensor : PreviewSensor
        The sensor.
    road_seed : int
        The road's seed (combined with ``sensor.seed``).
    n_samples : int, optional
        Controller samples of the record (default K): the scans are the ones
        taken at samples 0 .. n_samples - 1.

    Returns
    -------
    PreviewTrack
        A scan of a point past the end of ``road_m`` has no road to read: it
        counts as lost (``good`` 0), so the windows hold the newest earlier
        scan there and flag it held (until 2026-12-18 such a scan read the last
        height and was flagged fresh).
    """
    if not isinstance(sensor, PreviewSensor):
        raise ParameterError(f"`sensor` must be a PreviewSensor (got {type(sensor).__name__})")
    z = np.asarray(road_m, dtype=float)
    if z.ndim != 1 or z.size == 0 or not np.all(np.isfinite(z)):
        raise ParameterError("`road_m` must be a non-empty 1-D array of finite heights [m]")
    if not isinstance(road_seed, (int, np.integer)) or isinstance(road_seed, bool) or road_seed < 0:
        raise ParameterError(f"`road_seed` must be a non-negative integer (got {road_seed!r})")
    K = z.size
    if n_samples is None:
        n_samples = K
    if not isinstance(n_samples, (int, np.integer)) or isinstance(n_samples, bool) or not 1 <= n_samples <= K:
        raise ParameterError(f"`n_samples` must be a whole number of samples in 1 .. {K} (got {n_samples!r})")
    n_look, n_lat, n_ts = sensor.samples(control_dt)
    J = (int(n_samples) - 1) // n_ts + 1            # scans taken during the record
    noise_rng, drop_rng = (np.random.default_rng(s) for s in
                           np.random.SeedSequence([int(sensor.seed), int(road_seed)]).spawn(2))
    noise = noise_rng.standard_normal(J)
    pos = np.arange(J) * n_ts + n_look              # road sample each scan reads
    # A scan past the end of the road it was given read nothing: lost.
    lost = (drop_rng.random(J) < sensor.dropout_probability) | (pos >= K)
    scan = z[np.minimum(pos, K - 1)] + sensor.bias_m + sensor.height_noise_rms_m * noise
    # The newest good scan at or before each scan (-1: none yet).
    last_good = np.maximum.accumulate(np.where(lost, -1, np.arange(J)))
    held = np.where(last_good >= 0, scan[np.maximum(last_good, 0)], 0.0)
    return PreviewTrack(held, (~lost).astype(float), int(n_look), int(n_lat), int(n_ts))


def read_ahead(stream, n: int) -> np.ndarray:
    """The next ``n`` heights of a road ``stream`` past the record, for the preview
    sensor's last scans: (n,) from a road's stream, (tracks, n) from a vehicle's
    :class:`~mrsuspension.vehicle.roads.TrackFeeder`. None (a zero-length last axis)
    when the road refuses to be read there (a :class:`mrsuspension.roads.SampledRoad` with
    ``extrapolate="error"``), and only the samples before the first non-finite one (of
    any track): the scans of the points left out count as lost (:func:`preview_track`)."""
    if n <= 0:
        return np.zeros(0)
    try:
        more = np.asarray(stream.next(n), dtype=float)
    except (ValueError, ParameterError):
        return np.zeros(0)
    good = np.isfinite(more).reshape(-1, more.shape[-1]).all(axis=0)
    return more if good.all() else more[..., :int(np.argmin(good))]


def road_seed(road) -> int:
    """The seed a road's preview scans are drawn with: the road's own ``seed``
    (random roads), else 0 (deterministic roads: bump, sines, records)."""
    seed = getattr(road, "seed", 0)
    return int(seed) if isinstance(seed, (int, np.integer)) and seed >= 0 else 0


def stack_tracks(tracks: dict, shape: tuple) -> tuple:
    """The tracks of a batch as the engines' arrays.

    ``tracks`` maps an index into ``shape`` (a scenario, or a scenario and a
    corner) to its :class:`PreviewTrack`. Returns ``(heights, good, look, lat,
    ts, width)``: ``heights``/``good`` of shape ``shape + (J,)`` (J the longest
    track; a shorter one holds its last scan), ``look`` (-1 where there is no
    track), ``lat``, ``ts`` int64 of ``shape``, and ``width`` the largest
    window's points (0 when there is no track).
    """
    J = max((t.heights_m.size for t in tracks.values()), default=1)
    heights, good = np.zeros(shape + (J,)), np.zeros(shape + (J,))
    look = np.full(shape, -1, dtype=np.int64)
    lat, ts = np.zeros(shape, dtype=np.int64), np.ones(shape, dtype=np.int64)
    for key, t in tracks.items():
        heights[key][:t.heights_m.size] = t.heights_m
        heights[key][t.heights_m.size:] = t.heights_m[-1]
        good[key][:t.good.size] = t.good
        look[key], lat[key], ts[key] = t.n_look, t.n_lat, t.n_ts
    width = int(look.max()) + 1 if tracks else 0
    return heights, good, look, lat, ts, width


def preview_windows(road_m, control_dt: float, sensor: PreviewSensor, road_seed: int = 0, *,
                    n_samples: int | None = None) -> PreviewWindows:
    """The preview window of every controller sample of a road-height record.

    Arguments as :func:`preview_track` (windows for the ``n_samples`` samples of
    the record; points past the end of ``road_m`` hold the newest earlier scan,
    flagged held). Returns the heights and flags (:class:`PreviewWindows`): the
    same values as :func:`mrsuspension.control.preview.write_window` gives the
    law sample by sample, computed for the whole record at once.
    """
    tr = preview_track(road_m, control_dt, sensor, road_seed, n_samples=n_samples)
    n_look, n_lat, n_ts = tr.n_look, tr.n_lat, tr.n_ts
    K = np.asarray(road_m).size if n_samples is None else int(n_samples)
    J = tr.heights_m.size
    k = np.arange(K)[:, None]
    cover = np.floor_divide(k + np.arange(n_look + 1)[None, :] - n_look, n_ts)
    arrived = np.minimum(np.floor_divide(k - n_lat, n_ts), J - 1)
    use = np.minimum(cover, arrived)
    heights = np.where(use >= 0, tr.heights_m[np.clip(use, 0, J - 1)], 0.0)
    fresh = (cover >= 0) & (cover <= arrived) & (tr.good[np.clip(cover, 0, J - 1)] > 0)
    return PreviewWindows(heights, fresh, tr.good == 0.0, float(control_dt))


_KEYS = tuple(f.name for f in fields(PreviewSensor))


def parse_preview_sensor(data, *, source: str = "<preview>") -> PreviewSensor:
    """A :class:`PreviewSensor` from a parsed TOML document with a ``[preview]`` table.

    Unknown keys (top level or in the table) are refused by name.
    """
    if not isinstance(data, dict):
        raise ParameterError(f"{source}: expected a TOML document with a [preview] table")
    extra = sorted(set(data) - {"preview"})
    if extra:
        raise ParameterError(f"{source}: unknown key {extra[0]!r}; a preview-sensor file has one [preview] table")
    table = data.get("preview")
    if not isinstance(table, dict):
        raise ParameterError(f"{source}: missing [preview] table (keys: {', '.join(_KEYS)})")
    bad = sorted(set(table) - set(_KEYS))
    if bad:
        raise ParameterError(f"{source}: unknown key `preview.{bad[0]}`; known: {', '.join(_KEYS)}")
    try:
        return PreviewSensor(**table)
    except ParameterError as exc:
        raise ParameterError(f"{source}: {exc}") from None


def load_preview_sensor(path) -> PreviewSensor:
    """Read a preview-sensor TOML file (``examples/preview_250ms.toml``)."""
    from ._files import read_text
    path = Path(path)
    if not path.is_file():
        raise ParameterError(f"preview-sensor file {path} " + ("is a directory" if path.is_dir() else "not found")
                             + "; give an existing TOML file")
    try:
        data = tomllib.loads(read_text(path, "preview-sensor file"))
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: not valid TOML ({exc})") from None
    return parse_preview_sensor(data, source=str(path))
