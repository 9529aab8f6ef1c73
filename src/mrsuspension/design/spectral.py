"""Rightmost characteristic roots of a linear system with several discrete delays.

``dx/dt = A0 x(t) + sum_k A_k x(t - tau_k)`` has the characteristic matrix
``T(s) = s I - A0 - sum_k A_k exp(-s tau_k)``. Its rightmost roots are found
by Chebyshev pseudospectral collocation of the infinitesimal generator of the
solution semigroup (Breda, Maset & Vermiglio 2005) and then polished by
Newton's method on ``det T(s)`` (the step ``1 / tr(T^{-1} T')``), so that the
returned roots are exact to rounding, not only to the collocation order.

This serves systems where a plant delay ``tau`` and a controller's design
delay ``tau_d`` differ (:mod:`mrsuspension.design.loops`).

References
----------
D. Breda, S. Maset, R. Vermiglio, "Pseudospectral differencing methods for
characteristic roots of delay differential equations", SIAM J. Sci. Comput.
27(2), 482-495, 2005.
L. N. Trefethen, *Spectral Methods in MATLAB*, SIAM 2000 (``cheb``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ..errors import ParameterError
from .._validate import finite, nonnegative
from ._common import delay_terms

__all__ = ["RightmostRoots", "rightmost_roots", "characteristic_matrix", "SpectralMarginResult",
           "spectral_delay_margin", "default_nodes"]


@dataclass(frozen=True)
class RightmostRoots:
    """Rightmost characteristic roots of ``dx = A0 x + sum A_k x(t - tau_k)``.

    Attributes
    ----------
    roots : ndarray of complex, (m,)
        Roots sorted by decreasing real part [1/s]; Newton-polished where
        ``refined`` is True.
    refined : ndarray of bool, (m,)
        Whether the Newton polish converged for each root.
    abscissa : float
        ``max Re(roots)`` [1/s]: negative means asymptotically stable.
    n_nodes : int
        Chebyshev collocation nodes (M + 1).
    success, status, message
        ``status`` is ``"ok"`` or ``"unrefined"`` (the rightmost root did not
        polish; its value has collocation accuracy only).
    """

    roots: np.ndarray
    refined: np.ndarray
    abscissa: float
    n_nodes: int
    success: bool
    status: str
    message: str

    @property
    def rightmost(self) -> complex:
        """The rightmost root (largest real part, then non-negative imaginary part)."""
        return complex(self.roots[0])

    def unstable_count(self, tol: float = 1e-9) -> int:
        """Number of roots with real part above ``tol`` (with multiplicity)."""
        return int(np.sum(self.roots.real > tol))


def _cheb(M: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev points t_j = cos(j pi / M) and differentiation matrix (Trefethen, cheb.m)."""
    if M == 0:
        return np.array([1.0]), np.zeros((1, 1))
    t = np.cos(np.pi * np.arange(M + 1) / M)
    c = np.ones(M + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** np.arange(M + 1)
    X = np.tile(t, (M + 1, 1)).T
    dX = X - X.T
    D = np.outer(c, 1.0 / c) / (dX + np.eye(M + 1))
    D -= np.diag(D.sum(axis=1))
    return t, D


def _lagrange_row(nodes: np.ndarray, x: float) -> np.ndarray:
    """Values at ``x`` of the Lagrange basis on Chebyshev points (barycentric form)."""
    M = nodes.size - 1
    w = (-1.0) ** np.arange(M + 1)
    w[0] *= 0.5
    w[-1] *= 0.5
    d = x - nodes
    hit = np.abs(d) < 1e-14 * max(1.0, float(np.max(np.abs(nodes))))
    if np.any(hit):
        row = np.zeros(M + 1)
        row[np.argmax(hit)] = 1.0
        return row
    q = w / d
    return q / q.sum()


def characteristic_matrix(A0: np.ndarray, delayed, s: complex) -> np.ndarray:
    """``T(s) = s I - A0 - sum_k A_k exp(-s tau_k)`` (complex ``(n, n)``)."""
    n = A0.shape[0]
    T = s * np.eye(n, dtype=complex) - A0
    for Ak, tk in delayed:
        T = T - Ak * np.exp(-s * tk)
    return T


def _newton(A0, delayed, s0: complex, maxiter: int = 30) -> tuple[complex, bool]:
    """Polish a root of det T(s) by Newton: s <- s - 1 / tr(T(s)^{-1} T'(s))."""
    n = A0.shape[0]
    s = complex(s0)
    scale = 1.0 + abs(s0)
    for _ in range(maxiter):
        T = characteristic_matrix(A0, delayed, s)
        dT = np.eye(n, dtype=complex)
        for Ak, tk in delayed:
            dT = dT + tk * Ak * np.exp(-s * tk)
        try:
            tr = np.trace(np.linalg.solve(T, dT))
        except np.linalg.LinAlgError:
            return s, True  # T exactly singular: s is a root
        if tr == 0 or not np.isfinite(tr):
            return s, bool(np.isfinite(tr))
        step = 1.0 / tr
        s = s - step
        if abs(s - s0) > 0.1 * scale + 1.0:
            return complex(s0), False  # wandered to another root: keep the collocation value
        if abs(step) <= 1e-14 * (1.0 + abs(s)):
            return s, True
    return s, abs(step) <= 1e-9 * (1.0 + abs(s))


def _split(A0: np.ndarray, delayed) -> tuple[np.ndarray, list]:
    """Merge zero delays into A0; return (A0 + sum of zero-delay terms, non-zero terms)."""
    A0e = A0.copy()
    active = []
    for Ak, tk in delayed:
        if tk == 0.0:
            A0e = A0e + Ak
        else:
            active.append((Ak, tk))
    return A0e, active


def default_nodes(n: int) -> int:
    """Collocation nodes used when ``n_nodes`` is None: ``max(12, min(40, 64 // n))``.

    Small matrices keep LAPACK single-threaded (fast on a busy machine); the
    Newton polish restores full accuracy of the rightmost roots.
    """
    return max(12, min(40, 64 // max(n, 1)))


def rightmost_roots(A0, delayed: Sequence = (), *, n_nodes: int | None = None, count: int = 8,
                    refine: bool = True) -> RightmostRoots:
    """Rightmost characteristic roots by pseudospectral collocation (Breda et al. 2005).

    Parameters
    ----------
    A0 : array (n, n)
        Undelayed matrix [1/s].
    delayed : sequence of (A_k, tau_k)
        Delayed matrices [1/s] and delays [s] (``tau_k >= 0``; zero delays
        are added to ``A0``).
    n_nodes : int, optional
        Chebyshev nodes M + 1 on ``[-max tau_k, 0]``; default
        :func:`default_nodes`. Raise it when ``|s| max tau_k`` of the roots
        of interest is large (many oscillations over the delay).
    count : int
        Number of rightmost roots returned (conjugates counted separately).
    refine : bool
        Newton-polish each returned root on ``det T(s)``.

    Returns
    -------
    RightmostRoots
    """
    A0, delayed = delay_terms(A0, list(delayed))
    if n_nodes is None:
        n_nodes = default_nodes(A0.shape[0])
    if not isinstance(n_nodes, (int, np.integer)) or n_nodes < 2:
        raise ParameterError(f"`n_nodes` must be an integer >= 2 (got {n_nodes!r})")
    if not isinstance(count, (int, np.integer)) or count < 1:
        raise ParameterError(f"`count` must be a positive integer (got {count!r})")
    n = A0.shape[0]
    A0e, active = _split(A0, delayed)
    tau_max = max((tk for _, tk in active), default=0.0)
    if tau_max == 0.0:
        ev = np.linalg.eigvals(A0e).astype(complex)
        M = 0
    else:
        M = int(n_nodes) - 1
        t, D = _cheb(M)
        theta = 0.5 * tau_max * (t - 1.0)          # theta_0 = 0, theta_M = -tau_max
        G = np.zeros(((M + 1) * n, (M + 1) * n))
        G[n:, :] = np.kron((2.0 / tau_max) * D[1:, :], np.eye(n))
        G[:n, :n] += A0e
        for Ak, tk in active:
            G[:n, :] += np.kron(_lagrange_row(theta, -tk)[None, :], Ak)
        ev = np.linalg.eigvals(G).astype(complex)     # all-real eigenvalues come back as a real array
    order = np.lexsort((-ev.imag, -np.round(ev.real, 12)))
    ev = ev[order][:count]
    refined = np.zeros(ev.size, dtype=bool)
    if refine and active:
        for i, s0 in enumerate(ev):
            ev[i], refined[i] = _newton(A0e, active, s0)
        order = np.lexsort((-ev.imag, -np.round(ev.real, 12)))
        ev, refined = ev[order], refined[order]
    elif not active:
        refined[:] = True
    ok = bool(refined[0]) if ev.size else False
    return RightmostRoots(roots=ev, refined=refined, abscissa=float(ev.real.max()),
                          n_nodes=M + 1, success=ok, status="ok" if ok else "unrefined",
                          message="rightmost roots polished by Newton" if ok else
                          "the rightmost root did not polish; collocation accuracy only")


@dataclass(frozen=True)
class SpectralMarginResult:
    """First delay at which the spectral abscissa of a delay-parametrised family crosses zero.

    Attributes
    ----------
    margin : float or None
        First ``tau`` [s] in ``[0, tau_max]`` with abscissa >= 0; ``inf`` if the
        family is stable over the whole scan, None if unstable at ``tau = 0``.
    omega : float or None
        Imaginary part [rad/s] of the rightmost root at ``margin``.
    taus, abscissae : ndarray
        The scan grid [s] and the spectral abscissa there [1/s].
    success, status, message
    """

    margin: float | None
    omega: float | None
    taus: np.ndarray
    abscissae: np.ndarray
    success: bool
    status: str
    message: str


def spectral_delay_margin(system: Callable[[float], tuple], tau_max: float, *,
                          n_grid: int = 60, tol: float = 1e-7, n_nodes: int | None = None,
                          exclude: Callable[[complex], bool] | None = None) -> SpectralMarginResult:
    """Scan ``tau`` and bisect the first zero crossing of the spectral abscissa.

    Parameters
    ----------
    system : callable
        ``system(tau) -> (A0, [(A_k, tau_k), ...])``, the loop at plant delay ``tau``.
    tau_max : float
        End of the scan [s].
    n_grid : int
        Scan points (a stability set in tau need not be an interval; the scan
        finds the first boundary, the bisection refines it to ``tol``).
    tol : float
        Bisection tolerance [s].
    exclude : callable, optional
        ``exclude(root) -> bool`` removes known spurious roots (e.g. the root
        at s = 0 of an augmented realisation) before taking the abscissa.
    """
    tau_max = finite("tau_max", tau_max, "s")
    if tau_max <= 0:
        raise ParameterError(f"`tau_max` must be positive (got {tau_max:g} s)")
    nonnegative("tol", tol, "s")

    def abscissa(tau: float) -> tuple[float, complex]:
        A0, delayed = system(tau)
        r = rightmost_roots(A0, delayed, n_nodes=n_nodes, count=12).roots
        if exclude is not None:
            r = np.array([z for z in r if not exclude(z)])
        k = int(np.argmax(r.real))
        return float(r.real[k]), complex(r[k])

    taus = np.linspace(0.0, tau_max, n_grid)
    absc = np.empty(n_grid)
    roots = []
    for i, tau in enumerate(taus):
        absc[i], z = abscissa(float(tau))
        roots.append(z)
        if absc[i] >= 0.0:
            absc = absc[:i + 1]
            taus = taus[:i + 1]
            break
    if absc[0] >= 0.0:
        return SpectralMarginResult(None, None, taus, absc, True, "unstable_at_zero",
                                    "unstable at zero plant delay")
    if absc[-1] < 0.0:
        return SpectralMarginResult(np.inf, None, taus, absc, True, "stable_on_scan",
                                    f"stable for every scanned delay up to {tau_max:g} s")
    lo, hi = float(taus[-2]), float(taus[-1])
    z = roots[-1]
    # bisect on the crossing root, tracked by Newton from the last point past the boundary
    # (one eigenvalue problem per scan point only); fall back to the full abscissa if the
    # tracking fails
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        A0m, dlm = system(mid)
        A0m, dlm = delay_terms(A0m, list(dlm))
        zm, ok = _newton(*_split(A0m, dlm), z)
        a = zm.real
        if not ok:
            a, zm = abscissa(mid)
        if a >= 0.0:
            hi, z = mid, zm
        else:
            lo = mid
    a_hi, z_hi = abscissa(hi)
    if a_hi < -1e-9:  # pragma: no cover - tracking lost the crossing root
        return SpectralMarginResult(hi, abs(z.imag), taus, absc, False, "tracking_failed",
                                    "the tracked root disagrees with the full spectrum")
    return SpectralMarginResult(hi, abs(z.imag), taus, absc, True, "ok",
                                "first zero crossing of the spectral abscissa")
