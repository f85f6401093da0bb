"""Compiled (numba) kernel of the SLIP + motion-tactics model: the fast integrator.

Physics only; no Gymnasium here. Everything works on flat float64 arrays so that one
compiled call can advance a whole batch of runners (``run_batch``, parallel over cores)
or a single runner by one step (``update_controls`` + ``simulate_step``, used by the env).

Model (Kitagawa et al. 2025, Eq. 4-10; see docs/MODEL.md):

* Flight: ballistic, closed form. Touchdown when y = L0 cos(theta); foot at x + L0 sin(theta).
* Stance, foot at the origin, r = (x, y), l = |r|, u = r / l, l' = r.v / l:
  ``m a = [k (L0 - l) - c l' + f_push] u - m g e_y`` with ``f_push = f_in`` from maximum
  compression (l' = 0) to take-off, 0 before.
* Integrated with the 8th-order Dormand-Prince tableau (:mod:`slip_env.model.dop853`, SciPy's ``DOP853``) at a
  fixed step ``dt_s``; the events (maximum compression, take-off, lowest COG point) are located
  exactly by Newton iteration on the length of the last step, so the push-off discontinuity
  falls on a step boundary. The step is spelled out with the constant tableau (``dop853_step``, the
  same operations as the loop of ``rk_step``) and the acceleration at the current state is
  evaluated once per state (the results are those of the loop, bit for bit).
* Option ``stance_scheme="dense"`` (off by default): steps DENSE_STEP_FACTOR times as long, the
  events and the lowest point found on each step's 7th-order dense output (``stance_dense``).

Modules: the stance with the default scheme (tableau, dynamics, events) is
:mod:`slip_env.model.integrator`, the dense scheme :mod:`slip_env.model.integrator_dense`; the
flight, the tactics and one running step are :mod:`slip_env.model.step`; this module holds the
runs (one run, a batch LANES runs at a time per thread, the summary), and re-exports the other
modules' names (``kernel.stance``, ``kernel.dop853_step``, ``kernel.pre_stance``, ...).

Array layouts (``P_*`` parameters, ``S_*`` runner state, ``R_*`` per-step record, ``U_*`` run
summary, ``TD_*`` touchdown, ``TO_*`` take-off, ``ST_*`` status codes) are declared in
:mod:`slip_env.model.layout`.

Failures (docs/MODEL.md, "Falls and failures"): no input in the documented ranges makes the kernel
raise, return a non-finite value or run without bound. Every quotient whose denominator can be 0
is guarded by a status before it is computed (a step that takes no time: ``zero_time_step``); the
integrator's functions (``INTEGRATOR_JIT``) are compiled with numba's ``error_model="numpy"``, so
an arithmetic failure inside a stage (e.g. a zero leg length for a leg of L0 ~ 1e-300 m) gives
inf/NaN, which the finiteness check after every step reports as ``nonfinite``; the work of a run
is bounded by ``MAX_LEG_RATE_RAD_S`` (``too_stiff``) and :func:`max_run_steps` (``step_limit``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from numba.core import cgutils, types
from numba.extending import intrinsic

from . import dop853, dop853_steps, dynamics, indices, integrator, integrator_dense, layout, options, step, tactics
from .jit import CompileNotice, refresh_stale_cache, source_stamp
# the index constants of the layouts (slip_env.model.layout; also read as kernel.P_M etc. outside)
from .indices import (P_M, P_C, P_L0, P_G, P_VREF, P_EREF, P_FLOOR, P_MAXST, P_DT, P_SPEED, P_EVINIT, P_TAKEOFF,
                      P_AMP, P_DUR, P_WINDOW, P_SETTLE, P_PMODE, P_AREF, P_SCHEME, P_NTAC, P_TACTICS, TC_SIG, TC_ACT,
                      TC_GAIN, TC_SCALE, TC_FROM, NTC, S_T, S_X, S_Y, S_VX, S_VY, S_K, S_TH, S_F, S_EVL, S_EVP, S_EL, S_N, S_TDT, S_TDX,
                      S_STATUS, S_P, S_AL, R_TD_T, R_TD_X, R_LO_T, R_APEX_T, R_APEX_X, R_APEX_Y, R_APEX_VX, R_MIN_Y,
                      R_SPEED, R_E, R_K, R_TH, R_F, R_STRIDE, R_PERIOD, R_AMP, R_TD_Y, R_MC_T, R_START_Y, U_STATUS,
                      U_NSTEPS, U_T_END, U_NWIN, U_STRIDE, U_STRIDE_SD, U_CAD, U_CAD_SD, U_SPEED, U_SPEED_SD, U_AMP,
                      U_AMP_SD, U_SETTLE, U_SETTLED, U_K_END, U_TH_END, U_F_END, U_E_MEAN, TD_XREL, TD_Y, TD_VX,
                      TD_VY, TD_FOOT, TD_T, TD_X, TO_DUR, TO_X, TO_Y, TO_VX, TO_VY, TO_T_MC, TO_Y_MIN, ST_OK,
                      ST_APEX_LOW, ST_FLOOR, ST_BACK, ST_NOLIFT, ST_NONFINITE, ST_ZERO_TIME, ST_STEP_LIMIT,
                      ST_TOO_STIFF, NP, NS, NR, NU, NTD, NTO)
# the stance (re-exported: also read as kernel.<name> outside)
from .integrator import (N_STAGES, N_INTERP, WORK_ROWS, STIFF_STEP, MAX_LEG_RATE_RAD_S, DENSE_STEP_FACTOR,
                         MAX_CADENCE_HZ,
                         STEP_ALLOWANCE, stance_accel, rk_step, dop853_step, EV_MAXCOMP, EV_TAKEOFF_LEN,
                         EV_TAKEOFF_FORCE, stance_event, hermite_root, stance, stance_result, STANCE_GOES_ON,
                         LANES, LANE_ROWS, LANE_BUF_ROWS, LN_X, LN_Y, LN_VX, LN_VY, LN_AX, LN_AY, LN_H, LN_K, LN_C,
                         LN_L0, LN_M, LN_G, LN_PUSH, LN_PPERP, LO_X, LO_Y, LO_VX, LO_VY, LO_AX, LO_AY, LO_L, LO_LD,
                         LO_F, TINY_STEP, stance_begin, stance_step_event, step_event_at, locate_refine,
                         locate_newton, leg_event,
                         lowest_point_in_step, stance_finish, dop853_lanes)
from .integrator_dense import (dop853_step_stages, stance_dense, DENSE_BUF_ROWS, DN_X, DN_Y, DN_VX, DN_VY, DN_AX,
                               DN_AY, DN_H, DN_AL, DN_BK, DN_CC, DN_G, DO_X, DO_Y, DO_VX, DO_VY, dense_lanes,
                               lane_dense, dense_begin, dense_step_event, dense_step_located, dense_step_end)


# the one running step (re-exported: also read as kernel.<name> outside)
from .step import (PM_OFF, PM_LANDING_ANGLE, PM_REST_LENGTH, PM_PUSH_ANGLE, SIG_SPEED, SIG_SPEED_CHANGE, SIG_ENERGY,
                   SIG_POTENTIAL, ACT_STIFFNESS, ACT_LANDING_ANGLE, ACT_PUSH_OFF, ACT_POTENTIAL, init_state,
                   update_controls, max_run_steps, leg_rate, landing_angle, rest_length, push_angle, pre_stance,
                   post_stance, stance_dt, simulate_step, simulate_step_with, stance_inputs, step_stance)



# --------------------------------------------------------------------------- runs
@njit(cache=True, nogil=True)
def run_until(par, state, recs, n, t_stop_s, stop):
    """Continue a run whose first ``n`` steps are in ``recs`` until the apex time reaches
    par[P_DUR] or ``t_stop_s``, a fall, len(recs) steps, or ``stop[0] != 0`` (set by another
    thread to interrupt). Returns (status, number of steps recorded).

    Calls with increasing ``t_stop_s`` run exactly the steps of one call to the end, so a long
    run can return to Python between chunks (Ctrl-C) with a bit-for-bit identical result."""
    max_steps = recs.shape[0]
    status = ST_OK
    work = np.empty((WORK_ROWS, 4))
    buf = np.empty(NTD + NTO)
    while n < max_steps and state[S_T] < par[P_DUR] and state[S_T] < t_stop_s and stop[0] == 0:
        update_controls(state, par)
        status = simulate_step_with(state, par, recs[n], work, buf)
        n += 1
        if status != ST_OK:
            break
    return status, n


@njit(cache=True)
def run_one(par, state, recs):
    """Run from ``state`` until the apex time reaches par[P_DUR], a fall, or len(recs) steps
    (:func:`max_steps_for` holds every step a run can take). Returns (status, number of steps
    recorded)."""
    return run_until(par, state, recs, 0, par[P_DUR], np.zeros(1, dtype=np.uint8))


WINDOW_MEAN_COLS = (U_STRIDE, U_CAD, U_SPEED, U_AMP, U_E_MEAN)
"""Summary columns of the window's means, channel by channel (:func:`_window_value`)."""
WINDOW_SD_COLS = (U_STRIDE_SD, U_CAD_SD, U_SPEED_SD, U_AMP_SD)
"""Summary columns of the window's standard deviations (the energy has none)."""


@njit(cache=True, inline="always")
def _window_value(recs, i, ch):
    """Channel ``ch`` of step i's record: 0 stride, 1 cadence (1 / period), 2 speed, 3 amplitude,
    4 energy."""
    if ch == 0:
        return recs[i, R_STRIDE]
    if ch == 1:
        return 1.0 / recs[i, R_PERIOD]
    if ch == 2:
        return recs[i, R_SPEED]
    if ch == 3:
        return recs[i, R_AMP]
    return recs[i, R_E]


@njit(cache=True, inline="always")
def _window_mean(recs, n_ok, t_start, cnt, ch):
    """Mean of channel ``ch`` over the ``cnt`` steps of the summary's window (steps 1..n_ok - 1 whose
    apex time is >= t_start), summed in step order."""
    s = 0.0
    for i in range(1, n_ok):
        if recs[i, R_APEX_T] >= t_start:
            s += _window_value(recs, i, ch)
    return s / cnt


@njit(cache=True, inline="always")
def _window_sd(recs, n_ok, t_start, cnt, ch, mean):
    """Sample SD (n - 1; 0 for one step) of channel ``ch`` over the window, about its ``mean``."""
    q = 0.0
    for i in range(1, n_ok):
        if recs[i, R_APEX_T] >= t_start:
            q += (_window_value(recs, i, ch) - mean) ** 2
    dd = cnt - 1 if cnt > 1 else 1
    return math.sqrt(q / dd)


@njit(cache=True)
def summarize(recs, n, status, par, state, out):
    """Steady-state summary over the last ``window_s`` of the run (steps with a stride, i.e.
    from the second step on, whose apex time is >= t_end - window_s); settling time."""
    out[:] = 0.0
    out[U_STATUS] = status
    out[U_NSTEPS] = n
    n_ok = n if status == ST_OK else n - 1  # the failing step has no complete record
    t_end = recs[n_ok - 1, R_APEX_T] if n_ok > 0 else 0.0
    out[U_T_END] = t_end
    out[U_K_END] = state[S_K]
    out[U_TH_END] = landing_angle(state, par)
    out[U_F_END] = state[S_F]
    t_start = t_end - par[P_WINDOW]
    cnt = 0
    for i in range(1, n_ok):
        if recs[i, R_APEX_T] >= t_start:
            cnt += 1
    out[U_NWIN] = cnt
    if cnt == 0:
        return
    for ch in range(len(WINDOW_MEAN_COLS)):
        mean = _window_mean(recs, n_ok, t_start, cnt, ch)
        out[WINDOW_MEAN_COLS[ch]] = mean
        if ch < len(WINDOW_SD_COLS):
            out[WINDOW_SD_COLS[ch]] = _window_sd(recs, n_ok, t_start, cnt, ch, mean)
    m_str = out[U_STRIDE]
    # settling: the apex time of the last step outside the band (speed vs v_ref, stride vs mean)
    tol = par[P_SETTLE]
    vref = par[P_VREF]
    last_bad = -1
    amp_too = par[P_PMODE] != PM_OFF  # with T_p, the amplitude settles too (within tol of A_ref)
    aref = par[P_AREF]
    for i in range(1, n_ok):
        if abs(recs[i, R_SPEED] - vref) > tol * vref or abs(recs[i, R_STRIDE] - m_str) > tol * m_str:
            last_bad = i
        elif amp_too and abs(recs[i, R_AMP] - aref) > tol * aref:
            last_bad = i
    if status != ST_OK or last_bad == n_ok - 1:
        out[U_SETTLE] = t_end
        out[U_SETTLED] = 0.0
    else:
        out[U_SETTLE] = recs[last_bad, R_APEX_T] if last_bad >= 0 else 0.0
        out[U_SETTLED] = 1.0


def max_steps_for(duration_s: float) -> int:
    """Record capacity for a run of ``duration_s``: its :func:`max_run_steps` complete steps and
    the step that fails (``step_limit`` at the latest)."""
    return int(max_run_steps(duration_s)) + 1


# LANES (integrator.py): runs of a batch that one thread advances together (:func:`run_group`): their
# stances' DOP853 steps are taken by one :func:`dop853_lanes` call, which compiles to SIMD
# instructions. Scheduling only: each run's result is the same bits as alone.

GROUP_RUNS = 64
"""Most rows of a batch in one group (:func:`run_group`), which one thread runs. A batch is split
into MIN_GROUPS groups or more (of LANES rows at least), so that up to MIN_GROUPS threads all get
work; rows run in lanes freed by rows that ended, so fewer, longer groups waste fewer lanes. A
group's rows are every n_groups-th row of the batch, not a block: a grid shard's rows in order run
from falls in 3 steps to 60 s runs, so blocks of rows left one of 2 threads with 7 % of the work
(2 threads 1.03 x one on such a shard; 1.84 x with its rows shuffled). The threads take the groups
one at a time as they finish one (:func:`run_batch`), not in blocks fixed in advance."""

MIN_GROUPS = 16
"""Groups a batch of 16 * LANES rows or more is split into, at least (see GROUP_RUNS)."""

# a lane's stance state besides its dop853_lanes columns (rows of run_group's ``ls``): the stance's
# time, push-offs, event function at the step's start, lowest point, time of maximum compression,
# bounds and step dt; the step under way's length h, end state (XN..AYN) and event function there
(LS_T, LS_F_ALONG, LS_F_PERP, LS_G0, LS_D0, LS_YMIN, LS_T_MC, LS_FLOOR, LS_MAXST, LS_DT, LS_H, LS_XN, LS_YN, LS_VXN,
 LS_VYN, LS_AXN, LS_AYN, LS_G1, LS_D1) = range(19)
NLS = 19
# a lane's integers (rows of run_group's ``li``): its row (-1: none), steps, status, the stance's
# phase and take-off kind; the step under way's event kind, whether it fired, and what the lane's
# dop853_lanes column computes (LANE_STEP, LANE_EVENT or LANE_LOWEST); 1 if its stance is the dense
# scheme's (in dense_lanes: its state there, its k, c, L0, m, push in ``lanes``, the rest as the exact's)
LI_ROW, LI_N, LI_STATUS, LI_PHASE, LI_TO_KIND, LI_KIND, LI_FIRED, LI_STAGE, LI_DENSE = range(9)
NLI = 9
LANE_STEP, LANE_EVENT, LANE_LOWEST = 0, 1, 2
"""What a lane's column of dop853_lanes computes: the stance's next step of length dt, the step of
length tau to the located event (:func:`locate_refine` then follows), or the step to the lowest point."""


@njit(cache=True)
def _lane_to_stance(j, max_steps, stop, par, state, recs, buf, work, lanes, dlanes, ls, li, ended, st_end):
    """Advance lane ``j`` of a group, which runs one row, to its next stance and set it up in
    ``lanes``/``ls``/``li`` (the dense scheme's in ``dlanes`` too); ``ended``: its stance has just ended
    with status ``st_end`` (the take-off in ``buf``). Between stances it does what :func:`run_until`
    does (the step's end, the tactics, the flight; an exact-scheme stance whose step is below
    TINY_STEP whole). Returns True with a stance set up, or False
    once the row's run has ended (its step count and status in ``li``: :func:`_lane_next_row`).

    The lane runs its row on copies of the row's parameters and state and on records of its own
    (``par``, ``state``, ``recs``), copied back when the run ends: views of the batch's shared
    arrays at every step made the threads contend for their reference counts (the same results).
    The rows' own arrays are left to :func:`_lane_next_row`, called once per run: each array a
    function takes costs an atomic increment and decrement of its reference count at every call
    (about 6 ns), and this one is called once per running step.

    Its callers pass ``ended`` and ``st_end`` as ``np.bool_`` and ``np.int64`` values: numba compiles
    a function once for each set of literal arguments it is called with, and the literals ``False,
    ST_OK`` and ``True`` made two copies (1.7 s more of a first compile, the same results)."""
    td = buf[:NTD]
    res = buf[NTD:]
    n = li[LI_N, j]
    status = li[LI_STATUS, j]
    while True:
        if ended:  # the rest of simulate_step_with
            ended = False
            status = st_end
            if status == ST_OK:
                status = post_stance(state, par, recs[n], td, res)
            else:
                state[S_STATUS] = status
            n += 1
            if status != ST_OK:
                break
        if not (n < max_steps and state[S_T] < par[P_DUR] and stop[0] == 0):  # run_until's loop ends
            break
        update_controls(state, par)  # run_until's next step
        status = pre_stance(state, par, recs[n], td)
        if status != ST_OK:
            n += 1
            break
        x, y, vx, vy, k, c, l0, m, g, f_in, dt, rule, floor_y, max_st, angle = stance_inputs(state, par, td)
        if par[P_SCHEME] != 1.0 and not (dt > TINY_STEP):  # one stance alone
            st_end = step_stance(state, par, td, res, work)
            ended = True
            continue
        li[LI_N, j] = n
        li[LI_STATUS, j] = status
        lanes[LN_K, j] = k
        lanes[LN_C, j] = c
        lanes[LN_L0, j] = l0
        lanes[LN_M, j] = m
        lanes[LN_G, j] = g
        ls[LS_FLOOR, j] = floor_y
        ls[LS_MAXST, j] = max_st
        if par[P_SCHEME] == 1.0:  # the dense scheme's stance (step_stance's arguments), in dense_lanes
            phase, push, al, bk, cc, to_kind, g0, d0, ax, ay = dense_begin(x, y, vx, vy, k, c, l0, m, g, f_in, rule)
            dlanes[DN_H, j] = DENSE_STEP_FACTOR * dt
            dlanes[DN_BK, j] = bk
            dlanes[DN_CC, j] = cc
            dlanes[DN_G, j] = g
            ls[LS_F_ALONG, j] = f_in
            li[LI_TO_KIND, j] = to_kind
            _dense_lane_state(j, dlanes, lanes, ls, li, x, y, vx, vy, ax, ay, al, push, 0.0, g0, d0, y, 0.0, phase)
            li[LI_DENSE, j] = 1
            return True
        li[LI_DENSE, j] = 0
        phase, push, pperp, f_along, f_perp, to_kind, g0, d0, ax, ay = stance_begin(
            x, y, vx, vy, k, c, l0, m, g, f_in, rule, angle)
        ls[LS_F_ALONG, j] = f_along
        ls[LS_F_PERP, j] = f_perp
        ls[LS_DT, j] = dt
        li[LI_TO_KIND, j] = to_kind
        _lane_state(j, lanes, ls, li, x, y, vx, vy, ax, ay, push, pperp, 0.0, g0, d0, y, 0.0, phase)
        return True
    li[LI_N, j] = n
    li[LI_STATUS, j] = status
    return False


@njit(cache=True)
def _lane_next_row(j, params, states, stride, summaries, records, store, stop, nsteps, next_row, par, state, recs,
                   li):
    """Finish lane ``j``'s run, if it has one (its steps, state, records and summary into the batch's
    arrays, as :func:`run_batch`), and take the group's next row: its parameters and state into the
    lane's ``par`` and ``state``. Returns False once the group has no row left."""
    i = li[LI_ROW, j]
    if i >= 0:
        n = li[LI_N, j]
        nsteps[i] = n
        states[i, :] = state
        if store:
            records[i, :n, :] = recs[:n]
        if stop[0] == 0:
            summarize(recs, n, li[LI_STATUS, j], par, state, summaries[i])
        li[LI_ROW, j] = -1
    if next_row[0] >= params.shape[0]:
        return False
    i = next_row[0]
    next_row[0] += stride
    li[LI_ROW, j] = i
    li[LI_N, j] = 0
    li[LI_STATUS, j] = ST_OK
    par[:] = params[i]
    state[:] = states[i]
    return True


@njit(cache=True, nogil=True)
def run_group(params, states, first, stride, max_steps, summaries, records, store, stop, nsteps):
    """:func:`run_until` to the duration for rows first, first + stride, first + 2 stride, ... of the
    batch, LANES runs at a time: each lane goes
    from stance to stance, and the DOP853 steps of the LANES stances under way are taken together
    (:func:`dop853_lanes`; the dense scheme's, with their dense output, by :func:`dense_lanes`); after
    each, every lane's :func:`stance_advance` (the dense scheme's: the steps of
    ``integrator_dense.stance_dense``). Each run's steps, records and summary are those of
    :func:`run_until` alone, bit for bit.

    A lane's part of :func:`stance_advance` is written out in the loop, not called: numba increments
    and decrements the reference count of every array a function takes, inlined or not, unless the
    function is straight-line code, with an atomic instruction each, and a helper taking the lanes'
    four arrays cost 13 % of the kernel's time (measured, 2,000 runs of 60 s)."""
    lane_buf = np.zeros(LANE_BUF_ROWS * LANES)  # dop853_lanes's flat buffer
    lanes = lane_buf.reshape((LANE_BUF_ROWS, LANES))  # the same memory, row by row, for the lanes' own code
    dense_buf = np.zeros(DENSE_BUF_ROWS * LANES)  # dense_lanes's flat buffer
    dlanes = dense_buf.reshape((DENSE_BUF_ROWS, LANES))
    ls = np.zeros((NLS, LANES))
    li = np.full((NLI, LANES), -1, dtype=np.int64)
    bufs = np.zeros((LANES, NTD + NTO))
    work = np.empty((WORK_ROWS, 4))
    dense = np.empty(4 * N_INTERP)  # a dense lane's dense output, copied out of dense_buf
    scratch = np.empty((LANES, max_steps, NR))
    lpar = np.empty((LANES, params.shape[1]))
    lstate = np.empty((LANES, states.shape[1]))
    next_row = np.array([first], dtype=np.int64)
    active = np.zeros(LANES, dtype=np.bool_)
    n_active = 0
    for j in range(LANES):
        while _lane_next_row(j, params, states, stride, summaries, records, store, stop, nsteps, next_row, lpar[j],
                             lstate[j], scratch[j], li):
            if _lane_to_stance(j, max_steps, stop, lpar[j], lstate[j], scratch[j], bufs[j], work, lanes, dlanes, ls, li,
                               np.bool_(False), np.int64(ST_OK)):
                active[j] = True
                n_active += 1
                break
    while n_active > 0:
        n_dense = 0
        for j in range(LANES):
            if active[j] and li[LI_DENSE, j] == 1:
                n_dense += 1
        if n_dense < n_active:
            dop853_lanes(lane_buf)
        if n_dense > 0:
            dense_lanes(dense_buf)
        for j in range(LANES):
            if active[j] and li[LI_DENSE, j] == 1:  # stance_dense's step after dop853_step_stages
                x = dlanes[DN_X, j]
                y = dlanes[DN_Y, j]
                vx = dlanes[DN_VX, j]
                vy = dlanes[DN_VY, j]
                ax = dlanes[DN_AX, j]
                ay = dlanes[DN_AY, j]
                h = dlanes[DN_H, j]
                al = dlanes[DN_AL, j]
                bk = dlanes[DN_BK, j]
                cc = dlanes[DN_CC, j]
                g = dlanes[DN_G, j]
                k = lanes[LN_K, j]
                c = lanes[LN_C, j]
                l0 = lanes[LN_L0, j]
                m = lanes[LN_M, j]
                push = lanes[LN_PUSH, j]
                xn = dlanes[DO_X, j]
                yn = dlanes[DO_Y, j]
                vxn = dlanes[DO_VX, j]
                vyn = dlanes[DO_VY, j]
                phase = li[LI_PHASE, j]
                to_kind = li[LI_TO_KIND, j]
                g0 = ls[LS_G0, j]
                d0 = ls[LS_D0, j]
                ymin = ls[LS_YMIN, j]
                kind, g1, d1, axn, ayn, fired, low, peaked = dense_step_event(xn, yn, vxn, vyn, vy, phase, to_kind, d0,
                                                                              k, c, l0, m, g, push, al, bk, cc)
                if fired or low or peaked:
                    lane_dense(dense_buf, j, dense)
                    h, xn, yn, vxn, vyn, axn, ayn, fired, ymin = dense_step_located(
                        kind, x, y, vx, vy, ax, ay, xn, yn, vxn, vyn, axn, ayn, h, g0, d0, g1, d1, fired, low, peaked,
                        ymin, k, c, l0, m, g, push, al, bk, cc, dense)
                status, t, phase, push, al, g0, d0, ax, ay, ymin, t_mc = dense_step_end(
                    xn, yn, vxn, vyn, axn, ayn, h, ls[LS_T, j], fired, phase, push, al, g0, d0, g1, d1, ymin,
                    ls[LS_T_MC, j], k, c, l0, m, g, ls[LS_F_ALONG, j], to_kind, bk, cc, ls[LS_FLOOR, j],
                    ls[LS_MAXST, j])
                _dense_lane_state(j, dlanes, lanes, ls, li, xn, yn, vxn, vyn, ax, ay, al, push, t, g0, d0, ymin, t_mc,
                                  phase)
                if status == STANCE_GOES_ON:
                    continue
                if status == ST_OK:
                    stance_result(bufs[j, NTD:], t, xn, yn, vxn, vyn, t_mc, ymin)
            elif active[j]:
                x = lanes[LN_X, j]
                y = lanes[LN_Y, j]
                vx = lanes[LN_VX, j]
                vy = lanes[LN_VY, j]
                ax = lanes[LN_AX, j]
                ay = lanes[LN_AY, j]
                k = lanes[LN_K, j]
                c = lanes[LN_C, j]
                l0 = lanes[LN_L0, j]
                m = lanes[LN_M, j]
                g = lanes[LN_G, j]
                push = lanes[LN_PUSH, j]
                pperp = lanes[LN_PPERP, j]
                stage = li[LI_STAGE, j]
                waits = False  # the lane has asked for another step in ``lanes``
                if stage == LANE_STEP:
                    h = ls[LS_DT, j]
                    xn = lanes[LO_X, j]
                    yn = lanes[LO_Y, j]
                    vxn = lanes[LO_VX, j]
                    vyn = lanes[LO_VY, j]
                    kind, g1, d1, axn, ayn, fired = step_event_at(xn, yn, vxn, vyn, lanes[LO_AX, j], lanes[LO_AY, j],
                                                                  lanes[LO_L, j], lanes[LO_LD, j], lanes[LO_F, j],
                                                                  li[LI_PHASE, j], li[LI_TO_KIND, j], k, c, l0)
                    li[LI_KIND, j] = kind
                    li[LI_FIRED, j] = fired
                    ls[LS_G1, j] = g1
                    ls[LS_D1, j] = d1
                    if fired:  # _locate: the Hermite root, the step to it (in the lanes unless tiny), the refinement
                        tau = hermite_root(h, ls[LS_G0, j], ls[LS_D0, j], g1, d1)
                        ls[LS_H, j] = h
                        if tau > TINY_STEP:
                            lanes[LN_H, j] = tau
                            li[LI_STAGE, j] = LANE_EVENT
                            waits = True
                        else:
                            ox, oy, ovx, ovy = dop853_step(x, y, vx, vy, ax, ay, tau, k, c, l0, m, g, push, pperp)
                            h, xn, yn, vxn, vyn, axn, ayn = locate_refine(kind, x, y, vx, vy, ax, ay, h, tau, ox, oy,
                                                                          ovx, ovy, k, c, l0, m, g, push, pperp)
                elif stage == LANE_EVENT:  # the event function at the step's end from the lanes' acceleration there
                    ox = lanes[LO_X, j]
                    oy = lanes[LO_Y, j]
                    ovx = lanes[LO_VX, j]
                    ovy = lanes[LO_VY, j]
                    kind = li[LI_KIND, j]
                    gv, dg, oax, oay = leg_event(kind, ox, oy, ovx, ovy, lanes[LO_AX, j], lanes[LO_AY, j],
                                                 lanes[LO_L, j], lanes[LO_LD, j], lanes[LO_F, j], k, c, l0)
                    h, xn, yn, vxn, vyn, axn, ayn = locate_newton(kind, x, y, vx, vy, ax, ay, ls[LS_H, j],
                                                                  lanes[LN_H, j], ox, oy, ovx, ovy, gv, dg, oax, oay,
                                                                  k, c, l0, m, g, push, pperp)
                else:  # LANE_LOWEST: the step's end as it was; the lowest point's y from the lanes
                    h = ls[LS_H, j]
                    xn = ls[LS_XN, j]
                    yn = ls[LS_YN, j]
                    vxn = ls[LS_VXN, j]
                    vyn = ls[LS_VYN, j]
                    axn = ls[LS_AXN, j]
                    ayn = ls[LS_AYN, j]
                    if lanes[LO_Y, j] < ls[LS_YMIN, j]:
                        ls[LS_YMIN, j] = lanes[LO_Y, j]
                if not waits and stage != LANE_LOWEST and lowest_point_in_step(vy, vyn, h):
                    tv = hermite_root(h, vy, ay, vyn, ayn)
                    if tv > TINY_STEP:
                        ls[LS_H, j] = h
                        ls[LS_XN, j] = xn
                        ls[LS_YN, j] = yn
                        ls[LS_VXN, j] = vxn
                        ls[LS_VYN, j] = vyn
                        ls[LS_AXN, j] = axn
                        ls[LS_AYN, j] = ayn
                        lanes[LN_H, j] = tv
                        li[LI_STAGE, j] = LANE_LOWEST
                        waits = True
                    else:
                        ty = dop853_step(x, y, vx, vy, ax, ay, tv, k, c, l0, m, g, push, pperp)[1]
                        if ty < ls[LS_YMIN, j]:
                            ls[LS_YMIN, j] = ty
                status = STANCE_GOES_ON
                if not waits:
                    status, x, y, vx, vy, ax, ay, t, phase, push, pperp, g0, d0, ymin, t_mc = stance_finish(
                        xn, yn, vxn, vyn, axn, ayn, h, li[LI_FIRED, j] != 0, ls[LS_T, j], li[LI_PHASE, j], push, pperp,
                        ls[LS_F_ALONG, j], ls[LS_F_PERP, j], li[LI_TO_KIND, j], ls[LS_G0, j], ls[LS_D0, j],
                        ls[LS_G1, j], ls[LS_D1, j], ls[LS_YMIN, j], ls[LS_T_MC, j], k, c, l0, m, g, ls[LS_FLOOR, j],
                        ls[LS_MAXST, j])
                    _lane_state(j, lanes, ls, li, x, y, vx, vy, ax, ay, push, pperp, t, g0, d0, ymin, t_mc, phase)
                if status == STANCE_GOES_ON:
                    continue
                if status == ST_OK:
                    stance_result(bufs[j, NTD:], ls[LS_T, j], lanes[LN_X, j], lanes[LN_Y, j], lanes[LN_VX, j],
                                  lanes[LN_VY, j], ls[LS_T_MC, j], ls[LS_YMIN, j])
            else:
                continue
            if _lane_to_stance(j, max_steps, stop, lpar[j], lstate[j], scratch[j], bufs[j], work, lanes, dlanes, ls, li,
                               np.bool_(True), status):
                continue
            active[j] = False  # the run has ended: the lane's next row, to its first stance
            while _lane_next_row(j, params, states, stride, summaries, records, store, stop, nsteps, next_row,
                                 lpar[j], lstate[j], scratch[j], li):
                if _lane_to_stance(j, max_steps, stop, lpar[j], lstate[j], scratch[j], bufs[j], work, lanes,
                                   dlanes, ls, li, np.bool_(False), np.int64(ST_OK)):
                    active[j] = True
                    break
            if not active[j]:
                n_active -= 1


@njit(cache=True, inline="always")
def _lane_state(j, lanes, ls, li, x, y, vx, vy, ax, ay, push, pperp, t, g0, d0, ymin, t_mc, phase):
    """Lane ``j``'s stance state at the start of a step (:func:`stance_advance`'s result, or
    :func:`stance_begin`'s), its next column of dop853_lanes the step of length dt."""
    lanes[LN_X, j] = x
    lanes[LN_Y, j] = y
    lanes[LN_VX, j] = vx
    lanes[LN_VY, j] = vy
    lanes[LN_AX, j] = ax
    lanes[LN_AY, j] = ay
    lanes[LN_H, j] = ls[LS_DT, j]
    lanes[LN_PPERP, j] = pperp
    li[LI_STAGE, j] = LANE_STEP
    _lane_progress(j, lanes, ls, li, push, t, g0, d0, ymin, t_mc, phase)


@njit(cache=True, inline="always")
def _dense_lane_state(j, dlanes, lanes, ls, li, x, y, vx, vy, ax, ay, al, push, t, g0, d0, ymin, t_mc, phase):
    """Lane ``j``'s dense-scheme stance state at the start of a step (``dense_step_end``'s result, or
    ``dense_begin``'s), its next step in ``dlanes``."""
    dlanes[DN_X, j] = x
    dlanes[DN_Y, j] = y
    dlanes[DN_VX, j] = vx
    dlanes[DN_VY, j] = vy
    dlanes[DN_AX, j] = ax
    dlanes[DN_AY, j] = ay
    dlanes[DN_AL, j] = al
    _lane_progress(j, lanes, ls, li, push, t, g0, d0, ymin, t_mc, phase)


@njit(cache=True, inline="always")
def _lane_progress(j, lanes, ls, li, push, t, g0, d0, ymin, t_mc, phase):
    """What both schemes' lanes keep of a stance under way: the push-off, the time, the event
    function and its slope at the step's start, the lowest point, the time of maximum compression
    and the phase (straight-line code: numba then drops its arrays' reference-count updates)."""
    lanes[LN_PUSH, j] = push
    ls[LS_T, j] = t
    ls[LS_G0, j] = g0
    ls[LS_D0, j] = d0
    ls[LS_YMIN, j] = ymin
    ls[LS_T_MC, j] = t_mc
    li[LI_PHASE, j] = phase


@intrinsic
def _take_next(typingctx, counter):
    """``counter[0]``, incremented by one in the same atomic instruction (an int64 array of one
    element shared by numba's threads): the threads of :func:`run_batch` take groups with it."""
    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, signature.args[0], ary, [context.get_constant(types.intp, 0)])
        return builder.atomic_rmw("add", ptr, context.get_constant(types.int64, 1), "monotonic")
    return types.int64(counter), codegen


@njit(cache=True, parallel=True, nogil=True)
def run_batch(params, states, max_steps, summaries, records, store, stop):
    """Run every row of ``params`` from ``states`` (modified in place) to its duration.

    summaries: (N, NU) output; a row's summary is written only when its run is complete, so a
    row whose U_STATUS the caller preset to -1 and still finds there did not run (interrupted by
    ``stop[0] != 0``, or lost to an exception inside a thread). records: (N, max_steps, NR)
    output when ``store`` else any (1, 1, NR) array. Groups of rows (:func:`run_group`, every
    n_groups-th row, LANES runs at a time) run in parallel over numba's threads (``numba.set_num_threads``); the GIL is
    released, so another thread can set ``stop``. Each row's result is that of :func:`run_until`.

    Each thread takes the next group from a shared counter (:func:`_take_next`, one atomic
    increment) whenever it has finished one, so a thread that runs slower (its groups longer, or
    its core shared with another process) takes fewer groups. numba's ``prange`` alone hands each
    thread a fixed block of the iterations: on two shards of the paper grid the system's 2 cores
    were idle 1.5-11 % of the run's time in 8 runs, and 0.7-1.5 % in 4 runs with the counter.
    """
    n_runs = params.shape[0]
    nsteps = np.zeros(n_runs, dtype=np.int64)
    per_group = n_runs // MIN_GROUPS
    per_group = GROUP_RUNS if per_group > GROUP_RUNS else (LANES if per_group < LANES else per_group)
    n_groups = (n_runs + per_group - 1) // per_group
    next_group = np.zeros(1, dtype=np.int64)
    for _ in prange(n_groups):  # a thread's first iteration takes the next group until none is left
        g = _take_next(next_group)
        while g < n_groups:
            run_group(params, states, g, n_groups, max_steps, summaries, records, store, stop, nsteps)
            g = _take_next(next_group)
    return nsteps


@njit(cache=True, parallel=True, nogil=True)
def run_batch_rows(params, states, max_steps, summaries, records, store, stop):
    """:func:`run_batch` one run at a time per thread (each row's :func:`run_until`, no lanes): the
    same results, bit for bit; the kernel before the lanes, kept to compare them with
    (benchmarks/scale_kernels.py, tests/test_kernel_speed.py)."""
    n_runs = params.shape[0]
    nsteps = np.zeros(n_runs, dtype=np.int64)
    for i in prange(n_runs):
        if store:
            recs = records[i]
        else:
            recs = np.empty((max_steps, NR))
        status, n = run_until(params[i], states[i], recs, 0, params[i, P_DUR], stop)
        nsteps[i] = n
        if stop[0] == 0:
            summarize(recs, n, status, params[i], states[i], summaries[i])
    return nsteps


@njit(cache=True, inline="always")
def _step_row(params, states, records, active, status, i):
    """Row i of :func:`step_batch`: if active, the tactic update, then one simulated step."""
    if active[i]:
        update_controls(states[i], params[i])
        status[i] = simulate_step(states[i], params[i], records[i])


@njit(cache=True, parallel=True)
def step_batch(params, states, records, active):
    """Advance every active runner by one step (tactic update, then one simulated step).
    Returns the status of each row; inactive rows are left unchanged with status -1."""
    status = np.full(params.shape[0], -1, dtype=np.int64)
    for i in prange(params.shape[0]):
        _step_row(params, states, records, active, status, i)
    return status


@njit(cache=True)
def step_batch_serial(params, states, records, active):
    """Serial twin of :func:`step_batch` (cheaper for small batches: no thread launch)."""
    status = np.full(params.shape[0], -1, dtype=np.int64)
    for i in range(params.shape[0]):
        _step_row(params, states, records, active, status, i)
    return status


# --------------------------------------------------------------------------- cache guard
DEPENDENCY_STAMP = source_stamp(layout, indices, options, tactics, dop853, dynamics, dop853_steps, integrator,
                                integrator_dense, step)
"""Fingerprint of the sources this module's machine code depends on (:mod:`slip_env.model.jit`)."""


@njit(cache=True)
def dependency_stamp():
    return DEPENDENCY_STAMP


_STALE = refresh_stale_cache(dependency_stamp, globals(), DEPENDENCY_STAMP)
COMPILE_NOTICE = CompileNotice(_STALE)
"""Says, before an entry point (run_until, run_batch, step_batch, step_batch_serial) is first
called, that numba compiles it (the first run after an install: one line)."""
