"""The preview sensor model (sensing/preview.py).

References: the window of a noise-free sensor is the road record itself,
shifted (exact, by construction of the sampling); noise and dropout statistics
against their defining distributions with binomial / chi-square tolerances.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mrsuspension.errors import ParameterError
from mrsuspension.sensing.preview import (PreviewSensor, load_preview_sensor, parse_preview_sensor,
                                          preview_windows)

ROOT = Path(__file__).resolve().parents[1]
DT = 1e-3


def _road(n=3000, seed=0):
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.normal(0.0, 1e-4, n))


def test_noise_free_window_is_the_road_ahead():
    z = _road()
    w = preview_windows(z, DT, PreviewSensor(lookahead_s=0.25))
    n = 250
    assert w.heights_m.shape == (z.size, n + 1) and w.n_ahead == n
    k = np.arange(n, z.size - n)
    np.testing.assert_array_equal(w.heights_m[k], z[k[:, None] + np.arange(n + 1)])
    assert w.fresh[n:z.size - n].all()
    # Before the sensor has scanned a point (it starts at t = 0, 250 ms ahead) the point is
    # not fresh and holds 0 m.
    assert not w.fresh[0, :n].any() and w.fresh[0, n]
    assert np.all(w.heights_m[0, :n] == 0.0)
    # Past the end of the road it was given the sensor scans nothing: those points are
    # flagged held and hold the last scan of the road (its last height), never fresh.
    k, m = np.nonzero(np.arange(z.size)[:, None] + np.arange(n + 1)[None, :] >= z.size)
    assert k.size and not w.fresh[k, m].any()
    np.testing.assert_array_equal(w.heights_m[k, m], z[-1])


def test_a_longer_road_gives_the_last_windows_the_road_past_the_record():
    """Given the road a look-ahead past the record (as both engines give it), the last
    windows of the record read that road and are fresh, and every other window is the
    same as from the record alone."""
    z = _road()
    n = 250
    long = np.concatenate([z, 0.01 * np.sin(np.arange(n))])
    w = preview_windows(long, DT, PreviewSensor(lookahead_s=0.25), n_samples=z.size)
    alone = preview_windows(z, DT, PreviewSensor(lookahead_s=0.25))
    assert w.heights_m.shape == alone.heights_m.shape == (z.size, n + 1)
    k = np.arange(n, z.size)
    np.testing.assert_array_equal(w.heights_m[k], long[k[:, None] + np.arange(n + 1)])
    assert w.fresh[n:].all()
    inside = np.arange(z.size)[:, None] + np.arange(n + 1)[None, :] < z.size
    np.testing.assert_array_equal(w.heights_m[inside], alone.heights_m[inside])
    np.testing.assert_array_equal(w.fresh[inside], alone.fresh[inside])
    with pytest.raises(ParameterError, match="n_samples"):
        preview_windows(z, DT, PreviewSensor(lookahead_s=0.25), n_samples=z.size + 1)


def test_latency_holds_the_last_arrived_scan():
    z = _road()
    w = preview_windows(z, DT, PreviewSensor(lookahead_s=0.1, latency_s=0.01))
    k = 500
    np.testing.assert_array_equal(w.heights_m[k, :91], z[k:k + 91])
    assert w.fresh[k, :91].all() and not w.fresh[k, 91:].any()
    assert np.all(w.heights_m[k, 91:] == z[k + 90])


def test_scan_period_gives_a_spatial_sample_and_hold():
    z = _road()
    w = preview_windows(z, DT, PreviewSensor(lookahead_s=0.1, sample_time_s=0.005))
    k = 1000                                         # a scan instant
    row = w.heights_m[k]
    # Point i takes the scan of road sample 100 + 5 floor((k + i - 100) / 5).
    idx = 100 + 5 * ((k + np.arange(101) - 100) // 5)
    np.testing.assert_array_equal(row, z[idx])


def test_noise_and_bias_statistics():
    z = _road(20000)
    s = PreviewSensor(lookahead_s=0.05, height_noise_rms_m=1e-3, bias_m=2e-3, seed=7)
    w = preview_windows(z, DT, s, road_seed=3)
    err = w.heights_m[1000:19000, -1] - z[1050:19050]     # one fresh value per scan
    # Mean of 18000 draws: bias +- 5 sigma / sqrt(n); RMS within 5 % (chi-square, 18000 dof).
    assert abs(err.mean() - 2e-3) < 5 * 1e-3 / np.sqrt(err.size)
    assert err.std() == pytest.approx(1e-3, rel=0.05)


def test_dropouts_are_flagged_and_held():
    z = _road(20000)
    s = PreviewSensor(lookahead_s=0.05, dropout_rate_per_s=50.0, seed=1)
    w = preview_windows(z, DT, s)
    p = 1.0 - np.exp(-50.0 * DT)
    n = w.scan_lost.size
    assert abs(w.scan_lost.mean() - p) < 5 * np.sqrt(p * (1 - p) / n)
    j = int(np.flatnonzero(w.scan_lost[100:])[0]) + 100   # a lost scan, read at sample j
    k = j + 5
    i = j + 50 - k                                        # its point in the window at k
    assert not w.fresh[k, i]
    assert w.heights_m[k, i] == w.heights_m[k, i - 1]      # held from the scan before


def test_seeded_streams_are_reproducible_and_prefix_stable():
    z = _road(4000)
    s = PreviewSensor(lookahead_s=0.05, height_noise_rms_m=1e-3, dropout_rate_per_s=20.0, seed=2)
    a = preview_windows(z, DT, s, road_seed=5)
    b = preview_windows(z[:2000], DT, s, road_seed=5)
    c = preview_windows(z, DT, s, road_seed=6)
    np.testing.assert_array_equal(a.heights_m[:1900], b.heights_m[:1900])
    # The dropouts of the first scans do not depend on the record's length; the last 50
    # scans of the shorter road (50 ms ahead) read past its end: lost.
    np.testing.assert_array_equal(a.scan_lost[:1950], b.scan_lost[:1950])
    assert b.scan_lost[1950:].all()
    assert not np.array_equal(a.heights_m, c.heights_m)


def test_example_files_load():
    clean = load_preview_sensor(ROOT / "examples" / "preview_250ms.toml")
    lidar = load_preview_sensor(ROOT / "examples" / "preview_lidar.toml")
    assert clean == PreviewSensor(lookahead_s=0.25)
    assert lidar.height_noise_rms_m == 1e-3 and lidar.latency_s == 0.01 and lidar.lookahead_s == 0.25


@pytest.mark.parametrize("doc, match", [
    ({"preview": {"lookahead_s": 0.2, "range_m": 5.0}}, r"unknown key `preview.range_m`; known: lookahead_s"),
    ({"preview": {"lookahead_s": 0.2}, "sensor": {}}, r"unknown key 'sensor'"),
    ({}, r"missing \[preview\] table"),
    ({"preview": {"lookahead_s": 0.2, "latency_s": 0.2}}, r"`latency_s` = 0.2 s must be below `lookahead_s`"),
    ({"preview": {"lookahead_s": 250.0}}, r"`lookahead_s` = 250 s exceeds 2 s"),
    ({"preview": {"lookahead_s": 0.2, "height_noise_rms_m": -1.0}}, r"`height_noise_rms_m` must be non-negative"),
    ({"preview": {"lookahead_s": 0.2, "seed": 1.5}}, r"`seed` must be a non-negative integer"),
])
def test_bad_files_are_refused_by_name(doc, match):
    with pytest.raises(ParameterError, match=match):
        parse_preview_sensor(doc, source="p.toml")


def test_times_off_the_controller_grid_are_refused():
    with pytest.raises(ParameterError, match=r"`lookahead_s` = 0.2505 s is not a whole number"):
        preview_windows(_road(100), DT, PreviewSensor(lookahead_s=0.2505))


def test_write_window_gives_the_law_the_windows_of_the_whole_record():
    """The preview channel's per-sample writer (what both engines call before the law)
    against the vectorised whole-record computation, with noise, bias, latency, a scan
    period of 3 samples and dropouts; in Python and compiled by numba."""
    from mrsuspension.control.preview import PREVIEW_AT, window_points
    from mrsuspension.engine.jit import compiled
    from mrsuspension.control.preview import write_window
    from mrsuspension.sensing.preview import preview_track

    z = _road(900, seed=5)
    s = PreviewSensor(lookahead_s=0.06, height_noise_rms_m=1e-3, bias_m=-2e-3, latency_s=0.007,
                      sample_time_s=0.003, dropout_rate_per_s=40.0, seed=2)
    ref = preview_windows(z, DT, s, road_seed=9)
    tr = preview_track(z, DT, s, road_seed=9)
    assert tr.good.min() == 0.0                          # some scans were lost
    w = ref.n_ahead + 1
    for write in (write_window, compiled(write_window)):
        cs = np.zeros(PREVIEW_AT + 1 + 2 * w)
        for j in range(0, z.size, 7 if write is write_window else 1):
            write(cs, PREVIEW_AT, j, tr.heights_m, tr.good, tr.n_look, tr.n_lat, tr.n_ts)
            assert window_points(cs) == w
            np.testing.assert_array_equal(cs[PREVIEW_AT + 1:PREVIEW_AT + 1 + w], ref.heights_m[j])
            np.testing.assert_array_equal(cs[PREVIEW_AT + 1 + w:] > 0, ref.fresh[j])


def test_preview_sensor_scenario_field_and_cli_refusals(tmp_path):
    from mrsuspension.errors import ParameterTypeError
    from mrsuspension.simulate import Scenario

    with pytest.raises(ParameterTypeError, match="`preview` must be a PreviewSensor"):
        Scenario(preview=0.25)
    import subprocess
    import sys
    bad = tmp_path / "bad.toml"
    bad.write_text("[preview]\nlookahead_s = 0.25\nrange_m = 3\n")
    run = subprocess.run([sys.executable, "-m", "mrsuspension", "simulate", "--preview-sensor", str(bad)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "unknown key `preview.range_m`" in run.stderr
    assert "Traceback" not in run.stderr
    odd = tmp_path / "odd.toml"
    odd.write_text("[preview]\nlookahead_s = 0.2505\n")
    run = subprocess.run([sys.executable, "-m", "mrsuspension", "simulate", "--preview-sensor", str(odd)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "not a whole number of controller samples" in run.stderr


def test_the_quarter_cars_last_scans_read_the_road_past_the_record():
    """The quarter car's engine scans the road a look-ahead past t_end, so that the last
    scans of a record read the road the wheel meets next: scan j of a noise-free sensor is
    the road's height at t_j + lookahead_s for every scan of the record, fresh. (Before
    2026-12-18 the last lookahead_s of scans read the record's last height, flagged fresh.)"""
    from mrsuspension.roads import make_road
    from mrsuspension.simulate import Scenario
    from mrsuspension.simulate.engine import _preview_plan
    from mrsuspension.simulate.scenario import make_grid

    road = make_road("iso-C", speed=20.0, seed=3)
    grid = make_grid(0.5, 1e-4, 1e-3, 1)
    plan = _preview_plan([Scenario(road=road, preview=PreviewSensor(lookahead_s=0.1))], grid)
    assert plan.look[0] == 100 and plan.heights.shape == (1, grid.n_control)
    z = road.stream(0.5e-4).next(2 * (grid.n_steps + 100 * grid.substeps) + 1)[::2 * grid.substeps]
    np.testing.assert_array_equal(plan.heights[0], z[100:])
    assert (plan.good[0] == 1.0).all()


def test_a_record_that_ends_with_the_run_leaves_the_last_scans_lost():
    """A measured road that refuses to be read past its end (SampledRoad,
    extrapolate="error") still runs with a preview sensor to the record's end: the scans
    of points past it read nothing and count as lost (held, not fresh)."""
    from mrsuspension.roads import SampledRoad
    from mrsuspension.simulate import Scenario
    from mrsuspension.simulate.engine import _preview_plan
    from mrsuspension.simulate.scenario import make_grid

    t = np.linspace(0.0, 0.5, 501)
    road = SampledRoad(time=t, height=0.01 * np.sin(20.0 * t), extrapolate="error")
    grid = make_grid(0.5, 1e-4, 1e-3, 1)
    plan = _preview_plan([Scenario(road=road, preview=PreviewSensor(lookahead_s=0.1))], grid)
    good = plan.good[0]
    assert good.size == grid.n_control and (good[:grid.n_control - 100] == 1.0).all()
    assert not good[grid.n_control - 100:].any()
