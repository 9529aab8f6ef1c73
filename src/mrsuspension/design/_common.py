"""Shared argument checks and scaling helpers of :mod:`mrsuspension.design`."""
from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy.linalg import matrix_balance

from ..errors import ParameterError, ParameterTypeError
from .._jsonutil import json_float  # noqa: F401  (re-exported for design/)
from .._validate import finite_array, nonnegative, positive

__all__ = ["square_matrix", "matching_matrix", "delay_terms", "auto_scaling", "json_float",
           "first_boundary", "bisection_tol"]


def square_matrix(name: str, value) -> np.ndarray:
    """``value`` as a finite square float matrix (a scalar is read as 1x1)."""
    a = finite_array(name, value)
    if a.ndim == 0:
        a = a.reshape(1, 1)
    if a.ndim != 2 or a.shape[0] != a.shape[1] or a.shape[0] == 0:
        raise ParameterError(f"`{name}` must be a non-empty square matrix (got shape {a.shape}); "
                         "give it as [[a11, a12], [a21, a22]]")
    return a


def matching_matrix(name: str, value, n: int) -> np.ndarray:
    """``value`` as a finite ``(n, n)`` matrix, with a hint when the size differs."""
    a = square_matrix(name, value)
    if a.shape != (n, n):
        raise ParameterError(f"`{name}` must have the shape of `A0`, ({n}, {n}) (got {a.shape})")
    return a


def delay_terms(A0, delayed: Sequence) -> tuple[np.ndarray, list[tuple[np.ndarray, float]]]:
    """Validate ``(A0, [(A_k, tau_k), ...])`` of ``dx = A0 x + sum_k A_k x(t - tau_k)``."""
    A0 = square_matrix("A0", A0)
    n = A0.shape[0]
    if isinstance(delayed, np.ndarray) or not isinstance(delayed, (list, tuple)):
        raise ParameterTypeError("`delayed` must be a list of (A_k, tau_k) pairs, e.g. [(A1, 0.03)]")
    out = []
    for k, item in enumerate(delayed):
        try:
            Ak, tk = item
        except (TypeError, ValueError):
            raise ParameterTypeError(f"`delayed[{k}]` must be a pair (A_k, tau_k)") from None
        Ak = matching_matrix(f"delayed[{k}] matrix", Ak, n)
        tk = nonnegative(f"delayed[{k}] delay", tk, "s")
        out.append((Ak, tk))
    return A0, out


def auto_scaling(*mats: np.ndarray) -> tuple[float, np.ndarray]:
    """Time unit ``T0`` and diagonal state scaling ``S`` that balance ``mats``.

    ``T0 = 1 / max |eig|`` of the sum of the matrices (so the scaled system
    has unit-order dynamics) and ``S`` balances ``T0 * sum |M|`` (scipy's
    ``matrix_balance``, powers of two, exact). Every LMI criterion here is
    invariant under ``x -> S x`` and ``t -> t / T0`` (delays ``h -> h / T0``),
    so the scaling changes only the conditioning (docs/errata.md §5).
    """
    tot = sum(np.abs(m) for m in mats)
    rho = float(np.max(np.abs(np.linalg.eigvals(sum(mats))))) if tot.size else 1.0
    rho = max(rho, float(np.max(tot)) * 1e-6, 1e-12)
    T0 = 1.0 / rho
    _, (scale, _perm) = matrix_balance(T0 * tot + 1e-300, permute=False, separate=True)
    # matrix_balance returns D with B = D^{-1} M D; we want x' = S x, A' = S A S^{-1}.
    S = 1.0 / np.asarray(scale, dtype=float)
    return T0, S




#: Finest bisection tolerance relative to the scan end: the SDP solver's own tolerances
#: (about 1e-10) blur the boundary long before, and a tolerance below the spacing of
#: floats near the boundary never ends the bisection (``--tol 1e-300`` ran for ever).
MIN_RELATIVE_TOL = 1e-9


def bisection_tol(name: str, tol: float, h_max: float) -> float:
    """``tol`` [s] of a scan-and-bisect over (0, ``h_max``], or ParameterError naming ``name``
    when it is not positive or finer than :data:`MIN_RELATIVE_TOL` of ``h_max``."""
    tol = positive(name, tol, "s")
    if tol < MIN_RELATIVE_TOL * h_max:
        raise ParameterError(f"`{name}` = {tol:g} s is finer than {MIN_RELATIVE_TOL:g} of the scan end "
                             f"{h_max:g} s, below what the LMI solver resolves; give at least "
                             f"{MIN_RELATIVE_TOL * h_max:.3g} s, e.g. 1e-4")
    return tol


def first_boundary(test, h_max: float, n_scan: int, tol: float):
    """Scan (0, h_max] and bisect the first feasible -> infeasible boundary.

    The one scan-then-bisect of the package: cvxpy has no gevp, and the
    quasi-convex GEVP of Eq. 20 (and every criterion's largest certified
    delay) is found by bisection on feasibility problems. A feasible set in h
    need not be an interval (docs/errata.md §5), so the scan comes first;
    when no scan point is feasible the search refines towards zero.

    Parameters
    ----------
    test : callable
        ``test(h)`` returns an object with ``feasible``, ``delay`` and ``margin``.
    h_max : float
        Scan end [s].
    n_scan : int
        Scan points on (0, h_max].
    tol : float
        Bisection tolerance [s].

    Returns
    -------
    (good, status, scan)
        The last feasible result (None if none), ``"ok"``, ``"whole_scan"``
        (feasible at every scan point) or None, and the scan as (h, margin) pairs.
    """
    tol = bisection_tol("tol", tol, h_max)
    scan = []
    good = None
    grid = np.linspace(h_max / n_scan, h_max, n_scan)
    bad_h = None
    for h in grid:
        c = test(float(h))
        scan.append((float(h), c.margin))
        if c.feasible:
            good = c
        else:
            bad_h = float(h)
            break
    if good is None:
        # refine towards zero, geometrically down to the tolerance: the criterion may
        # certify only small delays, and a wide scan must not lose what a narrow one finds
        hi = float(grid[0])
        while hi / 8.0 >= min(tol, 1e-6 * h_max) and len(scan) < n_scan + 64:
            hi /= 8.0
            c = test(hi)
            scan.append((hi, c.margin))
            if c.feasible:
                good, bad_h = c, hi * 8.0
                break
        if good is None:
            return None, None, scan
    if bad_h is None:
        return good, "whole_scan", scan
    lo = good.delay
    hi = bad_h
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi:       # adjacent floats: nothing left to bisect
            break
        c = test(mid)
        if c.feasible:
            good, lo = c, mid
        else:
            hi = mid
    return good, "ok", scan
