"""Half and full car: the equations (sympy), the exact decouplings, the wheelbase delay, lsim.

Reference sources:

* the Lagrangian of a rigid body (heave z, pitch theta, roll phi; ISO 8855 axes)
  on linear corner springs, dampers, anti-roll bars, wheels and tyres, derived
  with sympy independently of :mod:`mrsuspension.vehicle.model`;
* the analytic decoupling of a two-axle body whose pitch inertia equals m a b
  (dynamic index 1): the body then acts as two independent masses m b / L over
  the front and m a / L over the rear axle;
* the left/right symmetry of a full car on identical tracks (exact zero roll);
* scipy.signal.lsim of the linear model (exact for piecewise-linear input);
* the isotropic road coherence of Dodds & Robson (1973) against a direct
  numerical integration of the isotropic surface spectrum (scipy.integrate.quad).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from scipy import integrate
from scipy.signal import lsim
from scipy.special import kv

from mrsuspension.control import Passive, PassiveMR
from mrsuspension.params import SigmoidDamper, Vehicle
from mrsuspension.roads import Bump, ISO8608Road, make_road
from mrsuspension.simulate import Scenario, simulate
from mrsuspension.vehicle import (Corner, VehicleModel, VehicleRoad, VehicleScenario, isotropic_coherence,
                                  run_vehicles, state_space, static_equilibrium)
from mrsuspension.vehicle.model import corner_plant_arrays
from mrsuspension.vehicle.physics import vehicle_rhs
from mrsuspension.vehicle.roads import TrackFeeder

DT = 1e-4
SPEED = 20.0
# L / v = 0.135 s = 2700 road steps of dt/2: the rear delay is exact.
FRONT = Corner(unsprung_mass=40.0, spring_stiffness=25_000.0, passive_damping=1500.0, tire_stiffness=200_000.0)
REAR = Corner(unsprung_mass=35.0, spring_stiffness=22_000.0, passive_damping=1400.0, tire_stiffness=190_000.0)


def _full(**kw):
    args = dict(sprung_mass=1400.0, front=FRONT, rear=REAR, pitch_inertia=2400.0, roll_inertia=500.0,
                front_axle_to_cg=1.2, rear_axle_to_cg=1.5, track_width=1.55, anti_roll=(12_000.0, 5000.0))
    args.update(kw)
    return VehicleModel.from_axles("full", **args)


def _half(**kw):
    args = dict(sprung_mass=700.0, front=FRONT, rear=REAR, pitch_inertia=1200.0, front_axle_to_cg=1.2,
                rear_axle_to_cg=1.5)
    args.update(kw)
    return VehicleModel.from_axles("half", **args)


# ---------------------------------------------------------------------------
# sympy: the Lagrangian gives the matrices of model.state_space
# ---------------------------------------------------------------------------
def _lagrange_matrices(kind: str):
    """(A, B, E) in the state [q, s, dq, ds] from the Lagrangian, and the symbols."""
    t = sp.Symbol("t")
    m, Iy, Ix, a, b, w = sp.symbols("m I_y I_x a b w", positive=True)
    names = {"half": ("f", "r"), "full": ("fl", "fr", "rl", "rr")}[kind]
    nc = len(names)
    pos = {"f": (a, 0), "r": (-b, 0), "fl": (a, w / 2), "fr": (a, -w / 2), "rl": (-b, w / 2), "rr": (-b, -w / 2)}
    k = sp.symbols(f"k_0:{nc}", positive=True)
    c = sp.symbols(f"c_0:{nc}", positive=True)
    kt = sp.symbols(f"kt_0:{nc}", positive=True)
    mt = sp.symbols(f"mt_0:{nc}", positive=True)
    karb = sp.symbols("karb_f karb_r", positive=True)
    u = sp.symbols(f"u_0:{nc}")
    zr = sp.symbols(f"zr_0:{nc}")
    z, th = sp.Function("z")(t), sp.Function("theta")(t)
    ph = sp.Function("phi")(t) if kind == "full" else sp.Integer(0)
    zt = [sp.Function(f"zt_{i}")(t) for i in range(nc)]
    zb = [z - pos[nm][0] * th + pos[nm][1] * ph for nm in names]    # ISO 8855: pitch nose down, roll left up
    s = [zb[i] - zt[i] for i in range(nc)]
    kinetic = m * z.diff(t) ** 2 / 2 + Iy * th.diff(t) ** 2 / 2 + sum(mt[i] * zt[i].diff(t) ** 2 / 2 for i in range(nc))
    if kind == "full":
        kinetic += Ix * ph.diff(t) ** 2 / 2
    V = sum(k[i] * s[i] ** 2 / 2 + kt[i] * (zt[i] - zr[i]) ** 2 / 2 for i in range(nc))
    if kind == "full":
        V += karb[0] * (s[0] - s[1]) ** 2 / 2 + karb[1] * (s[2] - s[3]) ** 2 / 2
    R = sum(c[i] * s[i].diff(t) ** 2 / 2 for i in range(nc))
    # u_i pushes the body down and the wheel up: virtual work -u_i delta s_i.
    coords = [z, th] + ([ph] if kind == "full" else []) + zt
    Lg = kinetic - V
    eqs = []
    for q in coords:
        work = -sum(u[i] * sp.diff(s[i], q) for i in range(nc))
        eqs.append(sp.diff(sp.diff(Lg, q.diff(t)), t) - sp.diff(Lg, q) + sp.diff(R, q.diff(t)) - work)
    acc_syms = sp.symbols(f"a0:{len(coords)}")
    vel_syms = sp.symbols(f"v0:{len(coords)}")
    pos_syms = sp.symbols(f"p0:{len(coords)}")
    rep = {}
    for q, a_, v_, p_ in zip(coords, acc_syms, vel_syms, pos_syms):
        rep[q.diff(t, 2)] = a_
    eqs = [e.subs(rep) for e in eqs]
    rep2 = {q.diff(t): v_ for q, v_ in zip(coords, vel_syms)}
    eqs = [e.subs(rep2) for e in eqs]
    rep3 = {q: p_ for q, p_ in zip(coords, pos_syms)}
    eqs = [e.subs(rep3) for e in eqs]
    # Each equation holds one acceleration (diagonal mass matrix in these coordinates).
    sol = {a_: -e.subs(a_, 0) / sp.diff(e, a_) for e, a_ in zip(eqs, acc_syms)}
    assert all(sp.diff(e, a_, 2) == 0 for e, a_ in zip(eqs, acc_syms))
    nb = len(coords) - nc
    # State [q, s, dq, ds] with s_i = zb_i(q) - zt_i.
    X = sp.symbols(f"x0:{2 * (nb + nc)}")
    qb, ss, dqb, dss = X[:nb], X[nb:nb + nc], X[nb + nc:2 * nb + nc], X[2 * nb + nc:]
    zb_of = [e.subs(rep3) for e in zb]
    body_pos = dict(zip(pos_syms[:nb], qb))
    body_vel = dict(zip(vel_syms[:nb], dqb))
    wheel_pos = {pos_syms[nb + i]: zb_of[i].subs(body_pos) - ss[i] for i in range(nc)}
    zbdot = [zb_of[i].subs({p: v for p, v in zip(pos_syms[:nb], vel_syms[:nb])}).subs(body_vel) for i in range(nc)]
    wheel_vel = {vel_syms[nb + i]: zbdot[i] - dss[i] for i in range(nc)}
    to_state = {**body_pos, **body_vel, **wheel_pos, **wheel_vel}
    acc = [sp.expand(sol[a_].subs(to_state)) for a_ in acc_syms]
    zb_acc = [zb_of[i].subs(dict(zip(pos_syms[:nb], acc[:nb]))) for i in range(nc)]
    xdot = list(dqb) + list(dss) + acc[:nb] + [sp.expand(zb_acc[i] - acc[nb + i]) for i in range(nc)]
    xdot = sp.Matrix(xdot)
    A = xdot.jacobian(sp.Matrix(X))
    B = xdot.jacobian(sp.Matrix(u))
    E = xdot.jacobian(sp.Matrix(zr))
    resid = (xdot - A * sp.Matrix(X) - B * sp.Matrix(u) - E * sp.Matrix(zr)).applyfunc(sp.expand)
    syms = dict(m=m, Iy=Iy, Ix=Ix, a=a, b=b, w=w, k=k, c=c, kt=kt, mt=mt, karb=karb)
    return A, B, E, resid, syms


def _values(vehicle: VehicleModel, syms) -> dict:
    vals = {syms["m"]: vehicle.sprung_mass, syms["Iy"]: vehicle.pitch_inertia, syms["Ix"]: vehicle.roll_inertia,
            syms["a"]: vehicle.front_axle_to_cg, syms["b"]: vehicle.rear_axle_to_cg, syms["w"]: vehicle.track_width,
            syms["karb"][0]: vehicle.anti_roll[0], syms["karb"][1]: vehicle.anti_roll[1]}
    for i, c in enumerate(vehicle.corners):
        vals.update({syms["k"][i]: c.spring_stiffness, syms["c"][i]: c.passive_damping,
                     syms["kt"][i]: c.tire_stiffness, syms["mt"][i]: c.unsprung_mass})
    return {k: sp.nsimplify(v) for k, v in vals.items()}


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["half", "full"])
def test_matrices_follow_from_the_lagrangian(kind):
    """A, B, E of model.state_space equal the Lagrangian's to 1e-12 relative (the
    sympy numbers are exact rationals; the tolerance is float64 rounding)."""
    A, B, E, resid, syms = _lagrange_matrices(kind)
    assert resid == sp.zeros(*resid.shape)          # linear in state, force and road
    veh = _full() if kind == "full" else _half()
    ss = state_space(veh)
    vals = _values(veh, syms)
    for name, sym, num in (("A", A, ss.A), ("B", B, ss.B), ("E", E, ss.E)):
        ref = np.array(sym.subs(vals).evalf(30).tolist(), dtype=float)
        scale = np.abs(ref).max()
        assert np.abs(num - ref).max() <= 1e-12 * scale, name


@pytest.mark.parametrize("make", [_half, _full])
def test_elementwise_rhs_is_the_state_space(make):
    """The step function the engines run equals A x + B u + E z_r (passive car: linear)."""
    veh = make()
    ss = state_space(veh)
    rng = np.random.default_rng(0)
    nb, nc = veh.n_body, veh.n_corners
    x = rng.normal(size=2 * (nb + nc)) * 0.01
    u = rng.normal(size=nc) * 100.0
    zr = rng.normal(size=nc) * 0.01
    cp = np.array([[c.unsprung_mass, c.spring_stiffness, c.passive_damping, c.tire_stiffness, k]
                   for c, k in zip(veh.corners, veh.corner_anti_roll())])
    out = np.empty_like(x)
    vehicle_rhs(x, u, zr, np.zeros(nc), veh.corner_map(), veh.body_inertia, cp, corner_plant_arrays(veh),
                veh.partners(), nb, nc, np.empty(nc), out)
    ref = ss.A @ x + ss.B @ u + ss.E @ zr
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


def test_static_loads_sum_to_the_weight_and_follow_the_lever_rule():
    """Static tyre loads: total = (m + sum m_t) g; per axle m g b / L and m g a / L (lever rule)."""
    veh = _full()
    st = static_equilibrium(veh)
    g = 9.81
    assert st.tire_load.sum() == pytest.approx((1400 + 2 * 40 + 2 * 35) * g, rel=1e-12)
    assert st.sprung_load[0] + st.sprung_load[1] == pytest.approx(1400 * g * 1.5 / 2.7, rel=1e-12)
    assert st.sprung_load[2] + st.sprung_load[3] == pytest.approx(1400 * g * 1.2 / 2.7, rel=1e-12)


# ---------------------------------------------------------------------------
# exact decouplings
# ---------------------------------------------------------------------------
def _rel_err(got, ref):
    return np.abs(got - ref).max() / np.abs(ref).max()


@pytest.mark.slow
@pytest.mark.parametrize("controller", [Passive(), PassiveMR(current=1.0)])
def test_half_car_with_dynamic_index_one_splits_into_two_quarter_cars(controller):
    """I_y = m a b: front and rear body accelerations equal the quarter cars of
    masses m b / L and m a / L (the rear road delayed by L / v) to 1e-9 relative.
    Holds for any corner force that depends on its own corner only (c_s alone, or
    the MR damper at a fixed current)."""
    m, a, b = 700.0, 1.2, 1.5
    L = a + b
    veh = _half(pitch_inertia=m * a * b)
    bump = Bump(height=0.05, length=2.0, speed=SPEED, start=0.05)
    t_end = 0.4          # the rear wheel leaves the bump at 0.05 + 0.135 + 0.1 s
    res = run_vehicles(VehicleScenario(vehicle=veh, controller=controller, road=bump), t_end=t_end, dt=DT,
                       engine="numba")
    assert res.success
    quarter = []
    for c, mass, start in ((FRONT, m * b / L, bump.start), (REAR, m * a / L, bump.start + L / SPEED)):
        qv = Vehicle(sprung_mass=mass, unsprung_mass=c.unsprung_mass, spring_stiffness=c.spring_stiffness,
                     tire_stiffness=c.tire_stiffness, passive_damping=c.passive_damping)
        road = Bump(height=bump.height, length=bump.length, speed=SPEED, start=start)
        quarter.append(simulate(Scenario(controller=controller, road=road, vehicle=qv), t_end=t_end, dt=DT,
                                engine="numba"))
    for i in range(2):
        got = res.corner_series["body_acceleration"][0, :, i]
        assert _rel_err(got, quarter[i].body_acceleration[0]) <= 1e-9
        assert _rel_err(res.corner_series["tire_load"][0, :, i], quarter[i].tire_load[0]) <= 1e-9


@pytest.mark.slow
def test_full_car_on_identical_tracks_has_no_roll_and_is_the_lumped_half_car():
    """Identical left and right tracks: roll and roll rate stay exactly 0 and the full
    car equals the half car with each axle's two corners lumped (k, c_s, k_t, m_t and
    the MR damper's force doubled) to 1e-9 relative; the anti-roll bars carry no load."""
    from dataclasses import replace
    damper = SigmoidDamper()
    doubled = replace(damper, **{k: 2 * getattr(damper, k) for k in ("f0", "b1", "b2", "c1", "c2")})
    full = _full()
    lump = {n: Corner(unsprung_mass=2 * c.unsprung_mass, spring_stiffness=2 * c.spring_stiffness,
                      passive_damping=2 * c.passive_damping, tire_stiffness=2 * c.tire_stiffness, damper=doubled)
            for n, c in (("f", FRONT), ("r", REAR))}
    half = VehicleModel.from_axles("half", sprung_mass=1400.0, front=lump["f"], rear=lump["r"],
                                   pitch_inertia=2400.0, front_axle_to_cg=1.2, rear_axle_to_cg=1.5)
    road = make_road("iso-C", speed=SPEED, seed=3)
    ctrl = PassiveMR(current=0.5)
    rf = run_vehicles(VehicleScenario(vehicle=full, controller=ctrl, road=VehicleRoad(road, tracks="identical")),
                      t_end=1.0, dt=DT, engine="numba")
    rh = run_vehicles(VehicleScenario(vehicle=half, controller=ctrl, road=road), t_end=1.0, dt=DT, engine="numba")
    Xf, Xh = rf.states[0], rh.states[0]
    np.testing.assert_array_equal(Xf[:, 2], 0.0)           # roll
    np.testing.assert_array_equal(Xf[:, 7 + 2], 0.0)       # roll rate
    np.testing.assert_array_equal(Xf[:, 3], Xf[:, 4])      # front strokes left = right
    assert _rel_err(Xf[:, :2], Xh[:, :2]) <= 1e-9          # heave, pitch
    assert _rel_err(Xf[:, 3], Xh[:, 2]) <= 1e-9            # front stroke
    assert _rel_err(Xf[:, 5], Xh[:, 3]) <= 1e-9            # rear stroke
    assert _rel_err(rf.body_acceleration[0, :, :2], rh.body_acceleration[0]) <= 1e-9
    tl = rf.corner_series["tire_load"][0]
    assert _rel_err(tl[:, 0] + tl[:, 1], rh.corner_series["tire_load"][0, :, 0]) <= 1e-9


@pytest.mark.parametrize("make", [_half, _full])
def test_corner_view_uses_each_scenarios_own_geometry(make):
    """A batch of two cars with different CG positions and track: each scenario's
    corner view (``corner(i)``: body height and velocity above the corner, tyre
    deflection) is that car's own T_i q, the same as the scenario run alone (the
    reference: a batch of one) bit for bit. (The view read the first scenario's
    corner map for every scenario before: z and dz above the corner 7 % off here.)"""
    cars = [make(), make(front_axle_to_cg=1.0, rear_axle_to_cg=1.8,
                     **({"track_width": 1.4} if make is _full else {}))]
    scs = [VehicleScenario(vehicle=v, controller=PassiveMR(current=1.0), road=Bump(speed=SPEED)) for v in cars]
    both = run_vehicles(scs, t_end=0.05, engine="numpy")
    alone = run_vehicles(scs[1], t_end=0.05, engine="numpy")
    np.testing.assert_array_equal(both.states[1], alone.states[0])
    T = cars[1].corner_map()
    nb, nc = cars[1].n_body, cars[1].n_corners
    for i in range(nc):
        got = both.corner(i)
        np.testing.assert_array_equal(got.states[1], alone.corner(i).states[0])
        np.testing.assert_array_equal(got.tire_deflection[1], alone.corner(i).tire_deflection[0])
        np.testing.assert_allclose(got.states[1, :, 0], alone.states[0, :, :nb] @ T[i], rtol=1e-15, atol=0)
        np.testing.assert_allclose(got.states[1, :, 2], alone.states[0, :, nb + nc:2 * nb + nc] @ T[i],
                                   rtol=1e-15, atol=0)


# ---------------------------------------------------------------------------
# roads under the car
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("tracks", ["identical", "independent"])
def test_rear_road_is_the_front_road_shifted_by_wheelbase_over_speed(tracks):
    """Recorded rear roads equal the front roads L / v = 0.135 s = 1350 plant steps
    earlier, sample for sample (the same stream, no second draw); before that the
    rear sees the front's first height."""
    veh = _full()
    road = VehicleRoad(make_road("iso-C", speed=SPEED, seed=5), tracks=tracks)
    res = run_vehicles(VehicleScenario(vehicle=veh, road=road), t_end=0.3, dt=DT, engine="numba")
    z = res.corner_series["road"][0]
    d = int(round(veh.wheelbase / SPEED / DT))
    assert d == 1350 and res.wheelbase_delay_applied_s[0] == pytest.approx(veh.wheelbase / SPEED, rel=1e-12)
    np.testing.assert_array_equal(z[d:, 2], z[:-d, 0])
    np.testing.assert_array_equal(z[d:, 3], z[:-d, 1])
    np.testing.assert_array_equal(z[:d, 2], z[0, 0])
    if tracks == "identical":
        np.testing.assert_array_equal(z[:, 0], z[:, 1])
    else:
        assert np.abs(z[:, 0] - z[:, 1]).max() > 1e-4


def test_one_sided_bump_excites_roll_and_leaves_the_other_track_flat():
    res = run_vehicles(VehicleScenario(vehicle=_full(), road=VehicleRoad(Bump(speed=SPEED), side="left")),
                       t_end=0.3, dt=DT, engine="numba")
    z = res.corner_series["road"][0]
    assert z[:, 0].max() == pytest.approx(0.06, rel=1e-6)
    np.testing.assert_array_equal(z[:, 1], 0.0)
    np.testing.assert_array_equal(z[:, 3], 0.0)
    assert np.abs(res.states[0, :, 2]).max() > 1e-3       # roll [rad]


def test_isotropic_coherence_matches_the_surface_integral():
    """gamma(n) = x K_1(x) (w = 2) and the general Bessel form equal the ratio of the
    isotropic surface's cross and auto spectra, integrated numerically: for a 2-D
    spectrum S(kappa) ~ kappa^-(w+1), gamma = int S cos(t B) dt / int S dt."""
    B = 1.55
    for w in (2.0, 2.5):
        for n in (0.02, 0.1, 0.3, 1.0):
            kx = 2 * math.pi * n

            def s2(t):
                return (kx * kx + t * t) ** (-(w + 1) / 2)

            cross = integrate.quad(s2, 0, np.inf, weight="cos", wvar=B)[0]
            auto = integrate.quad(s2, 0, np.inf)[0]
            assert isotropic_coherence(n, B, w) == pytest.approx(cross / auto, rel=1e-6, abs=1e-8)
    x = 2 * math.pi * 0.2 * B
    assert isotropic_coherence(0.2, B) == pytest.approx(x * kv(1, x), rel=1e-12)
    assert isotropic_coherence(0.0, B) == 1.0


def test_coherent_tracks_have_the_isotropic_coherence_and_the_same_spectrum():
    """Harmonic by harmonic, sum Re(R conj(L)) / sum |L|^2 over a band is the power-weighted
    gamma(n) of that band (to the sampling error of the random phases, 0.12), and sum |R|^2
    matches sum |L|^2 (0.25)."""
    road = ISO8608Road(road_class="C", speed=SPEED, seed=2, method="harmonic", n_harmonics=2000)
    vr = VehicleRoad(road, tracks="coherent")
    n, amp, phase = road._harmonics()
    right = vr._right_stream(1e-3, 1.55)
    cl = amp * np.exp(1j * phase)
    cr = right._amp * np.exp(1j * right._phase)
    g = isotropic_coherence(n, 1.55)
    for lo, hi in ((0.011, 0.2), (0.2, 0.5), (0.5, 1.0), (1.0, 2.83)):
        sel = (n >= lo) & (n < hi)
        power = np.abs(cl[sel]) ** 2
        est = np.sum(np.real(cr[sel] * np.conj(cl[sel]))) / np.sum(power)
        assert est == pytest.approx(np.sum(g[sel] * power) / np.sum(power), abs=0.12)
        assert np.sum(np.abs(cr[sel]) ** 2) / np.sum(np.abs(cl[sel]) ** 2) == pytest.approx(1.0, abs=0.25)


def test_rear_window_is_the_front_road_a_wheelbase_earlier():
    """Wheelbase preview: at every controller sample the rear law's window holds the
    road its wheel meets over the next L / v (= 135 ms at 20 m/s: 135 samples), which
    is the front road L / v earlier, exactly (L / v a whole number of road steps);
    the front corners get no window."""
    from mrsuspension.control.preview import PREVIEW_AT, write_window
    from mrsuspension.simulate.scenario import make_grid
    from mrsuspension.vehicle.engine import corner_preview, pack_vehicles

    v = _full()
    road = VehicleRoad(Bump(speed=SPEED, height=0.02, start=0.05))
    sc = VehicleScenario(vehicle=v, road=road, preview=True)
    grid = make_grid(0.5, 1e-4, 1e-3, 1)
    b = pack_vehicles([sc], grid)
    pv = corner_preview([sc], b, grid)
    n_wb = round(2.7 / SPEED / 1e-3)
    np.testing.assert_array_equal(pv.look[0], [-1, -1, n_wb, n_wb])
    front = TrackFeeder(road, "full", v.wheelbase, v.track_width, 0.5e-4).next(2 * grid.n_steps + 1)[0, ::20]
    assert np.ptp(front) > 0.019                        # the bump is under the front wheels
    cs = np.zeros(PREVIEW_AT + 1 + 2 * pv.width)
    for j in range(n_wb, grid.n_control, 11):
        write_window(cs, PREVIEW_AT, j, pv.heights[0, 2], pv.good[0, 2], int(pv.look[0, 2]),
                     int(pv.lat[0, 2]), int(pv.ts[0, 2]))
        w = int(cs[PREVIEW_AT])
        assert w == n_wb + 1
        window = cs[PREVIEW_AT + 1:PREVIEW_AT + 1 + w]
        np.testing.assert_array_equal(window, front[j - n_wb:j + 1])
        assert cs[PREVIEW_AT + 1 + w:PREVIEW_AT + 1 + 2 * w].all()      # every point fresh


def test_rear_preview_lowers_the_rear_corners_acceleration_peak():
    """A 2 cm bump under the front wheels at 20 m/s, pred_lqr at 28 ms (MR damper replacing
    c_s): with the wheelbase window the rear corners' body-acceleration peak is lower (on
    the 6 cm bump of Eq. 21 the 0 A force floor sets the peak and preview cannot lower it)."""
    from pathlib import Path

    from mrsuspension.vehicle import make_vehicle_controller
    from mrsuspension.vehicle.engine import run_vehicles
    from mrsuspension.vehicle.io import load_vehicle

    v = load_vehicle(Path(__file__).resolve().parents[1] / "examples" / "vehicle_full.toml").with_delay(0.028)
    road = VehicleRoad(Bump(speed=SPEED, height=0.02))
    scs = [VehicleScenario(vehicle=v, controller=make_vehicle_controller("pred_lqr"), road=road,
                           passive_damping=False, preview=p) for p in (False, True)]
    res = run_vehicles(scs, t_end=0.8, engine="numba", record=False)
    rear = [n for n in res.summary["corners"] if n.startswith("rear")]
    for n in rear:
        peak = res.summary["corners"][n]["body_acc_peak"]
        assert peak[1] < 0.9 * peak[0], (n, peak)
    front = res.summary["corners"]["front_left"]["body_acc_peak"]
    assert front[1] == pytest.approx(front[0], rel=1e-3)   # the front sees the same road either way


# ---------------------------------------------------------------------------
# passive car against an exact linear solution
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("make", [_half, _full])
def test_passive_car_matches_lsim(make):
    """RK4 at dt = 0.1 ms against lsim of (A, E) with the wheel roads of a one-sided
    bump sampled every 10 us (lsim is exact for the linearly interpolated input; its
    input-interpolation error is estimated by Richardson from a 20 us run).
    Tolerance: (omega_max dt)^4 of each state's scale, plus twice that estimate."""
    veh = make()
    bump = Bump(height=0.04, length=2.0, speed=SPEED, start=0.02)
    side = "left" if veh.kind == "full" else "both"
    t_end = 0.5
    res = run_vehicles(VehicleScenario(vehicle=veh, road=VehicleRoad(bump, side=side)), t_end=t_end, dt=DT,
                       engine="numba")
    ss = state_space(veh)
    delay = veh.wheelbase / SPEED
    omega = np.abs(np.linalg.eigvals(ss.A)).max()

    def lsim_fine(h):
        t = np.arange(int(round(t_end / h)) + 1) * h
        front = bump.height_at(t)
        rear = bump.height_at(t - delay)
        if veh.kind == "half":
            u = np.column_stack([front, rear])
        else:
            u = np.column_stack([front, 0 * front, rear, 0 * rear])
        nx = ss.A.shape[0]
        _, _, x = lsim((ss.A, ss.E, np.eye(nx), np.zeros((nx, ss.E.shape[1]))), u, t)
        return x[:: int(round(DT / h))]

    x10, x20 = lsim_fine(1e-5), lsim_fine(2e-5)
    scale = np.abs(x10).max(axis=0)
    lsim_err = np.abs(x10 - x20).max(axis=0) / 3.0
    tol = (omega * DT) ** 4 * scale + 2.0 * lsim_err + 1e-15
    err = np.abs(res.states[0] - x10).max(axis=0)
    assert np.all(err <= tol), (err / np.maximum(scale, 1e-300)).max()


@pytest.mark.parametrize("force", [False, True])
@pytest.mark.parametrize("contact", [False, True])
@pytest.mark.parametrize("make", [_half, _full])
def test_traced_rk4_is_the_elementwise_rk4_bit_for_bit(make, contact, force):
    """The straight-line step the kernel compiles (codegen, traced from physics.vehicle_rk4)
    run in plain Python gives the elementwise function's numbers exactly, with a
    working MR damper (current 0.7 A on a moving state); ``contact``: the plant
    variant with a unilateral damped tyre and stops, on a state where some
    wheels are off the road and some strokes are on a stop; ``force``: the
    variant with the force reading, the first corner reading the delayed force
    (a magnitude of 400 N) and the others the current. Its tyre and stop forces at
    the step's start (what the kernel's metrics read) are those of
    dynamics.tire_force and stop_force on the corner's state."""
    from mrsuspension.dynamics import PLANT_FIELDS, stop_force, tire_force
    from mrsuspension.params import TravelStops
    from mrsuspension.vehicle import codegen
    from mrsuspension.vehicle.physics import corner_state, vehicle_rk4
    veh = make()
    if contact:
        veh = veh.with_plant(tire_contact="unilateral", tire_damping=300.0,
                             stops=TravelStops(free_travel_compression=0.015, free_travel_rebound=0.015,
                                               stiffness=1e5, progression=1e8))
    nb, nc = veh.n_body, veh.n_corners
    nx = 2 * (nb + nc)
    rng = np.random.default_rng(1)
    x = rng.normal(size=nx) * (0.03 if contact else 0.02)
    applied = np.full(nc, 0.7)
    zr = [rng.normal(size=nc) * 0.01 for _ in range(3)]
    T, mass = veh.corner_map(), veh.body_inertia
    cp = np.array([[c.unsprung_mass, c.spring_stiffness, c.passive_damping, c.tire_stiffness, k]
                   for c, k in zip(veh.corners, veh.corner_anti_roll())])
    pd = np.array([c.damper.as_array() for c in veh.corners])
    ud, ideal = np.ones(nc), np.zeros(nc)
    pc = corner_plant_arrays(veh)
    if contact:   # the state exercises the contact: a wheel in the air and a stroke on a stop
        zrd = (zr[1] - zr[0]) / 0.5e-4
        lin = [tire_force(corner_state(x, T, nb, nc, i), zr[0][i], zrd[i], pc[i])[1] - pc[i, 7] for i in range(nc)]
        assert max(lin) >= 0 and any(stop_force(x[nb + i], pc[i]) != 0 for i in range(nc))
    fd, fr = np.full(nc, 400.0), np.zeros(nc)
    if force:
        fr[0] = 1.0
    w, u, fs, f1, xn = np.empty((5, nx)), np.empty(nc), np.empty(nc), np.empty(nc), np.empty(nx)
    vehicle_rk4(x, 1e-4, applied, fd, *zr, T, mass, cp, pc, pd, ud, ideal, fr, veh.partners(), nb, nc, w, u, fs,
                f1, xn)
    from mrsuspension.mathfn import tanh
    scope = {"np": np, "_tire_force": tire_force, "_stop_force": stop_force, "_tanh": tanh}
    exec(codegen.rk4_source(nb, nc, veh.partners(), contact=contact, force=force), scope)
    P = codegen.pack_params(*(a[None] for a in (T, mass, cp, pd, ud, ideal)), pc[None] if contact else None,
                            fr[None] if force else None)[0]
    xg, fg, dg, tg = np.empty(nx), np.empty(nc), np.empty(nx), np.empty(3 * nc)
    scope["rk4"](x, 1e-4, applied, fd, *zr, P, xg, fg, dg, tg)
    np.testing.assert_array_equal(xg, xn)
    np.testing.assert_array_equal(fg, f1)
    np.testing.assert_array_equal(dg, w[0])
    # the tyre and stop forces at the step's start, as the dynamics functions give them
    zrd = (zr[1] - zr[0]) / (0.5 * 1e-4)
    pv = pc if contact else np.array([[c.tire_stiffness if f == "tire_stiffness" else
                                       codegen._LINEAR_ROWS.get(f, 0.0) for f in PLANT_FIELDS] for c in veh.corners])
    want = [v for i in range(nc) for v in (*tire_force(corner_state(x, T, nb, nc, i), zr[0][i], zrd[i], pv[i]),
                                           stop_force(x[nb + i], pv[i]))]
    np.testing.assert_array_equal(tg, want)
    assert np.count_nonzero(f1) >= nc // 2          # the dampers act (some may be clipped to 0)
    if force:   # Eq. 3 literally on corner 0: |F| = 400 N with the sign of the stroke rate
        assert abs(f1[0]) == 400.0 * ud[0] or f1[0] == 0.0


def test_front_preview_sensor_reaches_the_rear_corners_a_wheelbase_later():
    """A preview sensor ahead of the front axle: the front corners' windows reach
    lookahead_s ahead, the rear corners' lookahead_s + L / v, and the rear corners'
    scans are the front's (the same scans of the same road points, noise included);
    `preview` and `preview_sensor` together are refused in one line."""
    from mrsuspension.errors import ParameterError
    from mrsuspension.sensing import PreviewSensor
    from mrsuspension.simulate.scenario import make_grid
    from mrsuspension.vehicle.engine import corner_preview, pack_vehicles

    sensor = PreviewSensor(lookahead_s=0.1, height_noise_rms_m=1e-3, latency_s=0.01, seed=2)
    road = VehicleRoad(make_road("iso-C", speed=SPEED, seed=5))
    sc = VehicleScenario(vehicle=_full(), road=road, preview_sensor=sensor)
    grid = make_grid(1.0, 1e-4, 1e-3, 1)
    b = pack_vehicles([sc], grid)
    pv = corner_preview([sc], b, grid)
    n_wb = round(2.7 / SPEED / 1e-3)
    np.testing.assert_array_equal(pv.look[0], [100, 100, 100 + n_wb, 100 + n_wb])
    assert (pv.lat[0] == 10).all()
    # Every scan of the record, the last ones reading the road past its end (the tracks are
    # read a look-ahead further), is the front's: fresh, the same heights.
    np.testing.assert_array_equal(pv.heights[0, 2], pv.heights[0, 0])
    assert (pv.good[0] == 1.0).all()
    assert np.ptp(pv.heights[0, 0]) > 0.01
    with pytest.raises(ParameterError, match="not both"):
        VehicleScenario(vehicle=_full(), road=road, preview=True, preview_sensor=sensor)
