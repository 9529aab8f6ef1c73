"""Exact delay margins from the characteristic equation.

Two exact methods:

* :func:`delay_margin` for one delay, ``dx = A0 x + A1 x(t - tau)``, by the
  Kronecker-sum eigenvalue method of Chen, Gu & Nett (1995). A root
  ``s = j omega`` with ``z = exp(-j omega tau)`` makes ``A0 + z A1`` and, by
  conjugation, ``A0 + conj(z) A1`` share the eigenvalues ``+-j omega``; so the
  Kronecker sum of the two is singular and, with ``conj(z) = 1/z``,

      det(z^2 (A1 (x) I) + z (A0 (+) A0) + (I (x) A1)) = 0,

  a quadratic eigenvalue problem of size n^2 whose unit-circle eigenvalues
  give every crossing frequency and delay. Each crossing is Newton-polished
  on the complex equation ``lambda(A0 + A1 e^{-j w tau}) = j w``.
* :func:`channel_delay_margin` for a delay acting on one scalar channel,
  ``dx = A0 x + sum_k A_k x(t - tau_k) + b f^T x(t - tau)``, with the other
  delays fixed (e.g. a plant delay ``tau`` under a controller with a fixed
  design delay ``tau_d``). Then ``det T(s) = det T0(s) (1 - G(s) e^{-s tau})``
  with ``G(s) = f^T T0(s)^{-1} b``, and the crossings are exactly the
  frequencies with ``|G(j omega)| = 1`` (found by a dense sweep and Brent's
  method), at delays ``tau = (arg G(j omega) + 2 pi k) / omega``.

For both, the direction of a crossing is the sign of ``Re ds/dtau`` from the
eigenvector sensitivity of the characteristic matrix, the number of unstable
roots at ``tau = 0`` comes from the eigenvalues (or the rightmost roots), and
the stability intervals follow by counting: each crossing at ``omega > 0``
moves a conjugate pair.

References
----------
J. Chen, G. Gu, C. N. Nett, "A new method for computing delay margins for
stability of linear delay systems", Systems & Control Letters 26, 107-117, 1995.
K. Gu, V. L. Kharitonov, J. Chen, *Stability of Time-Delay Systems*,
Birkhauser 2003 (the example with exact margin 6.17258, Sec. 2.4 and 3.x).
K. L. Cooke, P. van den Driessche, "On zeroes of some transcendental
equations", Funkcialaj Ekvacioj 29, 77-90, 1986 (crossing directions).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq

from ..errors import ParameterError
from .._validate import finite, finite_array
from ._common import delay_terms, json_float, matching_matrix, square_matrix
from .spectral import characteristic_matrix, rightmost_roots

__all__ = ["Crossing", "DelayMarginResult", "delay_margin", "channel_delay_margin",
           "crossing_direction"]

#: ``|z| - 1`` accepted for a unit-circle candidate before the Newton polish.
_CIRCLE_TOL = 1e-3


@dataclass(frozen=True)
class Crossing:
    """A pair of characteristic roots ``+-j omega`` on the imaginary axis at delay ``tau``.

    Attributes
    ----------
    omega : float
        Crossing frequency [rad/s] (> 0).
    tau : float
        Delay [s] at which the pair is on the axis.
    direction : {"destabilizing", "stabilizing", "tangent"}
        Sign of ``Re ds/dtau``: destabilizing moves the pair into the right half-plane.
    rate : float
        ``Re ds/dtau`` [1/s^2].
    """

    omega: float
    tau: float
    direction: str
    rate: float

    def as_dict(self) -> dict:
        return {"omega_rad_s": float(self.omega), "tau_s": float(self.tau), "direction": self.direction}


@dataclass(frozen=True)
class DelayMarginResult:
    """Exact delay margin and stability intervals of a delay system.

    Attributes
    ----------
    margin : float or None
        Supremum of the first stability interval ``[0, margin)`` [s]; ``inf``
        when delay-independent; None when unstable at ``tau = 0``.
    delay_independent : bool
        No crossing exists: stability at ``tau = 0`` holds for every delay.
    stable_at_zero : bool
        All roots at ``tau = 0`` in the open left half-plane.
    unstable_at_zero : int
        Number of roots in the closed right half-plane at ``tau = 0``.
    stable_intervals : tuple of (lo, hi or None)
        Delay intervals [s] of asymptotic stability (open at a crossing; hi
        None means unbounded), found up to ``tau_max``.
    crossings : tuple of Crossing
        Every crossing with ``tau <= tau_max``, sorted by delay.
    frequencies : tuple of float
        The distinct crossing frequencies [rad/s].
    tau_max : float
        End of the delay range examined [s].
    success, status, message
        ``status``: ``"ok"``, ``"delay_independent"``, ``"unstable_at_zero"``
        or ``"root_at_zero"`` (``det(A0 + A1) = 0``: s = 0 is a root for
        every delay, so no delay gives asymptotic stability).
    """

    margin: float | None
    delay_independent: bool
    stable_at_zero: bool
    unstable_at_zero: int
    stable_intervals: tuple
    crossings: tuple
    frequencies: tuple
    tau_max: float
    success: bool
    status: str
    message: str

    @property
    def margin_frequency(self) -> float | None:
        """Frequency [rad/s] of the crossing at ``margin`` (the one that ends ``[0, margin)``);
        the lowest crossing frequency when the margin is not finite or no crossing ends it,
        None without crossings."""
        if self.margin is not None and math.isfinite(self.margin) and self.margin > 0.0:
            for c in self.crossings:
                if c.tau == self.margin:
                    return float(c.omega)
        return float(self.frequencies[0]) if self.frequencies else None

    def as_dict(self) -> dict:
        """JSON-ready dict (the ``exact`` block of ``mrsuspension margin --json``)."""
        return {
            "margin_s": json_float(self.margin),
            "delay_independent": bool(self.delay_independent),
            "stable_intervals_s": [[float(lo), json_float(hi)] for lo, hi in self.stable_intervals],
            "crossings": [c.as_dict() for c in self.crossings],
            "status": self.status,
        }


def crossing_direction(A0: np.ndarray, delayed: Sequence, omega: float, index: int) -> float:
    """``Re ds/dtau_index`` at the root ``s = j omega`` [1/s^2].

    From ``T(s, tau) v = 0``: ``ds/dtau = -(w^H dT/dtau v) / (w^H dT/ds v)``
    with ``v``, ``w`` the right and left null vectors of ``T(j omega)``.
    """
    return _ds_dtau(A0, delayed, omega, index).real


def _ds_dtau(A0: np.ndarray, delayed: Sequence, omega: float, index: int) -> complex:
    """``ds/dtau_index`` at the root ``s = j omega`` (complex; see :func:`crossing_direction`)."""
    s = 1j * omega
    T = characteristic_matrix(A0, delayed, s)
    U, sv, Vh = np.linalg.svd(T)
    v = Vh[-1].conj()
    w = U[:, -1]
    n = A0.shape[0]
    dTds = np.eye(n, dtype=complex)
    for Ak, tk in delayed:
        dTds = dTds + tk * Ak * np.exp(-s * tk)
    Ai, ti = delayed[index]
    dTdt = s * Ai * np.exp(-s * ti)
    num = w.conj() @ dTdt @ v
    den = w.conj() @ dTds @ v
    return complex(-num / den)


#: ``|Re ds/dtau| / |ds/dtau|`` below which a crossing counts as tangent. Relative to the
#: modulus, so scale-free: slowing a system down by ``c`` (``A -> A / c``) scales
#: ``ds/dtau`` by ``1 / c^2`` and must not turn its crossings tangent.
_TANGENT_TOL = 1e-9


def _direction_name(dsdt: complex) -> str:
    if abs(dsdt.real) <= _TANGENT_TOL * abs(dsdt):
        return "tangent"
    return "destabilizing" if dsdt.real > 0 else "stabilizing"


def _intervals(nu0: int, crossings: list[Crossing], tau_max: float) -> tuple[list, int]:
    """Stability intervals from the unstable count at 0 and the signed crossings."""
    out = []
    nu = nu0
    start = 0.0 if nu0 == 0 else None
    for c in crossings:
        step = 2 if c.direction == "destabilizing" else (-2 if c.direction == "stabilizing" else 0)
        if nu == 0 and start is not None and step > 0:
            out.append((start, c.tau))
            start = None
        nu = max(nu + step, 0)
        if nu == 0 and start is None and step < 0:
            start = c.tau
    if start is not None:
        out.append((start, None))
    return out, nu


def _polish_crossing(A0, A1, omega: float, tau: float, lam_index_hint: complex,
                     maxiter: int = 12) -> tuple[float, float, bool]:
    """Newton on F(omega, tau) = lambda(A0 + A1 e^{-j omega tau}) - j omega = 0."""
    w_, t_ = float(omega), float(tau)
    f0 = None
    for _ in range(maxiter):
        z = np.exp(-1j * w_ * t_)
        ev, vl, vr = sla.eig(A0 + z * A1, left=True, right=True)
        k = int(np.argmin(np.abs(ev - 1j * w_)))
        lam, v, wl = ev[k], vr[:, k], vl[:, k]
        F = lam - 1j * w_
        f0 = abs(F) if f0 is None else f0
        if abs(F) > 10.0 * f0 + 1e-300:
            break  # diverging: not a crossing (a spurious unit-circle candidate)
        dl_dz = (wl.conj() @ A1 @ v) / (wl.conj() @ v)
        Fw = dl_dz * (-1j * t_ * z) - 1j
        Ft = dl_dz * (-1j * w_ * z)
        J = np.array([[Fw.real, Ft.real], [Fw.imag, Ft.imag]])
        try:
            dw, dt = np.linalg.solve(J, [-F.real, -F.imag])
        except np.linalg.LinAlgError:
            break
        w_ += dw
        t_ += dt
        # quadratic convergence: a step at 1e-11 relative means the next is at rounding level
        if abs(dw) <= 1e-11 * max(1.0, abs(w_)) and abs(dt) <= 1e-11 * max(1.0, abs(t_)):
            break
    z = np.exp(-1j * w_ * t_)
    res = np.min(np.abs(np.linalg.eigvals(A0 + z * A1) - 1j * w_))
    ok = bool(res <= 1e-8 * (1.0 + abs(w_) + np.linalg.norm(A0, 1) + np.linalg.norm(A1, 1)))
    return w_, t_, ok


def _same_branch(w1: float, phase1: float, w2: float, phase2: float, w_tol: float,
                 phase_tol: float) -> bool:
    """Same frequency (relative ``w_tol``) and the same phase ``w tau`` mod 2 pi (``phase_tol``)."""
    d = abs(phase1 - phase2) % (2.0 * np.pi)
    return abs(w1 - w2) <= w_tol * max(1.0, w1) and min(d, 2.0 * np.pi - d) <= phase_tol


def _branches_cgn(A0: np.ndarray, A1: np.ndarray) -> list[tuple[float, float]]:
    """Crossing branches (omega > 0, smallest tau >= 0) by Chen-Gu-Nett."""
    n = A0.shape[0]
    I = np.eye(n)
    In2 = np.eye(n * n)
    Q2 = np.kron(A1, I)
    Q1 = np.kron(A0, I) + np.kron(I, A0)
    Q0 = np.kron(I, A1)
    Z = np.zeros((n * n, n * n))
    LA = np.block([[Z, In2], [-Q0, -Q1]])
    LB = np.block([[In2, Z], [Z, Q2]])
    zs = sla.eigvals(LA, LB)
    zs = zs[np.isfinite(zs)]
    zs = zs[np.abs(np.abs(zs) - 1.0) < _CIRCLE_TOL]
    scale = 1.0 + np.linalg.norm(A0, 1) + np.linalg.norm(A1, 1)
    found: list[tuple[float, float]] = []
    for z in zs:
        z = z / abs(z)
        for lam in np.linalg.eigvals(A0 + z * A1):
            w = lam.imag
            if w <= 1e-9 * scale or abs(lam.real) > 1e-3 * scale:
                continue
            tau0 = (-np.angle(z)) % (2.0 * np.pi) / w
            # a branch is a frequency *and* a phase w tau (mod 2 pi): two blocks can cross
            # at the same frequency at different delays (diag(-1, 1) x + diag(-2, -2) x(t - tau):
            # w = sqrt(3) at tau = 1.209 and 0.605), and keeping the first found of them gave
            # the later crossing as the margin
            if any(_same_branch(w, w * tau0, wf, wf * tf, 1e-6, 1e-3) for wf, tf in found):
                continue  # the same branch from another candidate z (e.g. a near-double one)
            w2, t2, ok = _polish_crossing(A0, A1, w, tau0, lam)
            if not ok or w2 <= 0:
                continue
            t2 = t2 % (2.0 * np.pi / w2)
            if any(_same_branch(w2, w2 * t2, wf, wf * tf, 1e-7, 1e-6) for wf, tf in found):
                continue
            found.append((w2, t2))
    return sorted(found)


def _unstable_words(nu0: int, n_axis: int) -> str:
    """How many roots at zero delay are unstable, and how many of them sit on the axis."""
    if n_axis == 0:
        return f"{nu0} roots in the right half-plane"
    where = "all on" if n_axis == nu0 else f"{n_axis} of them on"
    return f"{nu0} roots in the closed right half-plane, {where} the imaginary axis: marginally stable at best"


def _assemble(branches, direction_of, nu0: int, stable0: bool, tau_max,
              root_at_zero: bool, max_crossings: int = 2000, n_axis: int = 0) -> DelayMarginResult:
    """Enumerate crossings of every branch, count, and build the result (``n_axis``: how
    many of the ``nu0`` unstable roots at zero delay are on the imaginary axis)."""
    if root_at_zero:
        return DelayMarginResult(None, False, False, nu0, (), (), (), 0.0, True, "root_at_zero",
                                 "s = 0 is a characteristic root for every delay "
                                 "(det(A0 + sum A_k) = 0): never asymptotically stable")
    freqs = []
    for w, _ in sorted(branches):     # distinct: two branches may share a frequency
        if not freqs or abs(w - freqs[-1]) > 1e-9 * max(1.0, w):
            freqs.append(float(w))
    freqs = tuple(freqs)
    if not branches:
        if stable0:
            return DelayMarginResult(math.inf, True, True, 0, ((0.0, None),), (), (), math.inf,
                                     True, "delay_independent",
                                     "no root crosses the imaginary axis: stable for every delay")
        return DelayMarginResult(None, False, False, nu0, (), (), (), math.inf, True,
                                 "unstable_at_zero",
                                 f"unstable at zero delay ({_unstable_words(nu0, n_axis)}) "
                                 "and no crossing exists: unstable for every delay")
    rates = [direction_of(w, t) for w, t in branches]
    auto = tau_max is None
    if auto:
        tau_max = max(t for _, t in branches) + 4.0 * max(2 * np.pi / w for w, _ in branches)
    for _ in range(12):
        crossings = []
        for (w, t0), rate in zip(branches, rates):
            period = 2.0 * np.pi / w
            k_max = int(min(max_crossings, math.floor((tau_max - t0) / period) + 1))
            for k in range(max(k_max, 0)):
                tk = t0 + k * period
                # the direction is the same on every crossing of a branch (Cooke & van den
                # Driessche 1986); it is recomputed only for the first one
                crossings.append(Crossing(float(w), float(tk), _direction_name(rate),
                                          float(rate.real)))
        crossings.sort(key=lambda c: c.tau)
        intervals, nu_end = _intervals(nu0, crossings, tau_max)
        if not auto or nu_end > 0 or len(crossings) >= max_crossings:
            break
        tau_max *= 2.0
    margin = None
    if stable0:
        margin = intervals[0][1] if intervals and intervals[0][0] == 0.0 else 0.0
        margin = math.inf if margin is None else margin
    status = "ok" if stable0 else "unstable_at_zero"
    msg = (f"stable for tau in [0, {margin:.6g}) s" if stable0 else
           f"unstable at zero delay ({_unstable_words(nu0, n_axis)})")
    return DelayMarginResult(margin, False, stable0, nu0, tuple(intervals), tuple(crossings),
                             freqs, float(tau_max), True, status, msg)


#: Most states :func:`delay_margin` takes: its quadratic eigenvalue problem has 2 n^2 rows, so
#: the work grows as n^6 (30 states took 22 s, 300 would need 60 GiB for one matrix).
MAX_ORDER = 30


def delay_margin(A0, A1, *, tau_max: float | None = None) -> DelayMarginResult:
    """Exact delay margin of ``dx/dt = A0 x(t) + A1 x(t - tau)`` (Chen, Gu & Nett 1995).

    Parameters
    ----------
    A0, A1 : array (n, n)
        Undelayed and delayed matrices [1/s].
    tau_max : float, optional
        End of the delay range for listing crossings and intervals [s].
        Default: several periods of the slowest crossing branch, extended
        until the system is unstable at the end of the range.

    Returns
    -------
    DelayMarginResult
        ``margin`` is the exact first destabilising delay [s]; every crossing
        (omega, tau) with its direction and the stability intervals.

    Raises
    ------
    ValueError, TypeError
        Non-square, mismatched or non-finite matrices, or a negative ``tau_max``.

    Examples
    --------
    >>> delay_margin([[0.0]], [[-1.0]]).margin   # dx = -x(t - tau): pi/2
    1.5707963267948966
    """
    A0 = square_matrix("A0", A0)
    A1 = matching_matrix("A1", A1, A0.shape[0])
    if A0.shape[0] > MAX_ORDER:
        raise ParameterError(f"`A0` has {A0.shape[0]} states, more than {MAX_ORDER}: the Chen-Gu-Nett pencil "
                             f"has 2 n^2 = {2 * A0.shape[0] ** 2} rows (minutes to hours of work and gigabytes "
                             "of memory); reduce the model, e.g. to its dominant modes")
    if tau_max is not None:
        tau_max = finite("tau_max", tau_max, "s")
        if tau_max <= 0:
            raise ParameterError(f"`tau_max` must be positive (got {tau_max:g} s)")
    c = _slow_scale(A0, A1)
    if c is not None:
        return _rescaled(_delay_margin(A0 / c, A1 / c, None if tau_max is None else tau_max * c), c)
    return _delay_margin(A0, A1, tau_max)


def _slow_scale(*mats) -> float | None:
    """``c = sum ||M||_1`` when it is below 1, else None.

    The tolerances of the crossing search are relative to ``1 + c``, i.e. absolute for a
    slow system: ``dx = 1e-9 (A0 x + A1 x(t - tau))`` lost its crossings (at 1e-9 rad/s)
    and was reported stable for every delay. Such a system is solved in the time unit
    ``1 / c`` (``A -> A / c``, ``tau -> c tau``) and the result scaled back (:func:`_rescaled`);
    a system with ``c >= 1`` is solved as given.
    """
    c = float(sum(np.linalg.norm(M, 1) for M in mats))
    return c if 0.0 < c < 1.0 else None


def _rescaled(r: DelayMarginResult, c: float) -> DelayMarginResult:
    """``r`` of the system ``A / c`` as the result of ``A``: delays / c, frequencies * c."""
    from dataclasses import replace

    margin = None if r.margin is None else r.margin / c
    msg = f"stable for tau in [0, {margin:.6g}) s" if r.status == "ok" and r.stable_at_zero else r.message
    return replace(r, margin=margin,
                   stable_intervals=tuple((lo / c, None if hi is None else hi / c)
                                          for lo, hi in r.stable_intervals),
                   crossings=tuple(Crossing(x.omega * c, x.tau / c, x.direction, x.rate * c * c)
                                   for x in r.crossings),
                   frequencies=tuple(w * c for w in r.frequencies),
                   tau_max=r.tau_max / c, message=msg)


def _delay_margin(A0: np.ndarray, A1: np.ndarray, tau_max: float | None) -> DelayMarginResult:
    """:func:`delay_margin` on validated matrices."""
    ev0 = np.linalg.eigvals(A0 + A1)
    scale = 1.0 + np.linalg.norm(A0, 1) + np.linalg.norm(A1, 1)
    sv = np.linalg.svd(A0 + A1, compute_uv=False)
    root_at_zero = bool(sv[-1] <= 1e-13 * max(sv[0], 1e-300))
    nu0 = int(np.sum(ev0.real >= -1e-12 * scale))
    n_axis = int(np.sum(np.abs(ev0.real) < 1e-12 * scale))
    stable0 = nu0 == 0
    branches = [] if root_at_zero else _branches_cgn(A0, A1)

    def direction_of(w, t):
        return _ds_dtau(A0, [(A1, t)], w, 0)

    return _assemble(branches, direction_of, nu0, stable0, tau_max, root_at_zero, n_axis=n_axis)


def _gain_crossings(G, w_lo: float, w_hi: float, n_grid: int = 4000) -> list[float]:
    """Frequencies in (w_lo, w_hi) where |G(j w)| = 1 (dense log sweep, Brent polish)."""
    ws = np.geomspace(w_lo, w_hi, n_grid)
    g = np.log(np.abs(G(ws)))
    out = []
    for i in np.nonzero(np.sign(g[:-1]) * np.sign(g[1:]) < 0)[0]:
        f = lambda w: float(np.log(np.abs(G(np.array([w])))[0]))
        out.append(brentq(f, ws[i], ws[i + 1], xtol=1e-14, rtol=1e-15))
    return out


def channel_delay_margin(A0, fixed: Sequence, b, f, *, tau_max: float | None = None,
                         n_nodes: int | None = None) -> DelayMarginResult:
    """Exact margin in a delay ``tau`` that acts on one scalar channel.

    System: ``dx = A0 x + sum_k A_k x(t - tau_k) + b f^T x(t - tau)``, with the
    ``(A_k, tau_k)`` of ``fixed`` held constant (a controller's own design
    delay) and ``tau`` (the plant's delay) varied.

    Parameters
    ----------
    A0 : array (n, n)
    fixed : sequence of (A_k, tau_k)
        The delays that stay fixed [s].
    b, f : array (n,)
        ``b f^T`` is the rank-one term delayed by ``tau`` (plant input
        column and control-law row).
    tau_max : float, optional
        As in :func:`delay_margin`.
    n_nodes : int, optional
        Collocation nodes for counting the unstable roots at ``tau = 0``
        when ``fixed`` holds non-zero delays (default: ``spectral.default_nodes``).

    Returns
    -------
    DelayMarginResult

    Notes
    -----
    ``det T(s) = det T0(s) (1 - G(s) e^{-s tau})``, ``G = f^T T0^{-1} b``, with
    ``T0`` the characteristic matrix without the ``tau`` term. Roots of
    ``det T0`` do not move with ``tau``; crossings are where
    ``G(j w) e^{-j w tau} = 1``.
    """
    A0, fixed = delay_terms(A0, list(fixed))
    n = A0.shape[0]
    b = finite_array("b", b).reshape(-1)
    f = finite_array("f", f).reshape(-1)
    if b.shape != (n,) or f.shape != (n,):
        raise ParameterError(f"`b` and `f` must have {n} entries, the size of `A0` "
                         f"(got {b.size} and {f.size})")
    if tau_max is not None:
        tau_max = finite("tau_max", tau_max, "s")
        if tau_max <= 0:
            raise ParameterError(f"`tau_max` must be positive (got {tau_max:g} s)")
    c = _slow_scale(A0, np.outer(b, f), *(Ak for Ak, _ in fixed))
    if c is not None:
        return _rescaled(_channel_delay_margin(A0 / c, [(Ak / c, tk * c) for Ak, tk in fixed], b / c, f,
                                               None if tau_max is None else tau_max * c, n_nodes), c)
    return _channel_delay_margin(A0, fixed, b, f, tau_max, n_nodes)


def _channel_delay_margin(A0, fixed, b, f, tau_max, n_nodes) -> DelayMarginResult:
    """:func:`channel_delay_margin` on validated arguments."""
    n = A0.shape[0]
    bf = np.outer(b, f)
    at0 = rightmost_roots(A0, fixed + [(bf, 0.0)], n_nodes=n_nodes, count=2 * n + 4)
    scale = 1.0 + np.linalg.norm(A0, 1) + sum(np.linalg.norm(Ak, 1) for Ak, _ in fixed) + \
        np.linalg.norm(bf, 1)
    full_static = A0 + bf + sum((Ak for Ak, _ in fixed), np.zeros_like(A0))
    sv = np.linalg.svd(full_static, compute_uv=False)
    root_at_zero = bool(sv[-1] <= 1e-13 * sv[0])
    nu0 = int(np.sum(at0.roots.real >= -1e-10 * scale))
    n_axis = int(np.sum(np.abs(at0.roots.real) < 1e-10 * scale))
    stable0 = nu0 == 0

    def G(ws):
        s = 1j * np.asarray(ws)[:, None, None]
        T0 = s * np.eye(n) - A0
        for Ak, tk in fixed:
            T0 = T0 - Ak * np.exp(-s * tk)
        x = np.linalg.solve(T0, np.broadcast_to(b.astype(complex), (len(ws), n))[..., None])
        return np.einsum("j,ij->i", f, x[..., 0])

    w_hi = 100.0 * scale
    ws = _gain_crossings(G, 1e-9 * w_hi, w_hi) if not root_at_zero else []
    branches = []
    for w in ws:
        t0 = (np.angle(G(np.array([w]))[0])) % (2 * np.pi) / w
        branches.append((w, t0))
    delayed_all = list(fixed)

    def direction_of(w, t):
        return _ds_dtau(A0, delayed_all + [(bf, t)], w, len(delayed_all))

    return _assemble(branches, direction_of, nu0, stable0, tau_max, root_at_zero, n_axis=n_axis)
