"""Template of the quarter car's compiled chunk kernel (over a range of lane groups).

Not imported as it stands: :func:`mrsuspension.simulate.kernel._variant_kernel`
writes this text, followed by the variant's constants (``_HAS_FED``,
``_HAS_OU``, ``_HAS_FORCE``, the law dispatcher), into a
module of its own in the kernel directory and imports that
(:func:`mrsuspension.engine.jit.generated_module`), so numba's per-file disk
cache stamps each variant with its own file. The arithmetic is the shared
elementwise functions', registered for compiled callers by
:func:`mrsuspension.engine.jit.jitable`; this text adds only the bookkeeping
of :func:`mrsuspension.simulate.engine.step_chunk_numpy` in the same
operation order (see :mod:`mrsuspension.simulate.kernel`).

Arguments are named tuples (:mod:`mrsuspension.simulate.kernel`):
``G_`` the step range and grid, ``B`` the batch's packed arrays, ``S`` the
engine state, ``R`` the road chunk and the in-kernel road parameters, ``M``
the running metrics' constants, ``REC`` the records. Batch on the last axis
of ``Z``, the state arrays, ``delay_steps`` and the records (the engine's
layout); on the first axis of ``params``, ``cs``, ``pv``, ``pd``.
"""
import numba
import numpy as np
from numba.extending import register_jitable

from mrsuspension.actuator import lag_step as _lag_step
from mrsuspension.control.laws import KIND_OPEN_LOOP as _KIND_OPEN_LOOP
from mrsuspension.control.laws import KIND_PREDICTIVE as _KIND_PREDICTIVE
from mrsuspension.control.laws import apply_law as _builtin_law
from mrsuspension.control.laws import predictive_decision as _predictive_decision
from mrsuspension.control.predict import PRED_LAYOUT, PRED_NPV
from mrsuspension.control.predict import PRED_RING as _PRED_RING
from mrsuspension.control.predict import PRED_STATE as _PRED_STATE
from mrsuspension.control.predict import predict_extrapolated as _predict_extrapolated
from mrsuspension.control.predict import predict_over_delay as _predict_over_delay
from mrsuspension.control.predict import predict_tabled as _predict_tabled
from mrsuspension.control.predict import road_ahead as _road_ahead
from mrsuspension.control.predict import road_velocity_update as _road_velocity_update
from mrsuspension.control.preview import PREVIEW_AT as _PREVIEW_AT
from mrsuspension.counter_rng import ou_increment as _ou_increment
from mrsuspension.counter_rng import ou_plant_step as _ou_plant_step
from mrsuspension.engine.jit import NJIT
from mrsuspension.engine.lanes import LANES
from mrsuspension.engine.lanes import any_positive as _any_positive
from mrsuspension.engine.lanes import constant as _constant
from mrsuspension.engine.lanes import from_scratch as _from_scratch
from mrsuspension.engine.lanes import gather as _gather
from mrsuspension.engine.lanes import gather_col as _gather_col
from mrsuspension.engine.lanes import gather_index as _gather_index
from mrsuspension.engine.lanes import gather_row as _gather_row
from mrsuspension.engine.lanes import lanes_indices as _lanes_indices
from mrsuspension.engine.lanes import select as _select
from mrsuspension.engine.lanes import to_scratch as _to_scratch
from mrsuspension.simulate.physics import plant_outputs as _plant_outputs
from mrsuspension.simulate.physics import command_from_law as _command_from_law
from mrsuspension.simulate.physics import delayed_force_magnitude as _delayed_force_magnitude
from mrsuspension.simulate.physics import desired_force as _desired_force
from mrsuspension.simulate.physics import rk4_step as _rk4_step
from mrsuspension.simulate.physics import stage_force as _stage_force
from mrsuspension.simulate.running import (ACC_BODY_PEAK, ACC_BODY_SQ, ACC_COUNT, ACC_DEFL_PEAK,
                                           ACC_DEFL_SQ, ACC_LIFT, ACC_LOAD_PEAK, ACC_LOAD_SQ,
                                           ACC_SETTLING, ACC_TDEFL_PEAK, ACC_TDEFL_SQ, ACC_WK_STATE,
                                           ACC_WK_SUM, SETTLING_FIELDS, ACC_CONTACT, N_CONTACT)
from mrsuspension.simulate.running import contact_step as _contact_step
from mrsuspension.simulate.running import settling_step as _settling_step
from mrsuspension.control.preview import write_window as _write_window
from mrsuspension.estimation.health import fallback_command as _fallback_command
from mrsuspension.estimation.observer import sensor_lowpass_step as _sensor_lowpass_step
from mrsuspension.estimation.sample import SP_DELAY as _SP_DELAY
from mrsuspension.estimation.sample import SS_FILT as _SS_FILT
from mrsuspension.estimation.sample import record_sample as _record_sample
from mrsuspension.estimation.sample import sensed_estimate as _sensed_estimate
from mrsuspension.simulate.running import wk_step as _wk_step

# Settling-state rows of the four signals (body acceleration, deflection,
# tyre deflection, tyre load).
_SETTLE_BODY = ACC_SETTLING
_SETTLE_DEFL = ACC_SETTLING + SETTLING_FIELDS
_SETTLE_TDEFL = ACC_SETTLING + 2 * SETTLING_FIELDS
_SETTLE_LOAD = ACC_SETTLING + 3 * SETTLING_FIELDS

# Offsets of the predictor's parameters (control.predict) read by the lane-group prediction.
_P_NPRED, _P_NSUB, _P_H, _P_GR, _P_GF, _P_PV, _P_PD, _P_DTC = (PRED_LAYOUT[k] for k in (
    "n_pred", "n_sub", "h", "gr", "gf", "pv", "pd", "dtc"))
if PRED_NPV != 12:  # pragma: no cover - the lane gathers of the model's plant vector below are written for 12
    raise ImportError("the lane-group prediction gathers 12 plant fields")

# Variant constants (the generated module redefines them after this text).
_HAS_FED = True
_HAS_OU = True
_HAS_FORCE = True
_HAS_SENSING = True
_apply_law = _builtin_law
# A variant serving the package's mpc law (its kind and its two halves around the
# prediction; injected by mrsuspension.simulate.kernel): mpc lanes join the lane-group
# prediction of the predictor laws, and outside a prediction group the kernel runs
# mpc_law's steps itself (the variant's law dispatcher has no mpc).
_HAS_MPC = False
_KIND_MPC = -1
_mpc_window_start = None
_mpc_decision = None


@register_jitable(**NJIT)
def _predict_lane(p, cs, x, zr):  # pragma: no cover - compiled
    """:func:`mrsuspension.control.predict.predict_over_delay` of one lane, called from a
    registered function as ``predictive_law`` calls it (so that both calls share its
    compiled code: numba keys a registered function's compiled code by whether its caller
    is the compiled entry point)."""
    return _predict_over_delay(p, cs, x, zr)


@register_jitable(**NJIT)
def _param_lanes(params, col, idx, on):  # pragma: no cover - compiled
    """Lanes of ``params[idx, col]``; column 0 unless ``on`` (a batch's parameter rows
    are as long as its longest law's, which may be shorter than the predictor's)."""
    return _gather_col(params, col if on else 0, idx)


@register_jitable(**NJIT)
def _state_to_scratch(x0, x1, x2, x3, xa):  # pragma: no cover - compiled
    """Rows 0..3 of ``xa`` = the lanes of the four state components."""
    _to_scratch(x0, xa, 0)
    _to_scratch(x1, xa, 1)
    _to_scratch(x2, xa, 2)
    _to_scratch(x3, xa, 3)


@register_jitable(**NJIT)
def _settling_gather(acc, row, idx):  # pragma: no cover - compiled
    """The SETTLING_FIELDS settling-state lanes stored from ``row`` on (see simulate.running)."""
    return (_gather_row(acc, row, idx), _gather_row(acc, row + 1, idx), _gather_row(acc, row + 2, idx),
            _gather_row(acc, row + 3, idx), _gather_row(acc, row + 4, idx))


@register_jitable(**NJIT)
def _store_lanes(v, arr, row, base, n, scratch):  # pragma: no cover - compiled
    """arr[row, base + lane] = lane of v, for the lanes inside the batch."""
    _to_scratch(v, scratch, 0)
    for lane in range(LANES):
        if base + lane < n:
            arr[row, base + lane] = scratch[0, lane]


@numba.njit(cache=True, nogil=True, **NJIT)
def _chunk_kernel(g0, g1, G_, B, S, R, M, REC, SE):  # pragma: no cover - compiled
    """Steps ``G_.k0 .. G_.k1 - 1`` of the lane groups ``g0 .. g1 - 1``: one
    iteration of :func:`mrsuspension.simulate.engine.step_chunk_numpy` per
    step, in the same operation order.

    A group of :data:`LANES` consecutive scenarios advances through the whole
    chunk (time inner) with its running values in registers. The plant step
    (lag, RK4, outputs, metrics) runs on lanes; the per-scenario work (the
    law at each controller sample, ring buffers, divergence, records) lane
    by lane through a small scratch array. A group's lanes past the batch's
    end repeat its last scenario and write nothing. ``nogil``: the engine
    runs group blocks on worker threads (:mod:`mrsuspension.engine.threads`).

    ``SE`` holds the sensors and the observer of a sensed batch
    (:class:`mrsuspension.sensing.closed_loop.SensingHook`'s arrays; empty
    for an unsensed batch): with ``_HAS_SENSING`` and a sensed batch the law reads the observer's estimates
    (:func:`mrsuspension.estimation.sample.sensed_estimate` at each controller
    sample, the sensors' low-pass at each plant step) and the fallback's
    command replaces its own in the degraded mode.

    ``_HAS_FED``, ``_HAS_OU``, ``_HAS_FORCE``, ``_HAS_SENSING`` and ``_apply_law`` are globals
    of the variant (:func:`mrsuspension.simulate.kernel._variant_kernel`):
    constants at compile time, so the code of an absent feature is not
    compiled in."""
    for grp in range(g0, g1):
        k0, k1, n_steps, h, sub, record_every, metrics_start_step = (
            G_.k0, G_.k1, G_.n_steps, G_.h, G_.sub, G_.record_every, G_.metrics_start_step)
        kind, params, window, outputs_current, uses_damper, ideal, force_reading = (
            B.kind, B.params, B.window, B.outputs_current, B.uses_damper, B.ideal, B.force_reading)
        delay_steps, gain_rise, gain_fall, pv, pd, limits, profile = (
            B.delay_steps, B.gain_rise, B.gain_fall, B.pv, B.pd, B.limits, B.profile)
        delay_rows = delay_steps.shape[0]    # 1: every scenario's delay is constant
        x, cs, cmd_buf, hist_buf, force_buf, io, alive, diverged_at, acc, ou_z = (
            S.x, S.cs, S.cmd_buf, S.hist_buf, S.force_buf, S.io, S.alive, S.diverged_at, S.acc, S.ou_z)
        Z, zcol, road_ou, ou_phi, ou_sigma, ou_base = R.Z, R.zcol, R.road_ou, R.ou_phi, R.ou_sigma, R.ou_base
        pw_h, pw_good, pw_look, pw_lat, pw_ts = R.pw_h, R.pw_good, R.pw_look, R.pw_lat, R.pw_ts
        wkc, static_load, settle_start, rel_band, settling = M.wk, M.static_load, M.settle_start, M.rel_band, M.settling
        do_record, rec_x, rec = REC.do_record, REC.rec_x, REC.rec
        n = kind.shape[0]
        # A variant with the sensing code serves unsensed batches too (SE empty).
        sensed = SE.op.shape[0] > 0
        G = LANES
        cmd_len = cmd_buf.shape[0]
        hist_len = hist_buf.shape[0]
        force_len = force_buf.shape[0]
        base = grp * G
        idx = _lanes_indices(base, n)
        xa = np.empty((4, G))   # scratch: state lanes
        sa = np.empty((8, G))   # scratch: other lanes
        la = np.empty((5, G))   # scratch: the state and road each law reads (true or estimated)
        # A group of predictor laws (pred_lqr, pred_skyhook, pred_sh_add and, in a
        # variant with it, mpc) with one horizon and substep count predicts on lanes
        # (control.predict.predict_extrapolated; with a preview window in the group
        # predict_tabled on each lane's road_ahead), each lane rounding as its scalar
        # call; then each lane's law decides on its prediction.
        i_first = idx[0]
        pred_group = True
        windowed = False
        for lane in range(G):
            i = idx[lane]
            predictor = kind[i] == _KIND_PREDICTIVE
            if _HAS_MPC:
                if kind[i] == _KIND_MPC:
                    predictor = True
            if not predictor or params[i, _P_NPRED] != params[i_first, _P_NPRED] \
                    or params[i, _P_NSUB] != params[i_first, _P_NSUB]:
                pred_group = False
            if pw_look[i] >= 0:
                windowed = True
        n_pred_g = int(params[i_first, _P_NPRED]) if pred_group else 0
        n_sub_g = int(params[i_first, _P_NSUB]) if pred_group else 0
        ring = np.empty((_PRED_RING if pred_group else 0, G))
        n_road = 3 * n_pred_g * n_sub_g if windowed else 0
        road_rows = np.empty((G, n_road))   # each lane's road over the prediction
        road = np.empty((n_road, G))        # ... as lanes
        pr = np.empty((6, G))   # scratch: the lanes' predictions
        ph = _param_lanes(params, _P_H, idx, pred_group)
        pgr = _param_lanes(params, _P_GR, idx, pred_group)
        pgf = _param_lanes(params, _P_GF, idx, pred_group)
        ppv = (_param_lanes(params, _P_PV, idx, pred_group), _param_lanes(params, _P_PV + 1, idx, pred_group),
               _param_lanes(params, _P_PV + 2, idx, pred_group), _param_lanes(params, _P_PV + 3, idx, pred_group),
               _param_lanes(params, _P_PV + 4, idx, pred_group), _param_lanes(params, _P_PV + 5, idx, pred_group),
               _param_lanes(params, _P_PV + 6, idx, pred_group), _param_lanes(params, _P_PV + 7, idx, pred_group),
               _param_lanes(params, _P_PV + 8, idx, pred_group), _param_lanes(params, _P_PV + 9, idx, pred_group),
               _param_lanes(params, _P_PV + 10, idx, pred_group), _param_lanes(params, _P_PV + 11, idx, pred_group))
        ppd = (_param_lanes(params, _P_PD, idx, pred_group), _param_lanes(params, _P_PD + 1, idx, pred_group),
               _param_lanes(params, _P_PD + 2, idx, pred_group), _param_lanes(params, _P_PD + 3, idx, pred_group),
               _param_lanes(params, _P_PD + 4, idx, pred_group), _param_lanes(params, _P_PD + 5, idx, pred_group),
               _param_lanes(params, _P_PD + 6, idx, pred_group), _param_lanes(params, _P_PD + 7, idx, pred_group))
        x0 = _gather_row(x, 0, idx)
        x1 = _gather_row(x, 1, idx)
        x2 = _gather_row(x, 2, idx)
        x3 = _gather_row(x, 3, idx)
        applied = _gather_row(io, 0, idx)
        command = _gather_row(io, 1, idx)
        desired = _gather_row(io, 2, idx)
        live = _gather(alive, idx)
        a0 = _gather_row(acc, ACC_BODY_SQ, idx)
        a1 = _gather_row(acc, ACC_DEFL_SQ, idx)
        a2 = _gather_row(acc, ACC_TDEFL_SQ, idx)
        a3 = _gather_row(acc, ACC_LOAD_SQ, idx)
        a4 = _gather_row(acc, ACC_BODY_PEAK, idx)
        a5 = _gather_row(acc, ACC_DEFL_PEAK, idx)
        a6 = _gather_row(acc, ACC_TDEFL_PEAK, idx)
        a7 = _gather_row(acc, ACC_COUNT, idx)
        gr = _gather(gain_rise, idx)
        gf = _gather(gain_fall, idx)
        # Flags of the shared physics, one lane per scenario.
        ud = _gather(uses_damper, idx)
        idl = _gather(ideal, idx)
        fr = _gather(force_reading, idx)
        pvl = (_gather_col(pv, 0, idx), _gather_col(pv, 1, idx), _gather_col(pv, 2, idx),
               _gather_col(pv, 3, idx), _gather_col(pv, 4, idx), _gather_col(pv, 5, idx),
               _gather_col(pv, 6, idx), _gather_col(pv, 7, idx), _gather_col(pv, 8, idx),
               _gather_col(pv, 9, idx), _gather_col(pv, 10, idx), _gather_col(pv, 11, idx))
        pdl = (_gather_col(pd, 0, idx), _gather_col(pd, 1, idx), _gather_col(pd, 2, idx),
               _gather_col(pd, 3, idx), _gather_col(pd, 4, idx), _gather_col(pd, 5, idx),
               _gather_col(pd, 6, idx), _gather_col(pd, 7, idx))
        any_force = False
        if _HAS_FORCE:
            for lane in range(G):
                if force_reading[min(base + lane, n - 1)] > 0:
                    any_force = True
        zidx = _gather_index(zcol, idx)
        ou = _gather(road_ou, idx)
        phil = _gather(ou_phi, idx)
        zou = _gather(ou_z, idx)
        a8 = _gather_row(acc, ACC_WK_SUM, idx)
        a9 = _gather_row(acc, ACC_LOAD_PEAK, idx)
        a10 = _gather_row(acc, ACC_LIFT, idx)
        wz = (_gather_row(acc, ACC_WK_STATE, idx), _gather_row(acc, ACC_WK_STATE + 1, idx),
              _gather_row(acc, ACC_WK_STATE + 2, idx), _gather_row(acc, ACC_WK_STATE + 3, idx),
              _gather_row(acc, ACC_WK_STATE + 4, idx), _gather_row(acc, ACC_WK_STATE + 5, idx),
              _gather_row(acc, ACC_WK_STATE + 6, idx), _gather_row(acc, ACC_WK_STATE + 7, idx))
        st0 = _settling_gather(acc, _SETTLE_BODY, idx)
        st1 = _settling_gather(acc, _SETTLE_DEFL, idx)
        st2 = _settling_gather(acc, _SETTLE_TDEFL, idx)
        st3 = _settling_gather(acc, _SETTLE_LOAD, idx)
        ct = (_gather_row(acc, ACC_CONTACT, idx), _gather_row(acc, ACC_CONTACT + 1, idx),
              _gather_row(acc, ACC_CONTACT + 2, idx), _gather_row(acc, ACC_CONTACT + 3, idx),
              _gather_row(acc, ACC_CONTACT + 4, idx), _gather_row(acc, ACC_CONTACT + 5, idx),
              _gather_row(acc, ACC_CONTACT + 6, idx), _gather_row(acc, ACC_CONTACT + 7, idx),
              _gather_row(acc, ACC_CONTACT + 8, idx), _gather_row(acc, ACC_CONTACT + 9, idx))
        static_l = _gather(static_load, idx)
        sstart = _gather(settle_start, idx)
        f_del = fr * 0.0
        # The sensors' low-passed signals (sensed batches).
        sf0 = fr * 0.0
        sf1 = fr * 0.0
        sf2 = fr * 0.0
        sg0 = fr * 0.0
        sg1 = fr * 0.0
        sg2 = fr * 0.0
        if _HAS_SENSING and sensed:
            sf0 = _gather_col(SE.ss, _SS_FILT, idx)
            sf1 = _gather_col(SE.ss, _SS_FILT + 1, idx)
            sf2 = _gather_col(SE.ss, _SS_FILT + 2, idx)
            sg0 = _gather_col(SE.gain, 0, idx)
            sg1 = _gather_col(SE.gain, 1, idx)
            sg2 = _gather_col(SE.gain, 2, idx)
        target_lo = _constant(0.0)
        target_hi = _constant(0.0)
        switch = _constant(0.0)
        k_interval = 0
        for k in range(k0, k1):
            local = 2 * (k - k0)
            # Road at t_k, t_k + h/2, t_k + h: fed by the driver (Z) and/or the
            # filtered-noise recurrence z_{j+1} = phi z_j + sigma e_j stepped here,
            # e_j drawn from the counter-based stream of the scenario's seed.
            if _HAS_OU:
                for lane in range(G):
                    i = min(base + lane, n - 1)
                    if road_ou[i] > 0:
                        sa[6, lane] = _ou_increment(ou_sigma[i], ou_base[i], np.uint64(2 * k))
                        sa[7, lane] = _ou_increment(ou_sigma[i], ou_base[i], np.uint64(2 * k + 1))
                    else:   # a driver-fed road: no draws (its lane takes Z below)
                        sa[6, lane] = 0.0
                        sa[7, lane] = 0.0
                zou_m, zou_1 = _ou_plant_step(zou, phil, _from_scratch(sa, 6), _from_scratch(sa, 7))
                if _HAS_FED:
                    zr0 = _select(ou, zou, _gather_row(Z, local, zidx))
                    zrm = _select(ou, zou_m, _gather_row(Z, local + 1, zidx))
                    zr1 = _select(ou, zou_1, _gather_row(Z, local + 2, zidx))
                else:
                    zr0 = zou
                    zrm = zou_m
                    zr1 = zou_1
                zou = zou_1
            else:
                zr0 = _gather_row(Z, local, zidx)
                zrm = _gather_row(Z, local + 1, zidx)
                zr1 = _gather_row(Z, local + 2, zidx)
            xs = (x0, x1, x2, x3)
            j = k // sub
            if k % sub == 0:
                _state_to_scratch(x0, x1, x2, x3, xa)
                _to_scratch(command, sa, 0)
                _to_scratch(desired, sa, 1)
                _to_scratch(zr0, sa, 2)
                if _HAS_SENSING and sensed:
                    _to_scratch(sf0, sa, 3)
                    _to_scratch(sf1, sa, 4)
                    _to_scratch(sf2, sa, 5)
                # What each law reads: the true state and road, or its observer's estimates.
                for lane in range(G):
                    i = base + lane
                    if i < n:
                        xl = (xa[0, lane], xa[1, lane], xa[2, lane], xa[3, lane])
                        zl = sa[2, lane]
                        if _HAS_SENSING and sensed:
                            se_os = SE.os[i]
                            for c in range(3):
                                SE.ss[i, _SS_FILT + c] = sa[3 + c, lane]
                            jd = j - 1 - int(SE.sp[i, _SP_DELAY])
                            target_est = cmd_buf[jd % cmd_len, i] if jd >= 0 else 0.0
                            _sensed_estimate(j, target_est, SE.op[i], se_os, SE.fp[i], SE.fs[i], SE.sp[i],
                                             SE.ss[i], pd[i, 8:], SE.nbase[i], SE.act[j - SE.j0[0], i],
                                             SE.kinds, SE.cols, SE.values, SE.held[i], SE.meas[i])
                            _record_sample(j, i, SE.meas[i], se_os, SE.fs[i], SE.meas_rec, SE.est_rec,
                                           SE.mode_rec)
                            xl = (se_os[0], se_os[1], se_os[2], se_os[3])
                            zl = se_os[4]
                        for c in range(4):
                            la[c, lane] = xl[c]
                        la[4, lane] = zl
                        if pw_look[i] >= 0:   # the preview channel (control.preview), before the prediction
                            _write_window(cs[i], _PREVIEW_AT, j, pw_h[i], pw_good[i], pw_look[i],
                                          pw_lat[i], pw_ts[i])
                        if pred_group:
                            _road_velocity_update(params[i], cs[i], zl)
                            if _HAS_MPC:
                                if kind[i] == _KIND_MPC:
                                    _mpc_window_start(params[i], cs[i])
                    else:   # a pad lane repeats the last scenario (it writes nothing)
                        for c in range(5):
                            la[c, lane] = la[c, lane - 1]
                if pred_group:
                    for lane in range(G):
                        i = idx[lane]
                        pos = int(cs[i, 0])
                        for m in range(n_pred_g):
                            ring[m, lane] = cs[i, _PRED_STATE + (pos + m) % n_pred_g]
                    if windowed:
                        for lane in range(G):
                            i = idx[lane]
                            _road_ahead(cs[i], la[4, lane], cs[i, 2], params[i, _P_DTC], params[i, _P_H], n_pred_g,
                                        n_sub_g, road_rows[lane])
                            for r in range(n_road):
                                road[r, lane] = road_rows[lane, r]
                        q = _predict_tabled(_from_scratch(la, 0), _from_scratch(la, 1), _from_scratch(la, 2),
                                            _from_scratch(la, 3), _gather_col(cs, 1, idx), road, ring, 0, n_pred_g,
                                            n_sub_g, ph, pgr, pgf, ppv, ppd)
                    else:
                        q = _predict_extrapolated(_from_scratch(la, 0), _from_scratch(la, 1), _from_scratch(la, 2),
                                                  _from_scratch(la, 3), _gather_col(cs, 1, idx),
                                                  _gather_col(cs, 2, idx), _from_scratch(la, 4), ring, 0, n_pred_g,
                                                  n_sub_g, ph, pgr, pgf, ppv, ppd)
                    for c in range(6):
                        _to_scratch(q[c], pr, c)
                for lane in range(G):
                    i = base + lane
                    if i < n:
                        xl = (la[0, lane], la[1, lane], la[2, lane], la[3, lane])
                        zl = la[4, lane]
                        win = window[i]
                        back = j - win
                        u_old = 0.0
                        if win > 0 and back >= 0:
                            u_old = hist_buf[back % hist_len, i]
                        if kind[i] == _KIND_OPEN_LOOP:
                            y = profile[j, i]
                        elif pred_group:
                            mpc_lane = False
                            if _HAS_MPC:   # (a constant: a variant without mpc compiles none of this)
                                mpc_lane = kind[i] == _KIND_MPC
                                if mpc_lane:
                                    y = _mpc_decision(params[i], cs[i], zl, pr[0, lane], pr[1, lane], pr[2, lane],
                                                      pr[3, lane], pr[5, lane])
                            if not mpc_lane:
                                y = _predictive_decision(params[i], cs[i], pr[0, lane], pr[1, lane], pr[2, lane],
                                                         pr[3, lane], pr[4, lane], pr[5, lane])
                        else:
                            mpc_lane = False
                            if _HAS_MPC:
                                mpc_lane = kind[i] == _KIND_MPC
                                if mpc_lane:
                                    # mpc_law's steps (control.mpc), in its order: the variant's law
                                    # dispatcher leaves mpc out, so that its QP is compiled (and
                                    # optimised by LLVM) in one caller fewer. Kept equal to mpc_law by
                                    # test_mpc::test_kernel_matches_numpy_engine_and_stays_semi_active.
                                    _road_velocity_update(params[i], cs[i], zl)
                                    _mpc_window_start(params[i], cs[i])
                                    xh0, xh1, xh2, xh3, _cur, i_next = _predict_lane(params[i], cs[i], xl, zl)
                                    y = _mpc_decision(params[i], cs[i], zl, xh0, xh1, xh2, xh3, i_next)
                            if not mpc_lane:
                                y = _apply_law(kind[i], params[i], cs[i], xl, zl, u_old)
                        hist_buf[j % hist_len, i] = y
                        oc = outputs_current[i]
                        c_new = _command_from_law(y, xl, pd[i, 8:], oc, ideal[i])
                        if _HAS_SENSING and sensed:   # the fallback's command in the degraded mode
                            c_new = _fallback_command(SE.fp[i], SE.fs[i], SE.os[i], pd[i, 8:], c_new)
                        cmd_buf[j % cmd_len, i] = c_new
                        sa[0, lane] = c_new
                        sa[1, lane] = _desired_force(y, xl, pd[i, 8:], oc)
                command = _from_scratch(sa, 0)
                desired = _from_scratch(sa, 1)
            # Current reading: the command is late by the delay d; force reading: the
            # force is. The command read at step k is cmd[jd], jd = (k - d) // sub (as
            # the numpy reference). Within controller interval j (k = j sub + t) that is
            # cmd[j - q - 1] for t < r and cmd[j - q] for t >= r, d = q sub + r: both
            # are looked up once per interval (and at the chunk's start).
            if k % sub == 0 or k == k0:
                for lane in range(G):
                    i = min(base + lane, n - 1)
                    d = delay_steps[j if delay_rows > 1 else 0, i]
                    if force_reading[i] > 0:
                        d = 0
                    q = d // sub
                    j_lo = j - q - 1
                    j_hi = j - q
                    sa[2, lane] = cmd_buf[j_lo % cmd_len, i] if j_lo >= 0 else 0.0
                    sa[3, lane] = cmd_buf[j_hi % cmd_len, i] if j_hi >= 0 else 0.0
                    sa[4, lane] = d - q * sub
                target_lo = _from_scratch(sa, 2)
                target_hi = _from_scratch(sa, 3)
                switch = _from_scratch(sa, 4)
                k_interval = j * sub
            target = _select(_constant(float(k - k_interval)) >= switch, target_hi, target_lo)
            applied = _lag_step(applied, target, gr, gf)
            if _HAS_FORCE and any_force:
                # The force history only matters for the force reading (stage_force
                # multiplies it by force_reading = 0 otherwise, and it is finite).
                _to_scratch(applied, sa, 3)
                _state_to_scratch(x0, x1, x2, x3, xa)
                for lane in range(G):
                    i = base + lane
                    fd = 0.0
                    if i < n and force_reading[i] > 0:
                        xl = (xa[0, lane], xa[1, lane], xa[2, lane], xa[3, lane])
                        force_buf[k % force_len, i] = _delayed_force_magnitude(sa[3, lane], xl, pd[i])
                        kf = k - delay_steps[j if delay_rows > 1 else 0, i]
                        if kf >= 0:
                            fd = force_buf[kf % force_len, i]
                        else:
                            fd = _delayed_force_magnitude(0.0, xl, pd[i])
                    sa[4, lane] = fd
                f_del = _from_scratch(sa, 4)
            stepping = k < n_steps
            if stepping:
                n0, n1, n2, n3, f1 = _rk4_step(xs, h, applied, f_del, zr0, zrm, zr1, pvl, pdl, ud, idl, fr)
            else:
                n0, n1, n2, n3 = x0, x1, x2, x3
                f1 = _stage_force(applied, f_del, x1, x3, pdl, ud, idl, fr)
            acc_b, defl, tdefl, load, lift, f_stop = _plant_outputs(xs, f1, zr0, (zrm - zr0) / (0.5 * h), pvl)
            if _HAS_SENSING and sensed:
                sf0, sf1, sf2 = _sensor_lowpass_step(sf0, sf1, sf2, sg0, sg1, sg2, xs, f1, zr0,
                                                     (zrm - zr0) / (0.5 * h), pvl)
            aw, wz = _wk_step(acc_b, wz, wkc)
            k_f = float(k)
            if settling:   # a batch with a road that is not stationary (running.tracks_settling)
                ms = live * (_constant(k_f) >= sstart)
                st0 = _settling_step(st0[0], st0[1], st0[2], st0[3], st0[4], acc_b, k_f, ms, rel_band)
                st1 = _settling_step(st1[0], st1[1], st1[2], st1[3], st1[4], defl, k_f, ms, rel_band)
                st2 = _settling_step(st2[0], st2[1], st2[2], st2[3], st2[4], tdefl, k_f, ms, rel_band)
                st3 = _settling_step(st3[0], st3[1], st3[2], st3[3], st3[4], load, k_f, ms, rel_band)
            if k >= metrics_start_step:
                a0 = a0 + live * acc_b * acc_b
                a1 = a1 + live * defl * defl
                a2 = a2 + live * tdefl * tdefl
                a3 = a3 + live * load * load
                a4 = np.maximum(a4, live * np.abs(acc_b))
                a5 = np.maximum(a5, live * np.abs(defl))
                a6 = np.maximum(a6, live * np.abs(tdefl))
                a7 = a7 + live
                a8 = a8 + live * aw * aw
                a9 = np.maximum(a9, live * np.abs(load))
                a10 = a10 + live * (load >= static_l)
                ct = _contact_step(ct[0], ct[1], ct[2], ct[3], ct[4], ct[5], ct[6], ct[7], ct[8], ct[9],
                                   lift, load, f_stop, k_f * h, h, live)
            if do_record and k % record_every == 0:
                r = k // record_every
                _state_to_scratch(x0, x1, x2, x3, xa)
                _to_scratch(acc_b, sa, 0)
                _to_scratch(load, sa, 1)
                _to_scratch(zr0, sa, 2)
                _to_scratch(desired, sa, 3)
                _to_scratch(command, sa, 4)
                _to_scratch(applied, sa, 5)
                _to_scratch(f1, sa, 6)
                for lane in range(G):
                    i = base + lane
                    if i < n:
                        for c in range(4):
                            rec_x[r, c, i] = xa[c, lane]
                        for c in range(7):
                            rec[r, c, i] = sa[c, lane]
            if stepping:
                # |x| within the limits, lane by lane (NaN and inf fail the comparison).
                ok = ((np.abs(n0) <= limits[0]) * (np.abs(n1) <= limits[1])
                      * (np.abs(n2) <= limits[2]) * (np.abs(n3) <= limits[3]))
                newly = live * (1.0 - ok)
                if _any_positive(newly):
                    _to_scratch(newly, sa, 5)
                    for lane in range(G):
                        if sa[5, lane] > 0 and base + lane < n:
                            diverged_at[base + lane] = (k + 1) * h
                live = live * ok
                x0 = _select(live, n0, x0)
                x1 = _select(live, n1, x1)
                x2 = _select(live, n2, x2)
                x3 = _select(live, n3, x3)
        _state_to_scratch(x0, x1, x2, x3, xa)
        for lane in range(G):
            i = base + lane
            if i < n:
                for c in range(4):
                    x[c, i] = xa[c, lane]
        _store_lanes(applied, io, 0, base, n, sa)
        _store_lanes(command, io, 1, base, n, sa)
        _store_lanes(desired, io, 2, base, n, sa)
        _to_scratch(live, sa, 0)
        for lane in range(G):
            if base + lane < n:
                alive[base + lane] = sa[0, lane]
        _store_lanes(a0, acc, ACC_BODY_SQ, base, n, sa)
        _store_lanes(a1, acc, ACC_DEFL_SQ, base, n, sa)
        _store_lanes(a2, acc, ACC_TDEFL_SQ, base, n, sa)
        _store_lanes(a3, acc, ACC_LOAD_SQ, base, n, sa)
        _store_lanes(a4, acc, ACC_BODY_PEAK, base, n, sa)
        _store_lanes(a5, acc, ACC_DEFL_PEAK, base, n, sa)
        _store_lanes(a6, acc, ACC_TDEFL_PEAK, base, n, sa)
        _store_lanes(a7, acc, ACC_COUNT, base, n, sa)
        _store_lanes(a8, acc, ACC_WK_SUM, base, n, sa)
        _store_lanes(a9, acc, ACC_LOAD_PEAK, base, n, sa)
        _store_lanes(a10, acc, ACC_LIFT, base, n, sa)
        for c in range(8):
            _store_lanes(wz[c], acc, ACC_WK_STATE + c, base, n, sa)
        for c in range(5):
            _store_lanes(st0[c], acc, _SETTLE_BODY + c, base, n, sa)
            _store_lanes(st1[c], acc, _SETTLE_DEFL + c, base, n, sa)
            _store_lanes(st2[c], acc, _SETTLE_TDEFL + c, base, n, sa)
            _store_lanes(st3[c], acc, _SETTLE_LOAD + c, base, n, sa)
        for c in range(N_CONTACT):
            _store_lanes(ct[c], acc, ACC_CONTACT + c, base, n, sa)
        _to_scratch(zou, sa, 0)
        for lane in range(G):
            if base + lane < n:
                ou_z[base + lane] = sa[0, lane]
        if _HAS_SENSING and sensed:
            _to_scratch(sf0, sa, 0)
            _to_scratch(sf1, sa, 1)
            _to_scratch(sf2, sa, 2)
            for lane in range(G):
                if base + lane < n:
                    for c in range(3):
                        SE.ss[base + lane, _SS_FILT + c] = sa[c, lane]
