"""The package's tanh (:mod:`mrsuspension.mathfn`).

Reference values: mpmath's tanh at 50 significant digits (mpmath ships with
sympy, a test dependency), rounded to the nearest double for the ulp scale.
"""
from __future__ import annotations

import numpy as np
import pytest

from mrsuspension.engine import jit
from mrsuspension.mathfn import MAX_ERROR_ULP, tanh, tanh_arithmetic

mpmath = pytest.importorskip("mpmath")


def _points() -> np.ndarray:
    rng = np.random.default_rng(20261217)
    return np.concatenate([
        rng.normal(size=6000) * 4.0,                       # the damper's range: a w / 2 within a few units
        rng.uniform(-25.0, 25.0, 3000),                    # past the clamp at 20
        10.0 ** rng.uniform(-300, 1.3, 3000) * rng.choice([-1.0, 1.0], 3000),   # tiny to large magnitudes
        np.array([0.0, 5e-324, 1e-300, 1e-8, 0.34657359027997264, 0.3465735902799727, 0.5, 1.0,
                  19.06, 19.07, 20.0, 20.000000000000004, 21.0, 700.0, 1e300]),
    ])


def test_within_max_error_ulp_of_mpmath():
    x = _points()
    got = tanh(x)
    with mpmath.workdps(50):
        exact = [mpmath.tanh(mpmath.mpf(float(v))) for v in x]
        err = np.array([float(abs(mpmath.mpf(float(g)) - e)) for g, e in zip(got, exact)])
    scale = np.spacing(np.abs(np.array([float(e) for e in exact])))
    ulp = err / np.maximum(scale, 5e-324)
    assert ulp.max() <= MAX_ERROR_ULP, (ulp.max(), x[np.argmax(ulp)])
    # and it is a tanh: within 3 ulp of numpy's too (numpy's is within ~1 ulp of the exact value)
    assert np.max(np.abs(got - np.tanh(x)) / np.maximum(np.spacing(np.abs(np.tanh(x))), 5e-324)) <= MAX_ERROR_ULP + 1.5


def test_special_values_and_symmetry():
    with np.errstate(invalid="ignore"):   # the comparisons of a NaN raise the invalid flag, as in numpy
        out = tanh(np.array([np.nan, np.inf, -np.inf, 0.0, -0.0]))
    assert np.isnan(out[0]) and out[1] == 1.0 and out[2] == -1.0 and out[3] == 0.0 and out[4] == 0.0
    x = _points()
    assert np.array_equal(tanh(-x), -tanh(x))                        # odd, exactly
    big = tanh(np.array([19.07, 20.0, 50.0]))
    assert np.all(big == 1.0)                                        # tanh rounds to 1 there (mpmath: 1 - 5.4e-17)
    assert tanh(0.5) == tanh_arithmetic(0.5) and isinstance(tanh(1), np.floating)


def test_numpy_form_and_compiled_ufunc_agree_bit_for_bit():
    # Short numpy-engine calls evaluate the arithmetic with numpy, long ones with the
    # compiled ufunc (mathfn.use_compiled_ufunc): the same numbers either way.
    from mrsuspension import mathfn
    x = _points()
    by_numpy = tanh_arithmetic(x)
    mathfn.use_compiled_ufunc()
    assert np.array_equal(mathfn._ufunc()(x), by_numpy)
    assert np.array_equal(tanh(x), by_numpy)


def test_compiled_scalar_rounds_as_numpy():
    # The kernels compile the arithmetic form for scalars (and lanes: the engines'
    # bit-identity tests in tests/test_kernel.py); every value must equal numpy's.
    def one(v):
        return tanh(v)
    f = jit.compiled(one)
    x = _points()
    assert np.array_equal(np.array([f(float(v)) for v in x]), tanh(x))


def test_symbols_keep_their_own_tanh():
    pytest.importorskip("casadi")
    from mrsuspension.optimal._symbolic import casadi_numpy
    with casadi_numpy() as casadi:
        s = casadi.SX.sym("s")
        e = tanh(s)
    assert isinstance(e, casadi.SX)
    f = casadi.Function("f", [s], [e])
    assert f.n_instructions() <= 3                                   # input, one tanh, output: not the arithmetic graph
    assert float(f(0.7)) == pytest.approx(np.tanh(0.7), rel=1e-15)
