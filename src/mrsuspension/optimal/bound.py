"""The clairvoyant optimal semi-active bound: the best commanded-current history for a known road.

The semi-active literature measures a controller against the best any
semi-active law could do with the same damper: the optimal control of the
damper current with the whole road known in advance (Savaresi et al.,
"Mixed sky-hook and ADD", ASME JDSMC 2007; Poussot-Vassal et al., "Survey
and performance evaluation on some automotive semi-active suspension
control methods", Annual Reviews in Control 2012). :func:`optimal_bound`
computes it for the car of Eq. 3-4, the Sigmoid damper of Eq. 1-2 with the
semi-active clip, the actuator's delay and lag, and a road record:

    minimise  J(I) = sum_s w_s mean(y_s^2)     over  I_j in [0, I_max]

with ``y_s`` the body acceleration (optionally Wk-weighted), the suspension
deflection, the tyre deflection and the tyre load, sampled as the engine's
running metrics sample them. The commanded current ``I_j`` is held over
controller sample ``j`` and reaches the damper ``delay`` later (the first
``delay`` seconds see the initial current, 0 A), through the lag.

Transcription
-------------
Direct multiple shooting at the controller sample (CasADi, Andersson et al.,
Math. Prog. Comp. 2019): one node state per sample, RK4 substeps of ``substep``
seconds inside each interval with the damper force at every stage, built
from the very functions the simulator steps (:mod:`._symbolic`), expanded
to SX and solved by IPOPT (Waechter & Biegler, Math. Prog. 2006) with exact
Hessians. The problem is non-convex (the Sigmoid damper and its clip): IPOPT
returns a local optimum, so it runs from several starts -- the current
histories of causal controllers (:data:`DEFAULT_STARTS`), optionally a
constant current -- and the best is kept and called "best found". Each start's own history is evaluated in the
same transcription and competes too, so the bound is never above the
controllers it started from (up to the transcription's discretisation,
which :func:`replay` measures by running the commanded history through the
simulator at its plant step).

``solver="fatrop"`` solves the same NLP with FATROP instead (Vanroye et al.,
IROS 2023; CasADi's ``fatrop`` plugin), reordered into stages
(:class:`_StageSolver`); IPOPT stays the default and the reference.
"""
from __future__ import annotations

import contextlib
import math
import os
import pickle
import select
import shutil
import signal
import tempfile
import time
import warnings
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..actuator import lag_gains
from ..errors import MrSuspensionError, ParameterError
from ..simulate import Scenario, kernel_available, simulate
from ._symbolic import IntervalSpec, casadi_numpy, interval_function, terminal_cost_function, wk_sections

__all__ = ["CostWeights", "BoundStart", "BoundResult", "BoundSolverError", "ReplayCheck",
           "optimal_bound", "prepare_bound", "replay", "gap_table", "DEFAULT_STARTS", "MAX_INTERVALS",
           "SIGNALS", "IPOPT_OPTIONS", "builtin_controllers", "controller_for", "jit_cache_dir"]

#: (weight name, metric key) of the signals a cost can weigh; SI units in the key.
SIGNALS = (("body_acc", "body_acc_rms_m_s2"), ("deflection", "deflection_rms_m"),
           ("tire_deflection", "tire_deflection_rms_m"), ("tire_load", "tire_load_rms_N"),
           ("body_acc_wk", "body_acc_weighted_rms_m_s2"))
_WEIGHT_NAMES = tuple(n for n, _ in SIGNALS)

#: Longest horizon in controller intervals (20 s at 1 ms): beyond it IPOPT's
#: sparse factorisation and the expanded SX graph outgrow a workstation.
MAX_INTERVALS = 20_000

#: Starts of the multi-start: the current histories of the two causal
#: controllers that gave the kept result on the training records (ISO B,
#: 20 m/s, 28 ms, layout replace, 5 s, seeds 0-4, ``python
#: benchmarks/bench_optimal.py starts 5``: skyhook 4 times, pred_lqr once;
#: a constant current and clipped LQR never, 0.3-1.3 % and 0.8-6.9 % above
#: the best). ``starts=["constant", "skyhook", "clipped_lqr", "pred_lqr"]``
#: is the earlier four-start set; "all" every registered law.
DEFAULT_STARTS = ("skyhook", "pred_lqr")

#: IPOPT's options of every solve. MUMPS's work space is 5 % above its analysis's
#: estimate instead of IPOPT's default 1000 %: the same factorisations and iterates
#: (IPOPT enlarges it and factorises again where MUMPS asks), a third less time in the
#: linear solver on the 5 s ISO-B record (``python benchmarks/bench_optimal.py ipopt``).
IPOPT_OPTIONS = {"print_level": 0, "sb": "yes", "mu_strategy": "adaptive", "mumps_mem_percent": 5}

#: IPOPT return statuses that end with a (locally) optimal point.
_SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


class BoundSolverError(MrSuspensionError, RuntimeError):
    """IPOPT ended no start with a solution; ``result`` holds the cheapest history found
    (an iterate or a start's own history)."""

    def __init__(self, message: str, result: "BoundResult"):
        super().__init__(message)
        self.result = result


@dataclass(frozen=True)
class CostWeights:
    """Weights of the bound's cost ``J = sum_s w_s mean(y_s^2)`` (SI units).

    Parameters
    ----------
    body_acc : float
        Weight of the body acceleration a_b [m/s^2] squared, [s^4/m^2].
    deflection : float
        Suspension deflection z_b - z_t [m], [1/m^2].
    tire_deflection : float
        Tyre deflection z_t - z_r [m], [1/m^2].
    tire_load : float
        Tyre dynamic load k_t (z_t - z_r) [N], [1/N^2].
    body_acc_wk : float
        ISO 2631-1 Wk-weighted body acceleration a_w [m/s^2], [s^4/m^2].

    With ``body_acc=1`` alone, sqrt(J) is the lowest a_b RMS any current
    history can reach.
    """

    body_acc: float = 1.0
    deflection: float = 0.0
    tire_deflection: float = 0.0
    tire_load: float = 0.0
    body_acc_wk: float = 0.0

    def __post_init__(self) -> None:
        for name in _WEIGHT_NAMES:
            v = getattr(self, name)
            try:
                v = float(v)
            except (TypeError, ValueError):
                raise ParameterError(f"`weight` {name} must be a number (got {v!r})") from None
            if not math.isfinite(v) or v < 0:
                raise ParameterError(f"`weight` {name} must be finite and >= 0 (got {v!r}); "
                                     "a cost weight cannot be negative")
            object.__setattr__(self, name, v)
        if not any(getattr(self, n) > 0 for n in _WEIGHT_NAMES):
            raise ParameterError("`weight`: at least one weight must be positive, e.g. body_acc=1")

    @classmethod
    def parse(cls, text: str) -> "CostWeights":
        """From ``"body_acc=1,deflection=0,tire_load=0"`` (unnamed signals weigh 0)."""
        values = {}
        for part in str(text).split(","):
            if not part.strip():
                continue
            name, sep, value = part.partition("=")
            name = name.strip()
            if not sep or name not in _WEIGHT_NAMES:
                raise ParameterError(f"`weight` {part.strip()!r} must be NAME=VALUE with NAME one of "
                                     f"{', '.join(_WEIGHT_NAMES)}")
            if name in values:
                raise ParameterError(f"`weight` {name} is given twice")
            try:
                values[name] = float(value)
            except ValueError:
                raise ParameterError(f"`weight` {name} must be a number (got {value.strip()!r})") from None
        if not values:
            raise ParameterError("`weight` is empty; give e.g. body_acc=1")
        return cls(**{n: values.get(n, 0.0) for n in _WEIGHT_NAMES})

    def as_tuple(self) -> tuple:
        return tuple(getattr(self, n) for n in _WEIGHT_NAMES)

    def to_dict(self) -> dict:
        return {n: getattr(self, n) for n in _WEIGHT_NAMES}

    def cost(self, metrics: dict) -> float:
        """``sum_s w_s rms_s^2`` from a metrics dict with the keys of :data:`SIGNALS`."""
        total = 0.0
        for (name, key), w in zip(SIGNALS, self.as_tuple()):
            if w > 0:
                v = metrics.get(key)
                if v is None:
                    return math.nan
                total += w * float(v) ** 2
        return total


@dataclass(frozen=True)
class BoundStart:
    """One start of the multi-start.

    Attributes
    ----------
    name : str
        "constant" or a controller name.
    start_cost : float
        Cost of the start's own history in the transcription.
    cost : float
        Cost of IPOPT's last iterate from this start.
    status : str
        IPOPT's return status (``casadi.nlpsol.stats()["return_status"]``).
    success : bool
    iterations : int
    solve_s : float
        Wall time of this solve [s].
    """

    name: str
    start_cost: float
    cost: float
    status: str
    success: bool
    iterations: int
    solve_s: float

    def to_dict(self) -> dict:
        return {"name": self.name, "start_cost": self.start_cost, "cost": self.cost,
                "status": self.status, "success": self.success, "iterations": self.iterations,
                "solve_s": self.solve_s}


@dataclass(frozen=True)
class BoundResult:
    """The best found current history and its certificate.

    Attributes
    ----------
    success : bool
        At least one start ended with IPOPT's "Solve_Succeeded" or
        "Solved_To_Acceptable_Level".
    status : str
        IPOPT status of the kept solution (or of the best iterate), or
        "start_kept" when a start's own history beat every IPOPT result.
    message : str
    label : str
        "best found": a local optimum of a non-convex NLP, no global certificate.
    cost : float
        J of the kept history in the transcription.
    metrics : dict
        RMS of each signal in the transcription (keys of :data:`SIGNALS`).
    time : ndarray (N + 1,)
        Controller sample times [s].
    current : ndarray (N + 1,)
        *Commanded* current [A] per controller sample, before the delay (a
        force [N] with an ideal actuator); samples whose command arrives after
        the record hold the last effective value.
    applied : ndarray (N,)
        Command reaching the actuator in each interval (after the delay,
        before the lag; with a delay remainder, its value after the switch).
    states : ndarray (N + 1, 4)
        Node states [z_b, z_b - z_t, dz_b, dz_b - dz_t].
    starts : tuple of BoundStart
    best_start : str
    iterations : int
        IPOPT iterations of the kept solution.
    total_iterations : int
    solve_s : float
        Wall time of all solves, build included [s].
    weights : CostWeights
    scenario : Scenario
    settings : dict
        t_end_s, dt_s, control_dt_s, substep_s, delay_s, ideal_actuator, intervals, ...
    """

    success: bool
    status: str
    message: str
    cost: float
    metrics: dict
    time: np.ndarray
    current: np.ndarray
    applied: np.ndarray
    states: np.ndarray
    starts: tuple
    best_start: str
    iterations: int
    total_iterations: int
    solve_s: float
    weights: CostWeights
    scenario: Scenario
    settings: dict
    label: str = "best found"

    def raise_if_failed(self) -> "BoundResult":
        if not self.success:
            raise BoundSolverError(self.message, self)
        return self

    def to_dict(self) -> dict:
        return {"label": self.label, "success": self.success, "status": self.status,
                "message": self.message, "cost": self.cost, **self.metrics,
                "best_start": self.best_start, "iterations": self.iterations,
                "total_iterations": self.total_iterations, "solve_s": self.solve_s,
                "starts": [s.to_dict() for s in self.starts], "weights": self.weights.to_dict(),
                **self.settings}

    def write(self, out: str | Path) -> dict:
        """Write ``current.csv`` (``time,current``: the commanded current) and ``bound.npz``."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        csv = out / "current.csv"
        from .._files import save_npz, write_atomic
        write_atomic(csv, lambda fh: np.savetxt(fh, np.column_stack([self.time, self.current]),
                                                delimiter=",", header="time,current", comments="",
                                                fmt="%.10g"))
        npz = out / "bound.npz"
        save_npz(npz, time=self.time, current=self.current, applied=self.applied, states=self.states)
        return {"current_csv": str(csv), "npz": str(npz)}


def builtin_controllers() -> tuple[str, ...]:
    """Registered controller names that run with their defaults (all but open-loop and Python
    laws: :func:`mrsuspension.control.closed_loop_names`)."""
    from ..control import closed_loop_names
    return closed_loop_names()


def controller_for(name: str, delay: float):
    """Controller ``name`` with its defaults; a design delay set to the plant's ``delay``."""
    from ..control import make_controller
    ctrl = make_controller(name)
    if hasattr(ctrl, "design_delay"):
        ctrl = replace(ctrl, design_delay=delay)
    return ctrl


def _check_scenario(sc: Scenario) -> None:
    if not isinstance(sc, Scenario):
        raise ParameterError(f"`scenario` must be a mrsuspension.simulate.Scenario (got {type(sc).__name__})")
    if sc.delay_profile is not None:
        raise ParameterError("`scenario.delay_profile`: the bound needs a constant delay; "
                             "set `actuator.delay` instead")
    if sc.actuator.reading != "current":
        raise ParameterError("`actuator.reading` must be 'current' for the bound (the delayed-force "
                             "reading of Eq. 3 is not transcribed)")


def _whole(name: str, ratio: float) -> int:
    n = int(round(ratio))
    if n < 1 or abs(ratio - n) > 1e-6 * max(1.0, n):
        raise ParameterError(name)
    return n


def _grid(t_end: float, dt: float, control_dt: float, substep: float, delay: float):
    for nm, v in (("t_end", t_end), ("dt", dt), ("control_dt", control_dt), ("substep", substep)):
        if not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ParameterError(f"`{nm}` must be a positive number of seconds (got {v!r})")
    sub = _whole(f"`control_dt` ({control_dt:g} s) must be a whole multiple of `dt` ({dt:g} s)",
                 control_dt / dt)
    m = _whole(f"`substep` ({substep:g} s) must divide `control_dt` ({control_dt:g} s) into whole "
               "substeps", control_dt / substep)
    q = _whole(f"`substep` ({substep:g} s) must be a whole multiple of `dt` ({dt:g} s)", substep / dt)
    from ..simulate.scenario import whole_steps
    n_steps = whole_steps(t_end, dt)
    if n_steps % sub:
        raise ParameterError(f"`t_end` ({t_end:g} s) must be a whole number of controller samples "
                             f"({control_dt:g} s)")
    N = n_steps // sub
    if N > MAX_INTERVALS:
        raise ParameterError(f"`t_end` = {t_end:g} s is {N} controller intervals; the bound's NLP is "
                             f"limited to {MAX_INTERVALS} ({MAX_INTERVALS * control_dt:g} s at this "
                             "`control_dt`): shorten the record")
    delay_steps = int(round(delay / dt))
    if delay_steps % q:
        raise ParameterError(f"`delay` ({delay:g} s) must be a whole number of substeps "
                             f"({substep:g} s); choose a `substep` that divides it")
    dsub = delay_steps // q
    dq, r = divmod(dsub, m)
    if N - dq < 1:
        raise ParameterError(f"`t_end` ({t_end:g} s) must be longer than the delay ({delay:g} s): "
                             "no command would reach the damper")
    return sub, m, q, N, dq, r


def optimal_bound(scenario: Scenario, *, t_end: float, dt: float = 1e-4, control_dt: float = 1e-3,
                  substep: float = 5e-4, weights: CostWeights | str | None = None,
                  starts: Sequence[str] | None = None, constant_current: float | None = None,
                  max_iter: int = 1000, tol: float = 1e-6, clip_width: float = 1.0,
                  polish_iter: int = 0, jit: bool | None = None, cost_start: float = 0.0,
                  engine: str | None = None, workers: int | None = None, solver: str = "ipopt",
                  ipopt_options: dict | None = None, progress: Callable[[str], None] | None = None) -> BoundResult:
    """The best found commanded-current history for ``scenario``'s road, car, damper and actuator.

    Parameters
    ----------
    scenario : Scenario
        Road, vehicle, damper, actuator (constant delay, current reading,
        lag), layout (``passive_damping``), ``ideal_actuator`` and ``x0``;
        its controller is ignored.
    t_end : float
        Record length [s], a whole number of controller samples.
    dt : float
        Plant step of the simulator the starts and the replay run at [s].
    control_dt : float
        Controller sample [s]: one decision and one shooting node per sample.
    substep : float
        RK4 substep of the transcription [s]; divides ``control_dt``, a
        multiple of ``dt``, and divides the delay.
    weights : CostWeights or str, optional
        Default ``body_acc=1``.
    starts : sequence of str or "all", optional
        "constant" and controller names (:data:`DEFAULT_STARTS`; names not
        registered are skipped); "all": "constant" and every registered
        controller that runs with its defaults. With an ideal actuator only
        force laws fit.
    constant_current : float, optional
        Current of the "constant" start [A]; default I_max / 4 (0 N with an
        ideal actuator).
    max_iter, tol : IPOPT's iteration limit and tolerance.
    clip_width : float
        Width [W] of the smoothed semi-active clip the optimiser sees (0: the
        exact step). The clip ``F (F v >= 0)`` is a step in the dynamics that
        stalls a Newton method near every zero of the stroke rate; IPOPT
        therefore solves with the step replaced by 0.5 (1 + tanh(F v / width))
        and exact Hessians. Every returned history is then simulated in the
        exact transcription, and that exact cost is the one compared, kept and
        reported.
    polish_iter : int
        Quasi-Newton (L-BFGS) IPOPT iterations on the exact clip after the
        smoothed solve, kept where they lower the exact cost (0: none).
    jit : bool, optional
        Compile the NLP's functions with the C compiler (about 6x faster per
        IPOPT iteration here, for ~8 s of compiling; with IPOPT the compiled
        NLP is kept in :func:`jit_cache_dir` and loaded by a later bound of
        the same NLP instead of compiled again).
        Default: when ``gcc`` or ``cc`` is on the PATH; otherwise the functions
        are expanded to SX and interpreted.
    cost_start : float
        The means count the samples from this time [s] on (whole controller
        samples), like the simulator's ``metrics_start``: e.g. the settled
        cycles of a sine road.
    engine : {"numpy", "numba"}, optional
        Engine of the start simulations (numba when available).
    workers : int, optional
        Processes that solve the starts side by side (default: one per CPU
        this process may run on, at most one per start). The extra ones are
        forked after the NLP is built and solve the same NLP, so the result
        does not depend on ``workers``; where ``os.fork`` is missing, or a
        worker fails, the starts are solved here one after the other.
    solver : {"ipopt", "fatrop"}
        NLP solver of every start. "fatrop" solves the same NLP ordered stage by
        stage (:class:`_StageSolver`); measured on the 5 s ISO-B record of the
        README from the constant start it took more iterations (294 against
        219) and stopped at a local optimum 3.5 % above IPOPT's, so IPOPT
        stays the default.
    ipopt_options : dict, optional
        IPOPT options (name to str, int or float) over :data:`IPOPT_OPTIONS`,
        e.g. ``{"mumps_mem_percent": 1000}`` for IPOPT's default work space;
        ``max_iter``, ``tol`` and ``hessian_approximation`` are set by the
        bound and refused here.
    progress : callable, optional
        Called with one line per stage.

    Returns
    -------
    BoundResult
        ``success`` False (status named, the cheapest iterate or start history
        kept) when no start solved; :meth:`BoundResult.raise_if_failed` turns that into
        :class:`BoundSolverError`.

    Raises
    ------
    ParameterError
        For a bad weight, grid, delay or an over-long horizon, before any solve.
    """
    t0 = time.perf_counter()
    say = progress or (lambda msg: None)
    st = _setup(scenario, t_end=t_end, dt=dt, control_dt=control_dt, substep=substep, weights=weights,
                starts=starts, constant_current=constant_current, max_iter=max_iter, tol=tol,
                clip_width=clip_width, polish_iter=polish_iter, cost_start=cost_start, engine=engine,
                workers=workers, solver=solver, ipopt_options=ipopt_options)
    weights, solver, engine, names, settings = st.weights, st.solver, st.engine, st.names, st.settings
    N, m, dq, nfree, ideal, i_max, w_tuple = st.N, st.m, st.dq, st.nfree, st.ideal, st.i_max, st.w_tuple
    tr, main, smooth = st.transcriptions(clip_width)
    compiler = _compiler(jit)
    settings["jit"] = compiler is not None
    settings["ipopt_options"] = {**IPOPT_OPTIONS, **st.ipopt_options}
    settings["solver"] = solver
    # IPOPT's NLP (J / j_ref, j_ref its parameter) before the starts: it needs none of them.
    if solver == "ipopt":
        nlp_solver, polisher = st.ipopt_solvers(tr, main, smooth, max_iter=max_iter, tol=tol,
                                                polish_iter=polish_iter, compiler=compiler)
        say(f"bound: NLP built in {time.perf_counter() - t0:.1f} s")

    # Start histories from the simulator (commanded currents per controller sample).
    say(f"bound: {N} intervals x {m} RK4 substeps, {nfree} free commands; simulating starts {names}")
    histories = _start_histories(scenario, names, t_end, dt, control_dt, st.sub, st.constant_current, engine,
                                 nfree, explicit=starts is not None)
    start_data = []
    for name, u in histories:
        Xs, ms = tr.forward(u)
        start_data.append((name, u, Xs, float(np.dot(w_tuple, ms))))
    finite = [c for *_, c in start_data if np.isfinite(c)]
    j_ref = min(finite) if finite else 1.0
    lbu, ubu = (-np.inf, np.inf) if ideal else (0.0, i_max)
    if solver == "fatrop":   # FATROP's stage form takes j_ref as a constant
        nlp_solver, polisher = main.stage_solver(j_ref, {"max_iter": max_iter, "tol": tol}, compiler), None
        say(f"bound: NLP built in {time.perf_counter() - t0:.1f} s")
    say(f"bound: solving from {len(start_data)} start(s)"
        + (f" (smoothed clip, {clip_width:g} W, then {polish_iter} exact iterations)" if smooth else ""))

    def solve_start(item):
        name, u, Xs, c0 = item
        ts = time.perf_counter()
        u_opt, status, iters = main.solve(nlp_solver, Xs, u, lbu, ubu, j_ref)
        if polisher is not None:
            Xp, _ = tr.forward(u_opt)
            u_pol, st_pol, it_pol = tr.solve(polisher, Xp, u_opt, lbu, ubu, j_ref)
            iters += it_pol
            # Keep the polish only where it helps the exact cost (it may stop at its limit).
            if float(np.dot(w_tuple, tr.forward(u_pol)[1])) < float(np.dot(w_tuple, tr.forward(u_opt)[1])):
                u_opt = u_pol
        return u_opt, status, iters, time.perf_counter() - ts

    n_workers = _workers(workers, len(start_data))
    settings["workers"] = n_workers
    solved_starts = _map_starts(solve_start, start_data, n_workers, say)
    records = []
    candidates = []  # (cost, kind, name, u, status, success, iterations)
    for (name, u, Xs, c0), (u_opt, status, iters, solve_s) in zip(start_data, solved_starts):
        if not ideal:
            u_opt = np.clip(u_opt, 0.0, i_max)
        # The certificate: the returned history simulated again in the exact transcription.
        _, ms = tr.forward(u_opt)
        c = float(np.dot(w_tuple, ms))
        ok = status in _SOLVED and np.isfinite(c)
        rec = BoundStart(name=name, start_cost=c0, cost=c, status=status, success=ok,
                         iterations=iters, solve_s=solve_s)
        records.append(rec)
        say(f"bound: start {name}: J {c0:.6g} -> {c:.6g} ({status}, {iters} iterations, "
            f"{rec.solve_s:.1f} s)")
        if np.isfinite(c):
            candidates.append((c, "ipopt", name, u_opt, status, ok, iters))
        if np.isfinite(c0):
            candidates.append((c0, "start", name, u, "start_kept", True, 0))

    solved = [cd for cd in candidates if cd[1] == "ipopt" and cd[5]]
    any_solved = bool(solved)
    # Solved or not, the kept history is the cheapest of the iterates and the starts' own
    # histories: never above a start (without a solve it carries no certificate either way).
    pool = candidates
    if not pool:
        raise BoundSolverError("bound: no start gave a finite cost (every IPOPT run and start "
                               "history diverged)", None)  # type: ignore[arg-type]
    cost, kind, best_name, u_best, status, _, iters = min(pool, key=lambda cd: cd[0])
    Xs, ms = tr.forward(u_best)
    metrics = {key: float(math.sqrt(max(v, 0.0))) for (_, key), v in zip(SIGNALS, ms)}
    if w_tuple[4] == 0:
        metrics.pop("body_acc_weighted_rms_m_s2")
    metrics["cost"] = cost
    current = np.concatenate([u_best, np.full(N + 1 - nfree, u_best[-1])])
    applied = np.concatenate([np.zeros(dq), u_best])[:N]
    total_iters = sum(rc.iterations for rc in records)
    if any_solved:
        msg = (f"best found: J = {cost:.6g} from start {best_name!r} "
               f"({solver.upper() + ' ' + status if kind == 'ipopt' else 'its own history beat every ' + solver.upper() + ' result'}); "
               f"{sum(rc.success for rc in records)}/{len(records)} starts solved, "
               f"{total_iters} iterations in all")
    else:
        kept = "the best iterate" if kind == "ipopt" else "the start's own history, below every iterate,"
        msg = (f"{solver.upper()} solved no start (statuses: {', '.join(sorted({rc.status for rc in records}))}); "
               f"{kept} (J = {cost:.6g}, start {best_name!r}) is kept but carries no "
               "optimality certificate: raise `max_iter`, loosen `tol` or shorten the record")
    return BoundResult(success=any_solved, status=status, message=msg, cost=cost, metrics=metrics,
                       time=np.arange(N + 1) * control_dt, current=current, applied=applied,
                       states=Xs[:4].T.copy(), starts=tuple(records), best_start=best_name,
                       iterations=iters, total_iterations=total_iters,
                       solve_s=time.perf_counter() - t0, weights=weights, scenario=scenario,
                       settings=settings)


def prepare_bound(scenario: Scenario, *, t_end: float, dt: float = 1e-4, control_dt: float = 1e-3,
                  substep: float = 5e-4, weights: CostWeights | str | None = None, max_iter: int = 1000,
                  tol: float = 1e-6, clip_width: float = 1.0, polish_iter: int = 0, jit: bool | None = None,
                  cost_start: float = 0.0, ipopt_options: dict | None = None) -> float:
    """Build the IPOPT NLP that :func:`optimal_bound` with the same arguments solves, and
    compile it into the disk cache (:func:`jit_cache_dir`), without simulating anything.

    The NLP does not depend on the starts (its cost is J / j_ref with j_ref a parameter),
    so a process without a compiled simulator can build it: ``reproduce`` does while the
    simulator's kernel compiles, and the bound then loads it. The arguments are
    :func:`optimal_bound`'s (checked the same way).

    Returns
    -------
    float
        The build's wall time [s] (about a second when the NLP is in the cache already).
    """
    t0 = time.perf_counter()
    st = _setup(scenario, t_end=t_end, dt=dt, control_dt=control_dt, substep=substep, weights=weights,
                starts=None, constant_current=None, max_iter=max_iter, tol=tol, clip_width=clip_width,
                polish_iter=polish_iter, cost_start=cost_start, engine="numpy", workers=None, solver="ipopt",
                ipopt_options=ipopt_options)
    tr, main, smooth = st.transcriptions(clip_width)
    st.ipopt_solvers(tr, main, smooth, max_iter=max_iter, tol=tol, polish_iter=polish_iter,
                     compiler=_compiler(jit))
    return time.perf_counter() - t0


def _setup(scenario: Scenario, *, t_end: float, dt: float, control_dt: float, substep: float, weights,
           starts, constant_current, max_iter: int, tol: float, clip_width: float, polish_iter: int,
           cost_start: float, engine, workers, solver: str, ipopt_options) -> "_Setup":
    """The checks of :func:`optimal_bound`'s arguments and everything it builds from them
    before any simulation: grid, cost, the road's samples, the interval specification."""
    _check_scenario(scenario)
    if weights is None:
        weights = CostWeights()
    elif isinstance(weights, str):
        weights = CostWeights.parse(weights)
    elif not isinstance(weights, CostWeights):
        raise ParameterError(f"`weights` must be CostWeights or 'name=value,...' (got {weights!r})")
    if not (isinstance(cost_start, (int, float)) and math.isfinite(cost_start) and cost_start >= 0):
        raise ParameterError(f"`cost_start` must be a non-negative time in s (got {cost_start!r})")
    if not (isinstance(clip_width, (int, float)) and math.isfinite(clip_width) and clip_width >= 0):
        raise ParameterError(f"`clip_width` must be a non-negative power in W (got {clip_width!r})")
    for nm, v in (("max_iter", max_iter), ("polish_iter", polish_iter + 1)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ParameterError(f"`{nm}` must be a positive integer (got {v!r})")
    if not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol > 0):
        raise ParameterError(f"`tol` must be a positive number (got {tol!r})")
    _workers(workers, 1)   # refuses a bad `workers` before any work
    ipopt_options = _check_ipopt_options(ipopt_options)
    solver = _check_solver(solver)
    delay = scenario.actuator.delay
    sub, m, q, N, dq, r = _grid(t_end, dt, control_dt, substep, delay)
    ideal = bool(scenario.ideal_actuator)
    damper = scenario.damper
    i_max = damper.max_current
    if constant_current is None:
        constant_current = 0.0 if ideal else 0.25 * i_max
    if not ideal and not (0.0 <= constant_current <= i_max):
        raise ParameterError(f"`constant_current` must lie in [0, {i_max:g}] A (got {constant_current!r})")
    if ideal and not (isinstance(constant_current, (int, float)) and math.isfinite(constant_current)):
        raise ParameterError(f"`constant_current` is the ideal actuator's constant force: a finite number "
                             f"in N, e.g. 0 (got {constant_current!r})")
    engine = engine or ("numba" if kernel_available() else "numpy")
    known = set(builtin_controllers())
    if isinstance(starts, str) and starts == "all":
        starts = ["constant", *sorted(known)]
    elif isinstance(starts, str):
        raise ParameterError(f"`starts` must be a list of names or 'all' (got {starts!r})")
    names = list(DEFAULT_STARTS if starts is None else starts)
    if not names:
        raise ParameterError("`starts` is empty; give at least 'constant'")
    unknown = [n for n in names if n != "constant" and n not in known]
    if starts is not None and unknown:
        raise ParameterError(f"`starts` {unknown} are not registered controllers; known: constant, "
                             f"{', '.join(sorted(known))}")
    names = [n for n in names if n == "constant" or n in known]
    if ideal and starts is not None:   # refused here, before the NLP is built, not at the starts' simulation
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # design-delay rounding notes of the SMC family
            for n in names:
                if n != "constant" and _commands_current(scenario, controller_for(n, delay), control_dt):
                    raise ParameterError(_IDEAL_CURRENT_START.format(name=n))

    vehicle = scenario.vehicle if scenario.passive_damping else scenario.vehicle.with_(passive_damping=0.0)
    if vehicle.tire_contact != "linear" or vehicle.stops is not None or vehicle.tire_damping:
        raise ParameterError("the bound is transcribed for the linear undamped tyre of Eq. 3 without travel "
                             "stops; give a Vehicle with tire_contact='linear', tire_damping=0, stops=None")
    lag = None
    act = scenario.actuator
    if act.has_lag:
        g_rise, g_fall = lag_gains(act.rise_time_constant, act.fall_time_constant, dt)
        pw = lambda g, k: 1.0 - (1.0 - g) ** k  # noqa: E731 - k plant steps of the exact lag
        lag = (pw(g_rise, q), pw(g_fall, q), pw(g_rise, 0.5 * (q + 1)), pw(g_fall, 0.5 * (q + 1)))
    w_tuple = weights.as_tuple()
    spec = IntervalSpec(h=substep, substeps=m, switch=r, pv=vehicle.plant_array(), pd=damper.as_array(),
                        ideal=ideal, lag_gains=lag,
                        wk=wk_sections(1.0 / substep) if w_tuple[4] > 0 else None)
    settings = {"t_end_s": float(t_end), "dt_s": float(dt), "control_dt_s": float(control_dt),
                "substep_s": float(substep), "delay_s": float(delay), "intervals": N,
                "ideal_actuator": ideal, "layout": "parallel" if scenario.passive_damping else "replace",
                "max_iter": max_iter, "tol": tol, "clip_width_W": float(clip_width),
                "cost_start_s": float(cost_start),
                "polish_iter": polish_iter}

    # The road exactly as the simulator sees it (half plant steps), then every
    # half substep of it: a random road's samples depend on the step it is drawn at.
    n_steps = N * sub
    z_full = scenario.road.stream(0.5 * dt).next(2 * n_steps + 1)
    if not np.all(np.isfinite(z_full)):
        raise ParameterError("`scenario.road` produced non-finite heights")
    z_half = z_full[::q]                       # (2 N m + 1,) at half substeps
    idx = (2 * m * np.arange(N))[None, :] + np.arange(2 * m + 1)[:, None]
    Z = z_half[idx]                            # (2 m + 1, N)
    x0 = np.zeros(spec.nx)
    if scenario.x0 is not None:
        x0[:4] = scenario.x0
    # Intervals whose samples count (from `cost_start`, like the engine's `metrics_start`).
    first = int(math.ceil(cost_start / control_dt - 1e-9))
    if first >= N:
        raise ParameterError(f"`cost_start` ({cost_start:g} s) must lie before `t_end` ({t_end:g} s)")
    mask = (np.arange(N) >= first).astype(float)
    count = int(mask.sum()) * m + 1            # samples of the means (the engine's: every plant step)
    nfree = N - dq
    return _Setup(weights=weights, ipopt_options=ipopt_options, solver=solver, sub=sub, m=m, N=N, dq=dq,
                  nfree=nfree, ideal=ideal, i_max=i_max, constant_current=constant_current, engine=engine,
                  names=names, w_tuple=w_tuple, spec=spec, settings=settings, Z=Z, z_last=float(z_half[-1]),
                  x0=x0, mask=mask, count=count)


@dataclass(frozen=True)
class _Setup:
    """What :func:`_setup` builds from the bound's arguments (checked) before any simulation."""

    weights: CostWeights
    ipopt_options: dict
    solver: str
    sub: int                # plant steps per controller sample
    m: int                  # RK4 substeps per interval
    N: int                  # intervals (controller samples)
    dq: int                 # the delay in controller samples
    nfree: int              # free commands (N - dq)
    ideal: bool
    i_max: float            # [A]
    constant_current: float  # [A]
    engine: str
    names: list             # the starts
    w_tuple: tuple
    spec: IntervalSpec
    settings: dict
    Z: np.ndarray           # (2 m + 1, N) road heights per interval [m]
    z_last: float           # [m]
    x0: np.ndarray
    mask: np.ndarray        # (N,) 1 where an interval counts in the cost
    count: int              # samples of the means

    def transcriptions(self, clip_width: float):
        """(exact, solved, smoothed): the exact transcription, the one IPOPT solves (the
        clip smoothed over ``clip_width`` W, unless the actuator is ideal) and whether
        they differ."""
        tr = _Transcription(self.spec, self.N, self.dq, self.Z, self.z_last, self.x0, self.w_tuple,
                            self.count, self.mask)
        smooth = clip_width > 0 and not self.ideal
        main = _Transcription(replace(self.spec, clip_width=clip_width), self.N, self.dq, self.Z, self.z_last,
                              self.x0, self.w_tuple, self.count, self.mask) if smooth else tr
        return tr, main, smooth

    def ipopt_solvers(self, tr, main, smooth: bool, *, max_iter: int, tol: float, polish_iter: int, compiler):
        """IPOPT on ``main`` and, with ``polish_iter``, the exact polisher (each from the disk
        cache of compiled NLPs where it is there)."""
        nlp_solver = main.solver({**self.ipopt_options, "max_iter": max_iter, "tol": tol}, "exact", compiler)
        polisher = (tr.solver({**self.ipopt_options, "max_iter": polish_iter, "tol": tol}, "limited-memory",
                              compiler) if smooth and polish_iter > 0 else None)
        return nlp_solver, polisher


#: NLP solvers of the bound: IPOPT (the default and the reference) and FATROP (the same NLP
#: in stage form, a Riccati recursion per Newton step; see :class:`_StageSolver`).
SOLVERS = ("fatrop", "ipopt")


def _check_solver(solver: str) -> str:
    if solver not in SOLVERS:
        raise ParameterError(f"`solver` must be one of {', '.join(SOLVERS)} (got {solver!r})")
    if solver == "fatrop":
        from ._symbolic import _ca
        if not _ca().has_nlpsol("fatrop"):
            raise ParameterError("`solver`: this CasADi build has no FATROP plugin; pass solver='ipopt'")
    return solver


#: IPOPT options the bound sets from its own parameters.
_OWN_IPOPT = ("max_iter", "tol", "hessian_approximation")


def _check_ipopt_options(options: dict | None) -> dict:
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ParameterError(f"`ipopt_options` must be a dict of IPOPT option names to values "
                             f"(got {type(options).__name__})")
    for k, v in options.items():
        if not isinstance(k, str) or not k:
            raise ParameterError(f"`ipopt_options`: option names must be strings (got {k!r})")
        if k in _OWN_IPOPT:
            raise ParameterError(f"`ipopt_options` {k!r} is set by the bound; pass it as its own "
                                 "parameter (max_iter, tol) instead")
        if isinstance(v, bool) or not isinstance(v, (str, int, float)) or (
                isinstance(v, float) and not math.isfinite(v)):
            raise ParameterError(f"`ipopt_options` {k!r} must be a string, integer or finite number "
                                 f"(got {v!r})")
    return dict(options)


def _workers(workers: int | None, n_starts: int) -> int:
    if workers is None:
        try:
            cpus = len(os.sched_getaffinity(0))
        except AttributeError:  # pragma: no cover - not Linux
            cpus = os.cpu_count() or 1
        workers = cpus
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError(f"`workers` must be a positive integer (got {workers!r})")
    return max(1, min(workers, n_starts))


def _map_starts(solve, items: list, workers: int, say: Callable[[str], None]) -> list:
    """``[solve(item) for item in items]``, with the items dealt round-robin to
    ``workers`` processes: this one and ``workers - 1`` forked children, each
    returning its results through a pipe. A child that fails, dies or outlasts
    this process's own share by far is replaced by solving its items here."""
    if workers <= 1 or not hasattr(os, "fork") or len(items) <= 1:
        return [solve(item) for item in items]
    shares = [list(range(w, len(items), workers)) for w in range(workers)]
    children = []
    parent = os.getpid()
    for share in shares[1:]:
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:  # pragma: no cover - runs in the child
            from .._process import die_with_parent
            die_with_parent(parent)     # a SIGKILL of this process ends the worker too
            os.close(r)
            try:
                payload = pickle.dumps(("ok", [solve(items[i]) for i in share]))
            except BaseException as exc:  # noqa: BLE001 - reported to the parent
                payload = pickle.dumps(("error", f"{type(exc).__name__}: {exc}"))
            with os.fdopen(w, "wb") as fh:
                fh.write(payload)
            os._exit(0)
        os.close(w)
        children.append((pid, r, share))
    t0 = time.perf_counter()
    out: list = [None] * len(items)
    try:
        for i in shares[0]:
            out[i] = solve(items[i])
    except BaseException:
        for pid, r, _ in children:   # this process failed: stop the workers, reap them
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
            os.close(r)
        raise
    own = time.perf_counter() - t0
    for pid, r, share in children:
        data = _read_child(r, timeout=3.0 * own + 60.0)
        if data is None:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        result = None
        if data:
            try:
                kind, value = pickle.loads(data)
            except Exception:  # noqa: BLE001 - a truncated message: solve here
                kind, value = "error", "its result was unreadable"
            if kind == "ok" and len(value) == len(share):
                result = value
            else:
                say(f"bound: a worker process failed ({value}); solving its starts here")
        elif data is None:
            say("bound: a worker process gave no result in time; solving its starts here")
        else:
            say("bound: a worker process ended without a result; solving its starts here")
        if result is None:
            result = [solve(items[i]) for i in share]
        for i, res in zip(share, result):
            out[i] = res
    return out


def _read_child(fd: int, timeout: float) -> bytes | None:
    """Everything the child writes to ``fd`` until it closes it; None after ``timeout`` s."""
    chunks = []
    deadline = time.monotonic() + timeout
    with os.fdopen(fd, "rb", buffering=0) as fh:
        while True:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([fh], [], [], left)[0]:
                return None
            chunk = fh.read(1 << 20)
            if not chunk:
                return b"".join(chunks)
            chunks.append(chunk)


def _compiler(jit: bool | None) -> str | None:
    import shutil
    found = shutil.which("gcc") or shutil.which("cc")
    if jit is None:
        return found
    if jit and not found:
        raise ParameterError("`jit` needs a C compiler (gcc or cc) on the PATH; pass jit=False")
    return found if jit else None


class _Transcription:
    """Multiple shooting NLP of one :class:`IntervalSpec` on a record (CasADi, expanded to SX)."""

    def __init__(self, spec: IntervalSpec, N: int, dq: int, Z: np.ndarray, z_last: float,
                 x0: np.ndarray, weights: tuple, count: int, mask: np.ndarray):
        self.spec, self.N, self.dq, self.x0, self.count, self.mask = spec, N, dq, x0, count, mask
        self.weights = weights
        self.nfree = N - dq
        self.nX = spec.nx * (N + 1)
        with casadi_numpy() as ca:
            self.F = interval_function(spec)
            self.G = terminal_cost_function(spec)
            self.Facc = self.F.mapaccum("forward", N)
            self.Z = ca.DM(Z)
            self.z_last = z_last
            U = ca.MX.sym("U", self.nfree)
            X = ca.MX.sym("X", spec.nx, N + 1)
            a = ca.vertcat(ca.MX.zeros(dq), U)[:N]
            b = ca.vertcat(ca.MX.zeros(dq + 1), U)[:N]
            Xn, SQ = self.F.map(N, "serial")(X[:, :N], b.T, a.T, self.Z)
            sq = ca.mtimes(SQ, ca.DM(mask)) + self.G(X[:, N], U[self.nfree - 1], z_last)
            self.J = ca.dot(ca.DM(weights), sq) / count
            self.w = ca.vertcat(ca.vec(X), U)
            self.g = ca.vec(Xn - X[:, 1:])

    def forward(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Node states (nx, N + 1) and mean squares (5,) of the history ``u`` (nfree,)."""
        with casadi_numpy() as ca:
            N, dq = self.N, self.dq
            u_now = np.concatenate([np.zeros(dq), u])[:N]
            u_prev = np.concatenate([np.zeros(dq + 1), u])[:N]
            Xs, S = self.Facc(ca.DM(self.x0), ca.DM(u_prev).T, ca.DM(u_now).T, self.Z)
            Xall = np.column_stack([self.x0, np.asarray(Xs)])
            s = np.asarray(S) @ self.mask + np.asarray(self.G(Xall[:, -1], u[-1], self.z_last)).ravel()
        return Xall, s / self.count

    def solver(self, ipopt: dict, hessian: str, compiler: str | None):
        """IPOPT on the NLP. Its cost is J / j_ref with j_ref a parameter of the NLP (given
        to :meth:`solve`), not a constant in it: the same bits, and the NLP and its compiled
        form do not depend on the starts (another set of starts loads it from the cache)."""
        with casadi_numpy() as ca:
            # The interval function stays one SX function mapped over the record; with
            # a C compiler the NLP's functions are generated once (the map is a loop)
            # and compiled, else they are expanded to one SX graph.
            opts = {**_jit_options(compiler), "print_time": False,
                    "ipopt": {**IPOPT_OPTIONS, "hessian_approximation": hessian, **ipopt}}
            j_ref = ca.MX.sym("j_ref")
            nlp = {"x": self.w, "p": j_ref, "f": self.J / j_ref, "g": self.g}
            return _nlpsol(ca, "ipopt", nlp, opts, compiler)

    def stage_solver(self, j_ref: float, fatrop: dict, compiler: str | None) -> "_StageSolver":
        """The same NLP ordered stage by stage and solved by FATROP (see :class:`_StageSolver`)."""
        return _StageSolver(self, j_ref, fatrop, compiler)

    def solve(self, solver, Xs: np.ndarray, u: np.ndarray, lbu: float, ubu: float, j_ref: float):
        """(u, IPOPT status, iterations) from the warm start (Xs, u); the cost is J / ``j_ref``."""
        if isinstance(solver, _StageSolver):
            return solver.solve(Xs, u, lbu, ubu)
        nx = self.spec.nx
        lbx = np.full(self.nX + self.nfree, -np.inf)
        ubx = np.full(self.nX + self.nfree, np.inf)
        lbx[:nx] = ubx[:nx] = self.x0
        lbx[self.nX:], ubx[self.nX:] = lbu, ubu
        w0 = np.concatenate([Xs[:nx].ravel(order="F"), np.clip(u, lbu, ubu)])
        sol = solver(x0=w0, p=j_ref, lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0)
        st = solver.stats()
        return (np.asarray(sol["x"]).ravel()[self.nX:], str(st.get("return_status", "unknown")),
                int(st.get("iter_count", 0)))


def _jit_options(compiler: str | None) -> dict:
    """CasADi's options for the NLP's functions: compiled by ``compiler``, or expanded to SX."""
    if not compiler:
        return {"expand": True}
    return {"jit": True, "compiler": "shell", "jit_name": "bound", "jit_cleanup": False,
            "jit_options": {"compiler": compiler, "flags": ["-O1"], "verbose": False, "cleanup": False}}


def _nlpsol(ca, plugin: str, nlp: dict, opts: dict, compiler: str | None):
    """``casadi.nlpsol`` built, with a compiler, in a private temporary directory.

    CasADi writes the generated C source and the shared object into the working
    directory: build them in a private temporary one, removed once loaded (the
    change of directory is process-wide: one bound at a time per process).

    For IPOPT the NLP's functions (objective, constraints, their derivatives and
    the Lagrangian's Hessian) are generated as C once, and the shared object
    compiled from that source is kept in :func:`jit_cache_dir` under the
    SHA-256 of the NLP's serialised expression graph (its constants, the road
    among them, included): a later bound of the same NLP (the same record,
    car, damper, delay and cost, whatever the starts: the cost's scale j_ref is
    the NLP's parameter) loads it instead of compiling again (the compilation is
    most of the NLP's build). A cache that cannot be written
    only costs the compilation.
    """
    if not compiler:
        return ca.nlpsol("bound", plugin, nlp, opts)
    if plugin == "ipopt":
        return _cached_nlpsol(ca, plugin, nlp, opts, compiler)
    tmp = tempfile.mkdtemp(prefix="mrsuspension_jit_")
    try:
        with contextlib.chdir(tmp):
            return ca.nlpsol("bound", plugin, nlp, opts)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


#: Flags of the compiled NLP (the functions are dominated by large constant sparsity tables:
#: higher optimisation levels compile longer for little faster evaluation).
_CC_FLAGS = ("-O1", "-fPIC", "-shared")


def jit_cache_dir() -> Path:
    """Directory of the compiled NLPs of the bound: ``$XDG_CACHE_HOME/mrsuspension/bound``
    (``~/.cache/mrsuspension/bound`` without it). Removing it only costs recompiling."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base, "mrsuspension", "bound")


def _cached_nlpsol(ca, plugin: str, nlp: dict, opts: dict, compiler: str):
    import hashlib
    import subprocess
    plain = {k: v for k, v in opts.items()
             if k not in ("jit", "compiler", "jit_name", "jit_cleanup", "jit_options", "expand")}
    # The key: the NLP's expression graph (CasADi's serialisation, constants included),
    # what decides which derivatives are generated, the CasADi version and the compiler.
    graph = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]]).serialize()
    hessian = plain.get(plugin, {}).get("hessian_approximation", "exact")
    key = hashlib.sha256(graph.encode() + repr((hessian, ca.__version__, os.path.basename(compiler),
                                                _CC_FLAGS)).encode()).hexdigest()[:32]
    cache = jit_cache_dir()
    lib = cache / f"nlp_{key}.so"
    if lib.is_file():
        return ca.nlpsol("bound", plugin, str(lib), plain)
    tmp = tempfile.mkdtemp(prefix="mrsuspension_jit_")
    try:
        with contextlib.chdir(tmp):
            ca.nlpsol("bound", plugin, nlp, plain).generate_dependencies("bound_nlp.c")
        src = Path(tmp, "bound_nlp.c")
        built = Path(tmp, "bound_nlp.so")
        subprocess.run([compiler, *_CC_FLAGS, str(src), "-o", str(built), "-lm"], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        try:
            cache.mkdir(parents=True, exist_ok=True)
            part = cache / f".{lib.name}.{os.getpid()}"
            shutil.copyfile(built, part)
            os.replace(part, lib)       # atomic: a concurrent bound sees all or nothing
        except OSError:
            lib = built                 # no writable cache: load it from here
        return ca.nlpsol("bound", plugin, str(lib), plain)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


class _StageSolver:
    """The transcription's NLP in the stage form of an optimal-control solver (FATROP).

    FATROP (Vanroye et al., "FATROP: A Fast Constrained Optimal Control Problem
    Solver for Robot Trajectory Optimization and Control", IROS 2023) is an
    interior-point method like IPOPT whose Newton step is a Riccati recursion
    over the stages instead of a sparse LDL^T of the whole KKT matrix. CasADi's
    ``fatrop`` plugin detects the stages from the sparsity
    (``structure_detection="auto"``) when the variables are ordered
    ``s_0, v_0, s_1, v_1, ..., s_n`` and every equality ``s_{i+1} - F(s_i, v_i)``
    follows its stage. The delay makes the NLP of :class:`_Transcription` not
    of that form (interval ``k`` sees the command of ``k - dq``), so here:

    * the ``dq`` intervals before the first free command arrives are simulated
      once (their commands are 0; their cost is a constant);
    * stage ``i`` is interval ``dq + i``, its control ``v_i`` the free command
      ``U[i]`` that reaches the actuator in it, its state the node state and the
      previous command (``u_prev`` of the delay's switch and the terminal cost).

    The cost, dynamics and bounds are the same functions, so the optimum is the
    same NLP's; only the linear algebra differs.
    """

    def __init__(self, tr: _Transcription, j_ref: float, fatrop: dict, compiler: str | None):
        self.tr = tr
        with casadi_numpy() as ca:
            dq, nx, n = tr.dq, tr.spec.nx, tr.nfree
            x = ca.DM(tr.x0)
            pre = np.zeros(5)
            for k in range(dq):          # the intervals before any free command arrives
                x, sq = tr.F(x, 0.0, 0.0, tr.Z[:, k])
                pre += tr.mask[k] * np.asarray(sq).ravel()
            self.s_init = np.concatenate([np.asarray(x).ravel(), [0.0]])
            ns = nx + 1
            self.ns, self.n = ns, n
            W = ca.MX.sym("w", (ns + 1) * n + ns)
            M = ca.reshape(W[:(ns + 1) * n], ns + 1, n)
            S = ca.horzcat(M[:ns, :], W[(ns + 1) * n:])
            V = M[ns, :]
            Xn, SQ = tr.F.map(n, "serial")(S[:nx, :n], S[nx, :n], V, tr.Z[:, dq:])
            sq = (ca.mtimes(SQ, ca.DM(tr.mask[dq:])) + tr.G(S[:nx, n], S[nx, n], tr.z_last)
                  + ca.DM(pre))
            J = ca.dot(ca.DM(tr.weights), sq) / tr.count
            g = ca.vertcat(S[:, 0] - ca.DM(self.s_init), ca.vec(S[:, 1:] - ca.vertcat(Xn, V)))
            opts = {**_jit_options(compiler), "print_time": False, "structure_detection": "auto",
                    "equality": [True] * g.shape[0],
                    "fatrop": {"print_level": 0, **fatrop}}
            self.solver = _nlpsol(ca, "fatrop", {"x": W, "f": J / j_ref, "g": g}, opts, compiler)
        self.v_index = (ns + 1) * np.arange(n) + ns

    def solve(self, Xs: np.ndarray, u: np.ndarray, lbu: float, ubu: float):
        """(u, status, iterations) from the warm start (Xs, u) of :meth:`_Transcription.forward`."""
        tr, n = self.tr, self.n
        u = np.clip(u, lbu, ubu)
        S = np.vstack([Xs[:, tr.dq:], np.concatenate([[0.0], u])[None, :]])   # (ns, n + 1)
        w0 = np.concatenate([np.vstack([S[:, :n], u[None, :]]).ravel(order="F"), S[:, n]])
        lbx = np.full(w0.size, -np.inf)
        ubx = np.full(w0.size, np.inf)
        lbx[self.v_index], ubx[self.v_index] = lbu, ubu
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                sol = self.solver(x0=w0, lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0)
            except RuntimeError as exc:   # FATROP raised (e.g. a failed restoration): keep the start
                return u, f"fatrop_error: {' '.join(str(exc).split())[-120:]}", 0
        st = self.solver.stats()
        status = "Solve_Succeeded" if st.get("success") else str(st.get("unified_return_status",
                                                                        st.get("return_status")))
        return np.asarray(sol["x"]).ravel()[self.v_index], status, int(st.get("iter_count", 0))


_IDEAL_CURRENT_START = ("`starts`: {name!r} commands a current; with an ideal force actuator give force laws "
                        "(skyhook, clipped_lqr) or constant")


def _commands_current(scenario: Scenario, ctrl, control_dt: float) -> bool:
    from ..model import state_space
    return bool(ctrl.pack(state_space(scenario.plant_vehicle), scenario.damper, control_dt,
                          scenario.actuator).outputs_current)


def _start_histories(scenario: Scenario, names, t_end, dt, control_dt, sub, constant_current,
                     engine, nfree, explicit: bool) -> list:
    """(name, commanded history (nfree,)) per start, from one simulator batch."""
    delay = scenario.actuator.delay
    out: list = []
    sims, labels = [], []
    for name in names:
        if name == "constant":
            out.append((name, np.full(nfree, float(constant_current))))
            continue
        ctrl = controller_for(name, delay)
        if scenario.ideal_actuator and _commands_current(scenario, ctrl, control_dt):
            # An ideal actuator applies a force: only force laws give a start history.
            if explicit:
                raise ParameterError(_IDEAL_CURRENT_START.format(name=name))
            continue
        sims.append(replace(scenario, controller=ctrl))
        labels.append(name)
    if sims:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # design-delay rounding notes of the SMC family
            res = simulate(sims, t_end=t_end, dt=dt, control_dt=control_dt, record_every=sub,
                           engine=engine)
        for i, name in enumerate(labels):
            if res.status[i] != "ok":
                continue
            out.append((name, np.asarray(res.current_command[i][:nfree], dtype=float).copy()))
    return out


def _metrics_start(settings: dict) -> float:
    """The simulator's ``metrics_start`` matching the bound's ``cost_start`` (whole samples)."""
    cdt = settings["control_dt_s"]
    return math.ceil(settings.get("cost_start_s", 0.0) / cdt - 1e-9) * cdt


@dataclass(frozen=True)
class ReplayCheck:
    """The bound's commanded history run through the simulator at its plant step.

    Attributes
    ----------
    success : bool
        Every weighted signal's RMS agrees within ``rtol`` (the cost, a sum of
        mean squares, then agrees within about 2 ``rtol``).
    metrics : dict
        The simulator's metrics of the replay (``summary.scenario_metrics`` keys).
    relative_error : dict
        (replay - bound) / bound per weighted signal and for the cost.
    rtol : float
    """

    success: bool
    metrics: dict
    relative_error: dict
    rtol: float
    message: str

    def to_dict(self) -> dict:
        return {"success": self.success, "rtol": self.rtol, "message": self.message,
                "metrics": self.metrics, "relative_error": self.relative_error}


def open_loop_scenario(result: BoundResult) -> Scenario:
    """The bound's scenario with the ``open_loop`` controller replaying its commanded history."""
    from ..control import OpenLoop
    if result.settings["ideal_actuator"]:
        raise ParameterError("`replay`: an ideal-actuator bound commands forces; the open-loop "
                             "controller replays currents")
    return replace(result.scenario, controller=OpenLoop(currents=tuple(result.current),
                                                        sample_time=result.settings["control_dt_s"]))


def replay(result: BoundResult, *, rtol: float = 0.01, engine: str | None = None) -> ReplayCheck:
    """Run ``result.current`` through :func:`mrsuspension.simulate.simulate` and compare."""
    from ..summary import scenario_metrics
    s = result.settings
    engine = engine or ("numba" if kernel_available() else "numpy")
    sc = open_loop_scenario(result)
    res = simulate(sc, t_end=s["t_end_s"], dt=s["dt_s"], control_dt=s["control_dt_s"], engine=engine,
                   metrics_start=_metrics_start(s))
    met = scenario_metrics(res, 0, settling=False, weighted=result.weights.body_acc_wk > 0)
    met["cost"] = result.weights.cost(met)
    err = {}
    for (name, key), w in zip(SIGNALS, result.weights.as_tuple()):
        if w > 0 or key in ("body_acc_rms_m_s2", "deflection_rms_m", "tire_load_rms_N"):
            ref = result.metrics.get(key)
            if ref is not None and met.get(key) is not None:
                err[key] = (met[key] - ref) / ref if ref else math.nan
    err["cost"] = (met["cost"] - result.cost) / result.cost if result.cost else math.nan
    weighted_keys = [key for (name, key), w in zip(SIGNALS, result.weights.as_tuple()) if w > 0]
    worst = max(abs(err[k]) for k in weighted_keys)
    ok = res.status[0] == "ok" and worst <= rtol
    msg = (f"replay at dt = {s['dt_s']:g} s: largest relative RMS difference of a weighted signal "
           f"{100 * worst:.3g} % ({'within' if ok else 'beyond'} {100 * rtol:g} %), cost "
           f"{100 * err['cost']:+.3g} %"
           + ("" if ok else "; refine the transcription (`substep` 2e-4 s) and solve again"))
    return ReplayCheck(success=ok, metrics=met, relative_error=err, rtol=rtol, message=msg)


def gap_table(result: BoundResult, controllers: Sequence[str] | None = None, *,
              reference: dict | None = None, engine: str | None = None) -> list[dict]:
    """The gap of every controller to the bound, on the bound's scenario.

    ``gap = controller RMS / bound RMS - 1`` per weighted signal (and the
    cost ratio minus one), with the bound's RMS from ``reference`` (the
    replay's metrics, so both come from the same simulator) or, without it,
    from the transcription.

    Returns
    -------
    list of dict
        One row per controller: ``controller``, ``status``, the metrics, and
        ``gap_<metric key>`` per weighted signal, ``gap_cost``, and ``car``
        ("c_s alone" for the passive car, which has no MR damper).
    """
    from ..summary import scenario_metrics
    s = result.settings
    engine = engine or ("numba" if kernel_available() else "numpy")
    names = list(builtin_controllers() if controllers is None else controllers)
    if not names:
        raise ParameterError("`controllers` is empty")
    ref = dict(reference or result.metrics)
    ref.setdefault("cost", result.cost)
    delay = s["delay_s"]
    scs = [replace(result.scenario, controller=controller_for(n, delay)) for n in names]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = simulate(scs, t_end=s["t_end_s"], dt=s["dt_s"], control_dt=s["control_dt_s"],
                       engine=engine, record=result.weights.body_acc_wk > 0, metrics_start=_metrics_start(s))
    weighted = [key for (name, key), w in zip(SIGNALS, result.weights.as_tuple()) if w > 0]
    keys = sorted(set(weighted) | {"body_acc_rms_m_s2", "deflection_rms_m", "tire_load_rms_N"})
    rows = []
    for i, n in enumerate(names):
        met = scenario_metrics(res, i, settling=False, weighted=result.weights.body_acc_wk > 0)
        row = {"controller": n, "status": met["status"],
               "car": "c_s alone" if n == "passive" else "MR damper"
               + (" + c_s" if result.scenario.passive_damping else "")}
        for k in keys:
            row[k] = met.get(k)
            bref = ref.get(k)
            row[f"gap_{k}"] = (met[k] / bref - 1.0) if (met.get(k) is not None and bref) else None
        c = result.weights.cost(met)
        row["cost"] = c
        row["gap_cost"] = c / ref["cost"] - 1.0 if ref.get("cost") else None
        rows.append(row)
    return rows
