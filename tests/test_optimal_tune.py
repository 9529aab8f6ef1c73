"""Multi-objective tuning (mrsuspension.optimal.tune).

Reference: on a quadratic test function with a known minimum (an analytic
optimum) the NSGA-II search must land near it; the other tests check the
search's bookkeeping (resume, controller file, dask, bad files).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from mrsuspension.control import load_controller_file
from mrsuspension.errors import ParameterError
from mrsuspension.optimal.tune import load_tune_file, parse_tune, parameter_bounds, tune

BASE = {
    "controller": "hybrid",
    "objectives": ["body_acc"],
    "params": {"sky_damping": [100.0, 1e5, "log"], "blend": [0.0, 1.0], "ground_damping": 1500.0},
    "training": {"roads": ["iso-B"], "seeds": [0, 1]},
    "test": {"roads": ["iso-C"], "seeds": [100]},
    "run": {"generations": 12, "population": 16, "t_end": 0.2, "seed": 3, "engine": "numpy"},
}

#: Known optimum of the test function: sky_damping = 1e3 N s/m, blend = 0.25.
OPT = (3.0, 0.25)


def quadratic(cands, roads):
    return np.array([[(math.log10(c["sky_damping"]) - OPT[0]) ** 2 + (c["blend"] - OPT[1]) ** 2]
                     for c in cands])


def test_quadratic_test_function_reaches_its_known_optimum(tmp_path):
    import optuna
    spec = parse_tune(BASE)
    # In-memory trials: this test is about the search, the SQLite resume is tested below.
    res = tune(spec, tmp_path, evaluate=quadratic, progress=None, storage=optuna.storages.InMemoryStorage())
    best = res.chosen
    assert abs(math.log10(best["sky_damping"]) - OPT[0]) < 0.1
    assert abs(best["blend"] - OPT[1]) < 0.05
    assert best["ground_damping"] == 1500.0
    assert res.n_trials == 12 * 16
    name, params = load_controller_file(res.controller_file)
    assert name == "hybrid" and params["blend"] == pytest.approx(best["blend"])


def test_resume_keeps_finished_generations(tmp_path):
    spec = parse_tune({**BASE, "run": {**BASE["run"], "generations": 2, "population": 4}})
    tune(spec, tmp_path, evaluate=quadratic, progress=None)
    from dataclasses import replace
    res = tune(replace(spec, generations=3), tmp_path, evaluate=quadratic, progress=None)
    assert res.n_resumed == 2 and res.n_trials == 3 * 4
    other = parse_tune({**BASE, "controller": "skyhook", "params": {"sky_damping": [100.0, 1e4]}})
    with pytest.raises(ParameterError, match="another problem"):
        tune(other, tmp_path, evaluate=quadratic, progress=None)


def test_resumed_tuning_equals_an_uninterrupted_one(tmp_path):
    """A resumed run asks the candidates an uninterrupted run asks (each generation's sampler
    is seeded from the seed and the generation) and counts a generation with a failed trial as
    done; a database of the earlier scheme (a kept generator state) is refused in one line."""
    from dataclasses import replace

    def with_failures(cands, roads):
        out = quadratic(cands, roads)
        out[[c["blend"] > 0.8 for c in cands]] = np.inf      # diverged candidates
        return out

    spec = parse_tune({**BASE, "run": {**BASE["run"], "generations": 5, "population": 4}})
    ref = tune(spec, tmp_path / "ref", evaluate=with_failures, progress=None)
    tune(replace(spec, generations=2), tmp_path / "b", evaluate=with_failures, progress=None)
    res = tune(spec, tmp_path / "b", evaluate=with_failures, progress=None)
    assert res.n_resumed == 2 and res.front == ref.front and res.chosen == ref.chosen
    again = tune(spec, tmp_path / "b", evaluate=with_failures, progress=None)
    assert again.n_resumed == 5 and again.n_trials == res.n_trials
    import optuna
    study = optuna.load_study(study_name="tune", storage=f"sqlite:///{tmp_path / 'b' / 'tune.db'}")
    study.set_user_attr("progress", {**study.user_attrs["progress"], "rng": []})
    with pytest.raises(ParameterError, match="earlier version.*use a new directory"):
        tune(spec, tmp_path / "b", evaluate=with_failures, progress=None)


def test_test_roads_that_spell_a_training_road_differently_are_refused():
    """Overlap was checked on the spelling: the case of a name, the default speed written
    out or a seed a bump ignores let a training road be reported as held out."""
    for train, test in [({"roads": ["iso-B"], "seeds": [1]}, {"roads": ["ISO-b"], "speeds": [20.0], "seeds": [1]}),
                        ({"roads": ["iso-B"], "seeds": [1]}, {"roads": ["iso-B:filtered"], "seeds": [1]}),
                        ({"roads": ["bump"], "seeds": [3]}, {"bump": True})]:
        with pytest.raises(ParameterError, match="repeat training roads"):
            parse_tune({**BASE, "training": train, "test": test})
    with pytest.raises(ParameterError, match="lists one road twice"):
        parse_tune({**BASE, "training": {"roads": ["iso-B", "ISO-B"], "seeds": [0]}})
    with pytest.raises(ParameterError, match="lists one road twice"):
        parse_tune({**BASE, "test": {"roads": ["iso-C"], "seeds": [100, 100]}})
    with pytest.raises(ParameterError, match="every `choose` weight is 0"):
        parse_tune({**BASE, "choose": {"body_acc": 0.0}})


@pytest.mark.parametrize("field, value", [("t_end", 0.1), ("delay", 0.0), ("layout", "parallel"),
                                          ("fixed", {"ground_damping": 900.0})])
def test_resume_refuses_a_run_whose_objectives_would_differ(tmp_path, field, value):
    """A resume with another record length, delay, layout or fixed parameter mixed the old
    trials' objectives with the new ones in one front."""
    from dataclasses import replace
    spec = parse_tune({**BASE, "run": {**BASE["run"], "generations": 1, "population": 4}})
    tune(spec, tmp_path, evaluate=quadratic, progress=None)
    with pytest.raises(ParameterError, match=f"another problem.*its {field} was"):
        tune(replace(spec, **{field: value}), tmp_path, evaluate=quadratic, progress=None)


@pytest.mark.slow
def test_simulated_tuning_in_process_and_on_dask(tmp_path):
    distributed = pytest.importorskip("distributed")
    doc = {**BASE, "objectives": ["body_acc", "tire_load"],
           "run": {**BASE["run"], "generations": 1, "population": 2, "t_end": 0.1}}
    spec = parse_tune(doc)
    local = tune(spec, tmp_path / "local", progress=None)
    assert local.executor == "in-process" and local.front
    for p in local.front:
        assert set(p["test"]) == {"body_acc", "tire_load"} and all(np.isfinite(list(p["test"].values())))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        remote = tune(spec, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=None)
    assert remote.executor.startswith("dask")
    # Same sampler seed, same batches: the same trials and objectives.
    assert [p["train"] for p in remote.front] == [p["train"] for p in local.front]


def test_bounds_come_from_tunable_and_bad_files_are_named(tmp_path):
    bounds, fixed = parameter_bounds("pred_lqr")
    assert set(bounds) == {"q_deflection", "q_tire", "r", "road_velocity_tau"} and not fixed
    with pytest.raises(ParameterError, match="declares no TUNABLE"):
        parameter_bounds("skyhook")
    with pytest.raises(ParameterError, match="no parameter 'nope'"):
        parse_tune({**BASE, "params": {"nope": [0, 1]}})
    with pytest.raises(ParameterError, match="never saw"):
        parse_tune({**BASE, "test": BASE["training"]})
    with pytest.raises(ParameterError, match="unknown key"):
        parse_tune({**BASE, "runs": {}})
    with pytest.raises(ParameterError, match="log scale needs lo > 0"):
        parse_tune({**BASE, "params": {"sky_damping": [0.0, 1e4, "log"], "blend": [0, 1]}})


def test_example_tune_file_is_valid():
    spec = load_tune_file("examples/tune_pred_lqr.toml")
    assert spec.controller == "pred_lqr" and len(spec.bounds) == 4
    assert all(c.seed <= 4 for c in spec.training) and all(c.seed >= 100 or c.spec == "bump" for c in spec.test)
