"""Running metrics (simulate/running.py): a metrics-only run gives the same
settling times, Wk-weighted RMS, peaks and tyre-load index as the series.

Reference: the series-based definitions of :mod:`mrsuspension.metrics` applied
to the recorded series of the same run (``metrics.settling``,
``metrics.comfort`` through ``scipy.signal.sosfilt``, ``metrics.peak``,
``metrics.tire_load_index``). The running versions follow the same
definitions at every plant step, so with every step recorded they agree to
rounding: settling and peaks exactly (same comparisons on the same numbers),
the Wk filter to 1e-9 (the same sections in the same operation order; the
tolerance only absorbs a compiler's different contraction of a*b + c).
"""
from __future__ import annotations

import numpy as np
import pytest

from mrsuspension.control import make_controller
from mrsuspension.params import Actuator
from mrsuspension.roads import Bump, Eq22Road
from mrsuspension.simulate import Scenario, simulate
from mrsuspension.summary import scenario_metrics


def _batch():
    return [Scenario(controller=make_controller("skyhook"), road=Bump(start=0.05),
                     actuator=Actuator(delay=0.01)),
            Scenario(controller=make_controller("passive"), road=Bump()),
            Scenario(controller=make_controller("dd_smc"), road=Eq22Road(seed=100),
                     actuator=Actuator(delay=0.02))]


def _assert_same_metrics(sc, got_res, want_res):
    """Every scenario's metrics of ``got_res`` equal those of ``want_res`` (floats to 1e-9)."""
    for i, s in enumerate(sc):
        start = getattr(s.road, "start", 0.0)
        want = scenario_metrics(want_res, i, excitation_start=start)
        got = scenario_metrics(got_res, i, excitation_start=start)
        assert set(got) == set(want)
        for key, ref in want.items():
            if isinstance(ref, float):
                assert got[key] == pytest.approx(ref, rel=1e-9, abs=0), (i, key)
            else:
                assert got[key] == ref, (i, key)


@pytest.mark.slow
@pytest.mark.parametrize("engine, t_end", [("numpy", 0.7), ("numba", 1.5)])
def test_metrics_only_equals_series_metrics(engine, t_end):
    sc = _batch()
    full = simulate(sc, t_end=t_end, engine=engine)
    bare = simulate(sc, t_end=t_end, engine=engine, record=False)
    assert bare.states is None
    _assert_same_metrics(sc, bare, full)
    # The bumps settle and the metric says when; a settling time exists for scenario 0.
    assert scenario_metrics(bare, 0, excitation_start=0.05)["body_acc_settling_time_s"] > 0


def test_series_metrics_count_from_metrics_start_as_the_running_ones():
    """With ``metrics_start`` > 0 the metrics a recorded run computes from its series
    (Wk, tyre-load peak and index, lift-off fraction) use the window of its running
    metrics, so a recorded run and a metrics-only run (the reference: the running
    accumulators, which count from ``metrics_start``) give the same metrics. (The
    series' ones counted from t = 0 before: here Wk 2-17 % and a tyre-load peak 45 % off.)"""
    sc = _batch()
    full = simulate(sc, t_end=0.3, engine="numba", metrics_start=0.1)
    bare = simulate(sc, t_end=0.3, engine="numba", metrics_start=0.1, record=False)
    assert full.metrics_start == bare.metrics_start == pytest.approx(0.1, abs=1e-12)
    _assert_same_metrics(sc, full, bare)


def test_running_metrics_agree_between_engines():
    sc = _batch()
    # 0.25 s: past both bumps (the later one ends at 0.23 s); every accumulator is compared.
    a = simulate(sc, t_end=0.25, engine="numpy", record=False)
    b = simulate(sc, t_end=0.25, engine="numba", record=False)
    for key in a.running:
        np.testing.assert_allclose(b.running[key], a.running[key], rtol=1e-9, atol=0, err_msg=key)


@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_stationary_roads_track_no_settling_and_change_nothing_else(engine):
    """A batch on stationary roads alone (``Road.stationary``: the random roads) leaves the
    settling trackers out and reports no settling time; every other running metric and
    the RMS and peaks are bit for bit those of the same scenario in a batch with a bump,
    which tracks them (the trackers only read the plant's outputs)."""
    rnd = Scenario(controller=make_controller("dd_smc"), road=Eq22Road(seed=100), actuator=Actuator(delay=0.02))
    # 0.2 s: past the bump (0.18 s), which the second car tracks the settling of.
    alone = simulate([rnd], t_end=0.2, engine=engine, record=False)
    mixed = simulate([rnd, Scenario(controller=make_controller("skyhook"), road=Bump())], t_end=0.2,
                     engine=engine, record=False)
    assert Eq22Road.stationary and not Bump.stationary
    assert not any(k.endswith("settling_time") for k in alone.running)
    m_alone, m_mixed = scenario_metrics(alone, 0), scenario_metrics(mixed, 0)
    assert not any(k.endswith("settling_time_s") for k in m_alone)
    assert m_alone == m_mixed      # the random road's own metrics: no settling time in either
    for key, v in alone.running.items():
        np.testing.assert_array_equal(v[0], mixed.running[key][0], err_msg=key)
    for key, v in alone.summary.items():
        np.testing.assert_array_equal(v[0], mixed.summary[key][0], err_msg=key)
    assert "body_acc_settling_time_s" in scenario_metrics(mixed, 1)   # the bump's (None: not settled by 0.2 s)
