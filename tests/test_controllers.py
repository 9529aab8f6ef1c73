"""Controllers (control/): the sliding-mode family, the semi-active laws, make_controller.

Reference sources:

* docs/errata.md §4 / Tables 5-7 of the paper: Controller I, Controller II and
  Smith compensation agree at tau = 0 (0.37 / 0.65 / 0.18), which holds only if
  they share one base law; so at zero design delay and zero plant delay their
  trajectories must be identical.
* Eq. 5-11: with the plant delay equal to the design delay and no actuator
  limits, Controller I's switching function obeys the reaching law Eq. 7-8,
  ds/dt = -alpha sat(s/mu) - beta s, for any initial state (the compensator
  P of Eq. 6 and the integral term of Eq. 5 cancel the delay exactly in
  continuous time). The reference solution is scipy.integrate.solve_ivp.
* The semi-active constraint (docs/errata.md §2): the damper force never
  injects energy, F (dz_b - dz_t) >= 0.
* Karnopp, Crosby & Harwood (1974) skyhook and Valasek et al. (1997)
  groundhook: extra damping on the absolute body (wheel) velocity lowers the
  body (wheel) resonance peak.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mrsuspension import Actuator, Vehicle, roads
from mrsuspension.control import (CONTROLLER_NAMES, PAPER_ALPHA, PAPER_BETA, PAPER_H, PAPER_K, PAPER_MU,
                                  Hybrid, PassiveMR, Skyhook, SlidingMode, make_controller)
from mrsuspension.model import state_space
from mrsuspension.simulate import Scenario, simulate

BUMP = roads.Bump()
SS = state_space(Vehicle())


# ---------------------------------------------------------------------------
# the sliding-mode family
# ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def smc_family():
    """The three variants at tau = tau_d = 0 and at tau = tau_d = 28 ms, real damper, bump."""
    sc = [Scenario(controller=make_controller(v, design_delay=d), road=BUMP, actuator=Actuator(delay=d))
          for d in (0.0, 0.028) for v in ("dd_smc", "smc", "smith")]
    # 0.2 s: the whole bump (0.18 s); by then the variants at 28 ms differ by 4.7e-3 or more in
    # their states (measured; the test asks 1e-6), as over 0.3 s.
    return simulate(sc, t_end=0.2, dt=1e-4, control_dt=1e-3)


def test_smc_variants_identical_at_zero_delay(smc_family):
    """Tables 5-7 agree at 0 ms (docs/errata.md §4): one base law, bit for bit."""
    res = smc_family
    assert res.success
    for i in (1, 2):
        for name in ("states", "current_command", "current_applied", "damper_force", "desired_force"):
            np.testing.assert_array_equal(getattr(res, name)[i], getattr(res, name)[0], err_msg=name)
    assert np.ptp(res.current_command[0]) > 1.0            # the damper is actually being driven


def test_smc_variants_differ_with_delay(smc_family):
    """At tau = tau_d = 28 ms the delay treatments differ (so the test above can fail)."""
    res = smc_family
    for i, j in ((3, 4), (3, 5), (4, 5)):
        assert np.abs(res.states[i] - res.states[j]).max() > 1e-6


def _switching_function(x, u, dt, n_window):
    """s_k of Eq. 5 recomputed from recorded states and commands (control_dt = dt):
    s_k = H x_k + HB dt sum_{j=k-N}^{k-1} u_j + P_k,  P_{k+1} = P_k - dt H (A + B K) x_k."""
    H, K = np.asarray(PAPER_H), np.asarray(PAPER_K)
    A, B = SS.A, SS.B[:, 0]
    hb = H @ B
    csum = np.concatenate([[0.0], np.cumsum(u)])
    k = np.arange(u.size)
    window = csum[k] - csum[np.maximum(k - n_window, 0)]
    hak = H @ (A + np.outer(B, K))
    P = -dt * np.concatenate([[0.0], np.cumsum(x @ hak)])[:-1]
    return x @ H + hb * dt * window + P


def _reaching(s):
    """Right-hand side of Eq. 7 with the saturation of Eq. 8."""
    return -PAPER_ALPHA * np.clip(s / PAPER_MU, -1.0, 1.0) - PAPER_BETA * s


def _reaching_law_run(dt, tau=0.028, t_end=0.2):
    sc = Scenario(controller=make_controller("dd_smc", design_delay=tau), road=roads.ZeroRoad(),
                  ideal_actuator=True, actuator=Actuator(delay=tau), x0=(0.01, 0.01, 0.0, 0.0))
    res = simulate(sc, t_end=t_end, dt=dt, control_dt=dt)
    assert res.success
    x, u, u_applied = res.states[0], res.current_command[0], res.current_applied[0]
    n = round(tau / dt)
    s = _switching_function(x, u, dt, n)
    # 1. The recorded command is Eq. 11 (z_r = 0) at this s: s is the law's own.
    hb = float(np.asarray(PAPER_H) @ SS.B[:, 0])
    u_law = x @ np.asarray(PAPER_K) - (PAPER_ALPHA * np.clip(s / PAPER_MU, -1, 1) + PAPER_BETA * s) / hb
    np.testing.assert_allclose(u, u_law, rtol=0, atol=1e-12 * np.abs(u).max())
    # The ideal actuator applies the command tau later.
    np.testing.assert_allclose(u_applied[n:], u[:-n], rtol=1e-15, atol=1e-15)
    # 2. Exact discrete identity: s_{k+1} = s_k + dt f(s_k) + d_k, where d_k is the
    #    forward-Euler defect of Eq. 6 along the plant's own (RK4) motion,
    #    d_k = H [x_{k+1} - x_k - dt (A x_k + B u_{k-N})].
    d = (x[1:] - x[:-1] - dt * (x[:-1] @ SS.A.T + np.outer(u_applied[:-1], SS.B[:, 0]))) @ np.asarray(PAPER_H)
    np.testing.assert_allclose(s[1:] - s[:-1] - dt * _reaching(s[:-1]), d, rtol=0, atol=1e-13)
    # 3. Against the continuous reaching law.
    sol = solve_ivp(lambda t, y: _reaching(y), (0.0, res.time[-1]), [s[0]], t_eval=res.time,
                    rtol=1e-11, atol=1e-14, max_step=1e-3)
    err = np.abs(s - sol.y[0])
    # Bound: the Euler map s -> s + dt f(s) is non-expansive (0 < 1 + dt f' <= 1 since
    # dt (alpha/mu + beta) = 0.0049 < 1), so errors add up: |e_n| <= sum_{k<n} (|d_k| + LTE),
    # LTE = dt^2/2 max|s''| <= dt^2/2 (alpha/mu + beta)(alpha + beta max|s|).
    lip = PAPER_ALPHA / PAPER_MU + PAPER_BETA
    assert dt * lip < 1.0
    lte = 0.5 * dt ** 2 * lip * (PAPER_ALPHA + PAPER_BETA * np.abs(s).max())
    bound = np.concatenate([[0.0], np.cumsum(np.abs(d) + lte)])
    assert np.all(err <= bound + 1e-12), (err - bound).max()
    return s, err


@pytest.mark.slow
def test_controller_I_switching_function_obeys_reaching_law():
    """Eq. 7-8 hold for Controller I up to its discretisation, which is first order in
    the sample time (forward-Euler compensator P, Eq. 6): halving dt halves the error."""
    s1, e1 = _reaching_law_run(1e-4)
    _, e2 = _reaching_law_run(5e-5)
    assert abs(s1[0]) > 10 * PAPER_MU                        # starts outside the boundary layer
    assert np.abs(s1[-1]) < 0.1 * PAPER_MU                    # and ends deep in the boundary layer
    assert np.max(e1) < 0.1 * abs(s1[0])                      # about 6 % of s(0) at 0.1 ms
    assert 1.9 < np.max(e1) / np.max(e2) < 2.1                # first order


def test_smith_prediction_is_the_future_state():
    """docs/errata.md §4: Smith feeds the base law the state predicted tau_d ahead from
    the model and the commands in flight. With a perfect model (ideal actuator, plant
    delay = tau_d, flat road, control_dt = dt) the prediction, recomputed from the
    recorded commands with the ZOH matrices (scipy.linalg.expm), is the state the plant
    reaches tau_d later, to RK4 accuracy; and the recorded command is the base law
    (Eq. 5-11 without the integral term) evaluated at it."""
    from mrsuspension.control.smc import discretize_prediction
    tau, dt = 0.01, 1e-4
    n = round(tau / dt)
    res = simulate(Scenario(controller=make_controller("smith", design_delay=tau), road=roads.ZeroRoad(),
                            ideal_actuator=True, actuator=Actuator(delay=tau), x0=(0.01, 0.01, 0.0, 0.0)),
                   t_end=0.1, dt=dt, control_dt=dt)
    x, u = res.states[0], res.current_command[0]
    Phi, Gamma, PhiN, PhiNGamma, _ = discretize_prediction(SS.A, SS.B, SS.E, dt, n)
    in_flight = np.zeros(4)
    u_past = np.concatenate([np.zeros(n), u])
    xh = np.empty_like(x)
    for k in range(u.size):
        xh[k] = PhiN @ x[k] + in_flight
        in_flight = Phi @ in_flight + Gamma * u[k] - PhiNGamma * u_past[k]
    scale = np.abs(x).max(axis=0)
    assert np.all(np.abs(xh[:-n] - x[n:]).max(axis=0) <= 1e-9 * scale)
    H, K = np.asarray(PAPER_H), np.asarray(PAPER_K)
    hb = H @ SS.B[:, 0]
    P = -dt * np.concatenate([[0.0], np.cumsum(xh @ (H @ (SS.A + np.outer(SS.B[:, 0], K))))])[:-1]
    s = xh @ H + P
    u_law = xh @ K - (PAPER_ALPHA * np.clip(s / PAPER_MU, -1, 1) + PAPER_BETA * s) / hb
    np.testing.assert_allclose(u, u_law, rtol=0, atol=1e-11 * np.abs(u).max())


# ---------------------------------------------------------------------------
# passivity of every semi-active law
# ---------------------------------------------------------------------------
SEMI_ACTIVE = ("passive_mr", "dd_smc", "smc", "smith", "skyhook", "skyhook_onoff", "groundhook", "hybrid",
               "add", "clipped_lqr", "sh_add", "pred_lqr", "pred_skyhook", "pred_sh_add", "dd_smc_comfort",
               "mpc")


def test_every_semi_active_law_respects_passivity():
    """F (dz_b - dz_t) >= 0 at every recorded step, with the delay in either reading,
    a lag, and c_s kept or replaced; and the current stays within [0, I_max]."""
    # open_loop and python take a current sequence / a callable: tested in test_registry.py
    assert set(SEMI_ACTIVE) | {"passive", "open_loop", "python"} == set(CONTROLLER_NAMES)
    sc = []
    for i, name in enumerate(SEMI_ACTIVE):
        kw = {"current": 1.0} if name == "passive_mr" else {}
        for reading in ("current", "force"):
            road = BUMP if reading == "current" else roads.make_road("iso-D", seed=i)
            act = Actuator.from_response_times(0.021, 0.027, delay=0.028, reading=reading)
            sc.append(Scenario(controller=make_controller(name, **kw), road=road, actuator=act,
                               passive_damping=(i % 2 == 0)))
    # 0.2 s: past the whole bump (0.18 s); the constraint is checked at every step.
    res = simulate(sc, t_end=0.2, dt=1e-4, control_dt=1e-3)
    assert res.success
    power = res.damper_force * res.states[..., 3]            # N m/s, dissipated if >= 0
    assert np.all(power >= -1e-12), [sc[i].controller.name for i in np.flatnonzero((power < -1e-12).any(1))]
    assert np.all((res.current_applied >= 0.0) & (res.current_applied <= 2.0))
    assert np.all((res.current_command >= 0.0) & (res.current_command <= 2.0))
    assert np.all(np.abs(res.damper_force).max(axis=1) > 10.0)   # every damper did something


def test_mpc_keeps_a_zero_prediction_horizon_and_a_block_growth_below_one():
    """Both are meaningful, so both stay: ``horizon`` = 0 is the predictor's horizon (the
    QP's is ``horizon_s``, refused at 0), the law without delay compensation; a
    ``block_growth`` below 1 mirrors the move blocking (long blocks first), still a
    partition of the QP's horizon. Both pack to finite law parameters."""
    from mrsuspension.control.mpc import MPC, _blocks
    assert MPC(horizon=0.0).horizon_samples(1e-3, Actuator(delay=0.028)) == 0
    blocks = _blocks(250, 8, 0.5)
    lengths = [n for _, n in blocks]
    assert blocks[0] == (0, 1) and sum(lengths) == 250 and lengths[1:] == sorted(lengths[1:], reverse=True)
    assert all(a + n == b for (a, n), (b, _) in zip(blocks[:-1], blocks[1:]))
    with pytest.raises(ValueError, match=r"`horizon_s` must be positive"):
        MPC(horizon_s=0.0)
    with pytest.raises(ValueError, match=r"`block_growth` must be positive"):
        MPC(block_growth=0.0)
    from mrsuspension.params import SigmoidDamper
    for kw in (dict(horizon=0.0), dict(block_growth=0.5)):
        packed = MPC(**kw).pack(SS, SigmoidDamper(), 1e-3, Actuator(delay=0.028))
        assert np.all(np.isfinite(packed.params)), kw


# ---------------------------------------------------------------------------
# physics direction: skyhook at the body resonance, groundhook at wheel hop
# ---------------------------------------------------------------------------
def _sine_road(freq, amplitude, t_end):
    t = np.arange(0.0, t_end + 0.01, 2e-4)
    return roads.SampledRoad(t, amplitude * np.sin(2 * np.pi * freq * t))


@pytest.fixture(scope="module")
def resonance_runs():
    """Sinusoidal roads at the body resonance (1.2 Hz, |lambda| of A's slow pair:
    1.22 Hz) and at wheel hop (12 Hz; fast pair 12.2 Hz). Metrics from 1 s on, after
    the start-up transient (e-folding ~0.5 s for the body mode) has mostly gone."""
    t_end = 2.0
    body, wheel = _sine_road(1.2, 0.01, t_end), _sine_road(12.0, 0.002, t_end)
    cases = {
        ("body", "passive", True): make_controller("passive"),
        ("body", "mr_0A", True): make_controller("passive_mr", current=0.0),
        ("body", "skyhook", True): make_controller("skyhook"),
        ("body", "skyhook", False): make_controller("skyhook"),
        ("body", "groundhook", True): make_controller("groundhook"),
        ("wheel", "passive", True): make_controller("passive"),
        ("wheel", "mr_0A", True): make_controller("passive_mr", current=0.0),
        ("wheel", "skyhook", True): make_controller("skyhook"),
        ("wheel", "groundhook", True): make_controller("groundhook"),
        ("wheel", "groundhook", False): make_controller("groundhook"),
    }
    sc = [Scenario(controller=c, road=body if k[0] == "body" else wheel, passive_damping=k[2])
          for k, c in cases.items()]
    # On the compiled kernel (the numpy reference's numbers to the printed digits; kernel =
    # numpy: test_kernel): 0.5 s with its load instead of 6 s on the numpy engine.
    res = simulate(sc, t_end=t_end, dt=2e-4, control_dt=1e-3, metrics_start=1.0, engine="numba")
    assert res.success
    return {k: {m: res.summary[m][i] for m in ("body_acc_rms", "tire_load_rms")}
            for i, k in enumerate(cases)}


def test_modal_frequencies_are_where_the_roads_excite():
    f = np.sort(np.abs(np.linalg.eigvals(SS.A))) / (2 * np.pi)
    assert f[0] == pytest.approx(1.2, abs=0.05) and f[-1] == pytest.approx(12.2, abs=0.1)


@pytest.mark.slow
def test_skyhook_lowers_body_acceleration_at_body_resonance(resonance_runs):
    """At the body resonance the body's absolute velocity is large and in phase with
    the force that would damp it; skyhook asks for -c_sky dz_b on the body, which raises
    the body mode's damping and so lowers its resonant acceleration, against the
    passive car, against the same hardware at 0 A, and against groundhook (which
    damps the wheel instead). Both readings of c_s (docs/errata.md §2) agree."""
    r = resonance_runs
    sky = r[("body", "skyhook", True)]["body_acc_rms"]
    assert sky < 0.9 * r[("body", "passive", True)]["body_acc_rms"]
    assert sky < 0.9 * r[("body", "mr_0A", True)]["body_acc_rms"]
    assert sky < 0.9 * r[("body", "groundhook", True)]["body_acc_rms"]
    assert r[("body", "skyhook", False)]["body_acc_rms"] < 0.9 * r[("body", "passive", True)]["body_acc_rms"]


def test_groundhook_lowers_tire_load_at_wheel_hop(resonance_runs):
    """At wheel hop the wheel moves on its tyre spring while the body stays almost
    still; groundhook asks for -c_g dz_t on the wheel, damping that mode and so the
    tyre load k_t (z_t - z_r). Skyhook sees almost no body velocity there and does
    not help: it stays at the 0 A hardware's level."""
    r = resonance_runs
    ground = r[("wheel", "groundhook", True)]["tire_load_rms"]
    assert ground < 0.9 * r[("wheel", "passive", True)]["tire_load_rms"]
    assert ground < 0.9 * r[("wheel", "mr_0A", True)]["tire_load_rms"]
    assert ground < 0.9 * r[("wheel", "skyhook", True)]["tire_load_rms"]
    assert r[("wheel", "groundhook", False)]["tire_load_rms"] < 0.95 * r[("wheel", "passive", True)]["tire_load_rms"]
    sky, zero = r[("wheel", "skyhook", True)]["tire_load_rms"], r[("wheel", "mr_0A", True)]["tire_load_rms"]
    assert sky == pytest.approx(zero, rel=0.02)


# ---------------------------------------------------------------------------
# make_controller and parameter validation
# ---------------------------------------------------------------------------
def test_make_controller_builds_every_name():
    needs = {"open_loop": {"currents": [0.5, 1.0]}, "python": {"func": lambda t, x, zr, mem: 0.0}}
    for name in CONTROLLER_NAMES:
        c = make_controller(name, **needs.get(name, {}))
        if name == "python":
            assert c.name == "python" and c.describe()["name"] == "python"
            continue
        assert c.name == name
        assert c.describe()["name"] == name


def test_unknown_controller_name_is_rejected():
    with pytest.raises(ValueError, match=r"unknown `controller` 'fuzzy'; choose one of passive, "):
        make_controller("fuzzy")


def test_unknown_controller_parameter_is_rejected():
    with pytest.raises(ValueError, match=r"controller 'skyhook' has no parameter 'gain'; its parameters: sky_damping"):
        make_controller("skyhook", gain=3.0)


@pytest.mark.parametrize("name, weight", [("clipped_lqr", "q_tire"), ("pred_lqr", "q_tire"),
                                          ("dd_smc_comfort", "q_deflection")])
def test_lqr_weights_without_a_riccati_solution_are_named(name, weight):
    """An overflowing weight failed in scipy's Riccati solver with its own words
    ('Reordering of (A, B) failed ...') and a numpy cast warning, naming no weight."""
    from mrsuspension.errors import ParameterError
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ParameterError, match=rf"the LQR weights \(.*{weight}=1e\+300.*give weights within"):
            simulate(Scenario(controller=make_controller(name, **{weight: 1e300})), t_end=0.002, engine="numpy")


def test_sliding_mode_parameter_errors():
    with pytest.raises(ValueError, match=r"`variant` must be 'dd_smc', 'smc' or 'smith'"):
        SlidingMode(variant="pid")
    with pytest.raises(ValueError, match=r"`H` must contain only finite numbers"):
        SlidingMode(H=(math.nan, 0.0, 0.0, 1.0))
    with pytest.raises(ValueError, match=r"`K` must have shape \(4,\)"):
        SlidingMode(K=(1.0, 2.0))
    with pytest.raises(ValueError, match=r"`mu` must be positive"):
        SlidingMode(mu=0.0)
    with pytest.raises(ValueError, match=r"`alpha` must be finite"):
        SlidingMode(alpha=math.nan)
    with pytest.raises(ValueError, match=r"`design_delay` must be non-negative"):
        SlidingMode(design_delay=-0.001)
    with pytest.raises(ValueError, match=r"`design_delay` = 28 s is implausible"):
        SlidingMode(design_delay=28.0)


def test_sliding_surface_without_authority_is_rejected():
    """H = [1, 0, 0, 0] gives H B = 0: Eq. 11 would divide by zero."""
    with pytest.raises(ValueError, match=r"`H` gives H.B = 0"):
        simulate(Scenario(controller=SlidingMode(H=(1.0, 0.0, 0.0, 0.0))), t_end=0.01)


def test_design_delay_rounding_warns_with_both_numbers():
    with pytest.warns(UserWarning, match=r"`design_delay` = 0.0285 s rounded to 28 samples of 0.001 s"):
        SlidingMode(design_delay=0.0285).window_samples(1e-3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert SlidingMode(design_delay=0.028).window_samples(1e-3) == 28


def test_semi_active_parameter_errors():
    with pytest.raises(ValueError, match=r"`sky_damping` must be non-negative"):
        Skyhook(sky_damping=-1.0)
    with pytest.raises(ValueError, match=r"`blend` must lie in \[0, 1\]"):
        Hybrid(blend=1.5)
    with pytest.raises(ValueError, match=r"`current` must be non-negative"):
        PassiveMR(current=-0.5)
    with pytest.raises(ValueError, match=r"`current` = 3 A exceeds the damper's `max_current` = 2 A"):
        simulate(Scenario(controller=PassiveMR(current=3.0)), t_end=0.01)
    with pytest.raises(ValueError, match=r"`r` must be positive"):
        make_controller("clipped_lqr", r=0.0)
