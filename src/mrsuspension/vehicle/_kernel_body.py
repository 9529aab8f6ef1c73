"""Template of the vehicle's compiled chunk kernel (over a range of lane groups of scenarios).

Not imported as it stands: :func:`mrsuspension.vehicle.kernel._kernel_for`
writes this text, followed by the straight-line RK4 step of one vehicle
structure (:func:`mrsuspension.vehicle.codegen.rk4_source`, traced from
:func:`mrsuspension.vehicle.physics.vehicle_rk4`), into a module of its own
in the kernel directory and imports that
(:func:`mrsuspension.engine.jit.generated_module`), so numba's per-file disk
cache stamps each structure with its own file.

Arguments are named tuples (:mod:`mrsuspension.vehicle.kernel`): ``G_`` the
step range, grid and structure, ``B`` the packed batch, ``S`` the state,
``R`` the roads: ``R.Z`` (n_fed, 2 nc, 2 m + 1) the fed scenarios' road chunk
(wheel tracks, then the road each corner's law reads; row ``R.zrow[s]``) and
the tracks the kernel steps itself (``R.own[s]``, :func:`_own_roads`),
``W`` the corners' preview tracks, ``REC`` the records,
``SE`` the sensors and observers of a sensed batch (one row per corner,
``s * nc + i``; ``SE.on[0]`` 0: the laws read the true states). Scenario
first on every array.
"""
import numba
import numpy as np
from numba.extending import register_jitable

from mrsuspension.actuator import lag_step as _lag_step
from mrsuspension.control.laws import KIND_OPEN_LOOP as _KIND_OPEN_LOOP
from mrsuspension.control.laws import apply_law as _builtin_law
from mrsuspension.control.laws import KIND_PREDICTIVE as _KIND_PREDICTIVE
from mrsuspension.control.laws import predictive_decision as _predictive_decision
from mrsuspension.control.predict import PRED_LAYOUT as _PRED_LAYOUT
from mrsuspension.control.predict import PRED_NPV as _PRED_NPV
from mrsuspension.control.predict import PRED_RING as _PRED_RING
from mrsuspension.control.predict import PRED_STATE as _PRED_STATE
from mrsuspension.control.predict import predict_extrapolated as _predict_extrapolated
from mrsuspension.control.predict import predict_tabled as _predict_tabled
from mrsuspension.control.predict import road_ahead as _road_ahead
from mrsuspension.control.predict import road_velocity_update as _road_velocity_update
from mrsuspension.control.preview import PREVIEW_AT as _PREVIEW_AT
from mrsuspension.control.preview import write_window as _write_window
from mrsuspension.counter_rng import ou_increment as _ou_increment
from mrsuspension.counter_rng import ou_plant_step as _ou_plant_step
from mrsuspension.dynamics import PLANT_FIELDS
from mrsuspension.dynamics import stop_force as _stop_force
from mrsuspension.dynamics import tire_force as _tire_force
from mrsuspension.engine.lanes import any_positive as _any_positive
from mrsuspension.engine.lanes import row_loader as _row_loader
from mrsuspension.engine.lanes import select as _select
from mrsuspension.engine.lanes import store_row as _store_row
from mrsuspension.engine.jit import NJIT
from mrsuspension.engine.lanes import scratch_store as _st
from mrsuspension.estimation.health import fallback_command as _fallback_command
from mrsuspension.estimation.observer import sensor_lowpass_signals as _sensor_lowpass_signals
from mrsuspension.estimation.sample import SP_DELAY as _SP_DELAY
from mrsuspension.estimation.sample import SS_FILT as _SS_FILT
from mrsuspension.estimation.sample import SS_U as _SS_U
from mrsuspension.estimation.sample import BV_V as _BV_V
from mrsuspension.estimation.sample import body_velocity as _body_velocity
from mrsuspension.estimation.sample import record_sample as _record_sample
from mrsuspension.estimation.sample import sensed_estimate as _sensed_estimate
from mrsuspension.estimation.sample import track_point as _track_point
from mrsuspension.mathfn import tanh as _tanh
from mrsuspension.simulate.physics import command_from_law as _command_from_law
from mrsuspension.simulate.physics import delayed_force_magnitude as _delayed_force_magnitude
from mrsuspension.simulate.physics import desired_force as _desired_force
from mrsuspension.simulate.running import contact_step as _contact_step
from mrsuspension.simulate.running import settling_step as _settling_step
from mrsuspension.simulate.running import wk_step as _wk_step
from mrsuspension.simulate.running import SETTLING_FIELDS as _SETF
from mrsuspension.simulate.running import WK_SECTIONS as _WKS
from mrsuspension.simulate.running import N_CONTACT
from mrsuspension.vehicle.control import KIND_MODAL
from mrsuspension.vehicle.control import modal_law as _modal_law
from mrsuspension.vehicle.layout import vehicle_lanes as _vehicle_lanes
from mrsuspension.vehicle.layout import (ACC_COUNT, CORNER_ACC, CORNER_CONTACT, CORNER_LIFT, CORNER_PEAK, CORNER_SETTLING,
                                         CORNER_SQ, CORNER_WK, NB_MAX, WEIGHTED0, WEIGHTED_ACC)
from mrsuspension.vehicle.physics import corner_state as _corner_state
from mrsuspension.vehicle.physics import corner_value as _corner_value

# The structure's corners (the generated module's own, mrsuspension.vehicle.kernel._kernel_for)
# and its lane group's width (mrsuspension.vehicle.layout.vehicle_lanes).
_STRUCTURE_NC = 4
_LANES = _vehicle_lanes(_STRUCTURE_NC)
# One vector load of a scratch row: _LANES lanes.
_ld = _row_loader(_LANES)

# The law dispatcher: the built-in laws (a variant with registered laws redefines it
# after this text, mrsuspension.engine.jit.law_dispatcher_source).
_apply_law = _builtin_law
# The force reading's ring of |F| (True in the variant of a batch with a corner on the
# force reading, whose RK4 step reads the flags and the delayed forces).
_HAS_FORCE = False

# Accumulator columns (mrsuspension.vehicle.layout.acc_index): per body DOF the
# sum of squares and the peak, then per corner the CORNER_ACC fields, then per
# weighted body channel (layout.WEIGHTED) the weighted sum of squares and the
# filter's states.
_BODY_SQ = 0
_BODY_PEAK = NB_MAX
_CORNER0 = 2 * NB_MAX
_PER_CORNER = len(CORNER_ACC)
_ACC_SQ, _DEFL_SQ, _TDEFL_SQ, _LOAD_SQ = CORNER_SQ
_ACC_PEAK, _DEFL_PEAK, _TDEFL_PEAK, _LOAD_PEAK = CORNER_PEAK
_LIFT = CORNER_LIFT
_WK_SUM = CORNER_ACC.index("wk_sum")
_STATIC = PLANT_FIELDS.index("static_tire_load")


@register_jitable(**NJIT)
def _wrap(p, n):  # pragma: no cover - compiled
    """``p % n`` for 0 <= p < 2 n (the ring positions step by at most 2 < n: no division)."""
    return p - n if p >= n else p


@register_jitable(**NJIT)
def _wk_state(a, o):  # pragma: no cover - compiled
    """The 2 WK_SECTIONS filter states in rows o .. o + 7 of a lane scratch, as lanes."""
    return (_ld(a, o), _ld(a, o + 1), _ld(a, o + 2), _ld(a, o + 3), _ld(a, o + 4), _ld(a, o + 5), _ld(a, o + 6),
            _ld(a, o + 7))


@register_jitable(**NJIT)
def _wk_store(a, o, z):  # pragma: no cover - compiled
    """The filter states ``z`` (8 lanes) into rows o .. o + 7 of a lane scratch (written
    out: a tuple indexed by a loop counter is a switch per element at LLVM's -O1)."""
    _st(a, o, z[0])
    _st(a, o + 1, z[1])
    _st(a, o + 2, z[2])
    _st(a, o + 3, z[3])
    _st(a, o + 4, z[4])
    _st(a, o + 5, z[5])
    _st(a, o + 6, z[6])
    _st(a, o + 7, z[7])


@register_jitable(**NJIT)
def _store5(a, o, v):  # pragma: no cover - compiled
    """The five lanes ``v`` into rows o .. o + 4 of a lane scratch (a settling state)."""
    _st(a, o, v[0])
    _st(a, o + 1, v[1])
    _st(a, o + 2, v[2])
    _st(a, o + 3, v[3])
    _st(a, o + 4, v[4])


@register_jitable(**NJIT)
def _store10(a, o, v):  # pragma: no cover - compiled
    """The ten lanes ``v`` into rows o .. o + 9 of a lane scratch (a contact state)."""
    _store5(a, o, (v[0], v[1], v[2], v[3], v[4]))
    _store5(a, o + 5, (v[5], v[6], v[7], v[8], v[9]))


@register_jitable(**NJIT)
def _corner_lanes(a, off, Pg, nb, i):  # pragma: no cover - compiled
    """:func:`mrsuspension.vehicle.physics.corner_value` on lanes: ``sum_j T[i, j] a[off + j]``
    of rows of a lane scratch ``a``, the corner map ``T`` from the RK4 parameters' rows
    ``Pg[i nb + j]`` (:func:`mrsuspension.vehicle.codegen.param_layout`: T first), in its
    order of operations."""
    z = _ld(Pg, i * nb) * _ld(a, off)
    for jb in range(1, nb):
        z = z + _ld(Pg, i * nb + jb) * _ld(a, off + jb)
    return z


if 2 * _WKS != 8 or _SETF != 5 or N_CONTACT != 10:  # pragma: no cover - written out for these
    raise ImportError("the vehicle kernel's lane Wk filter states are written for 4 sections")


# The predictor laws' prediction on lanes: a corner pair's lanes (the group's scenarios at
# two corners: 2 x _LANES = 8, the width of control.predict's lane functions) predict at
# once when all of them run a predictor law (KIND_PREDICTIVE) with one horizon and
# substep count; each lane rounds as its scalar call (the quarter car's kernel does the
# same for its lane groups).
_PLANES = 8
_ld8 = _row_loader(_PLANES)
#: Corners per prediction (2 on groups of four scenarios, 1 on groups of eight).
_CPP = _PLANES // _LANES
_P_NPRED, _P_NSUB, _P_H, _P_GR, _P_GF, _P_PV, _P_PD, _P_DTC = (_PRED_LAYOUT[k] for k in (
    "n_pred", "n_sub", "h", "gr", "gf", "pv", "pd", "dtc"))
if _PLANES % _LANES != 0 or _PRED_NPV != 12:  # pragma: no cover - the lane reads below are written for these
    raise ImportError("the vehicle kernel's lane prediction is written for 8 lanes and 12 plant fields")
#: Rows of a pair's parameter lanes: h, gr, gf, the plant vector (12), the damper (8).
_PP_ROWS = 3 + _PRED_NPV + 8


@register_jitable(**NJIT)
def _pair_lane(q, s0, nl, nc, p):  # pragma: no cover - compiled
    """(scenario, corner) of lane q of corner pair p (pad lanes repeat the group's last scenario)."""
    half = q // _LANES
    return s0 + min(q - half * _LANES, nl - 1), min(_CPP * p + half, nc - 1)


@register_jitable(**NJIT)
def _predict_pair(p, s0, nl, nc, cs, params, look, lin, n_pred, n_sub, pp, ring, road_rows, road, pr):  # pragma: no cover - compiled
    """The predictions of corner pair p's lanes into ``pr`` (6, 8): the scalar
    :func:`mrsuspension.control.predict.predict_over_delay` of each lane, on lanes."""
    windowed = False
    for q in range(_PLANES):
        s, i = _pair_lane(q, s0, nl, nc, p)
        pos = int(cs[s, i, 0])
        for m in range(n_pred):
            ring[m, q] = cs[s, i, _PRED_STATE + (pos + m) % n_pred]
        if look[s, i] >= 0:
            windowed = True
    lx = np.empty((7, _PLANES))   # the law's state and road, the applied-current and road-velocity estimates
    for q in range(_PLANES):
        s, i = _pair_lane(q, s0, nl, nc, p)
        l = q - (q // _LANES) * _LANES
        for c in range(5):
            lx[c, q] = lin[5 * i + c, min(l, nl - 1)]
        lx[5, q] = cs[s, i, 1]
        lx[6, q] = cs[s, i, 2]
    pv = (_ld8(pp, 3), _ld8(pp, 4), _ld8(pp, 5), _ld8(pp, 6), _ld8(pp, 7), _ld8(pp, 8), _ld8(pp, 9), _ld8(pp, 10),
          _ld8(pp, 11), _ld8(pp, 12), _ld8(pp, 13), _ld8(pp, 14))
    pd = (_ld8(pp, 15), _ld8(pp, 16), _ld8(pp, 17), _ld8(pp, 18), _ld8(pp, 19), _ld8(pp, 20), _ld8(pp, 21),
          _ld8(pp, 22))
    if windowed:
        n_road = 3 * n_pred * n_sub
        for q in range(_PLANES):
            s, i = _pair_lane(q, s0, nl, nc, p)
            _road_ahead(cs[s, i], lx[4, q], cs[s, i, 2], params[s, i, _P_DTC], params[s, i, _P_H], n_pred, n_sub,
                        road_rows[q])
            for r in range(n_road):
                road[r, q] = road_rows[q, r]
        out = _predict_tabled(_ld8(lx, 0), _ld8(lx, 1), _ld8(lx, 2), _ld8(lx, 3), _ld8(lx, 5), road, ring, 0,
                              n_pred, n_sub, _ld8(pp, 0), _ld8(pp, 1), _ld8(pp, 2), pv, pd)
    else:
        out = _predict_extrapolated(_ld8(lx, 0), _ld8(lx, 1), _ld8(lx, 2), _ld8(lx, 3), _ld8(lx, 5), _ld8(lx, 6),
                                    _ld8(lx, 4), ring, 0, n_pred, n_sub, _ld8(pp, 0), _ld8(pp, 1), _ld8(pp, 2), pv,
                                    pd)
    for c in range(6):
        _store_row(out[c], pr, c)


@register_jitable(**NJIT)
def _pair_setup(s0, nl, nc, lkind, params):  # pragma: no cover - compiled
    """Which corner pairs of the group predict on lanes (every lane a predictor law with
    one horizon and substep count), their horizons, substeps and parameter lanes."""
    n_pairs = (nc + _CPP - 1) // _CPP
    pair_pred = np.zeros(n_pairs, dtype=np.bool_)
    pair_npred = np.zeros(n_pairs, dtype=np.int64)
    pair_nsub = np.zeros(n_pairs, dtype=np.int64)
    pps = np.zeros((n_pairs, _PP_ROWS, _PLANES))
    n_road_max = 0
    for pp_ in range(n_pairs):
        s_, i_ = _pair_lane(0, s0, nl, nc, pp_)
        ok_ = True
        for q in range(_PLANES):   # lane 0 first: the others' rows are compared only with a predictor's
            s, i = _pair_lane(q, s0, nl, nc, pp_)
            if lkind[s, i] != _KIND_PREDICTIVE or params[s, i, _P_NPRED] != params[s_, i_, _P_NPRED] \
                    or params[s, i, _P_NSUB] != params[s_, i_, _P_NSUB]:
                ok_ = False
                break
        pair_pred[pp_] = ok_
        if ok_:
            pair_npred[pp_] = int(params[s_, i_, _P_NPRED])
            pair_nsub[pp_] = int(params[s_, i_, _P_NSUB])
            n_road_max = max(n_road_max, 3 * pair_npred[pp_] * pair_nsub[pp_])
            for q in range(_PLANES):
                s, i = _pair_lane(q, s0, nl, nc, pp_)
                pps[pp_, 0, q] = params[s, i, _P_H]
                pps[pp_, 1, q] = params[s, i, _P_GR]
                pps[pp_, 2, q] = params[s, i, _P_GF]
                for r in range(_PRED_NPV):
                    pps[pp_, 3 + r, q] = params[s, i, _P_PV + r]
                for r in range(8):
                    pps[pp_, 3 + _PRED_NPV + r, q] = params[s, i, _P_PD + r]
    any_pred = False
    for pp_ in range(n_pairs):
        if pair_pred[pp_]:
            any_pred = True
    return pair_pred, pair_npred, pair_nsub, pps, n_road_max, any_pred


# Rows of the group's road scratch (_own_roads): each side's front height, recurrence
# and flat-side flag, the copied-right-track flag, the front heights at road steps 2k,
# 2k + 1, 2k + 2 (3 a side) and the draws 2k, 2k + 1 (2 a side) of the step.
_RD_Z, _RD_PHI, _RD_FLAT, _RD_COPY, _RD_FV, _RD_INC = 0, 2, 4, 6, 7, 13
_RD_ROWS = 17


@register_jitable(**NJIT)
def _own_roads(k, s0, nl, n_sides, any_rear, rd, p_ring, r_ring, ring, own, delay, z0, mute, corner_side,
               corner_rear, z0s, zms, z1s):  # pragma: no cover - compiled
    """The roads at plant step ``k`` of the group's lanes whose tracks the kernel steps,
    from the step's draws (rows ``_RD_INC`` of the road scratch ``rd``, rows ``_RD_*``).

    Each side's front track's recurrence on lanes
    (:func:`mrsuspension.counter_rng.ou_plant_step`; a copied right track: the left one's
    heights after its own last one), the heights into the side's ring where a rear corner
    reads them (``any_rear``); then each corner's road at road steps 2k, 2k + 1, 2k + 2
    into rows of ``z0s``, ``zms``, ``z1s`` (a flat side: 0; a rear corner: its side's ring
    ``delay`` road steps back, lane by lane). Lanes that draw nothing hold finite values
    the caller overwrites or never reads (fed and pad lanes).

    ``R``'s arrays come one by one and nothing in here can raise: numba's pruning then
    drops the reference counts of the array arguments, which a named tuple's arrays or
    a call that may raise (the draws) would keep, two calls per array and step."""
    q0 = 2 * k
    n_ring = ring.shape[2]
    for sd in range(n_sides):
        z = _ld(rd, _RD_Z + sd)
        zm, z1 = _ou_plant_step(z, _ld(rd, _RD_PHI + sd), _ld(rd, _RD_INC + 2 * sd), _ld(rd, _RD_INC + 2 * sd + 1))
        if sd == 1:   # the copied right track: the left one's heights
            cp_ = _ld(rd, _RD_COPY)
            zm = _select(cp_, _ld(rd, _RD_FV + 1), zm)
            z1 = _select(cp_, _ld(rd, _RD_FV + 2), z1)
        _st(rd, _RD_FV + 3 * sd, z)
        _st(rd, _RD_FV + 3 * sd + 1, zm)
        _st(rd, _RD_FV + 3 * sd + 2, z1)
        _st(rd, _RD_Z + sd, z1)
    if any_rear:
        for l in range(nl):
            s = s0 + l
            if own[s] > 0:
                p1 = _wrap(p_ring[l] + 1, n_ring)
                p2 = _wrap(p_ring[l] + 2, n_ring)
                for sd in range(n_sides):
                    ring[s, sd, p1] = rd[_RD_FV + 3 * sd + 1, l]
                    ring[s, sd, p2] = rd[_RD_FV + 3 * sd + 2, l]
                p_ring[l] = p2
    for i in range(corner_side.shape[0]):
        sd = corner_side[i]
        flat = _ld(rd, _RD_FLAT + sd)
        if corner_rear[i] == 0:
            _st(z0s, i, _select(flat, 0.0 * flat, _ld(rd, _RD_FV + 3 * sd)))
            _st(zms, i, _select(flat, 0.0 * flat, _ld(rd, _RD_FV + 3 * sd + 1)))
            _st(z1s, i, _select(flat, 0.0 * flat, _ld(rd, _RD_FV + 3 * sd + 2)))
    if any_rear:
        for l in range(nl):
            s = s0 + l
            if own[s] > 0:
                r1 = _wrap(r_ring[l] + 1, n_ring)
                r2 = _wrap(r_ring[l] + 2, n_ring)
                q = q0 - delay[s]
                for i in range(corner_side.shape[0]):
                    if corner_rear[i] != 0:
                        sd = corner_side[i]
                        if mute[s, sd] > 0:
                            z0s[i, l] = 0.0
                            zms[i, l] = 0.0
                            z1s[i, l] = 0.0
                        else:
                            z0s[i, l] = ring[s, sd, r_ring[l]] if q >= 0 else z0[s, sd]
                            zms[i, l] = ring[s, sd, r1] if q + 1 >= 0 else z0[s, sd]
                            z1s[i, l] = ring[s, sd, r2] if q + 2 >= 0 else z0[s, sd]
                r_ring[l] = r2


@numba.njit(cache=True, nogil=True, **NJIT)
def _chunk_kernel(g0, g1, G_, B, S, R, W, REC, SE):  # pragma: no cover - compiled
    """Steps ``G_.k0 .. G_.k1 - 1`` of the lane groups ``g0 .. g1 - 1`` (group-outer,
    time-inner); group ``g`` is the :data:`_LANES` scenarios from ``g * _LANES`` (the last
    group's pad lanes repeat its last scenario and write nothing). ``nogil``: the engine
    runs blocks of groups on worker threads (:mod:`mrsuspension.engine.threads`).

    The groups' steps are this entry point's own body, not a registered function it
    calls: numba finalises each compiled function's LLVM module with all its callees
    linked in, so such a wrapper optimised and emitted the whole kernel twice (3.5 s
    of a 30 s cold compile), more than the few small shared functions that the
    kernel and the laws now each compile for themselves cost (numba keys a
    registered function's compiled code by whether its caller is the entry point).

    Per step: the roads (the stepped tracks' draws lane by lane, their recurrence on
    lanes, :func:`_own_roads`; the fed roads lane by lane) and, at a controller sample,
    the corners' true states on lanes and each scenario's sensors and laws lane by lane on
    scalars (a predictor law only reads its inputs and advances its road velocity there);
    the predictions of the corner pairs whose lanes all run a predictor
    law, on lanes (:func:`_predict_pair`); a predictor's decision on its prediction, lane
    by lane; the commands and desired forces, the actuators' lag and the RK4 step of the
    whole group on lanes (``_rk4_step``, traced with ``lanes``); the sensors' signals lane
    by lane; the running metrics, the divergence check and the state's commit on lanes;
    the records lane by lane. Each lane rounds as the scalar code does: one iteration of
    :func:`mrsuspension.vehicle.engine.step_chunk_numpy` per step, to the same bits."""
    for g in range(g0, g1):
        k0, k1, n_steps, h, sub, record_every, metrics_start_step, nb, nc = (
            G_.k0, G_.k1, G_.n_steps, G_.h, G_.sub, G_.record_every, G_.metrics_start_step, G_.nb, G_.nc)
        T, P, cp, pc, pd, static, lkind, params, window, oc, ideal, delay, gain_rise, gain_fall, limits = (
            B.T, B.P, B.cp, B.pc, B.pd, B.static_load, B.lkind, B.params, B.window, B.oc, B.ideal, B.delay_steps,
            B.gain_rise, B.gain_fall, B.limits)
        x, cs, cmd_buf, hist_buf, io, alive, diverged_at, acc, force_buf = (
            S.x, S.cs, S.cmd_buf, S.hist_buf, S.io, S.alive, S.diverged_at, S.acc, S.force_buf)
        fr = B.force_reading
        do_record, rec_x, rec_b, rec_c = REC.do_record, REC.rec_x, REC.rec_b, REC.rec_c
        nv = nb + nc
        nx = 2 * nv
        hist_len = hist_buf.shape[2]
        cmd_len = cmd_buf.shape[2]
        force_len = force_buf.shape[2]
        wkc, wec, rel_band = B.wk, B.we, B.rel_band
        sensed = SE.on[0] > 0
        Z = R.Z
        s0 = g * _LANES
        nl = min(_LANES, x.shape[0] - s0)
        n_par = P.shape[1]
        # The group's (rows, lanes) scratches of the RK4 step: state, parameters, applied
        # currents, delayed forces, roads in; new state, first-stage forces, derivative and
        # tyre/stop forces out. Pad lanes hold the last scenario's state and parameters.
        Xs = np.empty((nx, _LANES))
        Pg = np.empty((n_par, _LANES))
        apps = np.zeros((nc, _LANES))
        fds = np.zeros((nc, _LANES))
        z0s = np.zeros((nc, _LANES))
        zms = np.zeros((nc, _LANES))
        z1s = np.zeros((nc, _LANES))
        xns = np.empty((nx, _LANES))
        d0s = np.empty((nx, _LANES))
        f1s = np.empty((nc, _LANES))
        tls = np.empty((3 * nc, _LANES))   # per corner: tyre load, linear tyre load, stops' force at t_k
        # Each scenario's own values, lane by lane: its state and derivative as rows (the
        # scalar code's 1-D arrays), then (below) its command delays, held targets, tracks.
        XL = np.empty((_LANES, nx))
        D0L = np.empty((_LANES, nx))
        # The group's running metrics on lanes: accumulators, live flags (pad lanes 0),
        # seat weights, settling starts, static tyre loads (lift-off count; the plant's, contact).
        n_acc = acc.shape[1]
        accS = np.zeros((n_acc, _LANES))
        liveS = np.zeros((1, _LANES))
        seatS = np.zeros((nb, _LANES))
        settleS = np.zeros((1, _LANES))
        staticS = np.zeros((nc, _LANES))
        pcstatS = np.zeros((nc, _LANES))
        targets = np.zeros((nc, _LANES))      # the actuators' held targets, gains (lanes)
        grS = np.empty((nc, _LANES))
        gfS = np.empty((nc, _LANES))
        newS = np.zeros((1, _LANES))
        cmd_delay = np.empty((_LANES, nc), dtype=np.int64)
        phase = np.empty((_LANES, nc), dtype=np.int64)
        # The tracks the kernel steps, as lanes (R.own; pad and fed lanes draw nothing): the
        # road scratch of _own_roads (rows _RD_*) and R's arrays it reads.
        rd = np.zeros((_RD_ROWS, _LANES))
        r_sigma, r_base, r_heights, r_own, r_delay, r_z0, r_mute, r_side, r_rear = (
            R.sigma, R.base, R.ring, R.own, R.delay, R.z0, R.mute, R.corner_side, R.corner_rear)
        draws = np.zeros((2, _LANES), dtype=np.bool_)   # the lane draws the side's stream
        p_ring = np.zeros(_LANES, dtype=np.int64)
        r_ring = np.zeros(_LANES, dtype=np.int64)
        n_ring = R.ring.shape[2]
        n_sides = 0
        any_rear = False
        for i in range(nc):
            n_sides = max(n_sides, R.corner_side[i] + 1)
            if R.corner_rear[i] != 0:
                any_rear = True
        any_own = False
        any_fed = False
        any_modal = False   # a lane's corner runs the modal law (it reads the lane's whole state)
        for l in range(_LANES):
            s = s0 + min(l, nl - 1)
            for c in range(nx):
                XL[l, c] = x[s, c]
                Xs[c, l] = x[s, c]
            for q in range(n_par):
                Pg[q, l] = P[s, q]
            for i in range(nc):
                apps[i, l] = io[s, 0, i]
                grS[i, l] = gain_rise[s, i]
                gfS[i, l] = gain_fall[s, i]
        for l in range(nl):
            s = s0 + l
            liveS[0, l] = alive[s]
            for jb in range(nb):
                seatS[jb, l] = B.seat[s, jb]
            settleS[0, l] = B.settle_start[s]
            for i in range(nc):
                staticS[i, l] = static[s, i]
                pcstatS[i, l] = pc[s, i, _STATIC]
            for c in range(n_acc):
                accS[c, l] = acc[s, c]
            for i in range(nc):
                cmd_delay[l, i] = 0 if fr[s, i] > 0 else delay[s, i]
                phase[l, i] = cmd_delay[l, i] % sub
                if lkind[s, i] == KIND_MODAL:
                    any_modal = True
            # The tracks the kernel steps (R.own[s]; .engine.VehicleRoadPlan, .roads.TrackFeeder's
            # rules): each side's front track by its recurrence (the right one the left one with
            # identical tracks), its heights into the side's ring (road step q at q % n_ring) where
            # a rear corner reads them, d road steps back, the first height before the start; a
            # flat side 0.
            if R.own[s] > 0:
                any_own = True
                rd[_RD_COPY, l] = R.copy[s]
                for sd in range(2):
                    rd[_RD_Z + sd, l] = R.z[s, sd]
                    rd[_RD_PHI + sd, l] = R.phi[s, sd]
                    rd[_RD_FLAT + sd, l] = R.mute[s, sd]
                    draws[sd, l] = sd < n_sides and not (sd == 1 and R.copy[s] > 0)
            else:
                any_fed = True
            # Ring positions of road steps 2k and 2k - d (stepped by 2 below: no division per step).
            p_ring[l] = (2 * k0) % n_ring
            r_ring[l] = (2 * k0 - R.delay[s]) % n_ring
        # One body DOF and one corner whose map and seat weight are 1 on every lane: the seat's
        # vertical acceleration is the corner's body acceleration (1 x a = a), so its Wk
        # filter is the corner's, state for state (checked at the chunk's start); it runs once
        # and its states are copied into the seat's rows at the end.
        seat_wk0 = nb == 1 and nc == 1
        for l in range(nl):
            if seatS[0, l] != 1.0 or Pg[0, l] != 1.0:
                seat_wk0 = False
            for c in range(2 * _WKS):
                zs_, zc_ = accS[WEIGHTED0 + 1 + c, l], accS[_CORNER0 + CORNER_WK + c, l]
                if zs_ != zc_ or np.signbit(zs_) != np.signbit(zc_):
                    seat_wk0 = False
        # The controller-interval phases r_k at which some lane's delayed command changes
        # (below), and whether a lane of the group has a time-varying delay in the chunk.
        lookup_at = np.zeros(sub, dtype=np.bool_)
        for l in range(nl):
            for i in range(nc):
                lookup_at[phase[l, i]] = True
        tv_rows = B.delay_tv.shape[0]
        any_tv = False
        for jr in range(min(k0 // sub, tv_rows - 1), min((k1 - 1) // sub, tv_rows - 1) + 1):
            for l in range(nl):
                if B.delay_tv[jr, s0 + l] >= 0:
                    any_tv = True
        # Corner pairs whose lanes all run a predictor law with one horizon and substep count
        # predict on lanes (_predict_pair); their parameters' lanes once per chunk.
        pair_pred, pair_npred, pair_nsub, pps, n_road_max, any_pred = _pair_setup(s0, nl, nc, lkind, params)
        n_pairs = pair_pred.shape[0]
        # Each corner's law inputs (rows 5 i .. 5 i + 4: the state and road it reads), its law's
        # output, command and desired force, as lanes; the design dampers' models (8 rows a
        # corner), the force-law flags and the ideal actuators' flags as lanes.
        lin = np.zeros((5 * nc, _LANES))
        ys = np.zeros((nc, _LANES))
        cmdS = np.zeros((nc, _LANES))
        desS = np.zeros((nc, _LANES))
        pdmS = np.empty((8 * nc, _LANES))
        ocS = np.empty((nc, _LANES))
        idS = np.empty((nc, _LANES))
        for l in range(_LANES):
            s = s0 + min(l, nl - 1)
            for i in range(nc):
                for r in range(8):
                    pdmS[8 * i + r, l] = B.pdm[s, i, r]
                ocS[i, l] = oc[s, i]
                idS[i, l] = ideal[s, i]
        pring = np.empty((_PRED_RING if any_pred else 0, _PLANES))
        road_rows = np.empty((_PLANES, n_road_max))
        road_l = np.empty((n_road_max, _PLANES))
        prs = np.empty((n_pairs, 6, _PLANES))
        # k // sub, k % sub and k % record_every as counters (no division per step).
        j_k = k0 // sub
        r_k = k0 % sub
        r_rec = k0 % record_every
        for k in range(k0, k1):
            local = 2 * (k - k0)
            j = j_k
            # Each lane's state as a row (the scalar code's 1-D array) where lane-by-lane
            # code reads it: the modal law, the force ring, the sensors, the records.
            if (r_k == 0 and any_modal) or _HAS_FORCE or sensed or (do_record and r_rec == 0):
                for l in range(nl):
                    for c in range(nx):
                        XL[l, c] = Xs[c, l]
            if any_own:
                # Each side's draws 2k and 2k + 1, lane by lane (counter_rng.ou_increment).
                for l in range(_LANES):
                    for sd in range(n_sides):
                        if draws[sd, l]:
                            s = s0 + l
                            rd[_RD_INC + 2 * sd, l] = _ou_increment(r_sigma[s, sd], r_base[s, sd], np.uint64(2 * k))
                            rd[_RD_INC + 2 * sd + 1, l] = _ou_increment(r_sigma[s, sd], r_base[s, sd],
                                                                        np.uint64(2 * k + 1))
                _own_roads(k, s0, nl, n_sides, any_rear, rd, p_ring, r_ring, r_heights, r_own, r_delay, r_z0, r_mute,
                           r_side, r_rear, z0s, zms, z1s)
            if any_fed:   # the driver's road chunk (row R.zrow[s] of Z)
                for l in range(nl):
                    s = s0 + l
                    if R.own[s] <= 0:
                        for i in range(nc):
                            z0s[i, l] = Z[R.zrow[s], i, local]
                            zms[i, l] = Z[R.zrow[s], i, local + 1]
                            z1s[i, l] = Z[R.zrow[s], i, local + 2]
            if r_k == 0:
                # Each corner's true state (physics.corner_state) on lanes into its law's inputs
                # (a sensed batch: replaced below by the observer's estimates, lane by lane).
                for i in range(nc):
                    _st(lin, 5 * i, _corner_lanes(Xs, 0, Pg, nb, i))
                    _st(lin, 5 * i + 1, _ld(Xs, nb + i))
                    _st(lin, 5 * i + 2, _corner_lanes(Xs, nv, Pg, nb, i))
                    _st(lin, 5 * i + 3, _ld(Xs, nv + nb + i))
                for l in range(nl):
                    s = s0 + l
                    own = R.own[s] > 0
                    zrow = R.zrow[s]
                    # (No view of a lane's rows outside the code that reads it: each costs a
                    # reference count's increment and decrement.)
                    if sensed:
                        pms = B.pdm[s]       # the laws' damper models (inverse model, observer, fallback)
                        # Every corner's observer (its command of one delay ago), then the
                        # estimated wheelbase tracks' point j (the front observer's road).
                        for i in range(nc):
                            r = s * nc + i
                            jd = j - 1 - int(SE.sp[r, _SP_DELAY])
                            target = cmd_buf[s, i, jd % cmd_len] if jd >= 0 else 0.0
                            _sensed_estimate(j, target, SE.op[r], SE.os[r], SE.fp[r], SE.fs[r], SE.sp[r], SE.ss[r],
                                             pms[i], SE.nbase[r], SE.act[j - SE.j0[0], r], SE.kinds, SE.cols,
                                             SE.values, SE.held[r], SE.meas[r])
                            _record_sample(j, r, SE.meas[r], SE.os[r], SE.fs[r], SE.meas_rec, SE.est_rec, SE.mode_rec)
                            _body_velocity(SE.bv[r], j, SE.op[r], SE.os[r], SE.fs[r], SE.meas[r], SE.ss[r, _SS_U])
                            if j < SE.bv_rec.shape[0]:
                                SE.bv_rec[j, r] = SE.bv[r, _BV_V]
                        for i in range(nc):
                            f = W.source[s, i]
                            if f >= 0:
                                r = s * nc + f
                                _track_point(W.heights[s, i], W.good[s, i], j, SE.op[r], SE.os[r], SE.fs[r],
                                             SE.meas[r], SE.ss[r, _SS_U], W.tf[s, i])
                    for i in range(nc):
                        xl = (lin[5 * i, l], lin[5 * i + 1, l], lin[5 * i + 2, l], lin[5 * i + 3, l])
                        zl = z0s[i, l] if own else Z[zrow, nc + i, local]   # the law's road: its corner's (TrackFeeder)
                        if sensed:
                            r = s * nc + i
                            xl = (SE.os[r, 0], SE.os[r, 1], SE.bv[r, _BV_V], SE.os[r, 3])
                            zl = SE.os[r, 4]
                        win = window[s, i]
                        back = j - win
                        u_old = 0.0
                        if win > 0 and back >= 0:
                            u_old = hist_buf[s, i, back % hist_len]
                        kd = lkind[s, i]
                        if W.look[s, i] >= 0:   # the wheelbase preview window (control.preview)
                            _write_window(cs[s, i], _PREVIEW_AT, j, W.heights[s, i], W.good[s, i], W.look[s, i],
                                          W.lat[s, i], W.ts[s, i])
                        for c in range(4):
                            lin[5 * i + c, l] = xl[c]
                        lin[5 * i + 4, l] = zl
                        if pair_pred[i // _CPP]:   # predicts with its pair's lanes (below), then decides
                            _road_velocity_update(params[s, i], cs[s, i], zl)
                        elif kd == KIND_MODAL:
                            ys[i, l] = _modal_law(params[s, i], XL[l], nb, nv)
                        elif kd == _KIND_OPEN_LOOP:
                            ys[i, l] = B.profile[s, i, j]
                        else:
                            ys[i, l] = _apply_law(kd, params[s, i], cs[s, i], xl, zl, u_old)
            if r_k == 0 and any_pred:
                for pp_ in range(n_pairs):
                    if pair_pred[pp_]:
                        _predict_pair(pp_, s0, nl, nc, cs, params, W.look, lin, pair_npred[pp_], pair_nsub[pp_],
                                      pps[pp_], pring, road_rows, road_l, prs[pp_])
            if r_k == 0:
                # Each corner's command from its law's output (a predictor: its decision, lane by
                # lane) and the desired force, on lanes; then into the rings and io, lane by lane
                # (a sensed batch: the fallback's command in the degraded mode).
                for i in range(nc):
                    if pair_pred[i // _CPP]:
                        for l in range(nl):
                            s = s0 + l
                            q = (i - _CPP * (i // _CPP)) * _LANES + l
                            ys[i, l] = _predictive_decision(params[s, i], cs[s, i], prs[i // _CPP, 0, q],
                                                            prs[i // _CPP, 1, q], prs[i // _CPP, 2, q], prs[i // _CPP, 3, q],
                                                            prs[i // _CPP, 4, q], prs[i // _CPP, 5, q])
                    y = _ld(ys, i)
                    xl = (_ld(lin, 5 * i), _ld(lin, 5 * i + 1), _ld(lin, 5 * i + 2), _ld(lin, 5 * i + 3))
                    o = 8 * i
                    pdl = (_ld(pdmS, o), _ld(pdmS, o + 1), _ld(pdmS, o + 2), _ld(pdmS, o + 3), _ld(pdmS, o + 4),
                           _ld(pdmS, o + 5), _ld(pdmS, o + 6), _ld(pdmS, o + 7))
                    _st(cmdS, i, _command_from_law(y, xl, pdl, _ld(ocS, i), _ld(idS, i)))
                    _st(desS, i, _desired_force(y, xl, pdl, _ld(ocS, i)))
                for l in range(nl):
                    s = s0 + l
                    for i in range(nc):
                        hist_buf[s, i, j % hist_len] = ys[i, l]
                        c_new = cmdS[i, l]
                        if sensed:
                            c_new = _fallback_command(SE.fp[s * nc + i], SE.fs[s * nc + i], SE.os[s * nc + i],
                                                      B.pdm[s, i], c_new)
                        cmd_buf[s, i, j % cmd_len] = c_new
                        io[s, 1, i] = c_new
                        io[s, 2, i] = desS[i, l]
            # The delayed command cmd[(k - d) // sub] (as the numpy reference reads it) changes
            # only where (k - d) % sub == 0: looked up there and at the chunk's start, lane by
            # lane. A time-varying delay (delay_tv >= 0) is looked up at every step.
            if k == k0 or any_tv or lookup_at[r_k]:
                for l in range(nl):
                    s = s0 + l
                    dtv = B.delay_tv[min(j_k, tv_rows - 1), s]
                    for i in range(nc):
                        if dtv >= 0:
                            jd = (k - (0 if fr[s, i] > 0 else dtv)) // sub
                            targets[i, l] = cmd_buf[s, i, jd % cmd_len] if jd >= 0 else 0.0
                        elif k == k0 or r_k == phase[l, i]:
                            jd = (k - cmd_delay[l, i]) // sub
                            targets[i, l] = cmd_buf[s, i, jd % cmd_len] if jd >= 0 else 0.0
            # The actuators' lag on lanes (pad lanes: the last scenario's gains, target 0).
            for i in range(nc):
                _st(apps, i, _lag_step(_ld(apps, i), _ld(targets, i), _ld(grS, i), _ld(gfS, i)))
            if _HAS_FORCE:   # the force reading's ring of |F| and delayed forces, lane by lane
                for l in range(nl):
                    s = s0 + l
                    dtv = B.delay_tv[min(j_k, tv_rows - 1), s]
                    for i in range(nc):
                        xl = _corner_state(XL[l], T[s], nb, nc, i)
                        force_buf[s, i, k % force_len] = _delayed_force_magnitude(apps[i, l], xl, pd[s, i])
                        kf = k - (dtv if dtv >= 0 else delay[s, i])
                        fds[i, l] = (force_buf[s, i, kf % force_len] if kf >= 0
                                     else _delayed_force_magnitude(0.0, xl, pd[s, i]))
            stepping = k < n_steps
            # The last recorded step only needs d0 and f1 (its xn is not committed).
            _rk4_step(Xs, h, apps, fds, z0s, zms, z1s, Pg, xns, f1s, d0s, tls)
            summing = k >= metrics_start_step
            k_f = float(k)
            if do_record or sensed:   # the scalar code's rows of the derivative at t_k
                for l in range(nl):
                    for c in range(nx):
                        D0L[l, c] = d0s[c, l]
            if sensed:   # the sensors see each corner's true signals at t_k
                for l in range(nl):
                    s = s0 + l
                    X = XL[l]
                    d0 = D0L[l]
                    Ts = T[s]
                    for i in range(nc):
                        r = s * nc + i
                        sf = _sensor_lowpass_signals(SE.ss[r, _SS_FILT], SE.ss[r, _SS_FILT + 1],
                                                     SE.ss[r, _SS_FILT + 2], SE.gain[r, 0], SE.gain[r, 1],
                                                     SE.gain[r, 2], _corner_value(d0, nv, Ts, nb, i), d0[nv + nb + i],
                                                     X[nb + i])
                        SE.ss[r, _SS_FILT] = sf[0]
                        SE.ss[r, _SS_FILT + 1] = sf[1]
                        SE.ss[r, _SS_FILT + 2] = sf[2]
            # The running metrics of the whole group on lanes (accS: the group's
            # accumulators, pad lanes live 0), every step from k = 0 (the numpy reference's
            # order): the weighted body channels (the seat's vertical acceleration through Wk,
            # pitch and roll through We), each corner's Wk filter and settling states; the
            # sums of squares and the other running metrics from metrics_start_step
            # (mrsuspension.simulate.running.accumulate_corner's arithmetic).
            live = _ld(liveS, 0)
            sa = _ld(seatS, 0) * _ld(d0s, nv)
            for jb in range(1, nb):
                sa = sa + _ld(seatS, jb) * _ld(d0s, nv + jb)
            for c in range(nb):
                if c == 0 and seat_wk0:
                    continue   # the seat's channel is corner 0's: its Wk filter (below) serves both
                zb = WEIGHTED0 + WEIGHTED_ACC * c
                y, z = _wk_step(sa if c == 0 else _ld(d0s, nv + c), _wk_state(accS, zb + 1), wkc if c == 0 else wec)
                _wk_store(accS, zb + 1, z)
                if summing:
                    _st(accS, zb, _ld(accS, zb) + live * y * y)
            msk = live * (k_f >= _ld(settleS, 0))
            for i in range(nc):
                ca = _corner_lanes(d0s, nv, Pg, nb, i)
                zc = _corner_lanes(Xs, 0, Pg, nb, i)
                defl = _ld(Xs, nb + i)
                td = zc - defl - _ld(z0s, i)
                load = _ld(tls, 3 * i)
                b = _CORNER0 + _PER_CORNER * i
                aw, z = _wk_step(ca, _wk_state(accS, b + CORNER_WK), wkc)
                _wk_store(accS, b + CORNER_WK, z)
                sig = (ca, defl, td, load)
                for gs in range(4 if B.settling else 0):   # not on stationary roads (running.tracks_settling)
                    o = b + CORNER_SETTLING + _SETF * gs
                    ns = _settling_step(_ld(accS, o), _ld(accS, o + 1), _ld(accS, o + 2), _ld(accS, o + 3),
                                        _ld(accS, o + 4), sig[gs], k_f, msk, rel_band)
                    _store5(accS, o, ns)
                if summing:
                    _st(accS, b + _WK_SUM, _ld(accS, b + _WK_SUM) + live * aw * aw)
                    if i == 0 and seat_wk0:
                        _st(accS, WEIGHTED0, _ld(accS, WEIGHTED0) + live * aw * aw)
                    _st(accS, b + _ACC_SQ, _ld(accS, b + _ACC_SQ) + live * ca * ca)
                    _st(accS, b + _DEFL_SQ, _ld(accS, b + _DEFL_SQ) + live * defl * defl)
                    _st(accS, b + _TDEFL_SQ, _ld(accS, b + _TDEFL_SQ) + live * td * td)
                    _st(accS, b + _LOAD_SQ, _ld(accS, b + _LOAD_SQ) + live * load * load)
                    _st(accS, b + _ACC_PEAK, np.maximum(_ld(accS, b + _ACC_PEAK), live * np.abs(ca)))
                    _st(accS, b + _DEFL_PEAK, np.maximum(_ld(accS, b + _DEFL_PEAK), live * np.abs(defl)))
                    _st(accS, b + _TDEFL_PEAK, np.maximum(_ld(accS, b + _TDEFL_PEAK), live * np.abs(td)))
                    _st(accS, b + _LOAD_PEAK, np.maximum(_ld(accS, b + _LOAD_PEAK), live * np.abs(load)))
                    _st(accS, b + _LIFT, _ld(accS, b + _LIFT) + live * (load >= _ld(staticS, i)))
                    cb = b + CORNER_CONTACT
                    ct = _contact_step(_ld(accS, cb), _ld(accS, cb + 1), _ld(accS, cb + 2), _ld(accS, cb + 3),
                                       _ld(accS, cb + 4), _ld(accS, cb + 5), _ld(accS, cb + 6), _ld(accS, cb + 7),
                                       _ld(accS, cb + 8), _ld(accS, cb + 9), _ld(tls, 3 * i + 1) - _ld(pcstatS, i),
                                       load, _ld(tls, 3 * i + 2), k * h, h, live)
                    _store10(accS, cb, ct)
            if summing:
                for jb in range(nb):
                    aj = _ld(d0s, nv + jb)
                    _st(accS, _BODY_SQ + jb, _ld(accS, _BODY_SQ + jb) + live * aj * aj)
                    _st(accS, _BODY_PEAK + jb, np.maximum(_ld(accS, _BODY_PEAK + jb), live * np.abs(aj)))
                _st(accS, ACC_COUNT, _ld(accS, ACC_COUNT) + live)
            if do_record and r_rec == 0:
                for l in range(nl):
                    s = s0 + l
                    X = XL[l]
                    d0 = D0L[l]
                    Ts = T[s]
                    r = k // record_every
                    for c in range(nx):
                        rec_x[s, r, c] = X[c]
                    for jb in range(nb):
                        rec_b[s, r, jb] = d0[nv + jb]
                    for i in range(nc):
                        rec_c[s, r, 0, i] = _corner_value(d0, nv, Ts, nb, i)
                        rec_c[s, r, 1, i] = tls[3 * i, l]
                        rec_c[s, r, 2, i] = z0s[i, l]
                        rec_c[s, r, 3, i] = io[s, 2, i]
                        rec_c[s, r, 4, i] = io[s, 1, i]
                        rec_c[s, r, 5, i] = apps[i, l]
                        rec_c[s, r, 6, i] = f1s[i, l]
            if stepping:
                # |x| within the limits, on lanes (NaN and inf fail the comparison); a live lane
                # that fails diverges at t_k+1 and keeps its state; the others take the new one.
                ok = np.abs(_ld(xns, 0)) <= limits[0]
                for c in range(1, nx):
                    ok = ok * (np.abs(_ld(xns, c)) <= limits[c])
                newly = live * (1.0 - ok)
                if _any_positive(newly):
                    _st(newS, 0, newly)
                    for l in range(nl):
                        if newS[0, l] > 0:
                            diverged_at[s0 + l] = (k + 1) * h
                live = live * ok
                _st(liveS, 0, live)
                for c in range(nx):
                    _st(Xs, c, _select(live, _ld(xns, c), _ld(Xs, c)))
            r_k += 1
            if r_k == sub:
                r_k = 0
                j_k += 1
            r_rec += 1
            if r_rec == record_every:
                r_rec = 0
        if seat_wk0:
            for c in range(2 * _WKS):
                _st(accS, WEIGHTED0 + 1 + c, _ld(accS, _CORNER0 + CORNER_WK + c))
        for l in range(nl):
            s = s0 + l
            for c in range(nx):
                x[s, c] = Xs[c, l]
            for i in range(nc):
                io[s, 0, i] = apps[i, l]
            alive[s] = liveS[0, l]
            for c in range(n_acc):
                acc[s, c] = accS[c, l]
            if R.own[s] > 0:
                for sd in range(n_sides):
                    R.z[s, sd] = rd[_RD_Z + sd, l]


# ---- the structure's RK4 step (generated by mrsuspension.vehicle.kernel) ----
