"""A small box-constrained QP solver, elementwise, for real-time laws.

Solves

    minimise   1/2 x' H x + q' x     subject to   lo <= x <= hi

for a symmetric positive-definite H of a few rows (the condensed QP of the
``mpc`` law, :mod:`.mpc`) by a projected Newton method with a fixed iteration
cap, so that its worst-case time is known:

* at each iteration the *clamped* set holds the variables at a bound whose
  gradient points out of the box (x_i = lo_i with g_i > 0, or x_i = hi_i with
  g_i < 0); the others are free;
* the Newton step on the free variables solves H_FF d_F = -g_F (a
  square-root-free LDL' factorisation, so the C translation needs no
  ``sqrt``), d = 0 on the clamped ones;
* a projected back-tracking line search (Armijo, step halved up to
  :data:`LINE_SEARCH_STEPS` times) along x(a) = clip(x + a d); where no step
  of it descends, the same search along the diagonally scaled gradient
  d_i = -g_i / H_ii, which always descends on a box.

This is the projected Newton method of Bertsekas (1982), "Projected Newton
methods for optimization problems with simple constraints", SIAM J. Control
Optim. 20(2), in the form Tassa, Mansard & Todorov (2014), "Control-limited
differential dynamic programming", ICRA, use for their box-QP. Once the
clamped set is the optimal active set the full step is exact, so the method
ends in a few iterations on small problems (tested against cvxpy + Clarabel
in ``tests/test_boxqp.py``). Stopping test: the projected-gradient residual
max_i |x_i - clip(x_i - g_i)| <= ``tol``.

Written in the package's elementwise subset (scalar arithmetic, ``for``
loops over ``range``, ``if``, indexing of flat arrays): the same source runs
in Python, under numba and as C through :mod:`mrsuspension.export`. Nothing
is allocated: the caller passes a flat scratch array of at least
``workspace_size(m)`` doubles.
"""
from __future__ import annotations

import numpy as np

__all__ = ["boxqp_solve", "workspace_size", "LINE_SEARCH_STEPS", "ARMIJO"]

#: Halvings of the step in the projected line search.
LINE_SEARCH_STEPS = 12
#: Sufficient-decrease constant of the Armijo test.
ARMIJO = 1e-4
#: Floor on a pivot of the LDL' factorisation (guards a semi-definite H).
_PIVOT_FLOOR = 1e-300


def workspace_size(m: int) -> int:
    """Doubles of scratch :func:`boxqp_solve` needs for ``m`` variables."""
    return m * m + 3 * m


def _clip(v, lo, hi):
    return np.minimum(np.maximum(v, lo), hi)


def _objective(H, q, x, m):
    """1/2 x' H x + q' x of the first ``m`` entries (H row-major, m x m)."""
    total = 0.0
    for i in range(m):
        hx = 0.0
        for j in range(m):
            hx = hx + H[i * m + j] * x[j]
        total = total + x[i] * (0.5 * hx + q[i])
    return total


def _residual(H, q, lo, hi, x, m):
    """Projected-gradient residual max_i |x_i - clip(x_i - g_i, lo_i, hi_i)|."""
    res = 0.0
    for i in range(m):
        g = q[i]
        for j in range(m):
            g = g + H[i * m + j] * x[j]
        res = np.maximum(res, np.abs(x[i] - _clip(x[i] - g, lo[i], hi[i])))
    return res


def _line_search(H, q, lo, hi, x, work, m, f0):
    """Armijo back-tracking along clip(x + a d), d in the scratch; 1.0 if a step was taken."""
    og = m * m
    od = og + m
    ot = og + 2 * m
    alpha = 1.0
    accepted = 0.0
    for ls in range(LINE_SEARCH_STEPS):
        if accepted == 0.0:
            slope = 0.0
            for i in range(m):
                xt = _clip(x[i] + alpha * work[od + i], lo[i], hi[i])
                work[ot + i] = xt
                slope = slope + work[og + i] * (xt - x[i])
            ft = _objective(H, q, work[ot:ot + m], m)
            if ft <= f0 + ARMIJO * slope:
                accepted = 1.0
                for i in range(m):
                    x[i] = work[ot + i]
            alpha = 0.5 * alpha
    return accepted


def boxqp_solve(H, q, lo, hi, x, work, m, n_iter, tol):
    """Minimise 1/2 x'Hx + q'x on lo <= x <= hi, in place.

    Parameters
    ----------
    H : array, (>= m*m,)
        Symmetric positive-definite matrix, row-major: H[i*m + j].
    q : array, (>= m,)
        Linear term.
    lo, hi : array, (>= m,)
        Bounds, lo <= hi (finite).
    x : array, (>= m,)
        Start point on entry (clipped into the box first; a warm start from the
        last solution makes the method end sooner), the solution on return.
    work : array, (>= workspace_size(m),)
        Scratch, overwritten.
    m : int
        Number of variables.
    n_iter : int
        Iteration cap (each iteration: one factorisation, at most
        :data:`LINE_SEARCH_STEPS` objective evaluations).
    tol : float
        Stop when the projected-gradient residual is at most ``tol``.

    Returns
    -------
    (iterations, residual)
        Newton iterations taken and the final projected-gradient residual
        (``residual <= tol``: converged).
    """
    mm = m * m
    og = mm              # gradient
    od = mm + m          # search direction (the trial point follows it)
    of = mm + 2 * m      # free flags while the Newton system is built (then the trial point)
    for i in range(m):
        x[i] = _clip(x[i], lo[i], hi[i])
    used = 0.0
    done = 0.0           # 1 once the residual is within tol: x no longer moves
    for it in range(n_iter):
        if done == 0.0:
            res = 0.0
            for i in range(m):
                g = q[i]
                for j in range(m):
                    g = g + H[i * m + j] * x[j]
                work[og + i] = g
                res = np.maximum(res, np.abs(x[i] - _clip(x[i] - g, lo[i], hi[i])))
            if res <= tol:
                done = 1.0
        if done == 0.0:
            used = used + 1.0
            # Reduced Newton system: H on the free rows and columns, identity on the clamped.
            for i in range(m):
                gi = work[og + i]
                fi = 1.0 - ((x[i] <= lo[i]) * (gi > 0.0) + (x[i] >= hi[i]) * (gi < 0.0))
                work[of + i] = fi
                work[od + i] = -fi * gi
            for i in range(m):
                fi = work[of + i]
                for j in range(m):
                    work[i * m + j] = fi * work[of + j] * H[i * m + j] + (1.0 - fi) * (i == j)
            # LDL' in place (L below the diagonal, D on it), then the three solves.
            for j in range(m):
                djj = work[j * m + j]
                for k in range(j):
                    ljk = work[j * m + k]
                    djj = djj - ljk * ljk * work[k * m + k]
                djj = np.maximum(djj, _PIVOT_FLOOR)
                work[j * m + j] = djj
                for i in range(j + 1, m):
                    s = work[i * m + j]
                    for k in range(j):
                        s = s - work[i * m + k] * work[j * m + k] * work[k * m + k]
                    work[i * m + j] = s / djj
            for i in range(m):
                s = work[od + i]
                for k in range(i):
                    s = s - work[i * m + k] * work[od + k]
                work[od + i] = s
            for i in range(m):
                work[od + i] = work[od + i] / work[i * m + i]
            for ii in range(m):
                i = m - 1 - ii
                s = work[od + i]
                for k in range(i + 1, m):
                    s = s - work[k * m + i] * work[od + k]
                work[od + i] = s
            # Projected back-tracking line search; where the clipped Newton step does not
            # descend (a free variable at a bound pulled outwards by its coupling), the
            # diagonally scaled projected gradient does (Bertsekas 1982, Prop. 1).
            f0 = _objective(H, q, x, m)
            if _line_search(H, q, lo, hi, x, work, m, f0) == 0.0:
                for i in range(m):
                    work[od + i] = -work[og + i] / H[i * m + i]
                _line_search(H, q, lo, hi, x, work, m, f0)
    return used, _residual(H, q, lo, hi, x, m)
