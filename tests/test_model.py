"""The quarter car of Eq. 3-4 (model.py) and Table 3 (params.Vehicle).

Reference sources:

* Eq. 3 of Zhu et al. (2022), re-derived symbolically with sympy: the state
  matrices of Eq. 4 must follow from it with X = [z_b, z_b - z_t, dz_b, dz_b - dz_t],
  Y = [ddz_b, z_b - z_t, z_t - z_r] and the damper force u = F_MRD sgn(dz_b - dz_t)
  entering Eq. 3 as printed (it pushes the body down and the wheel up).
* The matrices as printed below Eq. 4 (text lines 145-151 of the paper) for
  :func:`mrsuspension.model.printed_matrices`.
* docs/errata.md §1 for the two slips (B and D) and H.B = -1.00125, and
  docs/errata.md §4 for H.E = -195 800 N/m.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from mrsuspension import Vehicle
from mrsuspension.control import PAPER_H
from mrsuspension.model import outputs, printed_matrices, rhs, state_space

# ---------------------------------------------------------------------------
# sympy derivation of Eq. 4 from Eq. 3
# ---------------------------------------------------------------------------
mb, mt, kb, kt, cs = sp.symbols("m_b m_t k_b k_t c_s", positive=True)
SYMBOLS = (mb, mt, kb, kt, cs)


def _derive_from_eq3():
    """A, B, E, C, D, G of Eq. 4 from Eq. 3, symbolically."""
    zb, zt, dzb, dzt, ddzb, ddzt, zr, u = sp.symbols("z_b z_t dz_b dz_t ddz_b ddz_t z_r u")
    # Eq. 3, with u standing for F_MRD(t - tau) sgn(dz_b - dz_t).
    eq_body = sp.Eq(mb * ddzb + kb * (zb - zt) + cs * (dzb - dzt) + u, 0)
    eq_wheel = sp.Eq(mt * ddzt - kb * (zb - zt) + kt * (zt - zr) - cs * (dzb - dzt) - u, 0)
    sol = sp.solve([eq_body, eq_wheel], [ddzb, ddzt], dict=True)[0]
    x = sp.symbols("x0:4")
    # Invert the state definition: z_t = x0 - x1, dz_t = x2 - x3.
    to_state = {zb: x[0], zt: x[0] - x[1], dzb: x[2], dzt: x[2] - x[3]}
    acc_b = sol[ddzb].subs(to_state)
    acc_t = sol[ddzt].subs(to_state)
    xdot = sp.Matrix([x[2], x[3], acc_b, sp.expand(acc_b - acc_t)])
    y = sp.Matrix([acc_b, x[1], (zt - zr).subs(to_state)])
    X = sp.Matrix(x)
    A = xdot.jacobian(X)
    B = xdot.jacobian(sp.Matrix([u]))
    E = xdot.jacobian(sp.Matrix([zr]))
    C = y.jacobian(X)
    D = y.jacobian(sp.Matrix([u]))
    G = y.jacobian(sp.Matrix([zr]))
    # Eq. 4 is linear: nothing must be left once the Jacobian parts are removed.
    residuals = ((xdot - A * X - B * u - E * zr).applyfunc(sp.simplify),
                 (y - C * X - D * u - G * zr).applyfunc(sp.simplify))
    return {k: v.applyfunc(sp.simplify) for k, v in dict(A=A, B=B, E=E, C=C, D=D, G=G).items()}, residuals


DERIVED, RESIDUALS = _derive_from_eq3()
NAMES = ("A", "B", "E", "C", "D", "G")

# Powers of two make every division and sum in model.state_space exact in
# binary floating point, so the comparison below can demand bit equality.
DYADIC = Vehicle(sprung_mass=256.0, unsprung_mass=32.0, spring_stiffness=16384.0,
                 tire_stiffness=131072.0, passive_damping=1024.0)


def _numeric(vehicle: Vehicle, name: str) -> np.ndarray:
    values = dict(zip(SYMBOLS, (sp.Rational(vehicle.sprung_mass), sp.Rational(vehicle.unsprung_mass),
                                sp.Rational(vehicle.spring_stiffness), sp.Rational(vehicle.tire_stiffness),
                                sp.Rational(vehicle.passive_damping))))
    return np.array(DERIVED[name].subs(values).evalf(30).tolist(), dtype=float)


def test_eq3_is_linear_in_state_input_and_road():
    """Eq. 3 solved for the accelerations is exactly A X + B u + E z_r (and Y = C X + D u + G z_r)."""
    assert RESIDUALS[0] == sp.zeros(4, 1)
    assert RESIDUALS[1] == sp.zeros(3, 1)


@pytest.mark.parametrize("name", NAMES)
def test_state_space_equals_sympy_derivation_exactly(name):
    """Eq. 3 -> Eq. 4 by sympy; the code's matrices are bit-equal on exact arithmetic."""
    got = getattr(state_space(DYADIC), name)
    np.testing.assert_array_equal(got, _numeric(DYADIC, name))


@pytest.mark.parametrize("name", NAMES)
def test_state_space_table3_matches_sympy_to_rounding(name):
    """Table 3 values (320 kg, 40 kg, ...) are not dyadic: agree to a few ulps."""
    v = Vehicle()
    np.testing.assert_allclose(getattr(state_space(v), name), _numeric(v, name), rtol=4e-16, atol=0)


def test_derivation_has_the_corrected_B_and_D_symbolically():
    """docs/errata.md §1: B = [0, 0, -1/m_b, -(1/m_b + 1/m_t)], D = [-1/m_b, 0, 0]."""
    B = DERIVED["B"]
    assert sp.simplify(B[3] + 1 / mb + 1 / mt) == 0
    assert sp.simplify(B[2] + 1 / mb) == 0
    assert sp.simplify(DERIVED["D"][0] + 1 / mb) == 0
    # The printed A (line 145 of the paper) is what Eq. 3 gives.
    A_printed = sp.Matrix([[0, 0, 1, 0], [0, 0, 0, 1], [0, -kb / mb, 0, -cs / mb],
                           [kt / mt, -kb / mt - kt / mt - kb / mb, 0, -cs / mt - cs / mb]])
    assert (DERIVED["A"] - A_printed).applyfunc(sp.simplify) == sp.zeros(4, 4)
    assert DERIVED["E"] == sp.Matrix([0, 0, 0, -kt / mt])
    assert DERIVED["G"] == sp.Matrix([0, 0, -1])


def test_state_space_without_passive_damping_drops_cs():
    """passive_damping=False is Eq. 3 with c_s = 0 (the MR damper replaces c_s)."""
    v = Vehicle()
    no_cs = state_space(v, passive_damping=False)
    ref = state_space(v.with_(passive_damping=0.0))
    for name in NAMES:
        np.testing.assert_array_equal(getattr(no_cs, name), getattr(ref, name))


# ---------------------------------------------------------------------------
# printed matrices (errata) and H.B
# ---------------------------------------------------------------------------
def test_printed_matrices_differ_exactly_as_notes_say():
    """docs/errata.md §1: only B[3] (printed -1/m_t) and D[0] (printed +1/m_b) differ."""
    v = Vehicle()
    fixed, printed = state_space(v), printed_matrices(v)
    for name in ("A", "E", "C", "G"):
        np.testing.assert_array_equal(getattr(printed, name), getattr(fixed, name))
    np.testing.assert_array_equal(printed.B[:3], fixed.B[:3])
    assert printed.B[3, 0] == -1.0 / v.unsprung_mass
    assert fixed.B[3, 0] == pytest.approx(-(1.0 / v.sprung_mass + 1.0 / v.unsprung_mass), rel=1e-15)
    assert printed.D[0, 0] == 1.0 / v.sprung_mass
    assert fixed.D[0, 0] == -1.0 / v.sprung_mass
    np.testing.assert_array_equal(printed.D[1:], fixed.D[1:])


def test_HB_normalisation_with_paper_H():
    """docs/errata.md §1: H B = -1.00125 with the corrected B, -0.89 with the printed one.

    By hand: 35.6 * (1/320 + 1/40) = 35.6 * 0.028125 = 1.00125; 35.6 / 40 = 0.89.
    """
    H = np.array(PAPER_H)
    assert H @ state_space().B[:, 0] == pytest.approx(-1.00125, rel=1e-14)
    assert H @ printed_matrices().B[:, 0] == pytest.approx(-0.89, rel=1e-14)


def test_HE_is_the_large_road_feedthrough():
    """docs/errata.md §4: H E = 35.6 * (-220000/40) = -195 800 N/m."""
    assert np.array(PAPER_H) @ state_space().E[:, 0] == pytest.approx(-195_800.0, rel=1e-14)


# ---------------------------------------------------------------------------
# the elementwise rhs/outputs used by the engines agree with the matrices
# ---------------------------------------------------------------------------
def test_rhs_and_outputs_agree_with_state_space():
    """model.rhs/outputs are what the engines integrate; they must be Eq. 4 (A, B, E, C, D, G)."""
    rng = np.random.default_rng(1)
    v = Vehicle()
    ss = state_space(v)
    n = 50
    x = rng.normal(scale=[[0.05], [0.02], [0.5], [1.0]], size=(4, n))
    u = rng.normal(scale=1000.0, size=n)
    zr = rng.normal(scale=0.03, size=n)
    pv = np.repeat(v.as_array()[:, None], n, axis=1)
    dx = np.array(rhs(x, u, zr, pv))
    ref = ss.A @ x + ss.B * u + ss.E * zr
    np.testing.assert_allclose(dx, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    acc, defl, tdefl, load = outputs(x, u, zr, pv)
    y_ref = ss.C @ x + ss.D * u + ss.G * zr
    np.testing.assert_allclose(np.array([acc, defl, tdefl]), y_ref, rtol=1e-12,
                               atol=1e-12 * np.abs(y_ref).max())
    np.testing.assert_allclose(load, v.tire_stiffness * y_ref[2], rtol=1e-12, atol=1e-9)


# ---------------------------------------------------------------------------
# Vehicle validation
# ---------------------------------------------------------------------------
def test_vehicle_defaults_are_table3():
    """Table 3: m_b 320 kg, m_t 40 kg, k_b 20 kN/m, k_t 220 kN/m, c_s 1317 N s/m."""
    v = Vehicle()
    assert (v.sprung_mass, v.unsprung_mass, v.spring_stiffness, v.tire_stiffness,
            v.passive_damping) == (320.0, 40.0, 20_000.0, 220_000.0, 1317.0)


@pytest.mark.parametrize("field", ["sprung_mass", "unsprung_mass", "spring_stiffness", "tire_stiffness"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_vehicle_rejects_non_positive_masses_and_stiffnesses(field, value):
    with pytest.raises(ValueError, match=rf"`{field}` must be positive"):
        Vehicle(**{field: value})


@pytest.mark.parametrize("field", ["sprung_mass", "unsprung_mass", "spring_stiffness", "tire_stiffness",
                                   "passive_damping"])
@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_vehicle_rejects_nan_and_inf(field, value):
    with pytest.raises(ValueError, match=rf"`{field}` must be finite"):
        Vehicle(**{field: value})


def test_vehicle_rejects_negative_damping_and_non_numbers():
    with pytest.raises(ValueError, match=r"`passive_damping` must be non-negative"):
        Vehicle(passive_damping=-1.0)
    with pytest.raises(TypeError, match=r"`sprung_mass` must be a real number"):
        Vehicle(sprung_mass="heavy")
    with pytest.raises(ValueError, match=r"`tire_stiffness` must be positive"):
        Vehicle().with_(tire_stiffness=0.0)


@pytest.mark.parametrize("kw, name", [
    (dict(sprung_mass=3.2e8), r"`sprung_mass` = 3.2e\+08 kg is implausible"),
    (dict(unsprung_mass=4e4), "`unsprung_mass`"), (dict(spring_stiffness=2e10), "`spring_stiffness`"),
    (dict(tire_stiffness=2.2e11), "`tire_stiffness`"), (dict(passive_damping=1.3e8), "`passive_damping`")])
def test_vehicle_refuses_a_unit_slip_as_the_vehicle_files_do(kw, name):
    """The quarter car's Vehicle applies the plausibility limits of the vehicle files and of
    the half and full cars' corners (320 kg typed as 3.2e8 ran before, without a word)."""
    with pytest.raises(ValueError, match=name):
        Vehicle(**kw)


def test_roads_refuse_an_implausible_speed():
    """A road's speed is a car's: 1 mm/s to 400 km/h, as the CLI's --speed (1e6 m/s ran before)."""
    from mrsuspension.roads import Bump, ISO8608Road, make_road
    for make in (lambda: make_road("iso-C", speed=1e6), lambda: Bump(speed=120.0),
                 lambda: ISO8608Road(road_class="B", speed=1e-4)):
        with pytest.raises(ValueError, match="`speed`"):
            make()
