"""Identification of the Sigmoid MR-damper model (Eq. 1-2) from measured loops.

The paper says only that F0 and C0 "are calculated according to the nonlinear
least square method" (Section II, Eq. 2). Two ways are offered, and both are
always computed so that they can be compared:

* **two-stage** (``"per-current"``): Eq. 1 is fitted separately at each constant
  current (a, k0, f0, F0, C0 free), then Eq. 2's linear laws F0 = b1 I + c1,
  C0 = b2 I + c2 are fitted across currents by weighted linear least squares
  (weights from the per-current standard errors); a, k0 and f0 are the
  inverse-variance weighted means of their per-current values.
* **joint** (``"joint"``): the seven parameters a, k0, f0, b1, b2, c1, c2 of Eq. 1
  with Eq. 2 substituted are fitted to all samples at once.

The joint fit minimises the error of exactly the model the simulator uses, over
all samples, and its confidence intervals carry the correlations between the
parameters; it is the one written back. The two-stage fit is the diagnostic:
if a, k0 or f0 drift with current, or F0(I), C0(I) bend, Eq. 2 does not hold
and the per-current table shows where.

Both use :func:`scipy.optimize.least_squares` (trust-region reflective) with
bounds (a > 0, k0 >= 0, F0, C0, b1, b2, c1, c2 >= 0 -- the semi-active damper
has no negative yield force or damping) and ``x_scale`` set to the parameters'
magnitudes. Start values come from a grid over (a, k0), on which the remaining
parameters enter linearly and are solved exactly (variable projection), so the
fit needs no user guess.

Confidence intervals are from the Jacobian at the solution,
cov = s^2 (J^T J)^-1 with s^2 = SSE / (N - p), and Student-t quantiles. They
assume white residuals. Loops that the model cannot follow leave correlated
residuals; the lag-1 autocorrelation rho1 is reported, and with it an AR(1)
inflation factor sqrt((1 + rho1) / (1 - rho1)) for the intervals.
"""
from __future__ import annotations

from .._files import save_figure_atomic as _save_figure_atomic

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import stats
from scipy.optimize import least_squares, lsq_linear

from .._jsonutil import clean
from ..errors import ParameterError
from .._validate import finite_array
from ..damper import sigmoid_force
from ..mathfn import tanh
from ..params import SigmoidDamper

__all__ = ["Estimate", "CurrentFit", "SigmoidFit", "IdentificationResult", "fit_sigmoid",
           "velocity_model",
           "group_currents", "plot_loops", "JOINT_PARAMETERS", "PER_CURRENT_PARAMETERS"]

JOINT_PARAMETERS = ("a", "k0", "f0", "b1", "b2", "c1", "c2")
PER_CURRENT_PARAMETERS = ("a", "k0", "f0", "F0", "C0")
_UNITS = {"a": "s/m", "k0": "1/s", "f0": "N", "b1": "N/A", "b2": "N s/(m A)", "c1": "N",
          "c2": "N s/m", "F0": "N", "C0": "N s/m"}
_A_GRID = np.logspace(0.5, 4.5, 17)          # s/m; Table 3 has 843.72
_K0_GRID = np.array([0.0, 0.1, 0.3, 1.0, 3.0, 10.0])    # 1/s; Table 3 has 0.31
_MISMATCH_RHO = 0.5


#: JSON keys of the per-current quality rows (NRMSE and R^2 are dimensionless).
_QUALITY_KEYS = {"current": "current_A", "rmse": "rmse_N"}


@dataclass(frozen=True)
class Estimate:
    """A fitted parameter with its standard error and confidence interval (SI units)."""

    name: str
    value: float
    stderr: float
    ci_low: float
    ci_high: float
    unit: str

    def to_dict(self) -> dict:
        return {k: _json(getattr(self, k)) for k in ("name", "value", "stderr", "ci_low", "ci_high", "unit")}


@dataclass(frozen=True)
class CurrentFit:
    """Eq. 1 fitted at one constant current (stage one of the two-stage fit).

    Attributes
    ----------
    current : float
        Mean current of the group [A].
    n : int
        Samples in the group.
    estimates : dict of str to Estimate
        a, k0, f0, F0, C0.
    rmse, nrmse, r2 : float
        Fit quality on this group (NRMSE = RMSE / force range).
    success, status, message
        Optimiser outcome.
    """

    current: float
    n: int
    estimates: dict
    rmse: float
    nrmse: float
    r2: float
    success: bool
    status: str
    message: str

    def to_dict(self) -> dict:
        return {"current_A": self.current, "n": self.n, "rmse_N": _json(self.rmse),
                "nrmse": _json(self.nrmse), "r2": _json(self.r2), "success": self.success,
                "status": self.status, "message": self.message,
                "estimates": {k: e.to_dict() for k, e in self.estimates.items()}}


@dataclass(frozen=True)
class SigmoidFit:
    """A complete Eq. 1-2 model fitted to loops at several currents.

    Attributes
    ----------
    method : {"joint", "per-current"}
    damper : SigmoidDamper
        The fitted model (``max_current`` as given to :func:`fit_sigmoid`).
    estimates : dict of str to Estimate
        a, k0, f0, b1, b2, c1, c2 with confidence intervals.
    quality : tuple of dict
        Per current: current, n, rmse, nrmse, r2 of *this* model.
    rmse, nrmse, r2 : float
        Over all samples (NRMSE = RMSE / overall force range).
    rho1 : float
        Lag-1 autocorrelation of the residuals (within each current, pooled).
    ci_inflation : float
        sqrt((1 + rho1) / (1 - rho1)) for rho1 > 0, else 1: multiply the
        interval half-widths by it for an AR(1) allowance.
    mismatch : bool
        True when rho1 > 0.5: the residuals are structure, not noise, and the
        model does not describe the loops' shape (the intervals understate
        the uncertainty).
    per_current : tuple of CurrentFit
        Stage-one fits (two-stage method only).
    success, status, message
    """

    method: str
    damper: SigmoidDamper
    estimates: dict
    quality: tuple
    rmse: float
    nrmse: float
    r2: float
    rho1: float
    ci_inflation: float
    mismatch: bool
    per_current: tuple
    success: bool
    status: str
    message: str

    def to_dict(self) -> dict:
        return {"method": self.method, "damper": self.damper.to_dict(),
                "estimates": {k: e.to_dict() for k, e in self.estimates.items()},
                "quality": [{_QUALITY_KEYS.get(k, k): _json(v) for k, v in q.items()} for q in self.quality],
                "rmse_N": _json(self.rmse), "nrmse": _json(self.nrmse), "r2": _json(self.r2),
                "rho1": _json(self.rho1), "ci_inflation": _json(self.ci_inflation),
                "mismatch": self.mismatch,
                "per_current": [c.to_dict() for c in self.per_current],
                "success": self.success, "status": self.status, "message": self.message}


@dataclass(frozen=True)
class IdentificationResult:
    """Both fits, which one is better, and the data they were fitted to.

    Attributes
    ----------
    joint, two_stage : SigmoidFit
    best : {"joint", "per-current"}
        The fit with the lower overall error (the joint fit unless it failed).
    reason : str
        Why, with the numbers.
    damper : SigmoidDamper
        ``best``'s model: the one to write back.
    stage_one_rmse : float
        RMSE [N] of Eq. 1 fitted freely at each current (5 parameters per
        current): the floor for any Eq. 1-2 model on these data.
    displacement, velocity, force, current : ndarray
        The data (SI units), kept for plots.
    groups : tuple of float
        The current levels found [A].
    success, status, message
    """

    joint: SigmoidFit
    two_stage: SigmoidFit
    best: str
    reason: str
    damper: SigmoidDamper
    stage_one_rmse: float
    displacement: np.ndarray = field(repr=False)
    velocity: np.ndarray = field(repr=False)
    force: np.ndarray = field(repr=False)
    current: np.ndarray = field(repr=False)
    groups: tuple
    success: bool
    status: str
    message: str

    @property
    def fit(self) -> SigmoidFit:
        return self.joint if self.best == "joint" else self.two_stage

    def to_dict(self) -> dict:
        return {"best": self.best, "reason": self.reason, "damper": self.damper.to_dict(),
                "stage_one_rmse_N": _json(self.stage_one_rmse),
                "group_currents_A": list(self.groups), "joint": self.joint.to_dict(),
                "two_stage": self.two_stage.to_dict(), "success": self.success,
                "status": self.status, "message": self.message}


_json = clean   # the package's one JSON cleaner (NaN -> None)


# --------------------------------------------------------------------------- helpers

def group_currents(current: np.ndarray, tolerance: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """Cluster samples by constant current.

    Sorted distinct currents closer than ``tolerance`` [A] form one level.

    Returns
    -------
    levels : ndarray (m,)
        Mean current of each level [A].
    labels : ndarray of int (n,)
        Level index of each sample.
    """
    c = np.asarray(current, dtype=float)
    order = np.argsort(c, kind="stable")
    cs = c[order]
    breaks = np.flatnonzero(np.diff(cs) > tolerance) + 1
    labels_sorted = np.zeros(c.size, dtype=int)
    for b in breaks:
        labels_sorted[b:] += 1
    labels = np.empty_like(labels_sorted)
    labels[order] = labels_sorted
    levels = np.array([c[labels == j].mean() for j in range(labels_sorted[-1] + 1)])
    return levels, labels


def _quality(force, model, labels, levels):
    rows = []
    for j, level in enumerate(levels):
        m = labels == j
        rows.append(_metrics(force[m], model[m]) | {"current": float(level), "n": int(m.sum())})
    return tuple(rows)


def _metrics(force, model):
    res = force - model
    rmse = float(np.sqrt(np.mean(res ** 2)))
    span = float(np.ptp(force))
    sst = float(np.sum((force - force.mean()) ** 2))
    return {"rmse": rmse, "nrmse": rmse / span if span > 0 else float("nan"),
            "r2": 1.0 - float(np.sum(res ** 2)) / sst if sst > 0 else float("nan")}


def _rho1(res, labels):
    num = den = 0.0
    for j in np.unique(labels):
        r = res[labels == j]
        r = r - r.mean()
        if r.size < 3:
            continue
        num += float(np.dot(r[1:], r[:-1]))
        den += float(np.dot(r, r))
    return num / den if den > 0 else 0.0


def _estimates(names, x, jac, residuals, confidence):
    n, p = jac.shape
    dof = max(n - p, 1)
    s2 = float(np.dot(residuals, residuals)) / dof
    cov = s2 * np.linalg.pinv(jac.T @ jac)
    # pinv gives a direction the data do not constrain (a Jacobian column of zeros,
    # or collinear columns) zero variance: a point "interval" for a parameter the
    # fit cannot see. Such parameters get an infinite standard error instead.
    norms = np.linalg.norm(jac, axis=0)
    scaled = jac / np.where(norms > 0, norms, 1.0)
    _, sv, vt = np.linalg.svd(scaled, full_matrices=False)
    null = vt[(sv <= 1e-10 * max(float(sv[0]), 1e-300)) | ~np.isfinite(sv)]
    blind = (norms == 0) | (np.abs(null) > 1e-8).any(axis=0) if null.size else norms == 0
    q = float(stats.t.ppf(0.5 + confidence / 2.0, dof))
    out = {}
    for i, name in enumerate(names):
        se = math.inf if blind[i] else float(math.sqrt(max(cov[i, i], 0.0)))
        out[name] = Estimate(name, float(x[i]), se, float(x[i] - q * se), float(x[i] + q * se),
                             _UNITS[name])
    return out, cov


def _pd(a, k0, f0, b1, b2, c1, c2, max_current=2.0):
    return np.array([a, k0, f0, b1, b2, c1, c2, max_current], dtype=float)


def _regressors_joint(a, k0, x, v, i):
    w = v + k0 * x
    th = tanh(0.5 * a * w)
    # F = f0 + b1 I th + b2 I w + c1 th + c2 w   (Eq. 1 with Eq. 2; columns f0, b1, b2, c1, c2)
    return np.column_stack([np.ones_like(w), i * th, i * w, th, w])


def _regressors_single(a, k0, x, v):
    w = v + k0 * x
    return np.column_stack([np.ones_like(w), tanh(0.5 * a * w), w])   # f0, F0, C0


def _grid_start(build, force, nonneg):
    """Best (a, k0) on the grid, the linear parameters by bounded linear least squares.

    Given (a, k0), Eq. 1-2 are linear in the remaining parameters (variable
    projection); ``nonneg`` lists the columns constrained to be >= 0.
    """
    best = None
    for a in _A_GRID:
        for k0 in _K0_GRID:
            X = build(a, k0)
            lb = np.full(X.shape[1], -np.inf)
            lb[nonneg] = 0.0
            sol = lsq_linear(X, force, bounds=(lb, np.inf), method="bvls")
            sse = float(np.sum((X @ sol.x - force) ** 2))
            if best is None or sse < best[0]:
                best = (sse, a, k0, sol.x)
    return best


def velocity_model(displacement, velocity, force, current, *,
                   max_current: float = 2.0) -> SigmoidDamper:
    """A quick Eq. 1-2 model for *predicting* force along the measured motion.

    (a, k0) from a grid, the other five parameters by bounded linear least
    squares; no nonlinear refinement and no confidence intervals. Used by the
    response-time analysis to remove the velocity-dependent force, where only
    the prediction on the measured (x, v) matters -- also when, as on a
    constant-velocity triangular stroke, F0 and C0 cannot be told apart.
    """
    x, v, f, i = (np.asarray(a, dtype=float) for a in (displacement, velocity, force, current))
    _, a, k0, (f0, b1, b2, c1, c2) = _grid_start(
        lambda a, k0: _regressors_joint(a, k0, x, v, i), f, [1, 2, 3, 4])
    return SigmoidDamper(a=float(a), k0=float(k0), f0=float(f0), b1=float(b1), b2=float(b2),
                         c1=float(c1), c2=float(c2), max_current=float(max_current))


def _scale(x0, floor):
    return np.maximum(np.abs(x0), floor)


# --------------------------------------------------------------------------- fits

def _fit_one_current(x, v, f, level, confidence):
    start = _grid_start(lambda a, k0: _regressors_single(a, k0, x, v), f, [1, 2])
    _, a0, k00, (f00, F00, C00) = start
    x0 = np.array([a0, k00, f00, F00, C00])

    def resid(p):
        return sigmoid_force(0.0, x, v, _pd(p[0], p[1], p[2], 0.0, 0.0, p[3], p[4])) - f

    lb = [1e-3, 0.0, -np.inf, 0.0, 0.0]
    ub = [1e6, 1e3, np.inf, np.inf, np.inf]
    x0 = np.clip(x0, lb, ub)
    sol = least_squares(resid, x0, bounds=(lb, ub), method="trf", jac="3-point",
                        x_scale=_scale(x0, np.array([10.0, 0.1, 10.0, 10.0, 10.0])), max_nfev=500)
    est, _ = _estimates(PER_CURRENT_PARAMETERS, sol.x, sol.jac, sol.fun, confidence)
    met = _metrics(f, f + sol.fun)
    return CurrentFit(float(level), int(f.size), est, met["rmse"], met["nrmse"], met["r2"],
                      bool(sol.success), "ok" if sol.success else "failed", sol.message)


def _linear_law(I, y, se):
    """Weighted fit y = slope I + intercept; returns (slope, intercept, cov)."""
    w = 1.0 / np.maximum(se, 1e-12 * max(np.max(np.abs(y)), 1.0)) ** 2
    X = np.column_stack([I, np.ones_like(I)])
    XtW = X.T * w
    cov = np.linalg.pinv(XtW @ X)
    coef = cov @ (XtW @ y)
    m = I.size
    if m > 2:        # Birge ratio: widen if the points scatter beyond their errors
        chi2 = float(np.sum(w * (y - X @ coef) ** 2)) / (m - 2)
        cov = cov * max(chi2, 1.0)
    return coef[0], coef[1], cov


def _weighted_mean(values, se):
    w = 1.0 / np.maximum(se, 1e-12) ** 2
    mean = float(np.sum(w * values) / np.sum(w))
    var = 1.0 / float(np.sum(w))
    if values.size > 1:
        chi2 = float(np.sum(w * (values - mean) ** 2)) / (values.size - 1)
        var *= max(chi2, 1.0)
    return mean, math.sqrt(var)


def _finish(method, pvec, estimates, x, v, f, i, labels, levels, max_current, per_current,
            success, status, message):
    b1, b2, c1, c2 = (max(pvec[k], 0.0) for k in (3, 4, 5, 6))
    damper = SigmoidDamper(a=float(max(pvec[0], 1e-9)), k0=float(max(pvec[1], 0.0)),
                           f0=float(pvec[2]), b1=float(b1), b2=float(b2), c1=float(c1),
                           c2=float(c2), max_current=float(max_current))
    model = sigmoid_force(i, x, v, damper.as_array())
    res = f - model
    overall = _metrics(f, model)
    rho = _rho1(res, labels)
    infl = math.sqrt((1 + rho) / (1 - rho)) if 0 < rho < 1 else (1.0 if rho <= 0 else float("inf"))
    mismatch = rho > _MISMATCH_RHO
    if mismatch:
        message = (f"{message}; residuals are strongly correlated (rho1 = {rho:.2f}): the "
                   "Sigmoid model misses part of the loops' shape, and the confidence "
                   f"intervals understate the uncertainty (AR(1) factor {infl:.1f})")
    return SigmoidFit(method, damper, estimates, _quality(f, model, labels, levels),
                      overall["rmse"], overall["nrmse"], overall["r2"], rho, infl, mismatch,
                      tuple(per_current), success, status, message)


def _fit_two_stage(x, v, f, i, labels, levels, confidence, max_current):
    fits = []
    for j, level in enumerate(levels):
        m = labels == j
        fits.append(_fit_one_current(x[m], v[m], f[m], level, confidence))
    I = np.array([c.current for c in fits])
    get = lambda name: (np.array([c.estimates[name].value for c in fits]),
                        np.array([c.estimates[name].stderr for c in fits]))
    q = float(stats.norm.ppf(0.5 + confidence / 2.0))
    est = {}
    for name in ("a", "k0", "f0"):
        mean, se = _weighted_mean(*get(name))
        est[name] = Estimate(name, mean, se, mean - q * se, mean + q * se, _UNITS[name])
    for slope_name, icpt_name, src in (("b1", "c1", "F0"), ("b2", "c2", "C0")):
        slope, icpt, cov = _linear_law(I, *get(src))
        for name, val, var in ((slope_name, slope, cov[0, 0]), (icpt_name, icpt, cov[1, 1])):
            se = math.sqrt(max(var, 0.0))
            est[name] = Estimate(name, float(val), se, val - q * se, val + q * se, _UNITS[name])
    pvec = [est[n].value for n in JOINT_PARAMETERS]
    ok = all(c.success for c in fits)
    bad = [p for p in ("b1", "b2", "c1", "c2") if est[p].value < 0]
    msg = "per-current Eq. 1 fits, then Eq. 2 by weighted linear least squares"
    if bad:
        msg += f"; {bad} came out negative and were clipped to 0 (F0 or C0 falls with current)"
    return _finish("per-current", pvec, est, x, v, f, i, labels, levels, max_current, fits,
                   ok, "ok" if ok else "failed", msg), pvec


def _fit_joint(x, v, f, i, labels, levels, confidence, max_current, extra_start=None):
    lb = np.array([1e-3, 0.0, -np.inf, 0.0, 0.0, 0.0, 0.0])
    ub = np.array([1e6, 1e3, np.inf, np.inf, np.inf, np.inf, np.inf])

    def resid(p):
        return sigmoid_force(i, x, v, _pd(*p)) - f

    start = _grid_start(lambda a, k0: _regressors_joint(a, k0, x, v, i), f, [1, 2, 3, 4])
    _, a0, k00, (f00, b10, b20, c10, c20) = start
    starts = [np.array([a0, k00, f00, b10, b20, c10, c20])]
    if extra_start is not None:
        starts.append(np.clip(np.asarray(extra_start, dtype=float), lb, ub))
    best = None
    for x0 in starts:
        x0 = np.clip(x0, lb, ub)
        sol = least_squares(resid, x0, bounds=(lb, ub), method="trf", jac="3-point",
                            x_scale=_scale(x0, np.array([10.0, 0.1, 10.0, 10.0, 10.0, 10.0, 10.0])),
                            max_nfev=700)
        if best is None or sol.cost < best.cost:
            best = sol
    est, _ = _estimates(JOINT_PARAMETERS, best.x, best.jac, best.fun, confidence)
    active = [JOINT_PARAMETERS[k] for k in np.flatnonzero(best.active_mask)]
    msg = f"joint Eq. 1-2 fit ({best.nfev} evaluations)"
    if active:
        msg += f"; {active} at a bound (their intervals are one-sided in truth)"
    return _finish("joint", best.x, est, x, v, f, i, labels, levels, max_current, (),
                   bool(best.success), "ok" if best.success else "failed", msg)


#: Ranges a passenger-car damper test stays in (a mislabelled unit lands far outside):
#: peak force [N], peak stroke [m], peak stroke rate [m/s].
PLAUSIBLE_CAR_DAMPER = {"force": (20.0, 5e4), "displacement": (1e-4, 0.5), "velocity": (1e-3, 10.0)}


#: A peak this many times the plausible range's top is refused (no unit slip is that large).
ABSURD_FACTOR = 1e6


def _warn_if_implausible(x, v, f) -> None:
    """Warn when the record's peaks lie outside what a car damper does (a unit slip:
    kN read as N, mm read as m); the fit still runs. Refuse a peak beyond
    :data:`ABSURD_FACTOR` times that range, where the fit would overflow."""
    import warnings

    for name, data, unit, other in (("force", f, "N", "kN"), ("displacement", x, "m", "mm"),
                                    ("velocity", v, "m/s", "mm/s")):
        lo, hi = PLAUSIBLE_CAR_DAMPER[name]
        peak = float(np.max(np.abs(data))) if data.size else 0.0
        if peak > ABSURD_FACTOR * hi:    # the fit's sums of squares overflow: refused, not a page of warnings
            raise ParameterError(f"`{name}` peaks at {peak:.4g} {unit}, over {ABSURD_FACTOR:g} times the {hi:g} "
                                 f"{unit} of a car damper test: no unit slip is that large; the column holds "
                                 "corrupt values (or the wrong quantity): fix it before fitting")
        if not lo <= peak <= hi:
            warnings.warn(f"`{name}` peaks at {peak:.4g} {unit}, outside the {lo:g}-{hi:g} {unit} of a car "
                          f"damper test: check the column's unit (e.g. --unit {name}={other}); the fitted "
                          "model may be off by that factor", stacklevel=3)


def fit_sigmoid(displacement, velocity, force, current, *, confidence: float = 0.95,
                current_tolerance: float = 0.02, max_current: float | None = None,
                min_samples: int = 20) -> IdentificationResult:
    """Fit Eq. 1-2 to loops at several constant currents, two-stage and jointly.

    Parameters
    ----------
    displacement, velocity : array (n,)
        Damper stroke x [m] and stroke rate [m/s] (x = z_b - z_t; positive
        force resists extension).
    force : array (n,)
        Measured damper force [N].
    current : array (n,)
        Coil current [A], constant within each loop.
    confidence : float
        Level of the confidence intervals (default 0.95).
    current_tolerance : float
        Currents within this distance [A] form one level (:func:`group_currents`).
    max_current : float, optional
        ``max_current`` of the returned damper; default max(2 A, largest current).
    min_samples : int
        Fewest samples per current level.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    ValueError
        Arrays of different lengths, non-finite values, negative currents, fewer
        than two current levels (Eq. 2 needs two), a level with too few samples, or a
        constant force, velocity or displacement.
    """
    x = finite_array("displacement", displacement)
    v = finite_array("velocity", velocity)
    f = finite_array("force", force)
    i = finite_array("current", current)
    if not (x.shape == v.shape == f.shape == i.shape) or f.ndim != 1:
        raise ParameterError("`displacement`, `velocity`, `force` and `current` must be 1-D arrays "
                         f"of one length (got {x.shape}, {v.shape}, {f.shape}, {i.shape})")
    if not 0 < confidence < 1:
        raise ParameterError(f"`confidence` must lie in (0, 1) (got {confidence})")
    if np.any(i < 0):
        raise ParameterError("`current` must be non-negative (A); the Sigmoid model's Eq. 2 "
                         "holds for 0-2 A")
    for name, a in (("force", f), ("velocity", v)):
        if a.size and float(np.ptp(a)) == 0.0:
            raise ParameterError(f"`{name}` has zero variance (every sample {a[0]:g}); the fit needs "
                                 f"a measured {name} that varies over the loops (NRMSE and R^2 would "
                                 "be undefined)")
    _warn_if_implausible(x, v, f)
    levels, labels = group_currents(i, current_tolerance)
    if levels.size < 2:
        raise ParameterError(f"`current` has a single level ({levels[0]:g} A); Eq. 2's linear laws "
                         "need loops at two or more currents")
    counts = np.bincount(labels)
    few = [f"{levels[j]:g} A ({counts[j]})" for j in range(levels.size) if counts[j] < min_samples]
    if few:
        raise ParameterError(f"`current` levels with fewer than {min_samples} samples: {few}; "
                         "record longer loops or raise `current_tolerance`")
    if np.ptp(v) == 0:
        raise ParameterError("`velocity` is constant; loops need a reversing stroke")
    if x.size and float(np.ptp(x)) == 0.0:
        # Eq. 1 sees x only through w = xdot + k0 x: a constant stroke leaves k0 unidentifiable
        # (zero: no effect at all; non-zero: barely told from f0), and a fit reported any k0 with a point interval.
        raise ParameterError(f"`displacement` has zero variance (every sample {x[0]:g} m); k0 of "
                             "w = xdot + k0 x cannot be identified: check the stroke column")
    i_used = levels[labels]          # the level, not its measurement noise
    max_current = float(max(2.0, levels.max()) if max_current is None else max_current)

    two_stage, pvec = _fit_two_stage(x, v, f, i_used, labels, levels, confidence, max_current)
    joint = _fit_joint(x, v, f, i_used, labels, levels, confidence, max_current, extra_start=pvec)

    # Stage one alone (5 free parameters per current) is the floor Eq. 1 can reach;
    # the gap to it is what Eq. 2's shared a, k0, f0 and linear laws cost.
    sse1 = sum(c.rmse ** 2 * c.n for c in two_stage.per_current)
    stage_one_rmse = math.sqrt(sse1 / f.size)
    if joint.success and joint.rmse <= two_stage.rmse * (1 + 1e-9):
        best = "joint"
        spread = {p: np.ptp([c.estimates[p].value for c in two_stage.per_current])
                  for p in ("a", "k0", "f0")}
        reason = (f"joint fit RMSE {joint.rmse:.4g} N (NRMSE {joint.nrmse:.4f}) <= two-stage "
                  f"{two_stage.rmse:.4g} N (NRMSE {two_stage.nrmse:.4f}): it fits the seven "
                  "parameters the simulator uses to all samples at once and shares a, k0, f0 "
                  "across currents as Eq. 1-2 assume, whereas the two-stage fit averages "
                  f"per-current values that spread by a: {spread['a']:.4g} s/m, k0: "
                  f"{spread['k0']:.3g} 1/s, f0: {spread['f0']:.3g} N. Eq. 1 fitted freely at "
                  f"each current reaches {stage_one_rmse:.4g} N; the difference to the joint "
                  "fit is the price of Eq. 2's structure")
    else:
        best = "per-current"
        reason = (f"two-stage fit RMSE {two_stage.rmse:.4g} N < joint {joint.rmse:.4g} N "
                  f"(joint status: {joint.status}: {joint.message})")
    result = joint if best == "joint" else two_stage
    ok = joint.success or two_stage.success
    return IdentificationResult(joint, two_stage, best, reason, result.damper, stage_one_rmse,
                                x, v, f, i_used, tuple(float(l) for l in levels), ok,
                                "ok" if ok else "failed", result.message)


# --------------------------------------------------------------------------- plot

def plot_loops(result: IdentificationResult, path, *, title: str | None = None):
    """Measured against fitted loops, force-displacement and force-velocity (PNG etc.).

    Uses matplotlib's Agg backend; returns the path written.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fit = result.fit
    x, v, f, i = result.displacement, result.velocity, result.force, result.current
    levels, labels = group_currents(i)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.5), constrained_layout=True)
    cmap = plt.get_cmap("viridis")
    pd = fit.damper.as_array()
    for j, level in enumerate(levels):
        m = labels == j
        col = cmap(j / max(len(levels) - 1, 1))
        model = sigmoid_force(i[m], x[m], v[m], pd)
        q = fit.quality[j]
        ax1.plot(1e3 * x[m], f[m], ".", ms=2, color=col, alpha=0.5)
        ax1.plot(1e3 * x[m], model, "-", lw=1.2, color=col, label=f"{level:.2f} A")
        ax2.plot(v[m], f[m], ".", ms=2, color=col, alpha=0.5)
        ax2.plot(v[m], model, "-", lw=1.2, color=col,
                 label=f"{level:.2f} A: NRMSE {q['nrmse']:.3f}, R² {q['r2']:.3f}")
    ax1.set_xlabel("displacement [mm]")
    ax1.set_ylabel("force [N]")
    ax2.set_xlabel("velocity [m/s]")
    ax1.set_title("force-displacement (dots measured, lines fitted)")
    ax2.set_title("force-velocity")
    ax1.legend(fontsize=8)
    ax2.legend(fontsize=7)
    fig.suptitle(title or f"Sigmoid model Eq. 1-2, {fit.method} fit (NRMSE {fit.nrmse:.3f})")
    _save_figure_atomic(fig, path, dpi=110)
    plt.close(fig)
    return path
