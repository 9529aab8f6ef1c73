"""Metrics: peak and adjustment time, RMS, Welch PSD, H1 transfer, ISO 2631-1 Wk,
comfort classes, tyre-load indices.

Sources of the reference values:

* ISO 2631-1:1997 Table 3 (Wk weighting factors x 1000 at the nominal
  one-third-octave frequencies 0.1-80 Hz), Annex A Table A.2 (Wk parameters;
  the same table is reproduced as Table 3.1 "source: ISO 8041" in the Larson
  Davis HVM200 manual) and Annex C (comfort reactions).
* Analytic results: a decaying exponential reaches 5 % of its peak after
  tau ln 20; the RMS of a sine over whole periods is A/sqrt 2; white noise of
  variance s^2 at fs has one-sided PSD 2 s^2/fs; the time fraction with
  c sin(2 pi t) >= 1 is (pi - 2 asin(1/c)) / (2 pi).
* Independent computations: scipy.signal.freqz of the filter that made the
  output, for the H1 estimate; a plain Python scan of the band condition, for
  the settling time.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from mrsuspension.metrics import (
    COMFORT_BANDS,
    FrequencyResponse,
    Settling,
    comfort,
    comfort_class,
    first_mode_peak,
    peak,
    psd,
    rms,
    settling,
    tire_load_index,
    transfer_h1,
    weighted_rms,
    wk_analog,
    wk_filter,
    wk_response,
    wk_sos,
)
from mrsuspension.params import Vehicle

# ISO 2631-1:1997 Table 3, Wk column (factor x 1000), nominal band frequencies [Hz].
ISO2631_WK_TABLE = {
    0.1: 31.2, 0.125: 48.6, 0.16: 79.0, 0.2: 121, 0.25: 182, 0.315: 263, 0.4: 352,
    0.5: 418, 0.63: 459, 0.8: 477, 1.0: 482, 1.25: 484, 1.6: 494, 2.0: 531, 2.5: 631,
    3.15: 804, 4.0: 967, 5.0: 1039, 6.3: 1054, 8.0: 1036, 10.0: 988, 12.5: 902,
    16.0: 768, 20.0: 636, 25.0: 513, 31.5: 405, 40.0: 314, 50.0: 246, 63.0: 186, 80.0: 132,
}
F_TAB = np.array(list(ISO2631_WK_TABLE))
W_TAB = np.array(list(ISO2631_WK_TABLE.values())) / 1000.0


# -- Wk weighting ------------------------------------------------------------------
def test_wk_analogue_matches_iso2631_table3():
    # Table 3 prints three significant figures (a rounding of up to 0.4 % at
    # 0.132) at the nominal frequencies; 0.5 % allows that rounding and nothing
    # more (a wrong constant, e.g. f6 = f5, is off by a factor ~2).
    np.testing.assert_allclose(wk_response(F_TAB), W_TAB, rtol=5e-3)


def test_wk_transfer_function_agrees_with_its_sections():
    b, a = wk_analog()
    _, h = signal.freqs(b, a, worN=2 * np.pi * F_TAB)
    np.testing.assert_allclose(np.abs(h), wk_response(F_TAB), rtol=1e-10)


@pytest.mark.parametrize("fs, rtol", [(2000.0, 4e-3), (10_000.0, 2e-4)])
def test_digital_wk_follows_the_analogue_filter(fs, rtol):
    # Bilinear warping error grows as (f/fs)^2: 0.35 % at 80 Hz for fs = 2 kHz.
    _, h = signal.sosfreqz(wk_sos(fs), worN=F_TAB, fs=fs)
    np.testing.assert_allclose(np.abs(h), wk_response(F_TAB), rtol=rtol)
    np.testing.assert_allclose(np.abs(h), W_TAB, rtol=rtol + 5e-3)


def test_weighted_rms_of_a_sine_is_its_weight_times_rms():
    fs = 1000.0
    t = np.arange(int(30 * fs)) / fs
    for f0, weight in ((1.0, 0.482), (6.3, 1.054), (16.0, 0.768)):  # Table 3
        a = 2.0 * np.sin(2 * np.pi * f0 * t)
        # skip 10 s of the filter's start-up transient (slowest pole ~0.4 Hz)
        aw = weighted_rms(a, fs, start=10.0)
        assert aw == pytest.approx(weight * 2.0 / math.sqrt(2), rel=6e-3)


def test_wk_filter_is_batched_along_the_first_axis():
    rng = np.random.default_rng(0)
    a = rng.standard_normal((3, 4000))
    out = wk_filter(a, 1000.0)
    np.testing.assert_allclose(out[1], wk_filter(a[1], 1000.0), rtol=0, atol=1e-15)


@pytest.mark.parametrize("aw, labels", [
    (0.0, ("not uncomfortable",)),
    (0.2, ("not uncomfortable",)),
    (0.315, ("a little uncomfortable",)),
    (0.55, ("a little uncomfortable", "fairly uncomfortable")),
    (0.7, ("fairly uncomfortable",)),
    (0.9, ("fairly uncomfortable", "uncomfortable")),
    (1.4, ("uncomfortable", "very uncomfortable")),
    (2.2, ("very uncomfortable", "extremely uncomfortable")),
    (5.0, ("extremely uncomfortable",)),
])
def test_comfort_classes_of_iso2631_annex_c(aw, labels):
    assert comfort_class(aw) == labels


def test_comfort_bands_cover_every_value():
    edges = sorted({lo for lo, _, _ in COMFORT_BANDS} | {hi for _, hi, _ in COMFORT_BANDS if hi < math.inf})
    for x in np.concatenate([edges, np.linspace(0, 4, 81)]):
        assert 1 <= len(comfort_class(float(x))) <= 2


def test_comfort_reports_weighted_and_plain_rms():
    fs = 1000.0
    t = np.arange(int(20 * fs)) / fs
    a = np.vstack([0.3 * np.sin(2 * np.pi * 1.0 * t), 4.0 * np.sin(2 * np.pi * 6.3 * t)])
    c = comfort(a, fs, start=10.0)
    np.testing.assert_allclose(c.unweighted_rms, [0.3 / math.sqrt(2), 4.0 / math.sqrt(2)], rtol=1e-3)
    assert c.labels[0] == ("not uncomfortable",)  # 0.482 * 0.212 = 0.10
    assert c.labels[1] == ("extremely uncomfortable",)  # 1.054 * 2.83 = 2.98
    assert c.weighted_rms[1] == pytest.approx(1.054 * 4 / math.sqrt(2), rel=6e-3)


# -- peak and settling --------------------------------------------------------------
def test_settling_of_an_exponential_is_tau_ln20_from_the_start():
    # Analytic: e^{-(t - t0)/tau} leaves the +-5 % band for good at tau ln 20.
    tau, t0, dt = 0.2, 0.5, 1e-3
    t = np.arange(0, 3.0, dt)
    y = np.where(t >= t0, np.exp(-(t - t0) / tau), 0.0)
    s = settling(t, y, start=t0)
    assert isinstance(s, Settling) and s.success and s.status == "ok"
    assert s.peak == pytest.approx(1.0)
    assert s.peak_time == pytest.approx(t0)
    assert s.band == pytest.approx(0.05)
    # Linear interpolation of a convex curve: error below dt^2/(8 tau^2) relative.
    assert s.time == pytest.approx(tau * math.log(20.0), abs=1e-5)
    assert s.settled_at == pytest.approx(t0 + tau * math.log(20.0), abs=1e-5)
    assert s.start == t0


def test_settling_matches_a_plain_scan_of_the_band_condition():
    dt = 1e-3
    t = np.arange(0, 6.0, dt)
    y = np.exp(-0.8 * t) * np.sin(2 * np.pi * 1.3 * t) + 0.002 * np.cos(40 * t)
    s = settling(t, y, start=0.0, rel_band=0.05)
    band = 0.05 * np.max(np.abs(y))
    last_out = max(k for k in range(t.size) if abs(y[k]) > band)
    assert t[last_out] <= s.settled_at <= t[last_out + 1]


def test_settling_abs_band_floor_and_not_settled():
    t = np.linspace(0, 1, 101)
    y = 1e-6 * np.cos(2 * np.pi * 3 * t)  # tiny, never decays
    s = settling(t, y, start=0.0)
    assert not s.success and s.status == "not_settled" and math.isnan(s.time)
    s2 = settling(t, y, start=0.0, abs_band=1e-5)
    assert s2.success and s2.time == 0.0 and s2.band == 1e-5


def test_settling_is_batched_and_measured_after_start():
    dt = 1e-3
    t = np.arange(0, 4.0, dt)
    y = np.vstack([np.where(t >= s0, np.exp(-(t - s0) / 0.1), 0.0) for s0 in (0.2, 1.0)])
    y[:, 10] = 5.0  # a spike before both starts is ignored
    s = settling(t, y, start=1.0)
    assert s.time.shape == (2,)
    np.testing.assert_allclose(s.peak, [math.exp(-0.8 / 0.1), 1.0], rtol=1e-9)
    assert s.time[1] == pytest.approx(0.1 * math.log(20), abs=1e-5)


def test_peak_with_and_without_start():
    t = np.linspace(0, 1, 11)
    y = np.array([0, -3, 1, 2, 0, 0, 0, 0, 0, 0, 0.5])
    assert peak(y) == 3.0
    assert peak(y, t=t, start=0.25) == 2.0
    assert peak(np.vstack([y, 2 * y])).tolist() == [3.0, 6.0]


# -- RMS, PSD, H1 ------------------------------------------------------------------
def test_rms_of_a_sine_over_whole_periods():
    fs = 1000.0
    t = np.arange(2000) / fs
    y = 3.0 * np.sin(2 * np.pi * 5.0 * t)
    assert rms(y) == pytest.approx(3.0 / math.sqrt(2), rel=1e-12)
    z = np.concatenate([np.full(500, 100.0), y])
    assert rms(z, fs=fs, start=0.5) == pytest.approx(3.0 / math.sqrt(2), rel=1e-12)


def test_psd_of_white_noise_and_parseval():
    rng = np.random.default_rng(1)
    fs, sigma = 200.0, 0.3
    y = sigma * rng.standard_normal(200_000)
    sp = psd(y, fs, nperseg=512)
    assert np.mean(sp.pxx[1:-1]) == pytest.approx(2 * sigma ** 2 / fs, rel=0.02)
    # Integral of the PSD is the variance.
    assert np.sum(sp.pxx) * (sp.f[1] - sp.f[0]) == pytest.approx(sigma ** 2, rel=0.02)
    assert psd(y, fs, resolution=0.5).nperseg == 400


def _resonator(fs):
    # A body-mode-like resonance: 1.3 Hz, damping ratio 0.25 (bilinear, prewarped).
    wn, zeta = 2 * np.pi * 1.3, 0.25
    return signal.bilinear([wn ** 2], [1, 2 * zeta * wn, wn ** 2], fs=fs)


def test_h1_recovers_a_known_filter_with_output_noise():
    rng = np.random.default_rng(2)
    fs = 50.0
    b, a = _resonator(fs)
    x = rng.standard_normal(100_000)
    y = signal.lfilter(b, a, x) + 0.05 * rng.standard_normal(x.size)  # noise on y only
    fr = transfer_h1(x, y, fs, resolution=0.05)
    assert isinstance(fr, FrequencyResponse)
    _, h = signal.freqz(b, a, worN=fr.f, fs=fs)
    m = (fr.f > 0.2) & (fr.f < 4.0)
    # ~200 averages; random error std of |H1| ~ sqrt((1 - coh)/(2 n coh)), and
    # coh > 0.6 here, so < 3.7 % per bin; 0.05 Hz resolution keeps the window
    # bias at the resonance (half-power width 0.65 Hz) below 1 %.
    assert np.all(fr.coherence[m] > 0.6)
    np.testing.assert_allclose(fr.magnitude[m], np.abs(h[m]), rtol=0.15)
    rel = np.abs(fr.magnitude[m] / np.abs(h[m]) - 1)
    assert np.median(rel) < 0.03
    assert np.all(fr.coherence <= 1 + 1e-12)


def test_first_mode_peak_finds_the_resonance():
    fs = 50.0
    b, a = _resonator(fs)
    f = np.linspace(0, 10, 1001)
    _, h = signal.freqz(b, a, worN=f, fs=fs)
    pk = first_mode_peak(np.abs(h), f=f)
    # |H| of wn^2/(s^2 + 2 zeta wn s + wn^2) peaks at fn sqrt(1 - 2 zeta^2).
    assert pk.frequency == pytest.approx(1.3 * math.sqrt(1 - 2 * 0.25 ** 2), abs=0.011)
    assert pk.value == pytest.approx(1 / (2 * 0.25 * math.sqrt(1 - 0.25 ** 2)), rel=1e-3)
    assert pk.success
    edge = first_mode_peak(np.abs(h), f=f, band=(2.0, 3.0))
    assert not edge.success and edge.status == "edge"


def test_first_mode_peak_on_a_frequency_response_batch():
    rng = np.random.default_rng(3)
    fs = 50.0
    b, a = _resonator(fs)
    x = rng.standard_normal(40_000)  # one input broadcast against two outputs
    y = signal.lfilter(b, a, x) * np.array([[1.0], [0.5]])
    pk = first_mode_peak(transfer_h1(x, y, fs, resolution=0.1))
    assert pk.value.shape == (2,)
    assert pk.value[1] / pk.value[0] == pytest.approx(0.5, rel=1e-9)


# -- tyre load -----------------------------------------------------------------------
def test_tire_load_relative_rms_and_lift_off():
    vehicle = Vehicle()
    static = (320 + 40) * 9.81  # Table 3 masses
    fs = 10_000.0
    t = np.arange(int(fs)) / fs  # one period of a 1 Hz load
    c = 1.2
    load = c * static * np.sin(2 * np.pi * t)
    idx = tire_load_index(load, vehicle, t=t)
    assert idx.static_load == pytest.approx(static)
    assert idx.relative_rms == pytest.approx(c / math.sqrt(2), rel=1e-9)
    assert idx.lift_off_fraction == pytest.approx((math.pi - 2 * math.asin(1 / c)) / (2 * math.pi), abs=2 / fs)
    assert idx.first_lift_off == pytest.approx(math.asin(1 / c) / (2 * math.pi), abs=1 / fs)
    assert idx.lifted_off
    # Compression-positive input: lift-off on the other half wave.
    idx2 = tire_load_index(load, static, fs=fs, compression_positive=True)
    assert idx2.first_lift_off == pytest.approx(0.5 + math.asin(1 / c) / (2 * math.pi), abs=1 / fs)


def test_tire_load_without_lift_off_and_batched():
    load = np.vstack([np.full(100, 10.0), np.full(100, 5000.0)])
    idx = tire_load_index(load, 3531.6, fs=100.0)
    assert idx.lifted_off.tolist() == [False, True]
    assert math.isnan(idx.first_lift_off[0]) and idx.first_lift_off[1] == 0.0
    assert tire_load_index(load[0], 3531.6).first_lift_off != 0.0  # NaN without a time axis


# -- bad input -----------------------------------------------------------------------
T = np.linspace(0, 1, 101)
Y = np.sin(2 * np.pi * T)


@pytest.mark.parametrize("call, exc, match", [
    (lambda: rms(np.array([1.0, np.nan, 2.0])), ValueError, "`y` must contain only finite"),
    (lambda: peak([1.0]), ValueError, "`y` is too short"),
    (lambda: rms(3.0), ValueError, "`y` must be an array"),
    (lambda: settling(T[:-1], Y, start=0.0), ValueError, "`t` has 100 samples"),
    (lambda: settling(T[::-1], Y, start=0.0), ValueError, "`t` must be strictly increasing"),
    (lambda: settling(T, Y, start=float("nan")), ValueError, "`start` must be finite"),
    (lambda: settling(T, Y, start=0.995), ValueError, "`start`.*fewer than 2 samples"),
    (lambda: settling(T, Y), TypeError, "start"),
    (lambda: settling(T, Y, start=0.0, rel_band=1.5), ValueError, "`rel_band` must be a fraction"),
    (lambda: settling(T, Y, start=0.0, abs_band=-1.0), ValueError, "`abs_band` must be non-negative"),
    (lambda: rms(Y, start=0.5), ValueError, "give `t`"),
    (lambda: rms(Y, t=T, fs=100.0, start=0.5), ValueError, "either `t` or `fs`"),
    (lambda: psd(Y, 0.0), ValueError, "`fs` must be positive"),
    (lambda: psd(Y, -5.0), ValueError, "`fs` must be positive"),
    (lambda: psd(Y, 100.0, nperseg=1000), ValueError, "`nperseg` must be between 8 and"),
    (lambda: psd(Y[:5], 100.0), ValueError, "`y` is too short"),
    (lambda: transfer_h1(Y, Y[:-1], 100.0), ValueError, "`x` and `y` must have the same number"),
    (lambda: transfer_h1(np.zeros(101), Y, 100.0), ValueError, "`x` has no power"),
    (lambda: transfer_h1(Y, Y, float("inf")), ValueError, "`fs` must be finite"),
    (lambda: first_mode_peak(np.ones(10)), ValueError, "`f`"),
    (lambda: first_mode_peak(np.ones(10), f=np.arange(10.0), band=(3.0, 1.0)), ValueError, "`band`"),
    (lambda: wk_sos(200.0), ValueError, "`fs` must exceed 2 f2 = 200 Hz"),
    (lambda: weighted_rms(Y, -1.0), ValueError, "`fs` must be positive"),
    (lambda: comfort_class(-0.1), ValueError, "`aw` must be non-negative"),
    (lambda: wk_response([-1.0]), ValueError, "`f` must be non-negative"),
    (lambda: tire_load_index(Y, 0.0), ValueError, "`static_load` must be positive"),
    (lambda: tire_load_index(Y, 100.0, start=0.5), ValueError, "give `t`"),
    (lambda: tire_load_index([np.inf, 0.0], 100.0), ValueError, "`tire_load` must contain only finite"),
])
def test_bad_input_is_rejected(call, exc, match):
    with pytest.raises(exc, match=match):
        call()
