"""The batched fixed-step simulator (simulate/): accuracy, order, batches, divergence, bad input.

Reference sources:

* The passive car (c_s alone) on the bump of Eq. 21 is a linear system, so its
  response is known exactly (docs/errata.md §6). On the bump the road is the
  output of a linear exosystem w = [1, cos(Omega t), sin(Omega t)],
  z_r = (lambda/2)(w_0 - w_1), Omega = 2 pi v / l. Augmenting Eq. 4's A and E
  with it gives an autonomous linear system whose solution
  ``scipy.signal.lsim`` propagates by matrix exponentials with no input
  interpolation error (after the bump, the car's own A from the state at
  t = l/v). This is an independent computation by a well-kept library. A second
  check drives lsim with Eq. 21 itself on a 10 us input grid, its interpolation
  error estimated by Richardson extrapolation.
* RK4's error for a linear oscillator of frequency omega is of order
  (omega h)^4 per unit of omega t; the fastest mode here is the wheel hop,
  omega = |lambda_max(A)| = 2 pi 12.2 Hz (the paper's Section V quotes 13.2 Hz), so
  (omega h)^4 = 3.5e-9 at h = 0.1 ms.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.signal import lsim

from mrsuspension import Actuator, Vehicle, roads
from mrsuspension.control import Controller, PackedLaw, Passive, make_controller, register_law
from mrsuspension.control import laws
from mrsuspension.model import state_space
from mrsuspension.simulate import Scenario, simulate
from mrsuspension.simulate.scenario import DIVERGENCE_LIMITS

BUMP = roads.Bump()
VEHICLE = Vehicle()
SS = state_space(VEHICLE)
OMEGA_MAX = float(np.abs(np.linalg.eigvals(SS.A)).max())    # wheel hop [rad/s]
T_END = 0.4                                                  # bump (0.18 s) and 0.22 s of free response


def exact_passive_bump(t: np.ndarray, bump: roads.Bump = BUMP) -> np.ndarray:
    """States (len(t), 4) of the passive car on ``bump`` (start 0), exact up to rounding."""
    A, E = SS.A, SS.E
    om = 2.0 * np.pi * bump.speed / bump.length
    S = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -om], [0.0, om, 0.0]])
    c = np.array([[bump.height / 2, -bump.height / 2, 0.0]])           # Eq. 21: (lambda/2)(1 - cos)
    A_aug = np.block([[A, E @ c], [np.zeros((3, 4)), S]])
    on = t <= bump.end
    t_on = t[on]
    _, _, xa = lsim((A_aug, np.zeros((7, 1)), np.eye(7), np.zeros((7, 1))), None, t_on,
                    X0=[0, 0, 0, 0, 1, 1, 0])
    x_end = (expm(A_aug * (bump.end - t_on[-1])) @ xa[-1])[:4]
    t_off = t[~on]
    if t_off.size == 0:
        return xa[:, :4]
    x_first = expm(A * (t_off[0] - bump.end)) @ x_end
    _, _, x_off = lsim((A, np.zeros((4, 1)), np.eye(4), np.zeros((4, 1))), None, t_off - t_off[0],
                       X0=x_first)
    return np.vstack([xa[:, :4], x_off.reshape(t_off.size, 4)])


def test_exosystem_reproduces_eq21():
    """Check of the reference itself: (lambda/2)(w0 - w1) is Eq. 21 on the bump."""
    t = np.linspace(0.0, BUMP.end, 50)
    om = 2.0 * np.pi * BUMP.speed / BUMP.length
    np.testing.assert_allclose(BUMP.height / 2 * (1 - np.cos(om * t)), BUMP.height_at(t), rtol=0, atol=1e-15)


@pytest.fixture(scope="module")
def passive_bump():
    res = simulate(Scenario(controller=Passive(), road=BUMP), t_end=T_END, dt=1e-4, control_dt=1e-3)
    return res, exact_passive_bump(res.time)


def test_passive_bump_matches_exact_linear_solution(passive_bump):
    """Time series agree to (omega h)^4 of each channel's peak (observed ~3e-11)."""
    res, x_ref = passive_bump
    assert res.success and res.status == ("ok",)
    tol = (OMEGA_MAX * 1e-4) ** 4
    assert 3e-9 < tol < 4e-9
    for i in range(4):
        scale = np.abs(x_ref[:, i]).max()
        err = np.abs(res.states[0, :, i] - x_ref[:, i]).max() / scale
        assert err <= tol, f"state {i}: relative error {err:.2e} > {tol:.2e}"


def test_passive_bump_outputs_and_peaks_match_exact_solution(passive_bump):
    """Outputs of Eq. 4 (C x + G z_r, u = 0) and their peaks, same tolerance."""
    res, x_ref = passive_bump
    zr = BUMP.height_at(res.time)
    np.testing.assert_array_equal(res.road[0], zr)                # the engine sees Eq. 21 exactly
    y_ref = x_ref @ SS.C.T + zr[:, None] * SS.G[:, 0]
    load_ref = VEHICLE.tire_stiffness * y_ref[:, 2]
    tol = (OMEGA_MAX * 1e-4) ** 4
    pairs = [(res.body_acceleration[0], y_ref[:, 0]), (res.suspension_deflection[0], y_ref[:, 1]),
             (res.tire_deflection[0], y_ref[:, 2]), (res.tire_load[0], load_ref)]
    for got, ref in pairs:
        scale = np.abs(ref).max()
        assert np.abs(got - ref).max() <= tol * scale
        assert abs(np.abs(got).max() - scale) <= tol * scale          # the peak
    np.testing.assert_array_equal(res.damper_force[0], 0.0)         # c_s alone: no MR force
    # The running summary sees every plant step, here all recorded.
    assert res.summary["body_acc_peak"][0] == pytest.approx(np.abs(y_ref[:, 0]).max(), rel=tol)
    assert res.summary["body_acc_rms"][0] == pytest.approx(np.sqrt(np.mean(y_ref[:, 0] ** 2)), rel=1e-6)


def test_passive_bump_matches_lsim_on_a_fine_input_grid(passive_bump):
    """The same check with lsim driven by Eq. 21 sampled every 10 us (linear
    interpolation in between). lsim's own error is then the O(h_in^2) input
    interpolation error, estimated by Richardson from a 20 us run (|x_10 - x_20| / 3;
    this estimate is checked against the exact reference). Tolerance: (omega h)^4
    for RK4 plus twice that estimate."""
    res, x_exact = passive_bump

    def lsim_fine(h_in):
        t = np.arange(int(round(T_END / h_in)) + 1) * h_in
        _, _, x = lsim((SS.A, SS.E, np.eye(4), np.zeros((4, 1))), BUMP.height_at(t), t)
        return x[:: int(round(1e-4 / h_in))]

    x10, x20 = lsim_fine(1e-5), lsim_fine(2e-5)
    scale = np.abs(x_exact).max(axis=0)
    lsim_err = np.abs(x10 - x20).max(axis=0) / 3.0
    np.testing.assert_allclose(np.abs(x10 - x_exact).max(axis=0), lsim_err, rtol=0.05)
    tol = (OMEGA_MAX * 1e-4) ** 4 * scale + 2.0 * lsim_err
    assert np.all(np.abs(res.states[0] - x10).max(axis=0) <= tol)
    # peaks of the states
    assert np.all(np.abs(np.abs(res.states[0]).max(axis=0) - np.abs(x10).max(axis=0)) <= tol)


def test_rk4_convergence_order_is_four():
    """Halving the plant step divides the error by 2^4 (classical RK4) on the smooth
    passive bump (the bump's ends, where z_r'' jumps, lie on every grid: 0.18 s)."""
    steps = (1e-3, 5e-4, 2.5e-4)
    errors = []
    for dt in steps:
        # 0.3 s: the bump and 0.12 s of its free response, where the largest errors lie (the
        # orders are those over 0.6 s to 8 digits, measured).
        res = simulate(Scenario(controller=Passive(), road=BUMP), t_end=0.3, dt=dt,
                       control_dt=steps[0])
        common = np.rint(res.time / steps[0]).astype(int) * steps[0]
        keep = np.isclose(res.time, common, rtol=0, atol=1e-12)    # the coarse grid's times
        x_ref = exact_passive_bump(res.time[keep])
        errors.append(np.abs(res.states[0, keep] - x_ref).max(axis=0) / np.abs(x_ref).max(axis=0))
    errors = np.array(errors)                                         # (3 steps, 4 states)
    orders = np.log2(errors[:-1] / errors[1:])
    assert np.all((orders > 3.8) & (orders < 4.2)), orders


# ---------------------------------------------------------------------------
# divergence
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class _NegativeSkyhook(Controller):
    """u = g . x with g = [0, 0, -c, 0]: the body force +c dz_b is negative damping
    (test-only destabilising law, applied by an ideal actuator)."""

    c: float = 20_000.0
    name: ClassVar[str] = "negative_skyhook"

    def pack(self, plant, damper, control_dt, actuator=None):
        return PackedLaw(laws.KIND_LINEAR, np.array([0.0, 0.0, -self.c, 0.0]))


def test_diverging_scenario_is_marked_with_its_time_and_no_nan():
    """Negative body damping c > c_s makes the closed loop A + B g unstable (checked by
    its eigenvalues); the state leaves the bounds of DIVERGENCE_LIMITS within the run."""
    gain = np.array([0.0, 0.0, -_NegativeSkyhook().c, 0.0])
    growth = np.linalg.eigvals(SS.A + SS.B @ gain[None, :]).real.max()
    assert growth > 10.0                                              # 1/s: e-fold in < 0.1 s
    bad = Scenario(controller=_NegativeSkyhook(), road=roads.ZeroRoad(), ideal_actuator=True,
                   x0=(0.01, 0.0, 0.0, 0.0))
    good = Scenario(controller=Passive(), road=roads.ZeroRoad(), x0=(0.01, 0.0, 0.0, 0.0))
    res = simulate([bad, good], t_end=0.2, dt=1e-4, control_dt=1e-3)       # it diverges at 0.14 s
    assert res.status == ("diverged", "ok")
    assert not res.success
    t_div = res.diverged_at[0]
    assert 0.0 < t_div < 0.2
    assert np.isnan(res.diverged_at[1])
    assert f"diverged at t = {t_div:.4f} s" in res.message[0]
    for name in ("states", "body_acceleration", "suspension_deflection", "tire_deflection", "tire_load",
                 "current_command", "current_applied", "damper_force", "desired_force"):
        assert np.all(np.isfinite(getattr(res, name))), name
    limits = np.asarray(DIVERGENCE_LIMITS)
    assert np.all(np.abs(res.states[0]) <= limits)                   # the last bounded state is held
    after = res.time >= t_div
    held = res.states[0, after]
    np.testing.assert_array_equal(held, np.broadcast_to(held[0], held.shape))
    m = res.metrics(0)
    assert m["status"] == "diverged" and m["diverged_at_s"] == pytest.approx(t_div)
    assert res.metrics(1)["diverged_at_s"] is None
    with pytest.raises(RuntimeError, match=r"#0: diverged at t ="):
        res.raise_if_diverged()


# ---------------------------------------------------------------------------
# batches
# ---------------------------------------------------------------------------
SERIES = ("states", "body_acceleration", "suspension_deflection", "tire_deflection", "tire_load", "road",
          "desired_force", "current_command", "current_applied", "damper_force", "diverged_at")


def test_scenario_alone_equals_scenario_in_mixed_batch():
    """A batch is a set of independent cases: mixing kinds, roads, delays, lags and
    readings around a scenario must not change it by a single bit."""
    target = Scenario(controller=make_controller("skyhook"), road=BUMP, actuator=Actuator(delay=0.012),
                      passive_damping=False, label="target")
    others = [
        Scenario(controller=Passive(), road=BUMP),
        Scenario(controller=make_controller("dd_smc", design_delay=0.02), road=roads.make_road("iso-C", seed=3),
                 actuator=Actuator.from_response_times(0.021, 0.027, delay=0.02)),
        Scenario(controller=make_controller("skyhook_onoff"), road=BUMP,
                 actuator=Actuator(delay=0.028, reading="force")),
        Scenario(controller=make_controller("add"), road=roads.make_road("eq22", seed=1),
                 delay_profile=np.full(300, 0.015)),
        Scenario(controller=make_controller("passive_mr", current=1.0), road=BUMP, x0=(0.01, 0, 0, 0)),
    ]
    kw = dict(t_end=0.1, dt=1e-4, control_dt=1e-3)
    alone = simulate(target, **kw)
    batch = simulate(others[:2] + [target] + others[2:], **kw)
    assert batch.n == 6 and batch.success
    assert batch.scenarios[2].label == "target"
    for name in SERIES:
        np.testing.assert_array_equal(getattr(batch, name)[2], getattr(alone, name)[0], err_msg=name)
    for key in alone.summary:
        assert batch.summary[key][2] == alone.summary[key][0], key


def test_record_false_keeps_the_same_summary():
    """record=False keeps only the running metrics, the same numbers."""
    sc = Scenario(controller=make_controller("skyhook"), road=BUMP)
    kw = dict(t_end=0.1, dt=1e-4, control_dt=1e-3)
    full, lean = simulate(sc, **kw), simulate(sc, record=False, **kw)
    assert lean.states is None and lean.body_acceleration is None
    for key in full.summary:
        assert lean.summary[key][0] == full.summary[key][0]


def test_record_every_and_metrics_start():
    """record_every = 10 keeps every 10th sample of the full record bit for bit; the
    running summary from metrics_start equals the statistics of the full record from
    there (both see every plant step)."""
    sc = Scenario(controller=make_controller("skyhook"), road=BUMP, actuator=Actuator(delay=0.01))
    kw = dict(t_end=0.15, dt=1e-4, control_dt=1e-3, metrics_start=0.05)
    full, thin = simulate(sc, **kw), simulate(sc, record_every=10, **kw)
    np.testing.assert_allclose(thin.time, full.time[::10], rtol=1e-15, atol=0)
    for name in SERIES[:-1]:
        np.testing.assert_array_equal(getattr(thin, name)[0], getattr(full, name)[0][::10], err_msg=name)
    keep = full.time >= 0.05 - 1e-12
    acc, load = full.body_acceleration[0, keep], full.tire_load[0, keep]
    assert full.summary["body_acc_rms"][0] == pytest.approx(np.sqrt(np.mean(acc ** 2)), rel=1e-12)
    assert full.summary["tire_load_rms"][0] == pytest.approx(np.sqrt(np.mean(load ** 2)), rel=1e-12)
    assert full.summary["body_acc_peak"][0] == np.abs(acc).max()
    assert full.summary["deflection_peak"][0] == np.abs(full.suspension_deflection[0, keep]).max()
    for key in full.summary:
        assert thin.summary[key][0] == full.summary[key][0], key


# ---------------------------------------------------------------------------
# bad input
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("dt", [0.0, -1e-4, math.nan])
def test_zero_or_bad_step_is_rejected(dt):
    with pytest.raises(ValueError, match=r"`dt` must be a positive number of seconds"):
        simulate(Scenario(), t_end=0.1, dt=dt)


def test_control_dt_must_be_whole_multiple_of_dt():
    with pytest.raises(ValueError, match=r"`control_dt` \(0.00015 s\) must be a whole multiple of `dt`"):
        simulate(Scenario(), t_end=0.1, dt=1e-4, control_dt=1.5e-4)
    with pytest.raises(ValueError, match=r"must be a whole multiple of `dt`"):
        simulate(Scenario(), t_end=0.1, dt=1e-4, control_dt=5e-5)


def test_other_grid_errors():
    with pytest.raises(ValueError, match=r"`t_end` must be a positive number"):
        simulate(Scenario(), t_end=0.0)
    with pytest.raises(ValueError, match=r"`dt` = 0.01 s is too coarse"):
        simulate(Scenario(), t_end=0.1, dt=1e-2, control_dt=1e-2)
    with pytest.raises(ValueError, match=r"`record_every` must be a positive integer"):
        simulate(Scenario(), t_end=0.1, record_every=0)
    with pytest.raises(ValueError, match=r"`scenarios` is empty"):
        simulate([], t_end=0.1)
    with pytest.raises(ValueError, match=r"`engine` must be one of"):
        simulate(Scenario(), t_end=0.1, engine="fortran")


#: Arguments every batched run (simulate, simulate_sensed, run_vehicles) refuses by
#: name before any work: a bare TypeError from inside, or silently read by truth value.
BAD_RUN_ARGUMENTS = [
    ("scenarios", dict(scenarios=None), TypeError, r"`scenarios` must be a \w+ or a sequence of them \(got NoneType\)"),
    ("scenarios", dict(scenarios="x"), TypeError, r"`scenarios` must be a \w+ or a sequence of them \(got str\)"),
    ("scenarios", dict(scenarios=[]), ValueError, r"`scenarios` is empty; give at least one \w+"),
    ("scenarios", dict(scenarios=["x"]), TypeError, r"`scenarios\[0\]` must be a \w+ \(got str\)"),
    ("progress", dict(progress=5), TypeError, r"`progress` must be None or a callable"),
    ("record", dict(record="no"), TypeError, r"`record` must be True or False \(got 'no'\)"),
    ("record", dict(record=0), TypeError, r"`record` must be True or False \(got 0\)"),
    ("record_every", dict(record_every=True), TypeError, r"`record_every` must be a positive integer \(got True\)"),
    ("record_every", dict(record_every=2.5), TypeError, r"`record_every` must be a positive integer \(got 2.5\)"),
    ("record_every", dict(record_every=0), ValueError, r"`record_every` must be a positive integer \(got 0\)"),
]


@pytest.mark.parametrize("name, kw, exc, match", BAD_RUN_ARGUMENTS, ids=[f"{r[0]}-{i}" for i, r in
                                                                         enumerate(BAD_RUN_ARGUMENTS)])
def test_simulate_refuses_bad_run_arguments_by_name(name, kw, exc, match):
    from mrsuspension.errors import ParameterError
    kw = dict(kw)
    scs = kw.pop("scenarios", Scenario())
    with pytest.raises(exc, match=match) as info:
        simulate(scs, t_end=0.01, engine="auto", **kw)      # "auto" too: refused before the engine is chosen
    assert isinstance(info.value, ParameterError)


def test_simulate_keeps_numpy_integers_and_booleans_of_the_run_arguments():
    res = simulate([Scenario()], t_end=0.002, engine="numpy", record_every=np.int64(2), record=np.True_)
    assert res.time.shape == (11,)


def test_t_end_off_the_step_grid_is_refused_where_it_is_typed_and_rounded_where_computed():
    """``--t-end 0.01005`` at dt = 0.1 ms ran 100 steps (0.01 s) while reporting 0.01005 s:
    the readers of typed values (the CLI, study and tune files) refuse it with
    ``exact=True``; the API rounds a computed t_end to the nearest step, and the
    result's time says where it ended."""
    from mrsuspension.simulate.scenario import make_grid
    with pytest.raises(ValueError, match=r"`t_end` \(0.01005 s\) must be a whole number of steps of `dt` "
                                         r"\(0.0001 s\); give 0.01 or 0.0101"):
        make_grid(0.01005, 1e-4, 1e-3, 1, exact=True)
    assert make_grid(0.3, 1e-4, 1e-3, 1, exact=True).n_steps == 3000      # 0.3 / 1e-4 rounds off
    res = simulate(Scenario(), t_end=0.01004, engine="numpy")
    assert res.time[-1] == pytest.approx(0.01, abs=1e-15)


def test_scenario_rejects_bad_parts():
    with pytest.raises(TypeError, match=r"`road` must be a road"):
        Scenario(road="bump")
    with pytest.raises(TypeError, match=r"`controller` must be a Controller"):
        Scenario(controller="skyhook")
    with pytest.raises(ValueError, match=r"`x0` must contain only finite numbers"):
        Scenario(x0=(math.nan, 0, 0, 0))
    with pytest.raises(ValueError, match=r"`x0` must have shape \(4,\)"):
        Scenario(x0=(0.0, 0.0))
    with pytest.raises(ValueError, match=r"`ideal_actuator` needs a force law"):
        simulate(Scenario(controller=make_controller("skyhook_onoff"), ideal_actuator=True), t_end=0.01)


@pytest.mark.parametrize("kw, match", [
    (dict(vehicle={"sprung_mass": 320.0}), r"`vehicle` must be a Vehicle"),
    (dict(damper=None), r"`damper` must be a SigmoidDamper"),
    (dict(actuator=0.028), r"`actuator` must be an Actuator"),
    (dict(model_vehicle={"sprung_mass": 320.0}), r"`model_vehicle` must be a Vehicle"),
    # a string's truth value: "no" kept c_s and ran the ideal actuator
    (dict(passive_damping="no"), r"`passive_damping` must be True or False"),
    (dict(ideal_actuator="no"), r"`ideal_actuator` must be True or False"),
    (dict(label=5), r"`label` must be a string"),
])
def test_scenario_refuses_parts_of_the_wrong_type_by_name(kw, match):
    """A part of the wrong type was taken as given: an AttributeError deep in the packing,
    or a flag read by its truth value (``passive_damping="no"`` ran as True)."""
    from mrsuspension.errors import ParameterError
    with pytest.raises(ParameterError, match=match):
        Scenario(**kw)
    assert Scenario(passive_damping=np.bool_(False)).passive_damping is False


def test_parameter_sets_store_numpy_numbers_as_floats_of_the_same_value():
    """``Vehicle(sprung_mass=np.array(320.))`` kept the 0-d array in the frozen dataclass;
    every numpy number of a parameter set is now stored as the Python float of its
    value, and a 0-d boolean or string array is refused as its scalar is."""
    from mrsuspension.errors import ParameterTypeError
    from mrsuspension.params import Actuator, SigmoidDamper, TravelStops, Vehicle
    from mrsuspension.vehicle.params import VehicleModel
    v = Vehicle(sprung_mass=np.array(320.0), unsprung_mass=np.float32(40.5), spring_stiffness=np.int64(20000))
    assert [type(x) for x in (v.sprung_mass, v.unsprung_mass, v.spring_stiffness)] == [float] * 3
    assert (v.sprung_mass, v.unsprung_mass, v.spring_stiffness) == (320.0, 40.5, 20000.0)
    assert v == Vehicle(sprung_mass=320.0, unsprung_mass=40.5, spring_stiffness=20000.0)
    assert type(Actuator(delay=np.array(0.028)).delay) is float and Actuator(delay=np.array(0.028)).delay == 0.028
    assert type(SigmoidDamper(a=np.float64(2.0)).a) is float
    assert type(TravelStops(np.array(0.05), 0.05, 1e5).free_travel_compression) is float
    assert type(VehicleModel.quarter().with_(sprung_mass=np.array(320.0)).sprung_mass) is float
    assert Vehicle(sprung_mass=3, unsprung_mass=40).sprung_mass == 3      # a Python number is kept as given
    for bad in (np.array(True), np.array("320")):
        with pytest.raises(ParameterTypeError, match=r"`sprung_mass` must be a real number"):
            Vehicle(sprung_mass=bad)


@pytest.mark.parametrize("spec", ["iso-Z", "iso-", "cobblestone", "iso-C:wavelet"])
def test_unknown_road_class_is_rejected(spec):
    with pytest.raises(ValueError, match=r"`road` .* is unknown; valid: bump, eq22, iso-A"):
        roads.make_road(spec)


def test_unknown_iso_class_in_road_object_is_rejected():
    with pytest.raises(ValueError, match=r"`road_class` must be one of the ISO 8608 classes A, B, C"):
        roads.ISO8608Road(road_class="Z")


def test_delay_profile_too_short_for_the_run():
    sc = Scenario(controller=make_controller("skyhook"), delay_profile=np.zeros(5))
    with pytest.raises(ValueError, match=r"`delay_profile` has 5 samples; the run needs 101"):
        simulate(sc, t_end=0.1, dt=1e-4, control_dt=1e-3)


def test_auto_engine_runs_tiny_row_law_batches_on_numpy_and_the_rest_compiled(monkeypatch):
    """engine="auto": a batch of built-in row laws whose numpy cost (plant steps weighted
    by the batch width) is within AUTO_NUMPY_STEPS runs on the numpy reference (the
    kernel's first load costs more), in a process that has not loaded the kernel; a
    predictor law, a longer or wider batch, a preview window, or a process with the
    kernel loaded take the kernel. The result names the engine; the numbers are the
    engines' own (equal to rounding, tests/test_kernel.py)."""
    import sys
    import types

    from mrsuspension.simulate import AUTO_NUMPY_STEPS, AUTO_NUMPY_WIDTH, _auto_engine, numpy_cost

    name = "mrsuspension.simulate.kernel"
    loaded = sys.modules.get(name) or types.ModuleType(name)
    monkeypatch.delitem(sys.modules, name, raising=False)
    tiny = [Scenario(controller=make_controller("skyhook"))]
    assert _auto_engine(tiny, 0.01, 1e-4, 1e-3) == "numpy"
    res = simulate(tiny, t_end=0.01, engine="auto")
    assert res.engine == "numpy"
    # One scenario: the limit is AUTO_NUMPY_STEPS plant steps, less the width's weight.
    limit_s = AUTO_NUMPY_STEPS / (1 + 1 / AUTO_NUMPY_WIDTH) * 1e-4
    assert _auto_engine(tiny, 0.99 * limit_s, 1e-4, 1e-3) == "numpy"
    assert _auto_engine(tiny, 1.01 * limit_s, 1e-4, 1e-3) == "numba"
    assert numpy_cost(2 * AUTO_NUMPY_WIDTH, 100) == 300.0
    widest = int((AUTO_NUMPY_STEPS / 100 - 1) * AUTO_NUMPY_WIDTH)   # 100 steps x (1 + n / width) at the limit
    wide = tiny * widest
    assert _auto_engine(wide, 0.01, 1e-4, 1e-3) == "numpy"
    assert _auto_engine(wide + tiny, 0.01, 1e-4, 1e-3) == "numba"
    assert _auto_engine([Scenario(controller=make_controller("pred_lqr"))], 0.01, 1e-4, 1e-3) == "numba"
    from mrsuspension.sensing import PreviewSensor
    assert _auto_engine([Scenario(preview=PreviewSensor(lookahead_s=0.01))], 0.01, 1e-4, 1e-3) == "numba"
    from mrsuspension.control import PythonLaw
    python = [Scenario(controller=PythonLaw(lambda t, x, zr, memory: 0.0, output="force"))]
    assert _auto_engine(python, 10.0, 1e-4, 1e-3) == "numpy"      # only numpy runs it
    assert _auto_engine([Scenario(controller=make_controller("mpc"))], 0.01, 1e-4, 1e-3) == "numba"
    monkeypatch.setitem(sys.modules, name, loaded)     # loaded: it costs nothing to start now
    assert _auto_engine(tiny, 0.01, 1e-4, 1e-3) == "numba"


def _probe_law(p, cs, x, zr, u_old):
    return p[0] * x[2]


_PROBE_KIND = None


@dataclass(frozen=True)
class _Probe(Controller):
    """A controller of a user-registered law (registered once per process)."""

    name: ClassVar[str] = "auto_engine_probe"

    def pack(self, plant, damper, control_dt, actuator=None):
        global _PROBE_KIND
        if _PROBE_KIND is None:
            _PROBE_KIND = register_law("auto_engine_probe", _probe_law)
        return PackedLaw(_PROBE_KIND, np.array([1000.0]))


def test_auto_engine_runs_a_short_batch_of_a_new_registered_law_on_numpy():
    """A user-registered law's kernel variant compiles on its first use (17-25 s): "auto"
    takes numpy for a batch the numpy reference ends in about that time
    (AUTO_NUMPY_COMPILE_STEPS), the kernel beyond it."""
    from mrsuspension.simulate import AUTO_NUMPY_COMPILE_STEPS, AUTO_NUMPY_WIDTH, _auto_engine

    one = [Scenario(controller=_Probe())]
    limit_s = AUTO_NUMPY_COMPILE_STEPS / (1 + 1 / AUTO_NUMPY_WIDTH) * 1e-4
    assert _auto_engine(one, 0.99 * limit_s, 1e-4, 1e-3) == "numpy"
    assert _auto_engine(one, 1.01 * limit_s, 1e-4, 1e-3) == "numba"


def test_the_sensed_loop_and_the_vehicles_pick_their_engine_by_the_quarter_cars_rule(monkeypatch):
    """One rule (``choose_engine``) for simulate, simulate_sensed and run_vehicles: a
    sensed batch of a user-registered law within AUTO_NUMPY_COMPILE_STEPS runs on numpy
    (its kernel variant would compile first; before, beyond the sensed limit of 500
    steps, it took the kernel), and a vehicle batch that mixes a registered law with a
    predictor law takes the kernel (the predictor laws run scenario by scenario on
    numpy; before, the registered law sent it to numpy)."""
    import sys

    from mrsuspension.sensing import SensorSet
    from mrsuspension.sensing.closed_loop import AUTO_NUMPY_STEPS, simulate_sensed
    from mrsuspension.simulate import batch_kinds, choose_engine

    res = simulate_sensed([Scenario(controller=_Probe())], SensorSet(), t_end=2 * AUTO_NUMPY_STEPS * 1e-4,
                          record=False)
    assert res.success and res.result.engine == "numpy+sensing"
    kernel = "mrsuspension.vehicle.kernel"
    monkeypatch.delitem(sys.modules, kernel, raising=False)
    own, pred = batch_kinds([Scenario(controller=_Probe()),
                             Scenario(controller=make_controller("pred_lqr"), actuator=Actuator(delay=0.028))],
                            0.01, 1e-4, 1e-3)()
    rule = dict(python_law=False, cost=100.0, kernel_module=kernel)
    assert choose_engine(lambda: {own}, **rule) == "numpy"
    assert choose_engine(lambda: {own, pred}, **rule) == "numba"
    assert choose_engine(lambda: {own, pred}, **{**rule, "python_law": True}) == "numpy"
