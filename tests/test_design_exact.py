"""Exact delay margins (Chen-Gu-Nett) and rightmost roots (Breda-Maset-Vermiglio)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mrsuspension.design.exact import channel_delay_margin, delay_margin
from mrsuspension.design.spectral import rightmost_roots, spectral_delay_margin

# Gu, Kharitonov & Chen, Stability of Time-Delay Systems (2003): the classic example
# dx = A x + Ad x(t - tau) with exact delay margin 6.17258 (crossing at w = 0.43589).
A_CLASSIC = np.array([[-2.0, 0.0], [0.0, -0.9]])
AD_CLASSIC = np.array([[-1.0, 0.0], [-1.0, -1.0]])


def _err(y, ref, atol, rtol=0.0):
    return abs(y - ref) / (atol + rtol * abs(ref))


def test_classic_example_exact_margin():
    r = delay_margin(A_CLASSIC, AD_CLASSIC)
    assert r.success and r.status == "ok"
    # literature value printed to 6 digits: 5e-6 absolute
    assert _err(r.margin, 6.17258, 5e-6) <= 1.0
    assert r.stable_intervals[0] == (0.0, r.margin)
    assert r.crossings[0].direction == "destabilizing"
    # independent check of the frequency: w^2 solves the real quartic of det(jwI - A - Ad z)
    assert r.frequencies[0] == pytest.approx(0.43589, abs=5e-5)


def test_scalar_delayed_feedback_is_half_pi():
    # dx = -x(t - tau): s + e^{-s tau} = 0 has s = j at tau = pi/2 (analytic)
    r = delay_margin([[0.0]], [[-1.0]])
    assert r.margin == pytest.approx(math.pi / 2, rel=1e-12)
    assert r.crossings[0].omega == pytest.approx(1.0, rel=1e-12)
    # later crossings every 2 pi / w, all destabilizing
    taus = [c.tau for c in r.crossings[:3]]
    assert np.allclose(np.diff(taus), 2 * math.pi, rtol=1e-12)
    assert {c.direction for c in r.crossings} == {"destabilizing"}


def test_scalar_with_undelayed_damping_analytic():
    # dx = -a x - b x(t - tau), b > a > 0: w = sqrt(b^2 - a^2), tau = arccos(-a/b) / w
    a, b = 1.0, 2.0
    w = math.sqrt(b * b - a * a)
    r = delay_margin([[-a]], [[-b]])
    assert r.margin == pytest.approx(math.acos(-a / b) / w, rel=1e-12)


@pytest.mark.parametrize("c", [1e-9, 1e-6, 1e-3, 1e3])
def test_margin_scales_with_the_time_unit(c):
    # A -> c A, Ad -> c Ad rescales time: the margin is (analytic scalar margin) / c. Slow
    # systems were reported stable for every delay: at c = 1e-6 their crossings were called
    # tangent (an absolute threshold on Re ds/dtau, which scales as c^2), at c = 1e-9 the
    # crossing at 1.7e-9 rad/s fell under the absolute frequency floor of the search.
    a, b = 1.0, 2.0
    ref = math.acos(-a / b) / math.sqrt(b * b - a * a) / c
    r = delay_margin([[-a * c]], [[-b * c]])
    assert r.status == "ok" and r.crossings[0].direction == "destabilizing"
    assert r.margin == pytest.approx(ref, rel=1e-9)
    ch = channel_delay_margin([[-a * c]], [], [1.0], [-b * c])
    assert ch.margin == pytest.approx(ref, rel=1e-9)
    assert ch.crossings[0].omega == pytest.approx(math.sqrt(b * b - a * a) * c, rel=1e-9)


@pytest.mark.parametrize("c", [1e-8, 1.0])
def test_channel_margin_with_a_fixed_delay_scales_with_the_time_unit(c):
    # the same loop in a time unit 1 / c: fixed delays * 1 / c, margin * 1 / c
    A0 = np.array([[0.0, 1.0], [-2.0, -0.6]])
    A1 = np.array([[0.0, 0.0], [0.3, -0.2]])
    b, f = np.array([0.0, 1.0]), np.array([-1.0, -0.8])
    ref = channel_delay_margin(A0, [(A1, 0.5)], b, f)
    r = channel_delay_margin(c * A0, [(c * A1, 0.5 / c)], c * b, f)
    assert r.status == ref.status == "ok"
    assert r.margin * c == pytest.approx(ref.margin, rel=1e-7)


def test_two_branches_at_one_frequency_and_the_margin_frequency():
    # decoupled scalar loops dx_i = -a_i x_i - b_i x_i(t - tau), each with the analytic
    # crossing w_i = sqrt(b_i^2 - a_i^2) at tau_i = arccos(-a_i / b_i) / w_i: the margin is
    # the smaller tau_i, at its own w_i. (a, b) = (1, 2) and (-1, 2) cross at the same
    # w = sqrt(3) (tau 1.209 and 0.605): one of them was dropped as a duplicate frequency.
    def ref(a, b):
        w = math.sqrt(b * b - a * a)
        return math.acos(-a / b) / w, w
    for pair in ([(1.0, 2.0), (-1.0, 2.0)], [(-1.0, 2.0), (1.0, 2.0)], [(1.0, 2.0), (10.0, 11.0)]):
        r = delay_margin(np.diag([-a for a, _ in pair]), np.diag([-b for _, b in pair]))
        tau, w = min(ref(a, b) for a, b in pair)
        assert r.margin == pytest.approx(tau, rel=1e-12)
        # the frequency of the crossing at the margin, not the lowest crossing frequency
        assert r.margin_frequency == pytest.approx(w, rel=1e-12)


def test_delay_independent_and_unstable_at_zero():
    # |b| < a: no crossing (delay-independent stability)
    r = delay_margin([[-2.0]], [[1.0]])
    assert r.delay_independent and r.margin == math.inf
    assert r.stable_intervals == ((0.0, None),)
    assert r.as_dict()["margin_s"] is None and r.as_dict()["delay_independent"] is True
    # unstable at zero delay: margin None, never a number
    r = delay_margin([[1.0]], [[0.5]])
    assert r.margin is None and r.status == "unstable_at_zero"
    # root at s = 0 for every delay (det(A0 + A1) = 0)
    r = delay_margin([[-1.0]], [[1.0]])
    assert r.margin is None and r.status == "root_at_zero"



def test_a_loop_on_the_axis_at_zero_delay_is_called_marginal_not_right_half_plane():
    """x' = A x + A_d x(t - tau) with A + A_d = [[0, 1], [-1, 0]] (roots +-i at tau = 0, an
    undamped oscillator: analytic): unstable at zero delay in the closed right half-plane
    sense, and the message says the roots are on the imaginary axis; with damping of the
    wrong sign (roots 0.25 +- 0.97i) they are in the open right half-plane."""
    Ad = np.array([[0.0, 0.0], [1.0, 0.0]])
    r = delay_margin(np.array([[0.0, 1.0], [-2.0, 0.0]]), Ad)
    assert r.status == "unstable_at_zero" and r.margin is None
    assert "all on the imaginary axis" in r.message and "marginally stable" in r.message
    r = delay_margin(np.array([[0.0, 1.0], [-2.0, 0.5]]), Ad)
    assert r.status == "unstable_at_zero" and "imaginary axis" not in r.message
    assert "2 roots in the right half-plane" in r.message


def test_stability_switches_agree_with_rightmost_roots():
    # oscillator with delayed velocity feedback x'' + 0.1 x' + x = -0.5 x'(t - tau):
    # several stability intervals; each interval's midpoint checked by collocation.
    A0 = np.array([[0.0, 1.0], [-1.0, -0.1]])
    A1 = np.array([[0.0, 0.0], [0.0, -0.5]])
    r = delay_margin(A0, A1)
    assert len(r.stable_intervals) >= 2
    for lo, hi in r.stable_intervals[:3]:
        mid = 0.5 * (lo + hi)
        assert rightmost_roots(A0, [(A1, mid)]).abscissa < 0
    # just past each destabilising crossing the collocation abscissa is positive
    for c in r.crossings[:4]:
        if c.direction == "destabilizing":
            assert rightmost_roots(A0, [(A1, c.tau + 1e-3)]).abscissa > 0
    # every crossing is a root of the characteristic equation on the axis
    for c in r.crossings[:6]:
        T = 1j * c.omega * np.eye(2) - A0 - A1 * np.exp(-1j * c.omega * c.tau)
        assert abs(np.linalg.det(T)) < 1e-10


def test_rightmost_roots_analytic_scalar():
    # at tau = pi/2 the roots of s + e^{-s tau} = 0 include +-j exactly
    r = rightmost_roots([[0.0]], [([[-1.0]], math.pi / 2)])
    assert r.success
    assert abs(r.rightmost - 1j) < 1e-12
    # Lambert W check of the second pair: s = W_k(-tau) / tau (scipy, independent)
    from scipy.special import lambertw
    tau = 1.0
    r = rightmost_roots([[0.0]], [([[-1.0]], tau)])
    ref = lambertw(-tau, 0) / tau
    assert abs(r.rightmost - ref) < 1e-10 or abs(r.rightmost - np.conj(ref)) < 1e-10


def test_spectral_margin_matches_exact_on_classic_example():
    res = spectral_delay_margin(lambda tau: (A_CLASSIC, [(AD_CLASSIC, tau)]), 8.0, n_grid=17,
                                tol=1e-7)
    assert res.margin == pytest.approx(6.17258, abs=5e-6)
    assert res.omega == pytest.approx(0.43589, abs=5e-5)


def test_channel_margin_equals_single_delay_margin_for_rank_one_term():
    # dx = A x + b f^T x(t - tau): the channel method and Chen-Gu-Nett must agree
    rng = np.random.default_rng(3)
    for _ in range(3):
        A = -np.eye(3) * 2 + 0.5 * rng.standard_normal((3, 3))
        b = rng.standard_normal(3)
        f = 3.0 * rng.standard_normal(3)
        ex = delay_margin(A, np.outer(b, f))
        ch = channel_delay_margin(A, [], b, f)
        if ex.margin is None:
            assert ch.margin is None
        elif math.isinf(ex.margin):
            assert math.isinf(ch.margin)
        else:
            assert ch.margin == pytest.approx(ex.margin, rel=1e-9)


def test_against_python_control_phase_margin():
    # single-input loop u(t - tau) = K x(t - tau): exact margin = PM / w_c (python-control)
    control = pytest.importorskip("control")
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    K = np.array([[-1.0, -2.0]])
    gm, pm, sm, wg, wp, ws = control.stability_margins(control.ss(A, B, -K, 0.0), returnall=False)
    ref = math.radians(pm) / wp
    r = delay_margin(A, B @ K)
    assert r.margin == pytest.approx(ref, rel=1e-6)


def test_against_simulation_below_and_above_margin():
    # fixed-step RK4 of the DDE (history on the grid, midpoints by linear interpolation)
    tau_c = delay_margin(A_CLASSIC, AD_CLASSIC).margin

    def growth(tau):
        m = 200
        dt = tau / m
        steps = int(400.0 / dt)
        x = np.zeros((steps + m + 1, 2))
        x[: m + 1] = 1.0  # constant initial function
        f = lambda xi, xd: A_CLASSIC @ xi + AD_CLASSIC @ xd
        for i in range(m, steps + m):
            d0, d1 = x[i - m], x[i - m + 1]
            dh = 0.5 * (d0 + d1)
            k1 = f(x[i], d0)
            k2 = f(x[i] + 0.5 * dt * k1, dh)
            k3 = f(x[i] + 0.5 * dt * k2, dh)
            k4 = f(x[i] + dt * k3, d1)
            x[i + 1] = x[i] + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        n = len(x)
        early = np.max(np.abs(x[n // 4: n // 2]))
        late = np.max(np.abs(x[3 * n // 4:]))
        # the window maxima sit at the window starts (decay) or ends (growth): half the
        # record apart in both cases
        return math.log(late / early) / (0.5 * (n - 1) * dt)

    for factor in (0.95, 1.05):
        rate = growth(factor * tau_c)
        alpha = rightmost_roots(A_CLASSIC, [(AD_CLASSIC, factor * tau_c)]).abscissa
        assert np.sign(rate) == np.sign(alpha) == (1 if factor > 1 else -1)
        assert rate == pytest.approx(alpha, rel=0.25)   # envelope estimate of the rate


@pytest.mark.parametrize("args, match", [
    (([[1.0, 2.0]], [[1.0]]), "square"),
    (([[1.0, 0.0], [0.0, 1.0]], [[1.0]]), "shape of `A0`"),
    (([[np.nan]], [[1.0]]), "finite"),
    ((["a"], [[1.0]]), "real numbers"),
])
def test_bad_matrices(args, match):
    with pytest.raises((ValueError, TypeError), match=match):
        delay_margin(*args)


def test_bad_delays():
    with pytest.raises(ValueError, match="non-negative"):
        rightmost_roots([[0.0]], [([[-1.0]], -0.01)])
    with pytest.raises(ValueError, match="tau_max"):
        delay_margin([[0.0]], [[-1.0]], tau_max=-1.0)
    with pytest.raises(ValueError, match="entries"):
        channel_delay_margin([[0.0]], [], [1.0, 2.0], [1.0])
