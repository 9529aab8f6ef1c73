"""The compiled kernel (simulate/kernel.py) against the numpy reference engine.

Sources of the reference values:

* The numpy reference engine ``simulate.engine.step_chunk_numpy``,
  which steps the same shared elementwise functions with numpy arrays. The
  kernel does the same operations in the same order with ``fastmath`` off,
  and the damper's tanh is the package's own arithmetic one
  (:mod:`mrsuspension.mathfn`; numpy's SIMD ``np.tanh`` and libm's differ by
  an ulp for about a quarter of the arguments, which is why it is not
  ``np.tanh``), so the two engines agree to the last bit: on the coverage
  batch (:func:`test_compiled_matches_numpy_reference`) and over longer runs
  with on-off laws and the passivity clip, whose switching products can sit
  within rounding of zero (:func:`test_engines_bit_identical_over_longer_runs`).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from mrsuspension.control import CONTROLLER_NAMES, Controller, PackedLaw, laws, make_controller
from mrsuspension.params import Actuator
from mrsuspension.roads import Bump, Eq22Road, FilteredNoiseRoad, ISO8608Road, SampledRoad
from mrsuspension.simulate import Scenario, simulate
from mrsuspension.simulate import kernel

CHANNELS = ("states", "body_acceleration", "suspension_deflection", "tire_deflection", "tire_load",
            "road", "desired_force", "current_command", "current_applied", "damper_force")

# Shared with the subprocesses below: builds the batch that covers every
# controller, both delay readings, a time-varying delay, the asymmetric lag,
# the ideal actuator and every road type.
COVERAGE_SOURCE = textwrap.dedent('''
    import numpy as np
    from mrsuspension.actuator import random_delay_profile
    from mrsuspension.control import CONTROLLER_NAMES, make_controller
    from mrsuspension.params import Actuator
    from mrsuspension.roads import Bump, Eq22Road, FilteredNoiseRoad, ISO8608Road, SampledRoad
    from mrsuspension.simulate import Scenario

    # Every controller the kernel runs (the plain-Python law runs on numpy only). The mpc
    # law compiles into a kernel variant of its own; tests/test_mpc.py compares it there,
    # so that this batch keeps to the built-in variant (one compile less in CI).
    KERNEL_NAMES = [n for n in CONTROLLER_NAMES if n not in ("python", "mpc")]

    def build(name):
        if name == "open_loop":   # a commanded-current sequence covering the whole range
            return make_controller(name, currents=1.0 + np.sin(0.05 * np.arange(5000)))
        return make_controller(name)

    def coverage_batch(t_end):
        tt = np.linspace(0.0, 2.0, 201)
        roads = [Bump(start=0.05), Eq22Road(seed=1), FilteredNoiseRoad(road_class="C", seed=2),
                 ISO8608Road(road_class="C", seed=3, method="harmonic", n_harmonics=50),
                 ISO8608Road(road_class="D", seed=4, method="filtered"),
                 ISO8608Road(road_class="B", seed=5, method="ifft", length=200.0),
                 SampledRoad(tt, 0.02 * np.sin(2 * np.pi * 1.5 * tt))]
        actuators = [Actuator(delay=0.028), Actuator(delay=0.015, reading="force"),
                     Actuator.from_response_times(0.021, 0.027, delay=0.01), Actuator()]
        out = []
        for i, name in enumerate(KERNEL_NAMES):
            for j, act in enumerate(actuators):
                out.append(Scenario(controller=build(name), road=roads[(i + j) % len(roads)],
                                    actuator=act, label=f"{name}/{j}"))
            out.append(Scenario(controller=build(name), road=roads[i % len(roads)],
                                actuator=Actuator(max_delay=0.03, reading=("current", "force")[i % 2]),
                                delay_profile=random_delay_profile(0.03, t_end + 0.01, 1e-3, seed=i),
                                label=f"{name}/profile"))
        for name in ("dd_smc", "skyhook", "clipped_lqr"):
            out.append(Scenario(controller=make_controller(name), road=roads[1],
                                actuator=Actuator.from_response_times(0.021, 0.027, delay=0.01),
                                ideal_actuator=True, label=f"{name}/ideal"))
        return out

    def odd_grid_batch():
        return [Scenario(controller=make_controller("dd_smc", design_delay=0.0123), road=Eq22Road(seed=8),
                         actuator=Actuator(delay=0.0123)),
                Scenario(controller=make_controller("skyhook"), road=Eq22Road(seed=9),
                         actuator=Actuator(delay=0.0077, reading="force")),
                Scenario(controller=make_controller("add"), road=Bump(),
                         actuator=Actuator(max_delay=0.03),
                         delay_profile=random_delay_profile(0.03, 0.46, 3e-4, seed=5)),
                Scenario(controller=make_controller("passive_mr"), road=Eq22Road(seed=10),
                         actuator=Actuator.from_response_times(0.021, 0.027, delay=0.0049))]
''')
_ns: dict = {}
exec(COVERAGE_SOURCE, _ns)  # noqa: S102 - our own source, shared with the subprocesses
coverage_batch = _ns["coverage_batch"]
KERNEL_NAMES = _ns["KERNEL_NAMES"]
build = _ns["build"]


def _run_child(code: str, env_extra: dict | None = None) -> str:
    env = dict(os.environ)
    env.update(env_extra or {})
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout


def _scaled_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """max |a - b| per scenario, relative to the scenario's max |a| in that channel."""
    axes = tuple(range(1, a.ndim))
    scale = np.max(np.abs(a), axis=axes)
    return np.max(np.abs(a - b), axis=axes) / np.where(scale > 0, scale, 1.0)


@pytest.fixture(scope="module")
def coverage_results():
    scenarios = coverage_batch(0.3)
    ref = simulate(scenarios, t_end=0.3, engine="numpy")
    fast = simulate(scenarios, t_end=0.3, engine="numba")
    return scenarios, ref, fast


def test_coverage_batch_covers_everything(coverage_results):
    scenarios, _, _ = coverage_results
    names = {sc.controller.name for sc in scenarios}
    assert names == set(CONTROLLER_NAMES) - {"python", "mpc"}
    assert {sc.actuator.reading for sc in scenarios} == {"current", "force"}
    assert any(sc.delay_profile is not None for sc in scenarios)
    assert any(sc.actuator.rise_time_constant != sc.actuator.fall_time_constant for sc in scenarios)
    assert any(sc.ideal_actuator for sc in scenarios)
    road_types = {type(sc.road) for sc in scenarios}
    assert road_types == {Bump, Eq22Road, FilteredNoiseRoad, ISO8608Road, SampledRoad}
    assert {sc.road.method for sc in scenarios if isinstance(sc.road, ISO8608Road)} == {
        "harmonic", "filtered", "ifft"}


def test_compiled_matches_numpy_reference(coverage_results):
    """Every output channel and running metric equal to the last bit (module docstring)."""
    scenarios, ref, fast = coverage_results
    assert fast.engine == "numba"
    assert ref.status == fast.status
    np.testing.assert_array_equal(ref.time, fast.time)
    for name in CHANNELS:
        d = _scaled_difference(getattr(ref, name), getattr(fast, name))
        worst = int(np.argmax(d))
        assert d[worst] == 0.0, f"{name}: {d[worst]:.3g} in {scenarios[worst].label}"
    for key, v in ref.summary.items():
        assert np.array_equal(fast.summary[key], v), key


@pytest.mark.slow
def test_engines_bit_identical_over_longer_runs():
    """Over a longer run, on-off laws and passivity clip included, and on an odd
    controller grid, the engines agree to the last bit (whatever numpy's SIMD build)."""
    sc = coverage_batch(0.6)
    r1 = simulate(sc, t_end=0.6, engine="numpy")
    r2 = simulate(sc, t_end=0.6, engine="numba")
    diff = [n for n in CHANNELS if not np.array_equal(getattr(r1, n), getattr(r2, n))]
    diff += [k for k in r1.summary if not np.array_equal(r1.summary[k], r2.summary[k])]
    # A controller sample of 3 plant steps: chunks (4000 steps) start inside a
    # controller interval; delays that are not whole controller samples.
    sc2 = _ns["odd_grid_batch"]()
    r3 = simulate(sc2, t_end=0.45, control_dt=3e-4, engine="numpy")
    r4 = simulate(sc2, t_end=0.45, control_dt=3e-4, engine="numba")
    diff += ["odd grid " + n for n in CHANNELS if not np.array_equal(getattr(r3, n), getattr(r4, n))]
    assert r1.status == r2.status and r3.status == r4.status
    assert diff == []


def _one(seed=7):
    return Scenario(controller=make_controller("dd_smc"), road=Eq22Road(seed=seed),
                    actuator=Actuator.from_response_times(0.021, 0.027, delay=0.028), label="probe")


@pytest.mark.parametrize("engine", ["numba", "numpy"])
def test_batch_size_and_order_independence(engine):
    """The same scenario alone and at position 37 of a shuffled batch of 50
    (other controllers, delays, buffer lengths and roads) gives identical results."""
    probe = _one()
    # 0.1 s: more than twice the largest delay of the batch (45 ms).
    alone = simulate(probe, t_end=0.1, engine=engine)
    rng = np.random.default_rng(3)
    others = []
    for i in range(49):
        name = KERNEL_NAMES[i % len(KERNEL_NAMES)]
        others.append(Scenario(controller=build(name), road=Eq22Road(seed=100 + i),
                               actuator=Actuator(delay=float(rng.uniform(0, 0.045)), max_delay=0.2,
                                                 reading=("current", "force")[i % 2])))
    order = list(rng.permutation(49))
    batch = [others[i] for i in order[:37]] + [probe] + [others[i] for i in order[37:]]
    inside = simulate(batch, t_end=0.1, engine=engine)
    for name in CHANNELS:
        np.testing.assert_array_equal(getattr(alone, name)[0], getattr(inside, name)[37], err_msg=name)
    for key in alone.summary:
        assert alone.summary[key][0] == inside.summary[key][37], key


_HASH_CODE = textwrap.dedent('''
    import hashlib
    from mrsuspension.control import make_controller
    from mrsuspension.roads import Eq22Road, FilteredNoiseRoad, ISO8608Road
    from mrsuspension.simulate import Scenario, simulate
    sc = [Scenario(controller=make_controller("dd_smc"), road=r)
          for r in (Eq22Road(seed=3), FilteredNoiseRoad(road_class="D", seed=4),
                    ISO8608Road(road_class="C", seed=5, method="harmonic", n_harmonics=40))]
    r = simulate(sc, t_end=0.2, engine="numba")
    h = hashlib.sha256()
    for a in (r.road, r.states, r.damper_force):
        h.update(a.tobytes())
    print(h.hexdigest())
''')


def test_seeds_bit_identical_across_processes():
    """A fresh process and this one give the same roads and responses, bit for bit."""
    ns: dict = {}
    import contextlib
    import io
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        exec(_HASH_CODE, ns)  # noqa: S102
    here = buf.getvalue().strip()
    there = _run_child(_HASH_CODE).strip()
    assert here == there
    assert len(here) == 64


def test_record_every_and_metrics_only():
    """Decimated records are the full record's every k-th sample; metrics-only
    runs give the same running metrics and no series."""
    sc = [_one(1), _one(2)]
    full = simulate(sc, t_end=0.2, engine="numba")
    every = simulate(sc, t_end=0.2, engine="numba", record_every=7)
    bare = simulate(sc, t_end=0.2, engine="numba", record=False)
    # The driver computes time as index * dt * record_every: equal to rounding.
    np.testing.assert_allclose(every.time, full.time[::7], rtol=1e-12, atol=0)
    for name in CHANNELS:
        full_ch = getattr(full, name)
        np.testing.assert_array_equal(getattr(every, name), full_ch[:, ::7], err_msg=name)
        assert getattr(bare, name) is None
    for key in full.summary:
        np.testing.assert_array_equal(bare.summary[key], full.summary[key])
        np.testing.assert_array_equal(every.summary[key], full.summary[key])


class _NegativeSkyhook(Controller):
    """u = -30 kN s/m * dz_b: negative damping, diverges (test-only controller)."""

    name = "negative_skyhook"

    def pack(self, plant, damper, control_dt, actuator=None):
        return PackedLaw(laws.KIND_LINEAR, np.array([0.0, 0.0, -30000.0, 0.0]))


class _NaNGain(Controller):
    """A linear law with a NaN gain: its output is NaN at the first sample (test-only)."""
    name = "nan_gain"

    def pack(self, plant, damper, control_dt, actuator=None):
        return PackedLaw(laws.KIND_LINEAR, np.array([0.0, 0.0, np.nan, 0.0]))


@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_non_finite_law_output_is_refused(engine):
    """A law returning NaN raises ParameterError naming the scenario on both backends
    (numpy at the sample, the kernel after the chunk), instead of a silent NaN or a
    divergence (the vehicles': ``tests/test_vehicle_engine.py``)."""
    from mrsuspension.errors import ParameterError
    with pytest.raises(ParameterError, match="scenario 0 .*non-finite output"):
        simulate(Scenario(controller=_NaNGain(), road=Bump()), t_end=0.01, engine=engine)


def test_divergence_marked_alike():
    """A diverging scenario is marked at the same step by both engines; its
    neighbour in the batch is unaffected."""
    sc = [Scenario(controller=_NegativeSkyhook(), road=Bump(), ideal_actuator=True), _one()]
    ref = simulate(sc, t_end=0.15, engine="numpy")
    fast = simulate(sc, t_end=0.15, engine="numba")
    assert fast.status == ref.status == ("diverged", "ok")
    assert fast.diverged_at[0] == ref.diverged_at[0] > 0
    assert np.all(np.isfinite(fast.states))
    np.testing.assert_array_equal(fast.states[1], simulate(_one(), t_end=0.15, engine="numba").states[0])


def test_no_allocation_per_step():
    """The kernel's heap allocations do not grow with the number of steps
    (numba's NRT allocation counters, enabled by NUMBA_NRT_STATS=1)."""
    code = textwrap.dedent('''
        import json
        import numpy as np
        from numba.core.runtime import rtsys
        from mrsuspension.control import make_controller
        from mrsuspension.roads import Eq22Road
        from mrsuspension.simulate import Scenario, engine, kernel
        from mrsuspension.simulate.scenario import make_grid, pack_batch
        kernel.warmup()
        sc = [Scenario(controller=make_controller(n), road=Eq22Road(seed=1))
              for n in ("dd_smc", "smith", "add", "skyhook_onoff")]
        counts = []
        for steps in (10, 4000):
            grid = make_grid(steps * 1e-4, 1e-4, 1e-3, 1)
            b = pack_batch(sc, grid)
            st = engine._new_state(b)
            Z = np.zeros((2 * steps + 1, b.n))
            before = rtsys.get_allocation_stats().alloc
            kernel.step_chunk_numba(0, steps, steps, Z, grid, 0, b, st, None, None)
            counts.append(rtsys.get_allocation_stats().alloc - before)
        print(json.dumps(counts))
    ''')
    counts = json.loads(_run_child(code, {"NUMBA_NRT_STATS": "1"}).splitlines()[-1])
    assert counts[0] == counts[1], counts


def test_warmup_and_disk_cache():
    """A second process loads the kernel from the disk cache instead of compiling."""
    here = kernel.warmup()
    assert here.success and here.status in ("compiled", "cached", "loaded")
    assert here.seconds >= 0 and here.n_threads >= 1
    code = textwrap.dedent('''
        import json
        from mrsuspension.simulate import kernel
        w = kernel.warmup()
        print(json.dumps({"status": w.status, "hit": w.cache_hit, "s": w.seconds}))
    ''')
    child = json.loads(_run_child(code).splitlines()[-1])
    assert child["status"] == "cached" and child["hit"] is True
    assert 0 < child["s"]


def test_cache_stamp_covers_the_shared_sources():
    """An edit of any shared physics file invalidates the cached kernel."""
    names = {os.path.relpath(p, os.path.dirname(kernel.__file__)) for p in kernel.kernel_source_files()}
    for expected in ("kernel.py", "_kernel_body.py", "physics.py", os.path.join("..", "model.py"),
                     os.path.join("..", "damper.py"), os.path.join("..", "actuator.py"),
                     os.path.join("..", "dynamics.py"), os.path.join("..", "counter_rng.py"),
                     os.path.join("..", "control", "laws.py"), os.path.join("..", "control", "predict.py"),
                     os.path.join("..", "estimation", "sample.py"), os.path.join("..", "estimation", "observer.py"),
                     os.path.join("..", "estimation", "health.py"), os.path.join("..", "estimation", "faults.py")):
        assert expected in names


def test_compiled_rejects_non_functions():
    with pytest.raises(TypeError, match="`func` must be a plain Python function"):
        kernel.compiled(np.tanh)
    with pytest.raises(TypeError, match="`func` must be a plain Python function"):
        kernel.compiled(len)


def test_compiled_function_matches_its_source():
    """Shared functions compiled from their source give their Python results
    (arithmetic only, so bit for bit; Eq. 3 right-hand side and the lag)."""
    from mrsuspension.actuator import lag_step
    from mrsuspension.model import rhs
    from mrsuspension.params import Vehicle
    pv = Vehicle().as_array()
    f_rhs = kernel.compiled(rhs)
    f_lag = kernel.compiled(lag_step)
    x = (0.01, -0.02, 0.3, -0.4)
    assert f_rhs(x, 250.0, 0.005, pv) == rhs(x, 250.0, 0.005, pv)
    for cur, tgt in ((0.2, 1.5), (1.5, 0.2)):
        assert f_lag(cur, tgt, 0.3, 0.1) == lag_step(cur, tgt, 0.3, 0.1)


def test_kernels_use_numba_public_api_only():
    """No numba internals, no functions rebuilt from code objects, no exec of
    source strings anywhere in the package (the kernels are generated modules
    imported normally, see mrsuspension.engine.jit)."""
    from pathlib import Path

    import mrsuspension
    root = Path(mrsuspension.__file__).parent
    found = [f"{p.relative_to(root)}: {pattern}" for p in root.rglob("*.py")
             for pattern in ("numba.core", "FunctionType(", "exec(") if pattern in p.read_text()]
    assert found == []


def test_filtered_roads_run_inside_the_kernel_and_match_their_streams():
    """The kernel steps the filtered-noise roads itself; its road samples equal
    the road's own stream (counter-based draws) bit for bit, whatever the
    batch, and the other roads are still fed."""
    from mrsuspension.simulate import engine
    sc = [Scenario(controller=make_controller("skyhook"), road=Eq22Road(seed=5)),
          Scenario(controller=make_controller("skyhook"),
                   road=FilteredNoiseRoad(road_class="D", seed=6, initial="stationary")),
          Scenario(controller=make_controller("skyhook"), road=Bump(start=0.01))]
    plan, _ = engine._road_plan(sc, 5e-5, True)
    assert plan.road_ou.tolist() == [1.0, 1.0, 0.0] and plan.fed == (2,)
    res = simulate(sc, t_end=0.05, engine="numba")
    for i, s in enumerate(sc):
        np.testing.assert_array_equal(res.road[i], s.road.sample(1001, 5e-5)[::2])
    alone = simulate(sc[1], t_end=0.05, engine="numba")
    np.testing.assert_array_equal(alone.road[0], res.road[1])
