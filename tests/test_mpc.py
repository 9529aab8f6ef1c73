"""The ``mpc`` law (control/mpc.py): its condensed QP, both engines, passivity,
the runtime and the C export.

References:
* the condensed cost against an independent computation: the continuous
  augmented model (Eq. 4 with the road model) integrated by
  scipy.integrate.solve_ivp at tight tolerances with the blocked force, the
  stage cost summed on the controller grid and the LQR terminal cost added;
* the compiled kernel against the numpy reference engine (same source);
* the exported C against the Python runtime (same source), at 1e-9 A;
* the window's unscanned start and its end against the road record the
  noise-free sensor reads (sensing/preview.py: the window is that record,
  shifted) and the extrapolation written out by hand.
"""
from __future__ import annotations

import numpy as np
import pytest

from mrsuspension.sensing.preview import PreviewSensor
from scipy.integrate import solve_ivp

from mrsuspension.control import MPC, make_controller
from mrsuspension.control.mpc import KIND_MPC, MPC_LAYOUT, _blocks, _horizon_road, condensed_qp, road_blocks
from mrsuspension.control.preview import PREVIEW_AT, fill_unscanned_start, load_window, window_road
from mrsuspension.sensing.preview import preview_windows
from mrsuspension.control.registry import law_spec
from mrsuspension.errors import ParameterError
from mrsuspension.model import state_space
from mrsuspension.params import Actuator, SigmoidDamper, Vehicle
from mrsuspension.roads import Bump, make_road
from mrsuspension.simulate import Scenario, simulate

DT = 1e-3


@pytest.mark.parametrize("growth", [1.0, 1.5, 2.0])
def test_blocks_cover_the_horizon_first_block_one_sample(growth):
    for n, m in [(100, 8), (250, 8), (7, 8), (1, 8), (50, 1), (9, 3)]:
        b = _blocks(n, m, growth)
        assert b[0][0] == 0 and sum(ln for _, ln in b) == n
        assert all(s1 == s0 + l0 for (s0, l0), (s1, _) in zip(b, b[1:]))
        if m > 1 and n > 1:
            assert b[0][1] == 1
        assert len(b) <= min(n, m)
        rb = road_blocks(n, growth)
        assert rb[0][0] == 0 and rb[-1][1] == n and all(e0 == s1 for (_, e0), (s1, _) in zip(rb, rb[1:]))
    # Lengths after the first block grow by the ratio (to the rounding of whole samples).
    lengths = [ln for _, ln in _blocks(250, 8, 1.5)[1:]]
    assert lengths == sorted(lengths) and lengths[-1] / lengths[0] == pytest.approx(1.5 ** 6, rel=0.15)


def _window_at(j, z, look_s=0.25):
    """The law state with the noise-free sensor's window of controller sample ``j`` loaded."""
    w = preview_windows(z, DT, PreviewSensor(lookahead_s=look_s))
    cs = np.zeros(PREVIEW_AT + 1 + 2 * w.heights_m.shape[1])
    load_window(cs, PREVIEW_AT, w.heights_m.shape[1], w.heights_m[j], w.fresh[j].astype(float))
    return cs, w


def test_window_start_before_the_first_scan_follows_the_velocity_estimate():
    """At the record's start the points the sensor has not scanned hold 0 m; filled, the
    road up to the first fresh point k0 is zr + vr u dtc and beyond it keeps the scans'
    differences from point k0; a window whose first point is fresh is left as it is."""
    rng = np.random.default_rng(3)
    z = 0.01 + np.cumsum(rng.normal(0.0, 1e-4, 2000))        # the road starts off 0 m
    vr, zr, n = 0.05, z[40], 250
    cs, w = _window_at(40, z)
    k0 = n - 40
    assert not w.fresh[40, :k0].any() and w.fresh[40, k0:].all()
    assert fill_unscanned_start(cs, vr, DT) == k0
    for u in (0.0, 10.5, k0 - 1.0, float(k0)):
        assert window_road(cs, u, zr, vr, DT) == pytest.approx(zr + vr * u * DT, abs=1e-15)
    for u in (k0 + 1, k0 + 25, n):
        expected = zr + vr * k0 * DT + (z[40 + u] - z[40 + k0])
        assert window_road(cs, float(u), zr, vr, DT) == pytest.approx(expected, abs=1e-15)
    # Past the window's end the law holds its last height.
    assert _horizon_road(cs, n + 30.0, zr, vr, DT) == window_road(cs, float(n), zr, vr, DT)
    # Once every point is scanned the window is the road ahead and the fill changes nothing.
    cs, _ = _window_at(600, z)
    before = cs.copy()
    assert fill_unscanned_start(cs, vr, DT) == 0
    np.testing.assert_array_equal(cs, before)
    for u in (0.0, 17.0, 133.5):
        assert window_road(cs, u, z[600], vr, DT) == pytest.approx(np.interp(600 + u, np.arange(z.size), z),
                                                                  abs=1e-15)
    # No fresh point at all: every point follows the velocity estimate.
    cs = np.zeros(PREVIEW_AT + 1 + 2 * 11)
    load_window(cs, PREVIEW_AT, 11, np.full(11, 0.3), np.zeros(11))
    assert fill_unscanned_start(cs, vr, DT) == 11
    assert window_road(cs, 7.0, zr, vr, DT) == pytest.approx(zr + 7 * vr * DT, abs=1e-15)


@pytest.mark.parametrize("growth, weight", [(1.0, 1.0), (1.5, 0.6)])
def test_condensed_cost_equals_the_cost_along_an_integrated_trajectory(growth, weight):
    """J(u) = 1/2 u'Hu + fq q0 . u + const, and |Rq q0 + Ru u|^2 equals the cost summed
    along the trajectory solve_ivp gives for the same blocked force and road model
    (terminal cost: ``weight`` times the LQR's Riccati solution)."""
    veh = Vehicle().with_(passive_damping=0.0)
    plant = state_space(veh)
    n_steps, tau_f = 30, 0.04
    w = dict(q_body_acc=1.0, q_deflection=36.0, q_tire=350.0, r=1e-6)
    qp = condensed_qp(plant, DT, n_steps, 5, **w, terminal_r=1e-5, road_forecast_tau=tau_f,
                      block_growth=growth, terminal_weight=weight)
    from mrsuspension.control.lqr import lqr_solution
    np.testing.assert_allclose(qp["X"], weight * lqr_solution(plant, 1.0, 36.0, 350.0, 1e-5)[1], rtol=1e-12)
    rng = np.random.default_rng(1)
    q0 = np.array([0.01, -0.004, 0.08, -0.3, 0.2])     # z_b - z_r, def, dz_b, ddef, road velocity
    u = rng.uniform(-1.0, 1.0, len(qp["blocks"]))        # kN
    force = np.concatenate([np.full(ln, 1000.0 * u[b]) for b, (_, ln) in enumerate(qp["blocks"])])
    A, B, E = plant.A, plant.B[:, 0], plant.E[:, 0]

    def rhs(t, s):
        k = min(int(t / DT + 1e-9), n_steps - 1)
        ds = np.zeros(6)
        ds[:4] = A @ s[:4] + B * force[k] + E * s[4]
        ds[4] = s[5]
        ds[5] = -s[5] / tau_f
        return ds

    s = np.array([q0[0], q0[1], q0[2], q0[3], 0.0, q0[4]])
    cost = 0.0
    rates = []
    for k in range(n_steps):
        x = s[:4]
        acc = plant.C[0] @ x + plant.D[0, 0] * force[k]
        tyre = x[0] - x[1] - s[4]
        cost += DT * (w["q_body_acc"] * acc ** 2 + w["q_deflection"] * x[1] ** 2 + w["q_tire"] * tyre ** 2
                      + w["r"] * force[k] ** 2)
        rates.append(x[3])
        s = solve_ivp(rhs, (k * DT, (k + 1) * DT), s, rtol=1e-12, atol=1e-14, method="DOP853").y[:, -1]
    rel = np.array([s[0] - s[4], s[1], s[2], s[3]])
    cost += rel @ qp["X"] @ rel
    direct = np.sum((qp["Rq"] @ q0 + qp["Ru"] @ u) ** 2)
    assert direct == pytest.approx(cost, rel=1e-7)
    const = np.sum((qp["Rq"] @ q0) ** 2)
    assert 0.5 * u @ qp["H"] @ u + (qp["fq"] @ q0) @ u + const == pytest.approx(cost, rel=1e-7)
    mids = [s0 + (ln - 1) // 2 for s0, ln in qp["blocks"]]
    np.testing.assert_allclose(qp["wq"] @ q0 + qp["wu"] @ u, np.array(rates)[mids], rtol=1e-7, atol=1e-10)
    assert np.all(np.linalg.eigvalsh(qp["H"]) > 0)        # strictly convex: the solver's assumption


@pytest.mark.parametrize("growth", [1.0, 1.15])
def test_preview_maps_equal_the_cost_along_an_integrated_trajectory(growth):
    """With a preview window the road velocity over the horizon is given, constant over
    each road block: J = |Rq q0' + Ru u + Rw v|^2 (q0' without the forecast velocity)
    equals the cost summed along the solve_ivp trajectory driven by those block
    velocities, and the blocks' rates follow from wq, wu, ww alike."""
    veh = Vehicle().with_(passive_damping=0.0)
    plant = state_space(veh)
    n_steps = 30
    w = dict(q_body_acc=1.0, q_deflection=36.0, q_tire=350.0, r=1e-6)
    qp = condensed_qp(plant, DT, n_steps, 5, **w, terminal_r=1e-5, road_forecast_tau=0.04,
                      block_growth=1.5, terminal_weight=0.6, road_block_growth=growth)
    rb = qp["road_blocks"]
    assert rb[0][0] == 0 and rb[-1][1] == n_steps and len(rb) == 10
    rng = np.random.default_rng(2)
    q0 = np.array([0.01, -0.004, 0.08, -0.3, 0.0])
    u = rng.uniform(-1.0, 1.0, len(qp["blocks"]))
    v = rng.normal(0.0, 0.3, len(rb))                     # road-block velocities [m/s]
    force = np.concatenate([np.full(ln, 1000.0 * u[b]) for b, (_, ln) in enumerate(qp["blocks"])])
    vel = np.concatenate([np.full(b1 - b0, v[b]) for b, (b0, b1) in enumerate(rb)])
    A, B, E = plant.A, plant.B[:, 0], plant.E[:, 0]

    def rhs(t, s):
        k = min(int(t / DT + 1e-9), n_steps - 1)
        ds = np.zeros(5)
        ds[:4] = A @ s[:4] + B * force[k] + E * s[4]
        ds[4] = vel[k]
        return ds

    s = np.array([q0[0], q0[1], q0[2], q0[3], 0.0])
    cost, rates = 0.0, []
    for k in range(n_steps):
        x = s[:4]
        acc = plant.C[0] @ x + plant.D[0, 0] * force[k]
        cost += DT * (w["q_body_acc"] * acc ** 2 + w["q_deflection"] * x[1] ** 2
                      + w["q_tire"] * (x[0] - x[1] - s[4]) ** 2 + w["r"] * force[k] ** 2)
        rates.append(x[3])
        s = solve_ivp(rhs, (k * DT, (k + 1) * DT), s, rtol=1e-12, atol=1e-14, method="DOP853").y[:, -1]
    rel = np.array([s[0] - s[4], s[1], s[2], s[3]])
    cost += rel @ qp["X"] @ rel
    assert np.sum((qp["Rq"] @ q0 + qp["Ru"] @ u + qp["Rw"] @ v) ** 2) == pytest.approx(cost, rel=1e-7)
    const = np.sum((qp["Rq"] @ q0 + qp["Rw"] @ v) ** 2)
    lin = qp["fq"] @ q0 + qp["fw"] @ v
    assert 0.5 * u @ qp["H"] @ u + lin @ u + const == pytest.approx(cost, rel=1e-7)
    mids = [s0 + (ln - 1) // 2 for s0, ln in qp["blocks"]]
    np.testing.assert_allclose(qp["wq"] @ q0 + qp["wu"] @ u + qp["ww"] @ v, np.array(rates)[mids],
                               rtol=1e-7, atol=1e-10)


def test_packs_within_the_padded_vectors_and_validates():
    c = make_controller("mpc")
    packed = c.pack(state_space(Vehicle().with_(passive_damping=0.0)), SigmoidDamper(), DT, Actuator(delay=0.028))
    assert packed.kind == KIND_MPC and packed.outputs_current
    assert law_spec(KIND_MPC).name == "mpc" and law_spec(KIND_MPC).scalar
    assert packed.params[MPC_LAYOUT["m"]] == 8
    assert set(MPC.TUNABLE) <= {f for f in MPC.__dataclass_fields__}
    with pytest.raises(ParameterError, match="`n_moves` must be an integer in 1..8"):
        MPC(n_moves=9)
    with pytest.raises(ParameterError, match="`horizon_s`"):
        MPC(horizon_s=0.0)
    with pytest.raises(ParameterError, match="`road_forecast_tau`"):
        MPC(road_forecast_tau=-1.0)
    for name in ("block_growth", "road_block_growth", "terminal_weight"):
        with pytest.raises(ParameterError, match=f"`{name}`"):
            MPC(**{name: 0.0})


def _scenarios():
    return [Scenario(controller=make_controller("mpc"), road=make_road("iso-B", speed=20.0, seed=3),
                     actuator=Actuator(delay=0.028), passive_damping=False),
            Scenario(controller=make_controller("mpc", horizon_s=0.03, n_moves=3, rti_passes=2),
                     road=Bump(start=0.02),
                     actuator=Actuator.from_response_times(0.021, 0.027, delay=0.01, reading="force")),
            Scenario(controller=make_controller("mpc"), road=make_road("iso-C", speed=20.0, seed=4),
                     actuator=Actuator(delay=0.0), passive_damping=False),
            # The preview channel: a noisy, late, dropping sensor; a clean one on pred_lqr.
            Scenario(controller=make_controller("mpc"), road=make_road("iso-B", speed=20.0, seed=5),
                     actuator=Actuator(delay=0.028), passive_damping=False,
                     preview=PreviewSensor(lookahead_s=0.2, height_noise_rms_m=1e-3, latency_s=0.01,
                                           sample_time_s=0.002, dropout_rate_per_s=20.0, seed=1)),
            Scenario(controller=make_controller("pred_lqr"), road=Bump(start=0.02),
                     actuator=Actuator(delay=0.028), passive_damping=False,
                     preview=PreviewSensor(lookahead_s=0.05))]


def test_kernel_matches_numpy_engine_and_stays_semi_active():
    """The kernel against the numpy reference on mpc, with and without a preview window.
    Its five lanes mix horizons and laws, so no prediction group forms: the mpc lanes run
    the kernel's own copy of ``mpc_law``'s steps (simulate/_kernel_body.py), which this
    checks against ``mpc_law`` itself (the numpy engine). Not slow: the quarter car's one
    kernel variant, which every kernel test compiles or loads, includes mpc (2 s warm)."""
    scs = _scenarios()
    ref = simulate(scs, t_end=0.25, engine="numpy")
    fast = simulate(scs, t_end=0.25, engine="numba")
    assert all(s == "ok" for s in ref.status) and all(s == "ok" for s in fast.status)
    for i in range(len(scs)):
        a, b = ref.states[i], fast.states[i]
        assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(a)), i
        cur = ref.current_command[i]
        assert cur.min() >= 0.0 and cur.max() <= SigmoidDamper().max_current
        assert cur.std() > 0.01                       # the law acts
        # A semi-active damper only dissipates: F (dz_b - dz_t) >= 0.
        assert np.all(ref.damper_force[i] * ref.states[i][:, 3] >= -1e-9)


def test_tune_sees_the_tunable_gains_and_the_defaults_lie_inside():
    from mrsuspension.optimal.tune import parameter_bounds
    bounds, fixed = parameter_bounds("mpc", {"horizon_s": 0.05})
    assert set(bounds) == set(MPC.TUNABLE) and fixed == {"horizon_s": 0.05}
    c = MPC()
    for name, (lo, hi, _) in bounds.items():
        assert lo <= getattr(c, name) <= hi, name
