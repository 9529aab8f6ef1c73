"""The package's hyperbolic tangent: one sequence of IEEE operations for every backend.

The Sigmoid damper (Eq. 1-2) evaluates ``tanh(a w / 2)`` four times per RK4
step. libm's ``tanh`` is a scalar call, so the quarter-car kernel's 8-lane
groups made it lane by lane, and numpy's own SIMD ``tanh`` (AVX2/AVX-512
builds) rounds differently from libm's. :func:`tanh` is instead written in
arithmetic, ``np.abs``, ``np.minimum``, ``np.sign`` and an exact power of
two (:func:`pow2`) only, so

* numpy runs it on batch rows, numba compiles it for scalars and for the
  kernel's lanes (where every operation is one vector instruction), the C
  export translates it, and each rounds every operation the same way: the
  engines agree to the last bit whatever numpy's build;
* its accuracy is a property of this file, tested against mpmath at 50
  digits (``tests/test_mathfn.py``): at most :data:`MAX_ERROR_ULP` units in
  the last place of the correctly rounded tanh.

Algorithm (for ``a = |x|``, clamped to 20 where tanh rounds to 1):
``tanh(a) = (e^{2a} - 1) / (e^{2a} + 1)`` with ``e^{2a} = 2^k e^r``,
``k = round(2a / ln 2)`` (the 1.5 * 2^52 rounding), ``r = 2a - k ln 2`` in two
parts (Cody & Waite), ``|r| <= ln(2) / 2``, ``e^r - 1`` its Taylor polynomial
of degree 13 (remainder below 1.2e-17 relative; Estrin's scheme) and
``2^k`` exact (:func:`pow2`: ``ldexp`` or the exponent field). Writing ``e^{2a} - 1``
as ``2^k (e^r - 1) + (2^k - 1)`` keeps small arguments accurate (k = 0 there).
The sign is restored with ``np.sign``: ``tanh(-0.0)`` is ``+0.0``; NaN stays
NaN, +-inf gives +-1.

CasADi symbols (the clairvoyant bound's NLP) and the vehicle code generator's
symbols take their own ``tanh`` (the NLP needs no bit identity and a shorter
expression graph is faster to differentiate).

References
----------
Cody, W. J. & Waite, W. (1980). Software Manual for the Elementary Functions.
Prentice-Hall (the two-part ln 2 argument reduction).
"""
from __future__ import annotations

import sys

import numpy as np

__all__ = ["tanh", "tanh_arithmetic", "pow2", "register_numba", "use_compiled_ufunc", "COMPILED_UFUNC_STEPS",
           "MAX_ERROR_ULP"]

#: The error bound of :func:`tanh` against mpmath's correctly rounded tanh that
#: tests/test_mathfn.py asserts, in ulp (measured there: 2.06 ulp on 15,000 points).
MAX_ERROR_ULP = 3.0

#: |x| is clamped here: tanh(x) rounds to 1.0 in double precision for |x| >= 19.07.
_CLAMP = 20.0
#: 1.5 * 2^52: (y + _ROUND) - _ROUND is y rounded to the nearest integer (|y| < 2^51).
_ROUND = 6755399441055744.0
_INV_LN2 = 1.4426950408889634
#: ln 2 in two parts: _LN2_HI is ln 2 rounded to a multiple of 2^-32 (31 significant bits),
#: so k * _LN2_HI is exact for |k| < 2^22; _LN2_LO = ln 2 - _LN2_HI rounded (mpmath, 50 digits).
_LN2_HI = 0.6931471806019545
_LN2_LO = -4.2009150726810846e-11
# 1 / n! for the Taylor polynomial of e^r - 1 (n = 2 ... 13).
_C2 = 0.5
_C3 = 0.16666666666666666
_C4 = 0.041666666666666664
_C5 = 0.008333333333333333
_C6 = 0.001388888888888889
_C7 = 0.0001984126984126984
_C8 = 2.48015873015873e-05
_C9 = 2.7557319223985893e-06
_C10 = 2.755731922398589e-07
_C11 = 2.505210838544172e-08
_C12 = 2.08767569878681e-09
_C13 = 1.6059043836821613e-10


def pow2(k):
    """``2.0 ** k`` for integer-valued ``k`` in [0, 1023), exactly (1.0 for NaN).

    numpy runs ``np.ldexp``; compiled code builds the exponent field
    (numba's ``math.ldexp`` on scalars, three integer vector instructions on
    the kernel's lanes, ``ldexp`` in the C export): all exact, so all equal.
    """
    k = np.asarray(k, dtype=float)
    return np.ldexp(1.0, np.where(k == k, k, 0.0).astype(np.int64))


def tanh_arithmetic(x):
    """tanh of ``x`` (scalar, array or compiled lanes) by the algorithm of the module docstring."""
    a = np.minimum(np.abs(x), _CLAMP)
    y = a + a
    k = (y * _INV_LN2 + _ROUND) - _ROUND
    r = (y - k * _LN2_HI) - k * _LN2_LO
    # e^r - 1 = r + r^2 (1/2! + r/3! + ... + r^11/13!), the bracket by Estrin's scheme
    # (pairs, then powers r^2, r^4, r^8: a short dependency chain for the pipelines).
    r2 = r * r
    r4 = r2 * r2
    q0 = _C2 + _C3 * r
    q1 = _C4 + _C5 * r
    q2 = _C6 + _C7 * r
    q3 = _C8 + _C9 * r
    q4 = _C10 + _C11 * r
    q5 = _C12 + _C13 * r
    bracket = ((q0 + q1 * r2) + (q2 + q3 * r2) * r4) + (q4 + q5 * r2) * (r4 * r4)
    em1 = r + r2 * bracket
    p2 = pow2(k)
    num = p2 * em1 + (p2 - 1.0)
    return np.sign(x) * (num / (num + 2.0))


def tanh(x):
    """The hyperbolic tangent every engine of the package uses (see the module docstring).

    Parameters
    ----------
    x : float or ndarray
        Argument; CasADi symbols and the code generator's symbols are passed
        to their own ``tanh``.

    Returns
    -------
    float or ndarray
        tanh(x), within :data:`MAX_ERROR_ULP` ulp of the correctly rounded value.

    Notes
    -----
    On numbers and numeric arrays it runs :func:`tanh_arithmetic`: with numpy
    (about forty array operations) until numba is imported or a long
    numpy-engine run asks for :func:`use_compiled_ufunc`, then as a numpy
    ufunc compiled by numba from the same function (``numba.vectorize``,
    disk cached): one pass instead of forty, the same operations in the same
    order, hence the same numbers. A short call (the CLI's start-up) does
    not import numba.
    """
    if isinstance(x, np.ndarray):
        if x.dtype.kind not in "fiub":
            return np.tanh(x)
        return _ufunc()(x) if _UFUNC or "numba" in sys.modules else tanh_arithmetic(x.astype(float, copy=False))
    if isinstance(x, (float, int, np.floating, np.integer)):
        return _ufunc()(x) if _UFUNC or "numba" in sys.modules else tanh_arithmetic(np.float64(x))
    own = getattr(x, "mrs_tanh", None)
    return own() if own is not None else np.tanh(x)


#: Scenario-steps of one numpy-engine chunk above which the engines ask for the compiled
#: ufunc (importing numba, about 0.4 s, pays for itself after about this many).
COMPILED_UFUNC_STEPS = 20_000


def use_compiled_ufunc(steps: int = COMPILED_UFUNC_STEPS + 1) -> None:
    """Evaluate :func:`tanh` on numbers and arrays with the compiled ufunc from now on
    when ``steps`` (scenario-steps of the numpy-engine chunk about to run) exceeds
    :data:`COMPILED_UFUNC_STEPS` (imports numba; built once)."""
    if steps > COMPILED_UFUNC_STEPS:
        _ufunc()


_UFUNC = []
_NUMBA_REGISTERED = []


def register_numba() -> None:
    """Register :func:`pow2`'s compiled form for numba scalars (once; numba is imported
    here, not at import of this module, so that the CLI's start-up does not pay for it)."""
    if _NUMBA_REGISTERED:
        return
    import math

    from numba import types
    from numba.extending import overload

    @overload(pow2, jit_options=dict(fastmath=False, error_model="numpy"))
    def _pow2_scalar(k):
        if isinstance(k, types.Float):
            return lambda k: math.ldexp(1.0, int(k)) if k == k else 1.0
        return None

    _NUMBA_REGISTERED.append(True)


def _ufunc():
    """:func:`tanh_arithmetic` as a float64 ufunc (numba, built on the first call)."""
    if not _UFUNC:
        register_numba()
        import numba
        built = numba.vectorize(["float64(float64)"], nopython=True, cache=True, fastmath=False)(tanh_arithmetic)
        # Eager compilation gives a numpy ufunc (numba's documentation); newer numba wraps it
        # in a DUFunc, whose Python-level call costs more than the ufunc inside.
        inner = getattr(built, "ufunc", None)
        _UFUNC.append(inner if isinstance(inner, np.ufunc) else built)
    return _UFUNC[0]
