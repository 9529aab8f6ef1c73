"""Counter-based standard normal draws: draw ``j`` of a stream is a pure
function of (seed, stream key, j).

A road sample then does not depend on how a run is cut into chunks, on the
number of threads, or on which other scenarios share the batch, and the
compiled kernel can draw it where it needs it instead of receiving it from
Python. The same functions run on numpy arrays of counters (the road
streams of :mod:`mrsuspension.roads`, the numpy engine) and on scalars inside
the compiled kernel, so both engines see the same numbers bit for bit.

* Bits: the SplitMix64 output function (Steele, Lea & Flood, "Fast
  splittable pseudorandom number generators", OOPSLA 2014) applied to
  ``base + (j + 1) * gamma``; ``base`` mixes the seed and the stream key.
* Normals: the ziggurat method of Marsaglia & Tsang ("The ziggurat method
  for generating random variables", J. Stat. Softw. 5(8), 2000) with 256
  layers, as numpy's legacy generator uses. One 64-bit word gives the layer
  (8 bits), the sign (1 bit) and a 53-bit uniform; about 98.8 % of draws are
  accepted at once (a multiply and a compare). The rare rest (wedges and
  the tail beyond r = 3.654) draws further words from a second counter
  stream keyed by (j, attempt), so it stays a function of j.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["stream_base", "standard_normal", "normal_fast", "normal_slow", "ZIGGURAT_R", "ou_increment",
           "ou_plant_step", "ou_segment"]

_GAMMA = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_RETRY = np.uint64(0xD1B54A32D192ED03)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S8 = np.uint64(8)
_S11 = np.uint64(11)
_ONE = np.uint64(1)
_LAYER = np.uint64(255)
_TO_UNIT = 2.0 ** -53

#: Start of the ziggurat's tail (256 layers, Marsaglia & Tsang 2000).
ZIGGURAT_R = 3.6541528853610088
_V = 4.92867323399e-3  # area of every layer


def _tables():
    """x_i of the layer edges (x_0 the base strip's virtual width, x_1 = r,
    x_256 = 0), the acceptance ratios x_{i+1}/x_i and f(x_i) = exp(-x_i^2/2)."""
    x = np.empty(257)
    f_r = math.exp(-0.5 * ZIGGURAT_R ** 2)
    x[0] = _V / f_r
    x[1] = ZIGGURAT_R
    for i in range(1, 255):
        x[i + 1] = math.sqrt(-2.0 * math.log(_V / x[i] + math.exp(-0.5 * x[i] ** 2)))
    x[256] = 0.0
    ratio = x[1:] / x[:-1]
    return x, ratio, np.exp(-0.5 * x * x)


_ZX, _ZK, _ZF = _tables()


def _mix64(z):
    """SplitMix64's output function (a bijection of uint64)."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


def stream_base(seed: int, key: int) -> np.uint64:
    """The 64-bit base of stream ``key`` of ``seed`` (both non-negative integers)."""
    with np.errstate(over="ignore"):
        s = _mix64(np.uint64(seed % (1 << 64)))
        return _mix64(s ^ _mix64(np.uint64(key % (1 << 64)) * _GAMMA + _RETRY))


def _bits(base, j):
    return _mix64(base + (j + _ONE) * _GAMMA)


def normal_fast(base, j):
    """Ziggurat fast path of draw ``j``: (value, accepted).

    Elementwise on uint64 scalars or arrays ``j``. Where ``accepted`` is
    False, :func:`normal_slow` gives the draw.
    """
    r = _bits(base, j)
    i = r & _LAYER
    u = (r >> _S11) * _TO_UNIT
    sign = ((r >> _S8) & _ONE) * 2.0 - 1.0
    return sign * (u * _ZX[i]), u < _ZK[i]


def normal_slow(base, j) -> float:
    """Draw ``j`` when its fast path was rejected (scalar): wedge test, tail,
    and retries from the (j, attempt) stream."""
    r = _bits(base, j)
    attempt = np.uint64(0)
    rbase = _mix64(base ^ _RETRY) + j * _GAMMA
    while True:
        i = r & _LAYER
        u = (r >> _S11) * _TO_UNIT
        sign = ((r >> _S8) & _ONE) * 2.0 - 1.0
        x = u * _ZX[i]
        if u < _ZK[i]:
            return sign * x
        if i == 0:
            # Tail beyond r (Marsaglia 1964): x = -ln(u1)/r until 2 y > x^2, y = -ln(u2).
            while True:
                attempt = attempt + _ONE
                u1 = ((_mix64(rbase + attempt * _M2) >> _S11) + _ONE) * _TO_UNIT
                attempt = attempt + _ONE
                u2 = ((_mix64(rbase + attempt * _M2) >> _S11) + _ONE) * _TO_UNIT
                xt = -math.log(u1) / ZIGGURAT_R
                if -2.0 * math.log(u2) > xt * xt:
                    return sign * (ZIGGURAT_R + xt)
        attempt = attempt + _ONE
        u2 = (_mix64(rbase + attempt * _M2) >> _S11) * _TO_UNIT
        if _ZF[i + 1] + u2 * (_ZF[i] - _ZF[i + 1]) < math.exp(-0.5 * x * x):
            return sign * x
        attempt = attempt + _ONE
        r = _mix64(rbase + attempt * _M2)


#: Rounds of normal_slow's loop that standard_normals runs on arrays.
_VECTOR_ROUNDS = 3


def standard_normal(base, j):
    """Draw ``j`` (uint64 scalar) of the stream ``base``: N(0, 1)."""
    x, ok = normal_fast(base, j)
    if ok:
        return x
    return normal_slow(base, j)


def ou_increment(sigma, base, j):
    """``sigma e_j``: draw ``j`` (uint64) of the stream ``base``, scaled, the
    increment of a filtered-noise road's step ``j`` (scalar; the road streams
    of :mod:`mrsuspension.roads` scale the vectorised draws the same way)."""
    return sigma * standard_normal(base, j)


def ou_plant_step(z, phi, inc0, inc1):
    """The recurrence ``z_{j+1} = phi z_j + sigma e_j`` of a filtered-noise road
    over one plant step (two road steps of half a plant step): from the height
    ``z`` at t to the heights at t + h/2 and t + h, with the increments
    ``inc0``, ``inc1`` of :func:`ou_increment` (road steps j = 2k, 2k + 1).

    The one recurrence of the compiled kernels (the quarter car's on lanes, the
    vehicle's per track); ``scipy.signal.lfilter`` evaluates the same
    ``phi * z + inc`` in the road streams, so every path gives the same bits.
    """
    zm = phi * z + inc0
    return zm, phi * zm + inc1


def ou_segment(phi, sigma, base, j0, z0, out):
    """Road steps ``j0 .. j0 + n - 1`` of a filtered-noise road (``n = out.shape[0]``):
    ``out[i] = z_{j0 + i}`` from ``z_{j0} = z0`` by ``z_{j+1} = phi z_j + sigma e_j``
    (:func:`ou_increment`, draw ``j`` uint64); returns ``z_{j0 + n}``.

    A scalar loop for compiled code (:func:`mrsuspension.engine.jit.compiled`): the
    operations the kernels perform (:func:`ou_plant_step`) and the road streams
    perform with :func:`standard_normals` and ``lfilter``, so the same bits.
    """
    z = z0
    j = j0
    for i in range(out.shape[0]):
        out[i] = z
        z = phi * z + ou_increment(sigma, base, j)
        j = j + _ONE
    return z


def standard_normals(base: np.uint64, j0: int, n: int) -> np.ndarray:
    """Draws ``j0 .. j0 + n - 1`` of the stream ``base`` (numpy).

    The fast path and, for the draws it rejects, the first rounds of
    :func:`normal_slow`'s loop (wedge test, retry) are vectorised with the same
    integer and floating-point operations (the exponential by ``math.exp``, as
    the scalar path); the few draws still undecided after them, or in the tail
    layer, go through :func:`normal_slow`, which decides them from the start.
    So every draw is the scalar path's.
    """
    j = np.arange(j0, j0 + n, dtype=np.uint64)
    with np.errstate(over="ignore"):
        x, ok = normal_fast(base, j)
        k = np.flatnonzero(~ok)
        if k.size:
            jk = j[k]
            r = _bits(base, jk)
            attempt = np.zeros(k.size, dtype=np.uint64)
            rbase = _mix64(base ^ _RETRY) + jk * _GAMMA
            for _ in range(_VECTOR_ROUNDS):
                i = r & _LAYER
                u = (r >> _S11) * _TO_UNIT
                sign = ((r >> _S8) & _ONE) * 2.0 - 1.0
                xk = u * _ZX[i]
                inner = u < _ZK[i]
                x[k[inner]] = (sign * xk)[inner]
                live = ~inner & (i != 0)          # the tail layer: normal_slow below
                attempt = attempt + _ONE
                u2 = (_mix64(rbase + attempt * _M2) >> _S11) * _TO_UNIT
                wedge = _ZF[i + _ONE] + u2 * (_ZF[i] - _ZF[i + _ONE])
                density = np.array([math.exp(v) for v in (-0.5 * xk[live] * xk[live]).tolist()])
                hit = np.zeros(k.size, dtype=bool)
                hit[live] = wedge[live] < density
                x[k[hit]] = (sign * xk)[hit]
                again = live & ~hit
                attempt = attempt + _ONE
                r = _mix64(rbase + attempt * _M2)
                tail = ~inner & (i == 0)
                for m in k[tail]:
                    x[m] = normal_slow(base, j[m])
                k, r, attempt, rbase = k[again], r[again], attempt[again], rbase[again]
                if not k.size:
                    break
            for m in k:
                x[m] = normal_slow(base, j[m])
    return x
