"""Delay-dependent gain synthesis of Eq. 18-20 (repaired) and the critical delay.

The sliding mode of Eq. 12 is ``dx = A x + B K x(t - tau) + E delta`` with
``delta = z_r(t) - z_r(t - tau)``. The paper certifies it with the
Lyapunov-Krasovskii functional of Eq. 14 and the free-weighting bound of
Eq. 15 (Moon et al. 2001 type), congruence-transformed into Eq. 17-18 with
``L = G^-1``, ``M = K L``, ``N = L X L``, ``J = L Y L``, ``S = L Q L``,
``T = Z^-1``.

Repairs (docs/errata.md §5):

* The third diagonal block of Eq. 18/19 (the delta channel) is 0 while its
  off-diagonal E blocks are not, so the printed LMIs can never hold. Two
  repairs: ``"nominal"`` drops the delta row and column (delta = 0), and
  ``gamma`` gives an L2-gain version with ``-gamma^2`` in that block and a
  performance output ``z = C x + D u(t - tau)`` (Eq. 4's outputs), i.e.
  ``V' + z'z - gamma^2 delta^2 < 0`` (without an output the gamma bound is
  meaningless: scaling V makes any gamma feasible).
* The coupling ``[[X, Y], [Y', Z]] >= 0`` of Eq. 15 becomes
  ``[[N, J], [J', L T^-1 L]] >= 0`` after the congruence, which is not
  linear. ``form="eq19"`` uses the paper's simplification ``T = L``
  (Eq. 19-20, ``[[N, J], [J', L]] >= 0``); ``form="eq18"`` keeps ``T`` free
  and uses ``L T^-1 L >= 2 L - T`` (a sufficient linearisation).
* The (T) row and column carry a factor tau; they are scaled by
  ``1/sqrt(tau)`` (a congruence), so the LMI stays well posed as tau -> 0.
* Strictness: normalise (trace sum = 1 in the homogeneous nominal form),
  maximise a margin t, accept only ``t > MARGIN_MIN``, and re-check the
  certificate with numpy eigenvalues on the unscaled matrices.
* Scaling: time in units of ~10 ms, a diagonal state balance and the input in
  units that make ``|B|`` of order one (``_common.auto_scaling``); K is
  unscaled afterwards.
* Eq. 20 is a generalised eigenvalue problem (gevp); cvxpy has none. The
  critical delay is found by a scan and a bisection on feasibility, with one
  parametrised cvxpy problem (tau as a Parameter) reused for every solve.

Stronger synthesis: ``criterion="jensen"`` / ``"wirtinger"`` use the
functionals of :mod:`.criteria` in descriptor form. With
``ξ = [xdot, x, x(t-h), Omega..]`` the model is added by Finsler's lemma
with the multiplier ``(eps xdot + x)' W^-T (-xdot + A x + B K x(t-h))``;
the congruence ``diag(W, .., W)`` makes it linear in ``W``, ``M = K W`` and
the transformed ``P, S, R`` (eps is scanned on a small grid).

The passive car is stable, so ``K = 0`` keeps Eq. 12 stable for every delay
(docs/errata.md §5): a critical delay of the synthesis LMI measures the
criterion's conservatism, not the car. Always read it beside the exact margin
(:mod:`.exact`).
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Literal

import cvxpy as cp
import numpy as np

from .._validate import finite, finite_array, positive
from ..errors import InfeasibleDesignError, ParameterError, ParameterTypeError
from ..model import StateSpace, state_space
from ._common import auto_scaling, first_boundary
from .criteria import (AnalysisProblem, SolveStats, _accept, _blocks, criterion_order,
                       timed_solve)
from .exact import DelayMarginResult, delay_margin

__all__ = ["PAPER_CRITICAL_DELAY", "DesignResult", "CriticalDelayResult", "design_gain",
           "critical_delay", "SynthesisProblem", "DescriptorSynthesisProblem"]

#: Section V: tau_c = 32.4 ms from 'gevp' on Eq. 20.
PAPER_CRITICAL_DELAY = 0.0324

Form = Literal["eq19", "eq18"]


@dataclass(frozen=True)
class _Scaling:
    """x' = diag(s) x, t' = t / T0, u = u_unit u'."""

    T0: float
    s: np.ndarray
    u_unit: float

    @classmethod
    def for_plant(cls, A: np.ndarray, B: np.ndarray) -> "_Scaling":
        T0, s = auto_scaling(A)
        bs = np.max(np.abs(T0 * s * B[:, 0]))
        u_unit = 10.0 ** round(-math.log10(bs)) if bs > 0 else 1.0
        return cls(T0, s, u_unit)

    def A(self, A):
        return self.T0 * (self.s[:, None] * A / self.s[None, :])

    def B(self, B):
        return self.T0 * self.u_unit * (self.s[:, None] * B)

    def E(self, E):
        return self.T0 * (self.s[:, None] * E)

    def K_unscaled(self, Ks):
        return self.u_unit * Ks * self.s[None, :]

    def K_scaled(self, K):
        return K / self.s[None, :] / self.u_unit


def _sym(X):
    return 0.5 * (X + X.T)


def _paper_lmi(A, B, E, C, D, tau, rt, L, M, N, J, S, T, gamma2):
    """Omega of the repaired Eq. 18/19 (numpy arrays or cvxpy expressions).

    Block order [x, x(t - tau), (delta), T-block, (z)]; the T-block row and
    column are divided by sqrt(tau) (``rt``). ``gamma2`` None = nominal.
    """
    n = A.shape[0]
    Zc = np.zeros((n, 1))
    phi11 = L @ A.T + A @ L + tau * N + J + J.T + S
    b12 = B @ M - J
    b13 = rt * (L @ A.T)
    b23 = rt * (M.T @ B.T)
    rows = []
    if gamma2 is None:
        rows = [[phi11, b12, b13],
                [b12.T, -S, b23],
                [b13.T, b23.T, -T]]
    else:
        p = C.shape[0]
        z_x = C @ L
        z_h = D @ M
        rows = [[phi11, b12, E, b13, z_x.T],
                [b12.T, -S, Zc, b23, z_h.T],
                [E.T, Zc.T, -gamma2 * np.eye(1), rt * E.T, np.zeros((1, p))],
                [b13.T, b23.T, rt * E, -T, np.zeros((n, p))],
                [z_x, z_h, np.zeros((p, 1)), np.zeros((p, n)), -np.eye(p)]]
    if isinstance(L, np.ndarray):
        return np.block(rows)
    return cp.bmat(rows)


class SynthesisProblem:
    """Parametrised repaired Eq. 18/19 (``tau`` a cvxpy Parameter), scaled.

    ``K`` fixed turns it into the analysis of that gain (``M = K L``).
    """

    def __init__(self, plant: StateSpace, *, form: Form = "eq19", gamma: float | None = None,
                 K: np.ndarray | None = None, solver: str = "CLARABEL"):
        A, B, E = plant.A, plant.B, plant.E
        self.plant, self.form, self.gamma = plant, form, gamma
        self.sc = _Scaling.for_plant(A, B)
        sc = self.sc
        self.As, self.Bs, self.Es = sc.A(A), sc.B(B), sc.E(E)
        # outputs z = C x + D u (Eq. 4): z unchanged, x = x'/s, u = u_unit u'
        self.Cs = plant.C / sc.s[None, :]
        self.Ds = plant.D * sc.u_unit
        n = A.shape[0]
        self.n = n
        self.solver = solver
        self.tau = cp.Parameter(nonneg=True)
        self.rt = cp.Parameter(nonneg=True)
        self.L = cp.Variable((n, n), symmetric=True)
        self.N = cp.Variable((n, n), symmetric=True)
        self.S = cp.Variable((n, n), symmetric=True)
        self.J = cp.Variable((n, n))
        self.T = self.L if form == "eq19" else cp.Variable((n, n), symmetric=True)
        self.t = cp.Variable()
        self.Kfixed = None if K is None else sc.K_scaled(np.asarray(K, float).reshape(1, n))
        self.M = cp.Variable((1, n)) if K is None else self.Kfixed @ self.L
        g2 = None if gamma is None else check_gamma("gamma", gamma) ** 2
        omega = _paper_lmi(self.As, self.Bs, self.Es, self.Cs, self.Ds, self.tau, self.rt,
                           self.L, self.M, self.N, self.J, self.S, self.T, g2)
        dim = omega.shape[0]
        I = np.eye(n)
        coupling = cp.bmat([[self.N, self.J],
                            [self.J.T, self.L if form == "eq19" else 2 * self.L - self.T]])
        cons = [_sym(omega) << -self.t * np.eye(dim), _sym(coupling) >> 0,
                self.L >> self.t * I, self.N >> self.t * I, self.S >> self.t * I, self.t <= 1.0]
        if form == "eq18":
            cons.append(self.T >> self.t * I)
        if gamma is None:
            tr = cp.trace(self.L) + cp.trace(self.N) + cp.trace(self.S)
            if form == "eq18":
                tr = tr + cp.trace(self.T)
            cons.append(tr == 1.0)
        self.problem = cp.Problem(cp.Maximize(self.t), cons)
        self.times: list[float] = []

    @property
    def stats(self) -> SolveStats:
        return SolveStats(len(self.times), tuple(self.times))

    def solve(self, tau: float) -> "_Solution":
        ts = tau / self.sc.T0
        self.tau.value = ts
        self.rt.value = math.sqrt(ts)
        status, seconds = timed_solve(self.problem, self.solver)
        self.times.append(seconds)
        if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or self.t.value is None:
            return _Solution(False, tau, -math.inf, math.nan, math.nan, status, None)
        vals = {k: np.asarray(getattr(self, k).value) for k in ("L", "N", "S", "J")}
        vals["T"] = vals["L"] if self.form == "eq19" else np.asarray(self.T.value)
        vals["M"] = np.asarray(self.M.value).reshape(1, self.n)
        # numpy re-check of the same LMI, and in the original (unscaled) coordinates
        g2 = None if self.gamma is None else float(self.gamma) ** 2
        om_s = _paper_lmi(self.As, self.Bs, self.Es, self.Cs, self.Ds, ts, math.sqrt(ts),
                          vals["L"], vals["M"], vals["N"], vals["J"], vals["S"], vals["T"], g2)
        unsc = self._unscale(vals)
        ss = self.plant
        om_o = _paper_lmi(ss.A, ss.B, ss.E, ss.C, ss.D, tau, math.sqrt(tau) if tau > 0 else 0.0,
                          unsc["L"], unsc["M"], unsc["N"], unsc["J"], unsc["S"], unsc["T"], g2)
        lmax = max(float(np.max(np.linalg.eigvalsh(_sym(om_s)))),
                   float(np.max(np.linalg.eigvalsh(_sym(om_o)))) if tau > 0 else -math.inf)
        lmin = float(np.min(np.linalg.eigvalsh(_sym(unsc["L"]))))
        t = float(self.t.value)
        K = self.sc.K_unscaled(vals["M"] @ np.linalg.inv(vals["L"]))
        ok = _accept(status, t) and lmax < 0.0 and lmin > 0.0
        return _Solution(bool(ok), tau, t, lmax, lmin, status, K[0])

    def _unscale(self, v: dict) -> dict:
        """Variables in the original coordinates (x = x'/s, seconds, newtons).

        With ``Si = diag(1/s)``: ``L_o = Si L Si / T0``, ``M_o = u_unit M Si / T0``,
        ``N_o = Si N Si / T0^3``, ``J_o = Si J Si / T0^2``, ``S_o = Si S Si / T0^2``,
        ``T_o = Si T Si / T0`` (the functional scales by T0 with time).
        """
        Si = np.diag(1.0 / self.sc.s)
        T0 = self.sc.T0
        return {"L": Si @ v["L"] @ Si / T0, "M": self.sc.u_unit * v["M"] @ Si / T0,
                "N": Si @ v["N"] @ Si / T0 ** 3, "J": Si @ v["J"] @ Si / T0 ** 2,
                "S": Si @ v["S"] @ Si / T0 ** 2, "T": Si @ v["T"] @ Si / T0}


@dataclass(frozen=True)
class _Solution:
    feasible: bool
    delay: float
    margin: float
    max_eig_lmi: float
    min_eig_L: float
    solver_status: str
    K: np.ndarray | None


class DescriptorSynthesisProblem:
    """Jensen (N = 0) or Wirtinger (N = 1) synthesis in descriptor form, scaled.

    ``Xi(h) = He(G' P H) + e_x'S e_x - e_h'S e_h + h^2 e_d'R e_d
    - sum_k (2k+1) chi_k'R chi_k + He((eps e_d + e_x)'(-W e_d + A W e_x + B M e_h)) < 0``
    with ``xi = [xdot, x, x(t-h), Omega_0..]``; ``K = M W^-1``.
    """

    def __init__(self, plant: StateSpace, N: int, *, solver: str = "CLARABEL"):
        A, B = plant.A, plant.B
        self.plant, self.N = plant, int(N)
        self.sc = _Scaling.for_plant(A, B)
        As, Bs = self.sc.A(A), self.sc.B(B)
        n = A.shape[0]
        self.n, self.solver = n, solver
        self.h = cp.Parameter(nonneg=True)
        self.h2 = cp.Parameter(nonneg=True)
        self.eps = cp.Parameter(nonneg=True)
        self.P = cp.Variable(((N + 1) * n, (N + 1) * n), symmetric=True)
        self.S = cp.Variable((n, n), symmetric=True)
        self.R = cp.Variable((n, n), symmetric=True)
        self.W = cp.Variable((n, n))
        self.M = cp.Variable((1, n))
        self.t = cp.Variable()
        # xi = [xdot, x, x(t-h), Omega_0 ..]: shift the criteria blocks by one
        e0, chis0 = _blocks(n, N)
        dim = (N + 3) * n

        def shift(m):
            out = np.zeros((m.shape[0], dim))
            out[:, n:] = m
            return out

        ed = np.zeros((n, dim))
        ed[:, :n] = np.eye(n)
        ex, eh = shift(e0(0)), shift(e0(1))
        chis = [shift(c) for c in chis0]
        zero = np.zeros((n, dim))
        G0 = np.vstack([ex] + [zero] * N)
        G1 = np.vstack([zero] + [shift(e0(2 + j)) for j in range(N)])
        Hm = np.vstack([ed] + chis[:N])
        P, S, R, W, M = self.P, self.S, self.R, self.W, self.M
        xi = G0.T @ P @ Hm
        xi = xi + xi.T
        if N > 0:
            x1 = G1.T @ P @ Hm
            xi = xi + self.h * (x1 + x1.T)
        xi = xi + ex.T @ S @ ex - eh.T @ S @ eh + self.h2 * (ed.T @ R @ ed)
        for k, c in enumerate(chis):
            xi = xi - (2 * k + 1) * (c.T @ R @ c)
        model = -W @ ed + As @ W @ ex + Bs @ M @ eh
        fin = self.eps * (ed.T @ model) + ex.T @ model
        xi = xi + fin + fin.T
        self.xi = xi
        cons = [_sym(xi) << -self.t * np.eye(dim),
                P >> self.t * np.eye((N + 1) * n), S >> self.t * np.eye(n),
                R >> self.t * np.eye(n),
                cp.trace(P) + cp.trace(S) + cp.trace(R) == 1.0, self.t <= 1.0]
        self.problem = cp.Problem(cp.Maximize(self.t), cons)
        self.times: list[float] = []

    @property
    def stats(self) -> SolveStats:
        return SolveStats(len(self.times), tuple(self.times))

    def solve(self, tau: float, eps_grid=(0.3, 1.0, 3.0)) -> _Solution:
        """Best solution over ``eps`` (in units of the scaled delay)."""
        hs = tau / self.sc.T0
        self.h.value, self.h2.value = hs, hs * hs
        best = _Solution(False, tau, -math.inf, math.nan, math.nan, "not_solved", None)
        for e in eps_grid:
            self.eps.value = e * max(hs, 1e-3)
            status, seconds = timed_solve(self.problem, self.solver)
            self.times.append(seconds)
            if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or self.t.value is None:
                continue
            t = float(self.t.value)
            if t <= best.margin:
                continue
            Wv = np.asarray(self.W.value)
            lmax = float(np.max(np.linalg.eigvalsh(_sym(np.asarray(self.xi.value)))))
            try:
                Ks = np.asarray(self.M.value) @ np.linalg.inv(Wv)
            except np.linalg.LinAlgError:
                continue
            K = self.sc.K_unscaled(Ks)[0]
            ok = _accept(status, t) and lmax < 0.0
            best = _Solution(bool(ok), tau, t, lmax, math.nan, status, K)
            if ok:
                break
        return best


@dataclass(frozen=True)
class DesignResult:
    """A gain designed at one delay, with its certificate.

    Attributes
    ----------
    K : ndarray (4,)
        The gain of Eq. 11 [N per state unit], unscaled.
    delay : float
        The design delay [s].
    criterion : str
        ``"paper"`` (repaired Eq. 19, T = L), ``"paper_eq18"`` (T free),
        ``"jensen"``, ``"wirtinger"``.
    gamma : float or None
        L2-gain bound of the delta channel (None: nominal repair).
    solver_status : str
    margin : float
        Maximised normalised LMI margin t.
    max_eig_lmi : float
        Largest eigenvalue of the LMI, re-checked with numpy (< 0).
    min_eig_lyapunov : float
        Smallest eigenvalue of L (paper forms) or of the analysis P, S, R at
        the designed K (descriptor forms), unscaled (> 0).
    exact : DelayMarginResult
        Exact margin of Eq. 12 with this K.
    stats : SolveStats
    success, status, message
    """

    K: np.ndarray
    delay: float
    criterion: str
    gamma: float | None
    solver_status: str
    margin: float
    max_eig_lmi: float
    min_eig_lyapunov: float
    exact: DelayMarginResult
    stats: SolveStats
    success: bool
    status: str
    message: str


def _criterion_problem(criterion: str, plant: StateSpace, gamma, K=None):
    if criterion in ("paper", "paper_eq18"):
        form = "eq19" if criterion == "paper" else "eq18"
        return SynthesisProblem(plant, form=form, gamma=gamma, K=K)
    if criterion in ("jensen", "wirtinger"):
        if gamma is not None:
            raise ParameterError("`gamma` is available with criterion 'paper' or 'paper_eq18' only")
        if K is not None:
            raise ParameterError("a fixed `K` is analysed with criteria.max_certified_delay")
        return DescriptorSynthesisProblem(plant, criterion_order(criterion))
    raise ParameterError("`criterion` must be 'paper', 'paper_eq18', 'jensen' or 'wirtinger' "
                     f"(got {criterion!r})")


#: Largest L2-gain bound ``gamma``: its square sits in the LMI beside entries of order one, and
#: the solver fails beyond (the paper's critical delay at gamma 1e5 is 9.39 ms, the nominal 10.16
#: ms; at 1e6 Clarabel fails, at 3e7 the problem reads unbounded). A gamma that large is the
#: nominal design: give none.
MAX_GAMMA = 1e5


def check_gamma(name: str, gamma: float) -> float:
    """``gamma`` as a float in (0, :data:`MAX_GAMMA`], or ParameterError naming ``name``."""
    gamma = positive(name, gamma)
    if gamma > MAX_GAMMA:
        raise ParameterError(f"`{name}` = {gamma:g} is beyond {MAX_GAMMA:g}, where the LMI solver fails "
                             f"(gamma^2 swamps the other entries); for the nominal design give no `{name}`")
    return gamma


def _check_common(delay, plant, gamma):
    plant = plant if plant is not None else state_space()
    if not isinstance(plant, StateSpace):
        raise ParameterTypeError(f"`plant` must be a model.StateSpace (got {type(plant).__name__})")
    if gamma is not None:
        gamma = check_gamma("gamma", gamma)
    return plant, gamma


def design_gain(delay: float = 0.028, *, criterion: str = "paper", gamma: float | None = None,
                plant: StateSpace | None = None) -> DesignResult:
    """Design K of Eq. 11 at ``delay`` by the repaired Eq. 18/19 or a stronger criterion.

    Parameters
    ----------
    delay : float
        Design delay tau [s] (paper: 28 ms, the measured worst case).
    criterion : {"paper", "paper_eq18", "jensen", "wirtinger"}
    gamma : float, optional
        L2-gain repair of the delta block (paper forms only).
    plant : model.StateSpace, optional
        Eq. 4 with the corrected B; Table 3 when omitted.

    Returns
    -------
    DesignResult

    Raises
    ------
    InfeasibleDesignError
        No certified solution; ``.margin`` holds the best margin achieved.
    """
    delay = finite("delay", delay, "s")
    if delay <= 0:
        raise ParameterError(f"`delay` must be positive (got {delay:g} s); the LMIs of Eq. 18-19 "
                         "are delay-dependent")
    plant, gamma = _check_common(delay, plant, gamma)
    prob = _criterion_problem(criterion, plant, gamma)
    sol = prob.solve(delay)
    if not sol.feasible or sol.K is None:
        raise InfeasibleDesignError(
            f"the {criterion} LMI is infeasible at tau = {delay * 1e3:.4g} ms "
            f"(best normalised margin {sol.margin:.3g}, status {sol.solver_status})",
            margin=sol.margin)
    K = np.asarray(sol.K, float)
    A, A1 = plant.A, plant.B @ K[None, :]
    exact = delay_margin(A, A1)
    lmin = sol.min_eig_L
    if criterion in ("jensen", "wirtinger"):
        # certificate on the unscaled closed loop: the analysis criterion at the designed K
        cert = AnalysisProblem(A, A1, criterion_order(criterion)).solve(delay)
        lmin = cert.min_eig_lyapunov if cert.feasible else -math.inf
        if not cert.feasible:
            raise InfeasibleDesignError(
                f"the designed K does not pass the {criterion} analysis at {delay * 1e3:.4g} ms "
                "on the unscaled matrices", margin=sol.margin)
    if sol.solver_status == cp.OPTIMAL_INACCURATE:
        warnings.warn("the LMI solve was inaccurate; the certificate was re-checked with numpy",
                      stacklevel=2)
    return DesignResult(K, delay, criterion, gamma, sol.solver_status, sol.margin,
                        sol.max_eig_lmi, lmin, exact, prob.stats, True, "ok",
                        f"K certified at tau = {delay * 1e3:.4g} ms by the {criterion} LMI")


@dataclass(frozen=True)
class CriticalDelayResult:
    """Critical delay of an LMI: the first boundary of its feasible set in tau.

    Attributes
    ----------
    delay : float or None
        Largest certified tau [s] of the first feasible interval (to ``tol``);
        ``tau_max`` if feasible on the whole scan; None if nowhere feasible.
    delay_ms : float or None
    criterion : str
    fixed_gain : bool
        True: analysis of a given K; False: synthesis (K free, Eq. 19-20).
    K : ndarray or None
        The gain found at ``delay`` (synthesis) or the given K.
    tau_max, tol : float
        Scan end and bisection tolerance [s].
    stats : SolveStats
        SDP solves (count and wall times).
    success, status, message
        ``status``: ``"ok"``, ``"whole_scan"``, ``"infeasible"``.
    """

    delay: float | None
    delay_ms: float | None
    criterion: str
    fixed_gain: bool
    K: np.ndarray | None
    tau_max: float
    tol: float
    stats: SolveStats
    success: bool
    status: str
    message: str


def critical_delay(*, criterion: str = "paper", gamma: float | None = None, K=None,
                   plant: StateSpace | None = None, tau_max: float = 0.2, tol: float = 1e-4,
                   n_scan: int = 20) -> CriticalDelayResult:
    """Critical delay of Eq. 19-20 (repaired): scan, then bisect on feasibility.

    Parameters
    ----------
    criterion : {"paper", "paper_eq18", "jensen", "wirtinger"}
    gamma : float, optional
        L2-gain repair (paper forms).
    K : array (4,), optional
        Analyse this fixed gain (e.g. the paper's) instead of designing one.
    plant : model.StateSpace, optional
    tau_max : float
        Scan end [s].
    tol : float
        Bisection tolerance [s] (default 0.1 ms).
    n_scan : int
        Scan points on (0, tau_max].

    Returns
    -------
    CriticalDelayResult
    """
    plant, gamma = _check_common(0.0, plant, gamma)
    tau_max = positive("tau_max", tau_max, "s")
    tol = positive("tol", tol, "s")
    if not isinstance(n_scan, (int, np.integer)) or n_scan < 1:
        raise ParameterError(f"`n_scan` must be a positive integer (got {n_scan!r})")
    if K is not None:
        K = finite_array("K", K).reshape(-1)
        if K.shape != (plant.A.shape[0],):
            raise ParameterError(f"`K` must have {plant.A.shape[0]} entries (got {K.size})")
    prob = _criterion_problem(criterion, plant, gamma, K)
    good, status, _ = first_boundary(prob.solve, tau_max, int(n_scan), tol)
    if good is None:
        return CriticalDelayResult(None, None, criterion, K is not None, K, tau_max, tol,
                                   prob.stats, True, "infeasible",
                                   "the LMI is infeasible at every delay tried")
    if status == "whole_scan":
        return CriticalDelayResult(good.delay, good.delay * 1e3, criterion, K is not None,
                                   good.K if K is None else K, tau_max, tol, prob.stats, True,
                                   "whole_scan", f"feasible up to tau_max = {tau_max * 1e3:g} ms")
    return CriticalDelayResult(good.delay, good.delay * 1e3, criterion, K is not None,
                               good.K if K is None else K, tau_max, tol, prob.stats, True, "ok",
                               f"feasible up to {good.delay * 1e3:.4g} ms (tolerance "
                               f"{tol * 1e3:g} ms); first boundary of the scan")
