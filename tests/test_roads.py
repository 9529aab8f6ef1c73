"""Roads: Eq. 21 bump, Eq. 22 random road, ISO 8608 classes, replay, streams.

Sources of the reference values:

* Eq. 21 and Eq. 22 of Zhu et al. (2022), re-implemented here independently.
* ISO 8608:2016, class geometric means G_d(n0) (A 16e-6, B 64e-6, C 256e-6 m^3,
  x4 per class, n0 = 0.1 cycles/m) and the spectrum G_d(n0) (n/n0)^-2.
* Analytic spectra of the first-order (Ornstein-Uhlenbeck) filter
  dz = -a z dt + b w dt: S(f) = b^2 / ((2 pi f)^2 + a^2) for w of unit
  one-sided PSD (docs/errata.md §6).
* Welch PSD estimates from scipy.signal.welch.

PSD acceptance: level within +-10 % and log-log slope within
+-0.1 over the band. "Level" is the geometric mean of estimate/target over
the band. With ~115 Hann segments at 50 % overlap, one Welch bin has a
relative standard deviation of ~0.1; the mean of the log over ~100 bins
(about half of them independent) has a standard deviation of ~1.5 %, so
+-10 % is a > 6 sigma bound and the test does not flake, yet a factor-2 error
in the noise scaling (N(0,1)/sqrt(dt) instead of /sqrt(2 dt)) or the class
upper bound used as the mean (x2) fails it by far.
"""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.integrate import quad
from scipy.signal import welch

from mrsuspension.roads import (
    DEFAULT_ISO_METHOD,
    ROAD_SPECS,
    ROAD_TYPES,
    ISO8608_CLASSES,
    Bump,
    Eq22Road,
    FilteredNoiseRoad,
    ISO8608Road,
    RoadStream,
    SampledRoad,
    ZeroRoad,
    iso8608_spatial_psd,
    make_road,
    unit_white_noise,
)


def _psd_errors(road, fs: float, duration: float, band: tuple[float, float], nperseg: int):
    """(level error, estimated slope, target slope) of a generated record."""
    z = road.sample(int(duration * fs), 1.0 / fs)
    f, p = welch(z, fs=fs, nperseg=nperseg)
    m = (f >= band[0]) & (f <= band[1])
    target = road.psd(f[m])
    level = math.exp(np.mean(np.log(p[m] / target))) - 1.0
    slope = np.polyfit(np.log10(f[m]), np.log10(p[m]), 1)[0]
    target_slope = np.polyfit(np.log10(f[m]), np.log10(target), 1)[0]
    return level, slope, target_slope


# Filtered roads: fs = 400 Hz keeps the aliases of the f^-2 spectrum below 0.3 %
# at 10 Hz; 600 s in 10.24 s segments gives ~115 averages.
FILTERED = [
    Eq22Road(seed=1, initial="stationary"),
    FilteredNoiseRoad(road_class="B", seed=2, initial="stationary"),
    FilteredNoiseRoad(road_class="E", speed=10.0, seed=3, initial="stationary"),
    ISO8608Road(road_class="C", method="filtered", seed=4, initial="stationary"),
]
# Harmonic / IFFT roads are band-limited to n_max v = 56.6 Hz < fs/2 = 100 Hz.
SYNTHESISED = [
    ISO8608Road(road_class="C", method="harmonic", seed=5),
    ISO8608Road(road_class="A", method="harmonic", speed=25.0, seed=6),
    ISO8608Road(road_class="C", method="ifft", seed=7),
    ISO8608Road(road_class="H", method="ifft", seed=8),
]


@pytest.mark.parametrize("road", FILTERED, ids=lambda r: f"{type(r).__name__}-{getattr(r, 'road_class', '')}")
def test_filtered_roads_hit_their_target_psd(road):
    level, slope, target_slope = _psd_errors(road, 400.0, 600.0, (0.5, 10.0), 4096)
    assert abs(level) < 0.10, f"PSD level off by {level:+.1%}"
    assert abs(slope - target_slope) < 0.1
    # Above the cut-on the first-order spectrum is the ISO f^-2 law.
    assert abs(target_slope + 2.0) < 0.1


@pytest.mark.parametrize("road", SYNTHESISED, ids=lambda r: f"{r.method}-{r.road_class}")
def test_synthesised_iso_roads_hit_iso8608_psd(road):
    level, slope, target_slope = _psd_errors(road, 200.0, 600.0, (0.5, 20.0), 2048)
    assert abs(level) < 0.10, f"PSD level off by {level:+.1%}"
    assert abs(slope - target_slope) < 0.1
    assert target_slope == pytest.approx(-road.waviness, abs=1e-9)


@settings(max_examples=8, deadline=None, derandomize=True)
@given(road_class=st.sampled_from("ABCDEFGH"), speed=st.floats(5.0, 40.0), seed=st.integers(0, 2**32))
def test_filtered_iso_road_hits_its_psd_at_any_class_speed_and_seed(road_class, speed, seed):
    # Property form of the PSD check: the level error has a standard
    # deviation of ~1.1 % and the slope error ~0.024 over 20 seeds, so the
    # +-10 % / +-0.1 bounds are > 4 sigma for any seed.
    road = FilteredNoiseRoad(road_class=road_class, speed=speed, seed=seed, initial="stationary")
    level, slope, target_slope = _psd_errors(road, 400.0, 600.0, (0.5, 10.0), 4096)
    assert abs(level) < 0.10
    assert abs(slope - target_slope) < 0.1


def test_iso_psd_is_the_class_spectrum_in_time():
    # ISO 8608: G_d(n) = G_d(n0) (n/n0)^-2, and S(f) = G_d(f/v)/v for f = n v.
    road = ISO8608Road(road_class="D", speed=15.0, method="harmonic")
    f = np.array([1.0, 3.0, 10.0])
    n = f / 15.0
    np.testing.assert_allclose(road.psd(f), 1024e-6 * (n / 0.1) ** -2 / 15.0, rtol=1e-12)
    assert road.psd(np.array([0.1, 60.0])).tolist() == [0.0, 0.0]  # outside 0.011-2.83 1/m


def test_iso_class_values_are_geometric_means():
    # ISO 8608 Table (class geometric means), x4 per class from A = 16e-6 m^3.
    assert ISO8608_CLASSES["A"] == pytest.approx(16e-6)
    assert ISO8608_CLASSES["B"] == pytest.approx(64e-6)
    assert ISO8608_CLASSES["C"] == pytest.approx(256e-6)
    assert ISO8608_CLASSES["H"] == pytest.approx(16e-6 * 4 ** 7)
    assert FilteredNoiseRoad().Gd_n0 == pytest.approx(64e-6)  # default class B
    assert ISO8608Road().Gd_n0 == pytest.approx(256e-6)  # default class C


def test_eq22_as_printed_is_100_times_the_iso_class_b_road():
    # docs/errata.md §6: Eq. 22 lacks the n0 = 0.1 factor, so its PSD is 1/n0^2
    # above both cut-ons (g0 = 0.1 Hz, n00 v = 0.22 Hz).
    f = np.array([5.0, 10.0, 20.0])
    ratio = Eq22Road().psd(f) / FilteredNoiseRoad(road_class="B").psd(f)
    np.testing.assert_allclose(ratio, 100.0, rtol=3e-3)
    # Eq. 22 analytic form: S = b^2/((2 pi f)^2 + a^2) with a = 2 pi g0, b = 2 pi sqrt(G0 v).
    a, b = 2 * np.pi * 0.1, 2 * np.pi * math.sqrt(64e-6 * 20.0)
    np.testing.assert_allclose(Eq22Road().psd(f), b ** 2 / ((2 * np.pi * f) ** 2 + a ** 2), rtol=1e-12)


def test_harmonic_variance_is_the_band_integral_of_the_iso_psd():
    road = ISO8608Road(road_class="C", method="harmonic", n_harmonics=200)
    _, amp, _ = road._harmonics()
    band, _ = quad(lambda n: iso8608_spatial_psd(np.array([n]), 256e-6)[0], 0.011, 2.83, limit=200)
    assert np.sum(amp ** 2 / 2) == pytest.approx(band, rel=1e-9)


def test_stationary_variance_of_filtered_road():
    # Analytic stationary variance b^2/(4a); 200 independent records of 1 sample
    # after the start would be slow, so check the record's own variance over
    # 2000 s (correlation time 1/a = 0.72 s, ~1400 independent values: 4 % std).
    road = FilteredNoiseRoad(road_class="C", seed=11, initial="stationary")
    z = road.sample(200_000, 0.01)
    assert np.var(z) == pytest.approx(road.variance, rel=0.2)
    a = 2 * np.pi * 0.011 * 20.0
    b = 2 * np.pi * 0.1 * math.sqrt(256e-6 * 20.0)
    assert road.variance == pytest.approx(b * b / (4 * a), rel=1e-12)


def test_unit_white_noise_has_unit_one_sided_psd():
    rng = np.random.Generator(np.random.PCG64(0))
    fs = 100.0
    w = unit_white_noise(200_000, 1 / fs, rng)
    f, p = welch(w, fs=fs, nperseg=1024)
    assert np.mean(p[1:-1]) == pytest.approx(1.0, rel=0.03)


# -- Eq. 21 ------------------------------------------------------------------
def test_bump_is_bit_exact_against_eq21():
    lam, l, v = 0.06, 2.0, 40 / 3.6  # Eq. 21 and Section VI: 40 km/h
    dt = 5e-5
    t = np.arange(40_000) * dt
    ref = np.where(t <= l / v, lam / 2 * (1 - np.cos(2 * np.pi * v / l * t)), 0.0)
    z = Bump().sample(t.size, dt)
    assert np.array_equal(z, ref)
    assert z.max() == pytest.approx(lam, rel=1e-6)  # crest at t = l/(2v)
    assert np.all(z[t > l / v] == 0.0)


def test_bump_start_delays_eq21():
    start, dt = 0.5, 1e-4
    t = np.arange(20_000) * dt
    tau = t - start
    lam, l, v = 0.06, 2.0, 40 / 3.6
    ref = np.where((tau >= 0) & (tau <= l / v), lam / 2 * (1 - np.cos(2 * np.pi * v / l * tau)), 0.0)
    bump = Bump(start=start)
    assert np.array_equal(bump.sample(t.size, dt), ref)
    assert bump.end == pytest.approx(start + l / v)


# -- streams and seeds ---------------------------------------------------------
ALL_ROADS = [
    Bump(start=0.01),
    Eq22Road(seed=3),
    FilteredNoiseRoad(seed=4, initial="stationary"),
    ISO8608Road(seed=5, method="harmonic", n_harmonics=300),
    ISO8608Road(seed=6, method="ifft", length=500.0),
    SampledRoad(time=[0.0, 0.1, 0.3], height=[0.0, 0.01, -0.02]),
    ZeroRoad(),
]


@pytest.mark.parametrize("road", ALL_ROADS, ids=lambda r: type(r).__name__)
@pytest.mark.parametrize("chunks", [[1] * 50 + [3950], [0, 7, 0, 513, 1, 2048, 1431], [4000]])
def test_streams_do_not_depend_on_chunking(road, chunks):
    dt = 5e-5
    whole = road.sample(4000, dt)
    stream = road.stream(dt)
    assert isinstance(stream, RoadStream)
    parts = np.concatenate([stream.next(n) for n in chunks])
    assert np.array_equal(parts, whole)


@pytest.mark.parametrize("cls", [Eq22Road, FilteredNoiseRoad,
                                 lambda seed: ISO8608Road(seed=seed, method="harmonic"),
                                 lambda seed: ISO8608Road(seed=seed, method="ifft")])
def test_seed_gives_the_same_road_and_different_seeds_differ(cls):
    a = cls(seed=42).sample(5000, 1e-3)
    assert np.array_equal(a, cls(seed=42).sample(5000, 1e-3))
    assert not np.allclose(a, cls(seed=43).sample(5000, 1e-3))


def test_seed_gives_the_same_road_in_another_process():
    import hashlib
    specs = ("eq22", "iso-C", "iso-C:harmonic", "iso-B:ifft")
    code = ("import hashlib; from mrsuspension.roads import make_road\n"
            f"for s in {specs!r}:\n"
            "    print(hashlib.sha256(make_road(s, seed=9).sample(3000, 5e-5).tobytes()).hexdigest())")
    here = [hashlib.sha256(make_road(s, seed=9).sample(3000, 5e-5).tobytes()).hexdigest() for s in specs]
    there = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True).stdout.split()
    assert here == there


def test_initial_zero_starts_flat_and_stationary_does_not():
    assert Eq22Road(seed=1).sample(3, 1e-3)[0] == 0.0
    assert FilteredNoiseRoad(seed=1, initial="stationary").sample(3, 1e-3)[0] != 0.0


def test_ifft_road_repeats_after_its_length():
    road = ISO8608Road(method="ifft", length=100.0, speed=20.0, seed=1)
    dt = 1e-3
    z = road.sample(10_000, dt)  # 10 s = 2 periods of 100 m / 20 m/s
    np.testing.assert_allclose(z[5000:], z[:5000], atol=1e-12)


def test_sampled_road_interpolates_and_extrapolates():
    road = SampledRoad(time=[0.0, 1.0, 2.0], height=[0.0, 0.1, 0.0])
    z = road.sample(5, 0.5)  # t = 0, .5, 1, 1.5, 2
    np.testing.assert_allclose(z, [0.0, 0.05, 0.1, 0.05, 0.0], atol=1e-15)
    held = SampledRoad(time=[0.5, 1.0], height=[0.2, 0.4]).sample(4, 0.5)
    np.testing.assert_allclose(held, [0.2, 0.2, 0.4, 0.4])
    zero = SampledRoad(time=[0.5, 1.0], height=[0.2, 0.4], extrapolate="zero").sample(4, 0.5)
    np.testing.assert_allclose(zero, [0.0, 0.2, 0.4, 0.0])
    strict = SampledRoad(time=[0.0, 1.0], height=[0.2, 0.4], extrapolate="error").stream(0.5)
    strict.next(3)
    with pytest.raises(ValueError, match="record covers"):
        strict.next(1)


def test_zero_road():
    assert np.array_equal(ZeroRoad().sample(10, 1e-3), np.zeros(10))
    assert np.array_equal(ZeroRoad().psd([1.0, 2.0]), np.zeros(2))


# -- make_road -----------------------------------------------------------------
def test_make_road_parses_specs():
    assert make_road("bump") == Bump()
    assert make_road("Bump", speed=10.0) == Bump(speed=10.0)
    assert make_road("eq22", seed=3) == Eq22Road(seed=3)
    assert make_road("eq22") == Eq22Road()
    # One default ISO method at every door: the CLI name and the API class agree.
    assert make_road("iso-C") == ISO8608Road(road_class="C") == ISO8608Road(road_class="C", method="filtered")
    assert ISO8608Road().method == DEFAULT_ISO_METHOD == "filtered"
    assert make_road("iso-h:harmonic", speed=30.0, seed=2) == ISO8608Road(
        road_class="H", method="harmonic", speed=30.0, seed=2)
    assert make_road("iso-A:ifft").method == "ifft"
    assert make_road("zero") == ZeroRoad()


def test_random_is_a_deprecated_alias_of_eq22():
    with pytest.warns(DeprecationWarning, match="'random' is deprecated.*'eq22'"):
        assert make_road("random", seed=3) == Eq22Road(seed=3)


def test_road_types_table_builds_the_short_names():
    """One table of road types; every short name builds one of its classes."""
    for spec in ROAD_SPECS:
        assert type(make_road(spec)) in ROAD_TYPES.values()
    assert ROAD_TYPES["eq22"] is Eq22Road


@pytest.mark.parametrize("spec", ["gravel", "iso-Z", "iso-C:fft", "bump:harmonic", "random:x", ""])
def test_make_road_rejects_unknown_specs(spec):
    with pytest.raises(ValueError, match=r"`road`.*valid: bump, eq22, iso-A"):
        make_road(spec)


# -- bad input -----------------------------------------------------------------
@pytest.mark.parametrize("build, exc, match", [
    (lambda: Bump(speed=-1.0), ValueError, "`speed` must be positive"),
    (lambda: Bump(height=float("nan")), ValueError, "`height` must be finite"),
    (lambda: Bump(start=-0.1), ValueError, "`start` must be non-negative"),
    (lambda: Eq22Road(G0=0.0), ValueError, "`G0` must be positive"),
    (lambda: Eq22Road(g0=float("inf")), ValueError, "`g0` must be finite"),
    (lambda: Eq22Road(seed=-1), ValueError, "`seed` must be a non-negative integer"),
    (lambda: Eq22Road(seed=1.5), TypeError, "`seed` must be a non-negative integer"),
    (lambda: Eq22Road(initial="warm"), ValueError, "`initial` must be"),
    (lambda: FilteredNoiseRoad(road_class="Z"), ValueError, "`road_class` must be one of"),
    (lambda: FilteredNoiseRoad(road_class="B", Gd_n0=1e-4), ValueError, "either `road_class` or `Gd_n0`"),
    (lambda: FilteredNoiseRoad(Gd_n0=-1e-4), ValueError, "`Gd_n0` must be positive"),
    (lambda: FilteredNoiseRoad(n00=0.0), ValueError, "`n00` must be positive"),
    (lambda: ISO8608Road(method="wavelet"), ValueError, "`method` must be one of"),
    (lambda: ISO8608Road(n_min=3.0), ValueError, "`n_min` must be below `n_max`"),
    (lambda: ISO8608Road(n_harmonics=0), ValueError, "`n_harmonics` must be an integer >= 1"),
    (lambda: ISO8608Road(method="filtered", waviness=2.5), ValueError, "`waviness` must be 2"),
    (lambda: ISO8608Road(method="ifft", length=0.1), ValueError, "`length`"),
    (lambda: SampledRoad(time=[0.0, 0.0, 1.0], height=[0, 0, 0]), ValueError, "strictly increasing"),
    (lambda: SampledRoad(time=[0.0, 1.0], height=[0.0]), ValueError, "`height` must have the shape"),
    (lambda: SampledRoad(time=[0.0, 1.0], height=[0.0, np.nan]), ValueError, "`height` must contain only finite"),
    (lambda: SampledRoad(time=[0.0], height=[0.0]), ValueError, "at least 2 samples"),
    (lambda: make_road("bump", speed=0.0), ValueError, "`speed` must be positive"),
    (lambda: make_road(3), TypeError, "`road` must be a string"),
    (lambda: make_road("iso-Z"), ValueError, "`road` 'iso-Z' is unknown"),
    (lambda: make_road("iso-C", seed=-1), ValueError, "`seed` must be a non-negative integer"),
    (lambda: make_road("iso-C", seed="3"), TypeError, "`seed` must be a non-negative integer"),
    (lambda: make_road("eq22", seed=2 ** 64), ValueError, "`seed` must be below 2\\*\\*64"),
    (lambda: Bump().stream(0.0), ValueError, "`dt` must be positive"),
    (lambda: Eq22Road().stream(-1e-3), ValueError, "`dt` must be positive"),
    (lambda: ISO8608Road().stream(float("nan")), ValueError, "`dt` must be finite"),
    (lambda: Bump().stream(1e-3).next(-1), ValueError, "`n` must be an integer >= 0"),
    (lambda: Eq22Road().stream(1e-3).next(2.0), TypeError, "`n` must be an integer"),
    (lambda: Eq22Road().psd([-1.0]), ValueError, "`f` must be non-negative"),
])
def test_bad_input_is_rejected(build, exc, match):
    from mrsuspension.errors import ParameterError
    with pytest.raises(exc, match=match) as info:
        build()
    assert isinstance(info.value, ParameterError)      # the API's refusal, not a bare ValueError


def test_vectorised_normals_are_the_scalar_draws_bit_for_bit():
    """``counter_rng.standard_normals`` (the fast path and the first rounds of the
    ziggurat's rejection loop on arrays) gives every draw exactly as the scalar
    ``standard_normal`` (the reference the compiled kernels run), over 60000 draws
    of two streams: 898 fast-path rejections, 16 of them in the tail layer and
    394 after a failed first wedge test (counted when this test was written)."""
    from mrsuspension import counter_rng as c
    for seed, key, j0 in ((3, 0, 0), (11, 1, 10 ** 9)):
        base = c.stream_base(seed, key)
        got = c.standard_normals(base, j0, 30000)
        with np.errstate(over="ignore"):
            want = np.array([c.standard_normal(base, np.uint64(j0 + m)) for m in range(30000)])
            _, fast = c.normal_fast(base, np.arange(j0, j0 + 30000, dtype=np.uint64))
        assert (~fast).sum() > 200
        np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("name", ["eq22", "iso-C", "iso-B"])
def test_short_reads_of_a_filtered_noise_road_equal_one_long_read_to_the_bit(name, monkeypatch):
    """The filtered-noise recurrence z_{j+1} = phi z_j + sigma e_j runs, in a process
    without numba, in a Python loop for short reads and in scipy.signal.lfilter for
    long ones: the same two roundings per sample, so reading 2e4 samples in short
    chunks or at once gives the same bits (the reference is scipy's lfilter on the
    long read)."""
    from mrsuspension.roads import _OU_LOOP_SAMPLES
    monkeypatch.delitem(sys.modules, "numba", raising=False)
    road = make_road(name, speed=20.0, seed=11)
    short, whole = road.stream(5e-5), road.stream(5e-5)
    parts = [short.next(1)] + [short.next(997) for _ in range(20)] + [short.next(20_000 - 1 - 20 * 997)]
    long = whole.next(20_000)
    assert 20_000 > _OU_LOOP_SAMPLES >= 997
    np.testing.assert_array_equal(np.concatenate(parts), long)
    assert np.array_equal(short.next(5), whole.next(5))


@pytest.mark.parametrize("name", ["eq22", "iso-C", "iso-B"])
def test_compiled_road_reads_are_the_numpy_streams_bits(name, monkeypatch):
    """In a process that has loaded numba a filtered-noise road is read by the compiled
    ``counter_rng.ou_segment`` (the draws and the recurrence in one loop); without numba
    by ``standard_normals`` and the Python loop or scipy's lfilter. The same reads give
    the same bits: 6e4 samples in chunks of 1 to 3e4, past the ziggurat's rejected and
    tail draws (the reference is the numpy path, which the test above ties to lfilter)."""
    pytest.importorskip("numba")
    road = make_road(name, speed=20.0, seed=5)
    sizes = [1, 997, 9000, 30_000, 20_002]
    compiled = road.stream(5e-5)
    got = np.concatenate([compiled.next(k) for k in sizes])
    monkeypatch.delitem(sys.modules, "numba")
    numpy_path = road.stream(5e-5)
    want = np.concatenate([numpy_path.next(k) for k in sizes])
    np.testing.assert_array_equal(got, want)


def test_class_roads_survive_dataclasses_replace():
    # A class road holds both road_class and its Gd_n0 after construction, which
    # replace() passes back: it raised "not both"; a disagreeing pair still raises.
    from dataclasses import replace
    for road in (ISO8608Road(road_class="C", seed=1), FilteredNoiseRoad(road_class="D", seed=1)):
        other = replace(road, seed=2)
        assert other.road_class == road.road_class and other.Gd_n0 == road.Gd_n0 and other.seed == 2
        np.testing.assert_array_equal(replace(road, seed=1).sample(64, 1e-3), road.sample(64, 1e-3))
        with pytest.raises(ValueError, match="not both"):
            replace(road, Gd_n0=1e-3)
    assert ISO8608Road(road_class="c", Gd_n0=256e-6).road_class == "C"
