"""Model predictive control of the semi-active damper on the predicted state (``mpc``).

At every controller sample the law

1. advances the filtered road-velocity estimate and predicts the state one
   actuator delay ahead with the nonlinear car and damper, the in-flight
   currents and the lag (:func:`.predict.predict_over_delay`, the predictor of
   ``pred_lqr``): x^ is the state when the current commanded now acts;
2. solves, from x^, a receding-horizon problem over ``horizon_s``: the cost of
   ``pred_lqr`` (:mod:`.lqr`) summed over the horizon on the controller grid,

       J = sum_k dt (q_a ddz_b,k^2 + q_d (z_b - z_t)_k^2 + q_t (z_t - z_r)_k^2 + r F_k^2)
           + x_N' X x_N,

   with the terminal cost X ``terminal_weight`` times the Riccati solution of
   the LQR with the same weights (its r no lower than ``terminal_r``: with a
   cost on ddz_b alone the unconstrained optimum cancels the spring, X is
   about zero and a short horizon turns myopic), x_N taken relative to the
   road height then;
3. the decision is the damper force, held over ``n_moves`` blocks (the first
   one sample, the rest splitting the horizon with lengths growing by the
   ratio ``block_growth`` from one block to the next: move blocking), each
   block boxed to the force range the damper has at its predicted stroke and
   stroke rate, F(0 A, x, w) .. F(I_max, x, w) (Eq. 1-2 with the semi-active
   clip). The stroke and rate come from the linear prediction at the block's
   middle sample with the last solution (real-time iteration: the box is
   re-linearised each sample about the previous solution; ``rti_passes`` > 1
   re-solves with the box at the new solution's rates);
4. without preview the road over the horizon is the shaping-filter forecast:
   the road-velocity estimate decaying with time constant
   ``road_forecast_tau`` (a first-order model of the road velocity; the ISO
   8608 road by the filtered method has a first-order height spectrum) and the
   height its integral. With a preview window it is the window's road, as
   road-velocity blocks (lengths growing by ``road_block_growth``), held at the
   window's last height past its end; window points before the first fresh
   one (the record's start, before the sensor has scanned the road near the
   wheel) are replaced by the velocity estimate's extrapolation
   (:func:`.preview.fill_unscanned_start`) before the prediction reads them;
5. the box-QP (:mod:`.boxqp`, projected Newton, ``qp_iterations`` cap) gives
   the first force, which goes through the inverse damper model at x^ as in
   ``pred_lqr``.

The dynamics are linear in the force, so the condensed Hessian, the maps from
the predicted state to the linear term and to the blocks' strokes and rates
are fixed: :meth:`MPC.pack` builds them once (exact zero-order-hold
discretisation of Eq. 4 augmented with the road model) and the law only does
O(n_moves^2) work per sample besides the predictor.

Simulation idealisation: like ``pred_lqr`` the law reads the full state and
the road height now from the simulator (with ``--sensing estimated`` the
observer's estimates take their place); it uses the nominal model unless
``model_vehicle``/``model_damper`` are given. It has no preview of the road.

The law is registered in :mod:`.registry` as a compiled law of its own kind
(:func:`.registry.register_law`), so the kernel compiles it only for batches
that use it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._layout import Layout
from .._validate import positive
from ..damper import damper_force, inverse_current
from ..errors import ParameterError
from ..model import StateSpace, state_space
from ..params import SigmoidDamper
from . import laws
from .base import PackedLaw
from .boxqp import boxqp_solve, workspace_size
from .lqr import check_lqr_weights, lqr_solution
from .preview import PREVIEW_AT, fill_unscanned_start, window_points, window_road
from .predict import (PRED_LAYOUT, PRED_N_PARAMS, PRED_RING, PRED_STATE, predict_over_delay,
                      push_command, road_velocity_update)
from .predictive import _Predictive
from .registry import register_law

__all__ = ["MPC", "mpc_law", "mpc_decision", "mpc_window_start", "MPC_LAYOUT", "MPC_PREVIEW_LAYOUT", "MPC_STATE", "MAX_ROAD_BLOCKS", "road_blocks", "MAX_MOVES", "KIND_MPC", "MPC_N_PARAMS",
           "MPC_N_STATE"]

#: Most force blocks (decision variables) of the QP.
MAX_MOVES = 8
#: Length of the predicted-state vector the condensed maps act on:
#: [z_b - z_r, z_b - z_t, dz_b, dz_b - dz_t, road velocity] at the end of the delay.
_NQ = 5
#: Force unit of the QP [N] (decision variables in kN keep H near 1).
_F_SCALE = 1000.0

_MM = MAX_MOVES * MAX_MOVES
_O = PRED_N_PARAMS
#: Parameter layout after the predictor's (:data:`.predict.PRED_LAYOUT`): number of moves,
#: QP iterations, RTI passes, QP tolerance [kN], then the condensed maps, row-major with
#: the actual number of moves as stride: H (m x m), fq (m x 5) linear term, sq/su the
#: blocks' strokes, wq/wu their rates (x 5 predicted state, x m forces [kN]).
MPC_LAYOUT = Layout(m=_O, n_iter=_O + 1, n_rti=_O + 2, tol=_O + 3, fscale=_O + 4,
                  H=_O + 5, fq=_O + 5 + _MM, sq=_O + 5 + _MM + 5 * MAX_MOVES,
                  su=_O + 5 + _MM + 10 * MAX_MOVES, wq=_O + 5 + 2 * _MM + 10 * MAX_MOVES,
                  wu=_O + 5 + 2 * _MM + 15 * MAX_MOVES)
#: Road blocks of the preview term: the horizon split into at most this many blocks of
#: constant road velocity (the window's mean velocity over each; :func:`road_blocks`).
MAX_ROAD_BLOCKS = 10
_RB = _O + 5 + 3 * _MM + 15 * MAX_MOVES
_MR = MAX_MOVES * MAX_ROAD_BLOCKS
#: The preview term after the maps above: number of road blocks, the blocks' first and
#: last horizon samples, then fw (m x nb) linear term, sw/ww the blocks' strokes and rates
#: (x nb road-block velocities [m/s]), row-major with nb as stride.
MPC_PREVIEW_LAYOUT = Layout(nb=_RB, b0=_RB + 1, b1=_RB + 1 + MAX_ROAD_BLOCKS,
                            fw=_RB + 1 + 2 * MAX_ROAD_BLOCKS, sw=_RB + 1 + 2 * MAX_ROAD_BLOCKS + _MR,
                            ww=_RB + 1 + 2 * MAX_ROAD_BLOCKS + 2 * _MR)
MPC_N_PARAMS = _RB + 1 + 2 * MAX_ROAD_BLOCKS + 3 * _MR
#: Controller-state layout after the predictor's ring: solution (warm start) [kN], linear
#: term, lower and upper bounds [kN], solver scratch, then the blocks' strokes and rates
#: without the force's part (m each). cs[5] and cs[6] hold the last
#: solve's iterations and projected-gradient residual (for inspection).
_S = PRED_STATE + PRED_RING
MPC_STATE = Layout(u=_S, q=_S + MAX_MOVES, lo=_S + 2 * MAX_MOVES, hi=_S + 3 * MAX_MOVES,
                 work=_S + 4 * MAX_MOVES,
                 fixed=_S + 4 * MAX_MOVES + workspace_size(MAX_MOVES))
MPC_N_STATE = _S + 6 * MAX_MOVES + workspace_size(MAX_MOVES)

if MPC_N_PARAMS > laws.P_MAX or MPC_N_STATE > PREVIEW_AT:  # pragma: no cover - layout guard
    raise ImportError(f"laws.P_MAX/PREVIEW_AT ({laws.P_MAX}/{PREVIEW_AT}) are below the mpc law's "
                      f"{MPC_N_PARAMS}/{MPC_N_STATE}")


def _horizon_road(cs, u, zr, vr, dtc):
    """Road height ``u`` samples ahead for the QP: the preview window's, and past its
    end its last height held (the road-velocity estimate is the velocity at the wheel
    now and says nothing of the road beyond the window)."""
    end = window_points(cs) - 1.0
    return window_road(cs, np.minimum(u, end), zr, vr, dtc)


def mpc_law(p, cs, x, zr, u_old):
    """The receding-horizon law of this module, one controller sample.

    Parameters and state as every law of :mod:`.laws` (layouts
    :data:`.predict.PRED_LAYOUT` + :data:`MPC_LAYOUT`, :data:`MPC_STATE`);
    returns the coil current [A]. The quarter car's kernel runs these four steps
    itself for its mpc lanes (a caller level fewer for the QP's compile); an edit
    here goes there too (``tests/test_mpc.py`` compares the two engines).
    """
    road_velocity_update(p, cs, zr)
    mpc_window_start(p, cs)
    xh0, xh1, xh2, xh3, cur, i_next = predict_over_delay(p, cs, x, zr)
    return mpc_decision(p, cs, zr, xh0, xh1, xh2, xh3, i_next)


def mpc_window_start(p, cs):
    """Before the prediction: the preview window's unscanned start filled
    (:func:`.preview.fill_unscanned_start`; nothing without a window)."""
    if window_points(cs) > 0:
        fill_unscanned_start(cs, cs[2], p[PRED_LAYOUT["dtc"]])


def mpc_decision(p, cs, zr, xh0, xh1, xh2, xh3, i_next):
    """The second half of :func:`mpc_law`: the QP on the state ``xh`` predicted over
    the delay and its current, entered into the ring with the next applied-current
    estimate ``i_next``. (The compiled kernel predicts a lane group at once and
    calls this lane by lane, as :func:`.laws.predictive_decision`.)"""
    L = PRED_LAYOUT
    M = MPC_LAYOUT
    S = MPC_STATE
    W = MPC_PREVIEW_LAYOUT
    vr = cs[2]
    n_pred = p[L["n_pred"]]
    dtc = p[L["dtc"]]
    seen = window_points(cs)
    nb = int(p[W["nb"]])
    # The road at the end of the delay, as the predictor had it (extrapolated with the
    # velocity estimate, or the preview window's); with a window the road over the
    # horizon is the window's (block velocities below) and not the decaying forecast.
    zr_tau = zr + vr * n_pred * dtc
    v_fc = vr
    if seen > 0:
        zr_tau = window_road(cs, n_pred, zr, vr, dtc)
        v_fc = 0.0
    q0 = xh0 - zr_tau
    pd = p[L["pd"]:L["pd"] + 8]
    imax = p[L["imax"]]
    fs = p[M["fscale"]]
    m = int(p[M["m"]])
    fq = M["fq"]
    sq = M["sq"]
    su = M["su"]
    wq = M["wq"]
    wu = M["wu"]
    ou = S["u"]
    # The road-block velocities ride in the solver's scratch until the solve.
    for b in range(nb):
        v_b = 0.0
        if seen > 0:
            u0 = n_pred + p[W["b0"] + b]
            u1 = n_pred + p[W["b1"] + b]
            v_b = (_horizon_road(cs, u1, zr, vr, dtc) - _horizon_road(cs, u0, zr, vr, dtc)) \
                / ((u1 - u0) * dtc)
        cs[S["work"] + b] = v_b
    for i in range(m):
        qi = (p[fq + 5 * i] * q0 + p[fq + 5 * i + 1] * xh1 + p[fq + 5 * i + 2] * xh2
              + p[fq + 5 * i + 3] * xh3 + p[fq + 5 * i + 4] * v_fc)
        for b in range(nb):
            qi = qi + p[W["fw"] + nb * i + b] * cs[S["work"] + b]
        cs[S["q"] + i] = qi
    for i in range(m):
        s_i = (p[sq + 5 * i] * q0 + p[sq + 5 * i + 1] * xh1 + p[sq + 5 * i + 2] * xh2
               + p[sq + 5 * i + 3] * xh3 + p[sq + 5 * i + 4] * v_fc)
        w_i = (p[wq + 5 * i] * q0 + p[wq + 5 * i + 1] * xh1 + p[wq + 5 * i + 2] * xh2
               + p[wq + 5 * i + 3] * xh3 + p[wq + 5 * i + 4] * v_fc)
        for b in range(nb):
            s_i = s_i + p[W["sw"] + nb * i + b] * cs[S["work"] + b]
            w_i = w_i + p[W["ww"] + nb * i + b] * cs[S["work"] + b]
        cs[S["fixed"] + i] = s_i
        cs[S["fixed"] + MAX_MOVES + i] = w_i
    for r in range(int(p[M["n_rti"]])):
        # Force box of each block at the stroke and rate the last solution predicts there.
        for i in range(m):
            stroke = cs[S["fixed"] + i]
            rate = cs[S["fixed"] + MAX_MOVES + i]
            for j in range(m):
                stroke = stroke + p[su + m * i + j] * cs[ou + j]
                rate = rate + p[wu + m * i + j] * cs[ou + j]
            f_soft = damper_force(0.0, stroke, rate, pd) / fs
            f_hard = damper_force(imax, stroke, rate, pd) / fs
            cs[S["lo"] + i] = np.minimum(f_soft, f_hard)
            cs[S["hi"] + i] = np.maximum(f_soft, f_hard)
        it, res = boxqp_solve(p[M["H"]:M["H"] + m * m], cs[S["q"]:S["q"] + m], cs[S["lo"]:S["lo"] + m],
                              cs[S["hi"]:S["hi"] + m], cs[ou:ou + m], cs[S["work"]:S["work"] + m * m + 3 * m],
                              m, int(p[M["n_iter"]]), p[M["tol"]])
        cs[5] = it
        cs[6] = res
    current = inverse_current(fs * cs[ou], xh1, xh3, pd)
    push_command(p, cs, current, i_next)
    return current


#: The law's kind (a compiled law of its own, registered like a user's law so that
#: the kernel compiles it only for the batches that use it).
KIND_MPC = register_law("mpc", mpc_law, outputs_current=True, scalar=True)


def _blocks(n_steps: int, n_moves: int, growth: float = 1.0) -> list[tuple[int, int]]:
    """(start, length) of each force block: the first one sample, the rest splitting the
    horizon with lengths in the ratio ``growth`` from one block to the next (1: even),
    rounded to whole samples."""
    m = max(1, min(n_moves, n_steps))
    if m == 1:
        return [(0, n_steps)]
    edges = _edges(1, n_steps, m - 1, growth)
    return [(0, 1)] + [(int(a), int(b - a)) for a, b in zip(edges[:-1], edges[1:]) if b > a]


def _edges(lo: int, hi: int, parts: int, growth: float) -> np.ndarray:
    """Whole-sample edges splitting [lo, hi] into ``parts`` pieces whose lengths grow in
    the ratio ``growth`` from one to the next (1: as evenly as whole samples allow)."""
    if growth == 1.0:
        return np.round(np.linspace(lo, hi, parts + 1)).astype(int)
    g = np.cumsum(np.concatenate([[0.0], growth ** np.arange(parts)]))
    return np.round(lo + (hi - lo) * g / g[-1]).astype(int)


def condensed_qp(plant: StateSpace, control_dt: float, horizon_steps: int, n_moves: int,
                 q_body_acc: float, q_deflection: float, q_tire: float, r: float, terminal_r: float,
                 road_forecast_tau: float, block_growth: float = 1.0, terminal_weight: float = 1.0,
                 road_block_growth: float = 1.0) -> dict:
    """The fixed matrices of the law's QP (force in kN), from Eq. 4 and the road model.

    Returns a dict with ``H`` (m, m), ``fq`` (m, 5) (linear term = fq @ q0),
    ``sq``/``su`` and ``wq``/``wu`` (m, 5)/(m, m) (stroke and rate at the
    blocks' middle samples), ``blocks`` [(start, length)] (:func:`_blocks` with
    ``block_growth``), ``X`` (the terminal cost's matrix: ``terminal_weight``
    times the Riccati solution) and the stacked residual maps ``Rq``/``Ru`` (J =
    |Rq q0 + Ru u|^2, for tests); the preview term's ``road_blocks``
    (:func:`road_blocks` with ``road_block_growth``), ``fw``, ``sw``, ``ww`` and
    ``Rw``.
    """
    from scipy.linalg import expm   # here, not at import: the CLI's start-up does not need scipy
    A, B, E = plant.A, plant.B[:, 0], plant.E[:, 0]
    n = 6
    Aa = np.zeros((n, n))
    Aa[:4, :4] = A
    Aa[:4, 4] = E
    Aa[4, 5] = 1.0
    Aa[5, 5] = -1.0 / road_forecast_tau
    Ba = np.zeros(n)
    Ba[:4] = B * _F_SCALE
    big = np.zeros((n + 1, n + 1))
    big[:n, :n] = Aa
    big[:n, n] = Ba
    ed = expm(big * control_dt)
    Phi, Gam = ed[:n, :n], ed[:n, n]
    blocks = _blocks(horizon_steps, n_moves, block_growth)
    m = len(blocks)
    T = np.zeros((horizon_steps, m))
    for b, (s0, ln) in enumerate(blocks):
        T[s0:s0 + ln, b] = 1.0
    # q0 = [z_b - z_r, def, dz_b, ddef, v_r] -> s0 (z_r measured from its value then).
    S0 = np.zeros((n, _NQ))
    S0[0, 0] = S0[1, 1] = S0[2, 2] = S0[3, 3] = S0[5, 4] = 1.0
    C1, D1 = plant.C[0], plant.D[0, 0] * _F_SCALE
    Xq, Xu = S0.copy(), np.zeros((n, m))
    rows_q, rows_u, mid_q, mid_u = [], [], {}, {}
    w = np.sqrt(control_dt * np.array([q_body_acc, q_deflection, q_tire]))
    mids = {s0 + (ln - 1) // 2: b for b, (s0, ln) in enumerate(blocks)}
    for k in range(horizon_steps):
        if k in mids:
            mid_q[mids[k]] = Xq.copy()
            mid_u[mids[k]] = Xu.copy()
        tk = T[k]
        rows_q.append(w[0] * (C1 @ Xq[:4]))
        rows_u.append(w[0] * (C1 @ Xu[:4] + D1 * tk))
        rows_q.append(w[1] * Xq[1])
        rows_u.append(w[1] * Xu[1])
        rows_q.append(w[2] * (Xq[0] - Xq[1] - Xq[4]))
        rows_u.append(w[2] * (Xu[0] - Xu[1] - Xu[4]))
        rows_q.append(np.zeros(_NQ))
        rows_u.append(np.sqrt(control_dt * r) * _F_SCALE * tk)
        Xq = Phi @ Xq
        Xu = Phi @ Xu + np.outer(Gam, tk)
    _, X = lqr_solution(plant, q_body_acc, q_deflection, q_tire, max(r, terminal_r))
    X = terminal_weight * X
    # Terminal state relative to the road then: [z_b - z_r, def, dz_b, ddef].
    Rel = np.zeros((4, n))
    Rel[0, 0], Rel[0, 4] = 1.0, -1.0
    Rel[1, 1] = Rel[2, 2] = Rel[3, 3] = 1.0
    Lx = np.linalg.cholesky(0.5 * (X + X.T) + 1e-12 * np.eye(4) * np.abs(X).max())
    rows_q.extend(Lx.T @ Rel @ Xq)
    rows_u.extend(Lx.T @ Rel @ Xu)
    Rq, Ru = np.array(rows_q), np.array(rows_u)
    H = 2.0 * Ru.T @ Ru
    fq = 2.0 * Ru.T @ Rq
    sq = np.array([mid_q[b][1] for b in range(m)])
    su = np.array([mid_u[b][1] for b in range(m)])
    wq = np.array([mid_q[b][3] for b in range(m)])
    wu = np.array([mid_u[b][3] for b in range(m)])
    # Preview: the road velocity over the horizon is given (constant over each road
    # block) instead of the decaying forecast: the same steps on the 6-state model with
    # the road-velocity state held, and set to its block's velocity at each step.
    rblocks = road_blocks(horizon_steps, road_block_growth)
    nrb = len(rblocks)
    Aw = Aa.copy()
    Aw[5, 5] = 0.0
    Phw = expm(Aw * control_dt)
    Xw = np.zeros((n, nrb))
    rows_w, mid_w = [], {}
    for k in range(horizon_steps):
        if k in mids:
            mid_w[mids[k]] = Xw.copy()
        rows_w.append(w[0] * (C1 @ Xw[:4]))
        rows_w.append(w[1] * Xw[1])
        rows_w.append(w[2] * (Xw[0] - Xw[1] - Xw[4]))
        rows_w.append(np.zeros(nrb))
        # Over step k the road velocity is its block's (the state is set to it).
        Xw[5] = [1.0 if b0 <= k < b1 else 0.0 for b0, b1 in rblocks]
        Xw = Phw @ Xw
    rows_w.extend(Lx.T @ Rel @ Xw)
    Rw = np.array(rows_w)
    fw = 2.0 * Ru.T @ Rw
    sw = np.array([mid_w[b][1] for b in range(m)])
    ww = np.array([mid_w[b][3] for b in range(m)])
    return dict(H=0.5 * (H + H.T), fq=fq, sq=sq, su=su, wq=wq, wu=wu, blocks=blocks, X=X, Rq=Rq, Ru=Ru,
                road_blocks=rblocks, fw=fw, sw=sw, ww=ww, Rw=Rw)


def road_blocks(n_steps: int, growth: float = 1.0) -> list[tuple[int, int]]:
    """(first, end) horizon samples of each road block of the preview term: the
    horizon split into at most :data:`MAX_ROAD_BLOCKS` blocks whose lengths grow in
    the ratio ``growth`` from one block to the next (1: as evenly as whole samples
    allow), rounded to whole samples."""
    edges = _edges(0, n_steps, max(1, min(MAX_ROAD_BLOCKS, n_steps)), growth)
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:]) if b > a]


@dataclass(frozen=True)
class MPC(_Predictive):
    """Receding-horizon control on the state predicted over the delay (``mpc``).

    Parameters
    ----------
    horizon_s : float
        Horizon of the QP [s] after the delay, on the controller grid (default
        0.25 s).
    n_moves : int
        Force blocks (decision variables), 1..8: the first block is one
        sample, the others split the rest of the horizon (default 8).
    block_growth : float
        Ratio of the lengths of successive force blocks after the first, any
        positive number (default 1.5: short blocks near the present, long ones
        at the end; 1: even; below 1 the mirror image, long blocks first and
        short ones where the terminal cost takes over: a coarser but valid
        move blocking, the QP as well posed). Blocks that round to no sample
        are dropped, at either extreme.
    road_block_growth : float
        The same ratio for the preview term's road blocks (default 1.15).
    terminal_weight : float
        Factor on the terminal LQR cost (default 0.6).
    q_body_acc, q_deflection, q_tire, r : float
        Weights of the cost of ``pred_lqr`` (:mod:`.lqr`), same units; the
        defaults are those of :class:`.predictive.PredictiveLQR` except r =
        1e-6 1/N^2.
    terminal_r : float
        Floor on the r of the terminal LQR [1/N^2] (default 1e-5: a
        regularised LQR, see the module docstring; it trades body acceleration
        for tyre load: 3e-6 .. 3e-5 moves a_b RMS by +1.2 % and tyre-load RMS by
        -2.8 % on the tuning roads).
    road_forecast_tau : float
        Time constant [s] with which the road-velocity estimate decays over
        the horizon (default 0.02 s).
    road_velocity_tau : float
        As for ``pred_lqr``, but default 0.05 s.

    The defaults marked "ours" (r, terminal_r, road_forecast_tau,
    road_velocity_tau) were set by a grid search on ISO-B road
    seeds 0-4 (5 s records), 20 m/s, 28 ms, layout replace, without preview;
    the other settings within the grid changed the a_b RMS by less than 1 %.
    horizon_s, block_growth, road_block_growth and terminal_weight were set by
    a grid search on the same records with the noise-free 250 ms preview
    sensor (horizon 0.1-0.4 s, growths 1-1.8, weights 0.25-4; the a_b RMS
    against the clairvoyant bound of each record): from 0.1 s, even blocks and
    weight 1 they lower the a_b RMS by 3 % there; horizons beyond 0.25 s were
    worse (0.275 s: up to +7 %).
    qp_iterations : int
        Projected-Newton iteration cap per solve (default 8).
    rti_passes : int
        Box re-linearisations (and solves) per sample (default 1).
    horizon, substeps, model_vehicle, model_damper
        The predictor's, as for ``pred_lqr`` (``horizon``: the prediction over the
        delay, not the QP's; 0 predicts nothing, the law's uncompensated
        baseline against the actuator delay).
    """

    horizon_s: float = 0.25
    n_moves: int = 8
    q_body_acc: float = 1.0
    q_deflection: float = 36.0
    q_tire: float = 350.0
    r: float = 1e-6
    terminal_r: float = 1e-5
    road_forecast_tau: float = 0.02
    road_velocity_tau: float = 0.05
    qp_iterations: int = 8
    rti_passes: int = 1
    block_growth: float = 1.5
    road_block_growth: float = 1.15
    terminal_weight: float = 0.6
    name: ClassVar[str] = "mpc"
    TUNABLE: ClassVar[dict] = {"q_deflection": (1.0, 1e6, "log"), "q_tire": (1.0, 1e7, "log"),
                               "r": (1e-9, 1e-4, "log"), "road_velocity_tau": (0.002, 0.2, "log"),
                               "road_forecast_tau": (0.002, 1.0, "log"), "terminal_r": (1e-7, 1e-3, "log")}

    def __post_init__(self) -> None:
        super().__post_init__()
        check_lqr_weights(self)
        positive("horizon_s", self.horizon_s, "s")
        positive("terminal_r", self.terminal_r, "1/N^2")
        positive("road_forecast_tau", self.road_forecast_tau, "s")
        positive("block_growth", self.block_growth)
        positive("road_block_growth", self.road_block_growth)
        positive("terminal_weight", self.terminal_weight)
        for name, lo, hi in (("n_moves", 1, MAX_MOVES), ("qp_iterations", 1, 100), ("rti_passes", 1, 10)):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or not lo <= v <= hi:
                raise ParameterError(f"`{name}` must be an integer in {lo}..{hi} (got {v!r})")

    def _base(self, plant):
        return 0.0, np.zeros(4), 0.0

    def qp(self, plant: StateSpace, control_dt: float) -> dict:
        """The condensed QP matrices for ``plant`` (see :func:`condensed_qp`)."""
        veh = self.model_vehicle or plant.vehicle
        model = state_space(veh) if self.model_vehicle is not None else plant
        n_steps = max(1, int(round(self.horizon_s / control_dt)))
        if n_steps > 10000:
            raise ParameterError(f"`horizon_s` = {self.horizon_s:g} s is {n_steps} controller samples; "
                                 "keep it below 10000 samples")
        return condensed_qp(model, control_dt, n_steps, self.n_moves, self.q_body_acc, self.q_deflection,
                            self.q_tire, self.r, self.terminal_r, self.road_forecast_tau, self.block_growth,
                            self.terminal_weight, self.road_block_growth)

    def pack(self, plant: StateSpace, damper: SigmoidDamper, control_dt: float,
             actuator=None) -> PackedLaw:
        base = super().pack(plant, damper, control_dt, actuator)
        qp = self.qp(plant, control_dt)
        m = len(qp["blocks"])
        M = MPC_LAYOUT
        p = np.zeros(MPC_N_PARAMS)
        p[:PRED_N_PARAMS] = base.params
        p[M["m"]] = m
        p[M["n_iter"]] = self.qp_iterations
        p[M["n_rti"]] = self.rti_passes
        p[M["tol"]] = 1e-9
        p[M["fscale"]] = _F_SCALE
        for key in ("H", "su", "wu"):
            p[M[key]:M[key] + m * m] = qp[key].ravel()
        for key in ("fq", "sq", "wq"):
            p[M[key]:M[key] + 5 * m] = qp[key].ravel()
        W = MPC_PREVIEW_LAYOUT
        rb = qp["road_blocks"]
        p[W["nb"]] = len(rb)
        p[W["b0"]:W["b0"] + len(rb)] = [b0 for b0, _ in rb]
        p[W["b1"]:W["b1"] + len(rb)] = [b1 for _, b1 in rb]
        for key in ("fw", "sw", "ww"):
            p[W[key]:W[key] + m * len(rb)] = qp[key].ravel()
        return PackedLaw(KIND_MPC, p, outputs_current=True)

