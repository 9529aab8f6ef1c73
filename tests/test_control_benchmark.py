"""The control benchmark's one batch: every part of it gets the numbers its own
``simulate`` call gives.

Reference: each part simulated on its own (the scenarios are independent, and
each is computed on lanes of its own, so the batch's order and company must
not change a bit of any scenario's metrics).
"""
from __future__ import annotations

import numpy as np

from mrsuspension.control import make_controller
from mrsuspension.experiments import control_benchmark as cb
from mrsuspension.experiments.setup import Setup
from mrsuspension.params import Actuator, Vehicle
from mrsuspension.simulate import Scenario, simulate


def _part(names, delay, seeds, **kw):
    act = Actuator(delay=delay, max_delay=0.1)
    return [Scenario(controller=make_controller(c), road=cb._road("B", 20.0, s), actuator=act, **kw)
            for c in names for s in seeds]


def test_batch_parts_equal_their_own_runs_bit_for_bit():
    setup = Setup()
    # Predictor laws of two horizons, non-predictive laws, another tyre and stops, so
    # that the batch's ordering (predictor laws first, longest horizon first) mixes them.
    parts = {"a": _part(("skyhook", "pred_lqr"), 0.028, (100, 101, 102), passive_damping=False),
             "b": _part(("pred_skyhook", "passive"), 0.045, (103, 104, 105, 106, 107)),
             "c": _part(("pred_lqr", "clipped_lqr"), 0.028, (108,),
                        vehicle=Vehicle(tire_contact="unilateral", stops=cb.BENCHMARK_STOPS))}
    batch = cb._Batch()
    for key, scs in parts.items():
        batch.add(key, scs)
    order = sorted(range(len(batch.scenarios)), key=lambda i: cb._lane_key(batch.scenarios[i]))
    assert order != list(range(len(order)))       # the batch is reordered
    got = batch.run(setup, t_end=0.3, metrics_start=0.1)
    for key, scs in parts.items():
        own = simulate(scs, t_end=0.3, dt=setup.dt, control_dt=setup.control_dt, engine=setup.engine,
                       record=False, metrics_start=0.1)
        assert got[key].status == own.status
        for k, v in own.summary.items():
            assert np.array_equal(got[key].summary[k], v, equal_nan=True), (key, k)
        for k, v in own.running.items():
            assert np.array_equal(got[key].running[k], v, equal_nan=True), (key, k)


def test_predictor_laws_come_first_longest_horizon_first():
    act = lambda d: Actuator(delay=d, max_delay=0.1)  # noqa: E731
    scs = [Scenario(controller=make_controller("skyhook"), actuator=act(0.045)),
           Scenario(controller=make_controller("pred_lqr"), actuator=act(0.028)),
           Scenario(controller=make_controller("pred_lqr", horizon=0.035), actuator=act(0.028)),
           Scenario(controller=make_controller("pred_skyhook"), actuator=act(0.045))]
    order = sorted(range(4), key=lambda i: cb._lane_key(scs[i]))
    assert order == [3, 2, 1, 0]
