"""The box-QP solver of the mpc law (control/boxqp.py) against cvxpy + Clarabel.

Reference: an independent computation with a well-kept library -- each random
problem solved by cvxpy with the Clarabel interior-point solver at tight
tolerances (gap and feasibility 1e-12); the solutions must agree to 1e-6 in
the max norm (problems scaled to O(1) entries, so that is a relative 1e-6).
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from mrsuspension.control.boxqp import boxqp_solve, workspace_size

cp = pytest.importorskip("cvxpy")


def _random_problem(rng, m):
    """A random strictly convex box-QP of m variables with O(1) data.

    H = A'A + mu I with condition numbers up to ~1e3; the box is random, so
    at the solution some bounds are active and some not.
    """
    A = rng.standard_normal((m + int(rng.integers(0, 3)), m))
    H = A.T @ A + 10.0 ** rng.uniform(-2.0, 0.0) * np.eye(m)
    q = 3.0 * rng.standard_normal(m)
    lo = -rng.uniform(0.0, 2.0, m)
    hi = lo + rng.uniform(0.0, 3.0, m)
    return H, q, lo, hi


def _clarabel_all(problems):
    """Every problem in one cvxpy problem (they are separable, so its optimum is
    theirs side by side), solved by Clarabel: one canonicalisation for all."""
    sizes = [H.shape[0] for H, *_ in problems]
    L = sp.block_diag([np.linalg.cholesky(H).T for H, *_ in problems], format="csr")
    q, lo, hi = (np.concatenate([pr[k] for pr in problems]) for k in (1, 2, 3))
    z = cp.Variable(sum(sizes))
    prob = cp.Problem(cp.Minimize(0.5 * cp.sum_squares(L @ z) + q @ z), [z >= lo, z <= hi])
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
    assert prob.status == cp.OPTIMAL
    return np.split(z.value, np.cumsum(sizes)[:-1])


def _solver():
    """The kernel's numba compile of the solver (the same source; compared with the
    Python source below), or the Python source without numba."""
    try:
        from mrsuspension.simulate.kernel import compiled
    except ImportError:  # pragma: no cover - numba missing
        return boxqp_solve
    return compiled(boxqp_solve)


def test_agrees_with_clarabel_on_1000_random_box_qps():
    rng = np.random.default_rng(20261217)
    problems, starts = [], []
    for trial in range(1000):
        m = int(rng.integers(1, 11))
        problems.append(_random_problem(rng, m))
        lo, hi = problems[-1][2:]
        starts.append(rng.uniform(lo, hi) if trial % 2 else np.zeros(m))   # warm and cold starts
    refs = _clarabel_all(problems)
    solve = _solver()
    active, iters = 0, []
    for trial, ((H, q, lo, hi), x, ref) in enumerate(zip(problems, starts, refs)):
        m = q.size
        it, res = solve(H.ravel(), q, lo, hi, x, np.zeros(workspace_size(m)), m, 30, 1e-12)
        err = np.max(np.abs(x - ref))
        assert err <= 1e-6, (trial, m, err)
        assert res <= 1e-9
        assert np.all(x >= lo) and np.all(x <= hi)
        active += int(np.any((x == lo) | (x == hi)))
        iters.append(it)
    # The set covers constrained problems, and the method ends in few iterations.
    assert active > 500
    assert max(iters) <= 15


def test_python_source_and_compiled_solver_agree():
    """What numba runs is what the Python source (and its C translation) computes."""
    solve = _solver()
    rng = np.random.default_rng(11)
    for trial in range(40):
        m = int(rng.integers(1, 11))
        H, q, lo, hi = _random_problem(rng, m)
        x1, x2 = np.zeros(m), np.zeros(m)
        a = boxqp_solve(H.ravel(), q, lo, hi, x1, np.zeros(workspace_size(m)), m, 20, 1e-12)
        b = solve(H.ravel(), q, lo, hi, x2, np.zeros(workspace_size(m)), m, 20, 1e-12)
        assert a[0] == b[0]
        np.testing.assert_allclose(x2, x1, rtol=0, atol=1e-13)


def test_unconstrained_solution_is_the_newton_step():
    """With a box that does not bind the answer is -H^-1 q (analytic), in one iteration."""
    rng = np.random.default_rng(3)
    H, q, _, _ = _random_problem(rng, 6)
    ref = -np.linalg.solve(H, q)
    lo, hi = ref - 10.0, ref + 10.0
    x = np.zeros(6)
    it, res = boxqp_solve(H.ravel(), q, lo, hi, x, np.zeros(workspace_size(6)), 6, 10, 1e-12)
    assert it == 1.0 and res <= 1e-12
    np.testing.assert_allclose(x, ref, rtol=0, atol=1e-12)


def test_iteration_cap_is_respected():
    rng = np.random.default_rng(5)
    H, q, lo, hi = _random_problem(rng, 10)
    x = np.zeros(10)
    it, _ = boxqp_solve(H.ravel(), q, lo, hi, x, np.zeros(workspace_size(10)), 10, 1, 0.0)
    assert it == 1.0
    assert np.all(x >= lo) and np.all(x <= hi)
