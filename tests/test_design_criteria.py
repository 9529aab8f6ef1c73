"""LMI criteria: Jensen, Wirtinger, Bessel-Legendre N = 2, 3."""
from __future__ import annotations

import numpy as np
import pytest

from mrsuspension.design.criteria import (AnalysisProblem, lmi_stability, max_certified_delay,
                                          phi_matrix)
from mrsuspension.design.exact import delay_margin

A_CLASSIC = np.array([[-2.0, 0.0], [0.0, -0.9]])
AD_CLASSIC = np.array([[-1.0, 0.0], [-1.0, -1.0]])


# Seuret & Gouaisbaut, Automatica 2013, Table 1: Jensen-based 4.472, Wirtinger 6.059;
# Seuret & Gouaisbaut, Syst. Control Lett. 2015, Table 1: N = 2 6.165, N = 3 6.171 (the
# issue quotes "about 6.166" and "about 6.172"; the tolerance 2e-3 covers both readings).
# Drift: the bisection accepts a point only when the maximised normalised margin
# exceeds MARGIN_MIN = 1e-9 and the numpy certificate holds; that margin falls roughly
# quadratically at the boundary, so our values sit below the supremum by ~5e-4.
@pytest.mark.parametrize("criterion, ref", [
    ("jensen", 4.472), ("wirtinger", 6.059),
    ("bessel_legendre_2", 6.166), ("bessel_legendre_3", 6.172),
])
def test_classic_example_literature_bounds(criterion, ref):
    r = max_certified_delay(A_CLASSIC, AD_CLASSIC, criterion=criterion, tol=2e-4)
    assert r.success and r.status == "ok"
    assert abs(r.delay - ref) <= 2e-3
    c = r.certificate
    assert c.feasible and c.max_eig_lmi < 0 and c.min_eig_lyapunov > 0
    # the certificate is re-checked on the unscaled matrices here, independently
    phi = phi_matrix(A_CLASSIC, AD_CLASSIC, r.order, c.delay, c.delay ** 2, c.P, c.S, c.R)
    assert np.max(np.linalg.eigvalsh(0.5 * (phi + phi.T))) < 0
    assert min(np.min(np.linalg.eigvalsh(M)) for M in (c.P, c.S, c.R)) > 0
    # and never above the exact margin 6.17258 (Gu, Kharitonov & Chen 2003)
    assert r.delay < 6.17258


def _random_stable(rng, n=2):
    while True:
        A0 = rng.standard_normal((n, n)) - 2.0 * np.eye(n)
        A1 = 0.8 * rng.standard_normal((n, n))
        ex = delay_margin(A0, A1)
        if ex.margin is not None and np.isfinite(ex.margin) and ex.margin > 0.05:
            return A0, A1, ex.margin


def test_invariants_on_seeded_random_examples():
    # sound criteria never exceed the exact margin, and the hierarchy is nested
    # (Seuret & Gouaisbaut 2015, Theorem 2): bounds non-decreasing with N.
    rng = np.random.default_rng(2024)
    for _ in range(3):
        A0, A1, exact = _random_stable(rng)
        tol = 2e-3 * exact
        bounds = []
        for crit in ("jensen", "wirtinger", "bessel_legendre_2", "bessel_legendre_3"):
            r = max_certified_delay(A0, A1, criterion=crit, tol=tol, n_scan=4)
            bounds.append(0.0 if r.delay is None else r.delay)
        assert all(b <= exact * (1 + 1e-9) for b in bounds)
        assert bounds[1] >= bounds[0] - 2 * tol
        assert bounds[2] >= bounds[1] - 2 * tol
        assert bounds[3] >= bounds[2] - 2 * tol


def test_parametrised_problem_is_reused():
    p = AnalysisProblem(A_CLASSIC, AD_CLASSIC, 1)
    a = p.solve(3.0)
    b = p.solve(6.5)   # above the exact margin: must not be certified
    assert a.feasible and not b.feasible
    assert p.stats.count == 2


def test_infeasible_is_reported_not_certified():
    # unstable at zero delay: nothing to certify
    r = max_certified_delay([[1.0]], [[0.5]], criterion="jensen")
    assert r.delay is None and r.status == "infeasible"
    # above the exact margin pi/2 of dx = -x(t - h): never certified
    c = lmi_stability([[0.0]], [[-1.0]], 1.7, criterion="bessel_legendre", order=3)
    assert not c.feasible


def test_bad_input():
    with pytest.raises(ValueError, match="`criterion`"):
        lmi_stability(A_CLASSIC, AD_CLASSIC, 1.0, criterion="park")
    with pytest.raises(ValueError, match="`order`"):
        lmi_stability(A_CLASSIC, AD_CLASSIC, 1.0, criterion="bessel_legendre")
    with pytest.raises(ValueError, match="non-negative"):
        lmi_stability(A_CLASSIC, AD_CLASSIC, -1.0)
    with pytest.raises(ValueError, match="shape of `A0`"):
        lmi_stability(A_CLASSIC, [[1.0]], 1.0)
    with pytest.raises(ValueError, match="finite"):
        max_certified_delay(A_CLASSIC, [[np.nan, 0], [0, 0]])
    # below the spacing of floats near the boundary the bisection never ended
    with pytest.raises(ValueError, match="`tol` = 1e-300 s is finer"):
        max_certified_delay(A_CLASSIC, AD_CLASSIC, tol=1e-300)
    with pytest.raises(ValueError, match="`A0` has 31 states"):
        delay_margin(np.eye(31), np.eye(31))
