"""Kalman observer of the quarter car with the road as a shaping-filter state.

Model (continuous time, then zero-order-hold at the sample time ``T``)::

    xi = [x (Eq. 4), z_r, b_body, b_wheel]
    dx      = A x + B u + E z_r                     (Eq. 4, corrected B; model.py)
    dz_r    = -a z_r + b w                          (the ISO 8608 road of roads.py:
                                                     a = 2 pi n00 v, b = 2 pi n0 sqrt(G_d(n0) v),
                                                     w white of unit one-sided PSD)
    db_body = w_b,  db_wheel = w_w                  (accelerometer biases: random walks)
    y       = [ddz_b + b_body, ddz_t + b_wheel, z_b - z_t] + v

with ``ddz_b = C_1 x + D_1 u`` (Eq. 4) and ``ddz_t = ddz_b - d(dz_b - dz_t)/dt``.
``u`` is the *applied*-force estimate: the Sigmoid damper (Eq. 1-2) at the
current the controller commanded ``tau`` ago (through the actuator lag), at the
estimated stroke and stroke rate; its error is process noise of standard
deviation ``force_noise`` held over a sample.

Noise: ``w`` has two-sided intensity 1/2 (one-sided PSD 1, roads.py), so the
road row carries ``b^2 / 2``; the bias walks ``bias_walk^2``. ``Q_d`` is the
exact (Van Loan) discretisation; ``R = diag(sigma^2)`` from the sensors
(:meth:`SensorSet.noise_std`). The steady-state prior covariance solves the
filter DARE (:func:`scipy.linalg.solve_discrete_are`); the time-varying filter
propagates the same Riccati recursion sample by sample (:mod:`.observer`).

Accelerometer bias: a constant offset would otherwise be read as a static
force (a body acceleration with no deflection to match), so both biases are
estimated states; they are observable because the stroke is measured and the
spring force it implies fixes the mean accelerations to zero.

What the observer does not model: the sensors' low-pass (a phase lag of
f / f_c rad, 0.01 rad at 10 Hz for a 1 kHz corner), the force-reading
delay of Eq. 3 (it assumes the current reading), and the road model's class
and speed are design parameters, not estimated.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.linalg import expm, solve_discrete_are

from .._validate import plausible
from ..errors import ParameterError
from ..model import state_space
from ..params import Vehicle
from ..roads import ISO8608_CLASSES
from ..estimation import observer as ob
from .sensors import SensorSet

__all__ = ["KalmanObserver", "ObserverDesign", "design_observer", "road_shaping_filter",
           "STATE_NAMES", "TRACK_CROSSOVER_HZ"]

STATE_NAMES = ("z_b", "z_b - z_t", "dz_b", "dz_b - dz_t", "z_r", "b_body", "b_wheel")

#: Default crossover [Hz] of the estimated wheelbase track's wheel-height filter
#: (:attr:`KalmanObserver.track_crossover`). Set on road seeds 0-4
#: (examples/vehicle_full.toml, MR dampers replacing c_s, ISO C harmonic road with
#: coherent tracks, 20 m/s, 28 ms, ``mpc`` at every corner, 5 s, metrics from 1 s,
#: the vehicle engine's default observer): rear a_b RMS with the window over without
#: it 0.8471x / 0.8441x / 0.8449x / 0.8521x at 0.1 / 0.2 / 0.3 / 1 Hz, pitch 0.884x /
#: 0.883x / 0.885x / 0.892x; with the observer's road estimate as the track 0.8715x,
#: pitch 0.903x (without the body-velocity filter: 0.8687x / 0.8681x / 0.8670x /
#: 0.8678x and 0.885x).
TRACK_CROSSOVER_HZ = 0.2


def road_shaping_filter(road_class: str, speed: float, n0: float = 0.1, n00: float = 0.011) -> tuple[float, float]:
    """(a [1/s], b [m/sqrt(s)]) of ``dz_r = -a z_r + b w`` for an ISO 8608 class at
    ``speed`` [m/s] -- the filtered-white-noise road of :class:`mrsuspension.roads.FilteredNoiseRoad`."""
    if road_class not in ISO8608_CLASSES:
        raise ParameterError(f"`road_class` must be one of {', '.join(ISO8608_CLASSES)} (got {road_class!r})")
    return 2 * math.pi * n00 * speed, 2 * math.pi * n0 * math.sqrt(ISO8608_CLASSES[road_class] * speed)


@dataclass(frozen=True)
class KalmanObserver:
    """Settings of the Kalman observer (the design is :func:`design_observer`).

    Parameters
    ----------
    kind : {"steady", "time_varying"}
        Steady-state gain from the DARE, or the gain of the Riccati recursion
        started from ``initial_std``.
    road_class : str
        ISO 8608 class of the road model ("A".."H"). Default "B".
    speed : float
        Vehicle speed of the road model [m/s]. Default 20 m/s.
    force_noise : float
        Standard deviation [N] of the applied-force estimate's error, held over
        a sample. Default 100 N (ours: about the Sigmoid force spread of a
        sample of lag and a 10 % model error at 1 kN).
    bias_walk : float
        Intensity of the bias random walks [(m/s^2)/sqrt(s)]. Default 0.01.
    body_acc_model_std : float
        Standard deviation [m/s^2] of the model's error in the body acceleration,
        added in quadrature to the body accelerometer's noise in the design only
        (R of the filter and the innovation bound of the health check; the
        simulated readings keep the sensor's noise). Default 0: the quarter
        car, whose model is the plant. A vehicle corner's quarter car misses
        the other corners' forces on the rigid body (about 0.5-1 m/s^2 on ISO C
        at 20 m/s); :func:`mrsuspension.vehicle.run_vehicles` sets its own default.
    initial_std : 7 floats
        Standard deviations of the initial estimate (zero) in the order of
        :data:`STATE_NAMES` [m, m, m/s, m/s, m, m/s^2, m/s^2]; the
        time-varying filter starts from them.
    track_crossover : float or None
        Crossover frequency [Hz] of the road a vehicle's front corner gives
        its rear corner's estimated wheelbase track
        (:func:`mrsuspension.estimation.sample.track_point`): the wheel
        accelerometer double integrated above it, the observer's wheel height
        below it, less the observer's tyre deflection. None: the observer's
        road estimate (``z_r``), which follows the road's shape at about 0.6x
        its height. The observer's own estimates do not depend on it.
        Default 0.2 Hz (:data:`TRACK_CROSSOVER_HZ`).
    body_velocity_crossover : float or None
        Crossover frequency [Hz] of the body velocity a vehicle corner's law
        reads (:func:`mrsuspension.estimation.sample.body_velocity`): the body
        accelerometer integrated above it, the observer's body velocity below
        it. None (default): the observer's estimate. The vehicle engine's
        default observer sets
        :data:`mrsuspension.vehicle.engine.VEHICLE_BODY_VELOCITY_CROSSOVER_HZ` on a
        half or full car. The observer's own estimates do not depend on it.
        The quarter car's sensed loop
        (:func:`mrsuspension.sensing.closed_loop.simulate_sensed`) refuses it:
        its laws read the observer's estimate.
    """

    kind: Literal["steady", "time_varying"] = "steady"
    road_class: str = "B"
    speed: float = 20.0
    force_noise: float = 100.0
    bias_walk: float = 0.01
    body_acc_model_std: float = 0.0
    initial_std: tuple = (0.02, 0.02, 0.1, 0.1, 0.02, 0.5, 0.5)
    track_crossover: float | None = TRACK_CROSSOVER_HZ
    body_velocity_crossover: float | None = None

    def __post_init__(self) -> None:
        for name in ("track_crossover", "body_velocity_crossover"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
                                  or v <= 0):
                raise ParameterError(f"`{name}` must be a positive frequency in Hz or None (got {v!r})")
        if self.kind not in ("steady", "time_varying"):
            raise ParameterError(f"`kind` must be 'steady' or 'time_varying' (got {self.kind!r})")
        road_shaping_filter(self.road_class, 1.0)
        plausible("speed", self.speed, "road_model_speed")
        for name in ("force_noise", "bias_walk", "body_acc_model_std"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ParameterError(f"`{name}` must be a non-negative number (got {v!r})")
        std = np.asarray(self.initial_std, dtype=float)
        if std.shape != (ob.NX,) or not np.all(np.isfinite(std)) or np.any(std < 0):
            raise ParameterError(f"`initial_std` must be {ob.NX} non-negative numbers (got {self.initial_std!r})")
        object.__setattr__(self, "initial_std", tuple(std.tolist()))

    def with_(self, **changes) -> "KalmanObserver":
        from dataclasses import replace
        return replace(self, **changes)


@dataclass(frozen=True)
class ObserverDesign:
    """Matrices of a designed observer (discrete time, sample ``sample_time``).

    Attributes
    ----------
    Phi, Gamma, C, D : ndarray
        (7, 7), (7,), (3, 7), (3,): ``xi+ = Phi xi + Gamma u``, ``y = C xi + D u + v``.
    Q, R : ndarray
        (7, 7) process and (3,) measurement noise covariances.
    K : ndarray
        (7, 3) steady-state gain (``P C' (C P C' + R)^-1``).
    P_prior, P_post : ndarray
        (7, 7) steady-state covariances before and after the update.
    P0 : ndarray
        (7, 7) initial covariance of the time-varying filter.
    settings : KalmanObserver
    dare_residual : float
        Max ``|DARE residual|`` of ``P_prior`` re-checked with numpy (the certificate).
    spectral_radius : float
        Of the estimator error map ``(I - K C) Phi`` (< 1: the error converges).
    """

    Phi: np.ndarray
    Gamma: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    K: np.ndarray
    P_prior: np.ndarray
    P_post: np.ndarray
    P0: np.ndarray
    settings: KalmanObserver
    sample_time: float
    dare_residual: float
    spectral_radius: float

    def packed(self) -> np.ndarray:
        """The parameter vector ``op`` of :mod:`.observer` (steady gain)."""
        op = np.zeros(ob.OP_LEN)
        op[ob.O_PHI:ob.O_PHI + ob.NX * ob.NX] = self.Phi.ravel()
        op[ob.O_GAMMA:ob.O_GAMMA + ob.NX] = self.Gamma
        op[ob.O_C:ob.O_C + ob.NY * ob.NX] = self.C.ravel()
        op[ob.O_D:ob.O_D + ob.NY] = self.D
        op[ob.O_K:ob.O_K + ob.NX * ob.NY] = self.K.ravel()
        return op

    def packed_noise(self) -> np.ndarray:
        """``cq`` of :mod:`.observer`: Q (row-major) then the diagonal of R."""
        cq = np.zeros(ob.CQ_LEN)
        cq[ob.Q_Q:ob.Q_Q + ob.NX * ob.NX] = self.Q.ravel()
        cq[ob.Q_R:ob.Q_R + ob.NY] = self.R
        return cq

    def initial_covariance(self) -> np.ndarray:
        """``cov`` of :mod:`.observer` holding P0 as the first prior."""
        cov = np.zeros(ob.COV_LEN)
        cov[ob.C_P:ob.C_P + ob.NX * ob.NX] = self.P0.ravel()
        return cov


def _doubling_dare(a, b, q, r, tol: float = 1e-12, max_iter: int = 100) -> np.ndarray:
    """X of ``X = a' X a - a' X b (r + b' X b)^-1 b' X a + q`` (the DARE of
    :func:`scipy.linalg.solve_discrete_are`) by the structured doubling algorithm
    (quadratic convergence; Chu, Fan, Lin and Wang 2004)."""
    n = a.shape[0]
    A, G, H, eye = a.copy(), b @ np.linalg.solve(r, b.T), q.copy(), np.eye(n)
    for _ in range(max_iter):
        W = eye + G @ H
        V1 = np.linalg.solve(W, A)
        V2 = np.linalg.solve(W, G)
        G_next = G + A @ V2 @ A.T
        H_next = H + V1.T @ H @ A
        A = A @ V1
        G, H_prev, H = 0.5 * (G_next + G_next.T), H, 0.5 * (H_next + H_next.T)
        if np.max(np.abs(H - H_prev)) <= tol * np.max(np.abs(H)):
            return H
    raise np.linalg.LinAlgError(f"the doubling iteration did not converge in {max_iter} steps")


#: Largest relative DARE residual of a solution :func:`design_observer` keeps (the plausible
#: designs solve to 1e-4 or better; a solver that fails silently leaves 1 or more).
_DARE_RESIDUAL = 1e-3

#: The DARE solvers :func:`design_observer` tries, in order.
_DARE_SOLVERS = (solve_discrete_are,
                 lambda a, b, q, r: solve_discrete_are(a, b, q, r, balanced=False),
                 _doubling_dare)


def continuous_model(vehicle: Vehicle, road_a: float):
    """(A, B, C, D) of the augmented continuous model of this module's docstring."""
    ss = state_space(vehicle)
    A = np.zeros((ob.NX, ob.NX))
    A[:4, :4] = ss.A
    A[:4, 4] = ss.E[:, 0]
    A[4, 4] = -road_a
    B = np.zeros(ob.NX)
    B[:4] = ss.B[:, 0]
    C = np.zeros((ob.NY, ob.NX))
    C[0, :4] = ss.C[0]
    C[0, 5] = 1.0
    C[1, :] = A[2] - A[3]
    C[1, 6] = 1.0
    C[2, 1] = 1.0
    D = np.array([ss.D[0, 0], B[2] - B[3], 0.0])
    return A, B, C, D


def design_observer(vehicle: Vehicle, sensors: SensorSet, settings: KalmanObserver | None = None,
                    sample_time: float | None = None) -> ObserverDesign:
    """Discretise the observer model and solve its DARE.

    Parameters
    ----------
    vehicle : Vehicle
        The car the plant integrates (``passive_damping`` 0 when the MR damper
        replaces c_s: ``Scenario.plant_vehicle``).
    sensors : SensorSet
        Noise levels (R) and the sample time.
    settings : KalmanObserver, optional
    sample_time : float, optional
        Default the sensors' sample time; must equal it.

    Returns
    -------
    ObserverDesign

    Raises
    ------
    ParameterError
        If the sample times differ, or the DARE has no stabilising solution.
    """
    settings = settings or KalmanObserver()
    T = plausible("sample_time", sensors.sample_time if sample_time is None else sample_time, "sample_time")
    sensors.check_sample_time(T)
    a, b = road_shaping_filter(settings.road_class, settings.speed)
    A, B, C, D = continuous_model(vehicle, a)
    Qc = np.zeros((ob.NX, ob.NX))
    Qc[4, 4] = 0.5 * b * b
    Qc[5, 5] = Qc[6, 6] = settings.bias_walk ** 2
    n = ob.NX
    # Van Loan: expm([[-A, Qc], [0, A']] T) = [[., Phi^-1 Qd], [0, Phi']].
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = Qc
    M[n:, n:] = A.T
    F = expm(M * T)
    Phi = F[n:, n:].T
    Qd = Phi @ F[:n, n:]
    # ZOH input matrix.
    Mb = np.zeros((n + 1, n + 1))
    Mb[:n, :n] = A
    Mb[:n, n] = B
    Gamma = expm(Mb * T)[:n, n]
    Qd = 0.5 * (Qd + Qd.T) + settings.force_noise ** 2 * np.outer(Gamma, Gamma)
    R = np.array(sensors.noise_std()) ** 2
    R[0] = R[0] + settings.body_acc_model_std ** 2
    if np.any(R <= 0):
        zero = [c for c, r in zip(("body_acc", "wheel_acc", "deflection"), R) if r <= 0]
        raise ParameterError(f"sensor(s) {zero} have zero noise; give each a positive `noise_density` "
                             "(the Kalman gain needs R > 0)")
    Rm = np.diag(R)
    # The DARE is badly scaled (metres of road beside m/s^2 of bias, a road pole of 1e-5 per
    # sample): scipy's balanced solver fails on some plausible designs (ISO H at 62 m/s, 1 kHz)
    # that its unbalanced one or the doubling iteration solve. The first stabilising solution
    # is kept, so a design the balanced solver solves is unchanged.
    failure = ""
    for solve in _DARE_SOLVERS:
        try:
            P = solve(Phi.T, C.T, Qd, Rm)
        except (np.linalg.LinAlgError, ValueError) as exc:
            failure = failure or str(exc)
            continue
        if not np.all(np.isfinite(P)):
            continue
        P = 0.5 * (P + P.T)
        S = C @ P @ C.T + Rm
        K = np.linalg.solve(S, C @ P).T
        Ppost = P - K @ C @ P
        Ppost = 0.5 * (Ppost + Ppost.T)
        # Certificate: the DARE residual and the error map's spectral radius.
        res = Phi @ Ppost @ Phi.T + Qd - P
        residual = float(np.max(np.abs(res)) / max(1e-300, np.max(np.abs(P))))
        rho = float(np.max(np.abs(np.linalg.eigvals((np.eye(n) - K @ C) @ Phi))))
        if rho < 1.0 and residual <= _DARE_RESIDUAL:
            break
        failure = failure or (f"the error map's spectral radius is {rho:.6f} >= 1" if not rho < 1.0 else
                              f"its residual is {residual:.2g} of P")
    else:
        raise ParameterError(f"the observer's Riccati equation has no stabilising solution ({failure}); "
                             "check the sensors' noise and `force_noise`")
    P0 = np.diag(np.asarray(settings.initial_std) ** 2)
    return ObserverDesign(Phi=Phi, Gamma=Gamma, C=C, D=D, Q=Qd, R=R, K=K, P_prior=P, P_post=Ppost,
                          P0=P0, settings=settings, sample_time=T, dare_residual=residual,
                          spectral_radius=rho)
