"""Public helpers shared by the tests and the benchmarks: random batches of runs as the compiled
kernel takes them, one compiled batch call, a digest of its outputs, and a naive fixed-step RK4
kernel to compare the integrator with (benchmarks/scale_kernels.py times it).

Nothing in the package uses this module; it is public so that tests/ and benchmarks/ need no
private names and import nothing from each other.
"""

from __future__ import annotations

import hashlib

import numpy as np
from numba import njit

from slip_env.model import kernel as K
from slip_env.model.options import DEFAULT_OPTIONS, ModelOptions
from slip_env.model.participants import PARTICIPANTS, get_participant
from slip_env.simulate import make_params, make_state, set_tactics

E_REF_SPAN_J = 300.0
"""Random batches draw E_ref uniform in [E_min, E_min + E_REF_SPAN_J] (as benchmarks/bench_sim.py)."""


def random_batch(n_runs: int, seed: int) -> tuple[list[str], np.ndarray, np.ndarray]:
    """(participants, weights, E_ref) of ``n_runs`` random runs: participants P1-P4, weights uniform
    in [0, 2]^3, E_ref uniform in [E_min, E_min + 300 J] (the draws of benchmarks/bench_sim.py)."""
    rng = np.random.default_rng(seed)
    names = list(PARTICIPANTS)
    who = [names[i] for i in rng.integers(0, len(names), n_runs)]
    weights = rng.uniform(0.0, 2.0, size=(n_runs, 3))
    e_ref = np.array([PARTICIPANTS[n].e_min_j for n in who]) + rng.uniform(0.0, E_REF_SPAN_J, n_runs)
    return who, weights, e_ref


def batch_arrays(who, weights, e_ref, options: ModelOptions = DEFAULT_OPTIONS,
                 duration_s: float = 60.0) -> tuple[np.ndarray, np.ndarray]:
    """The (params, states) arrays ``simulate_batch`` builds for these rows."""
    n = len(who)
    params = np.empty((n, K.NP))
    states = np.empty((n, K.NS))
    for i, name in enumerate(who):
        p = get_participant(name)
        params[i] = make_params(p, (1.0, 1.0, 1.0), p.table4_e_ref_j, options, duration_s)
        states[i] = make_state(p, params[i])
        set_tactics(params[i], p, weights[i], options)
    params[:, K.P_EREF] = e_ref
    return params, states


def run_kernel_batch(params: np.ndarray, states: np.ndarray, kernel=K):
    """One compiled ``kernel.run_batch`` call over (params, copy of states), records kept:
    (steps per run, summaries, records, final states)."""
    states = states.copy()
    max_steps = K.max_steps_for(float(params[:, K.P_DUR].max()))
    summaries = np.zeros((len(params), K.NU))
    recs = np.zeros((len(params), max_steps, K.NR))
    n = kernel.run_batch(params, states, max_steps, summaries, recs, True, np.zeros(1, dtype=np.uint8))
    return n, summaries, recs, states


OUTPUT_NAMES = ("steps", "summaries", "records", "states")
"""The names of :func:`run_kernel_batch`'s outputs, in order."""


def kernel_digest(outputs) -> dict[str, str]:
    """SHA-256 (hex) of each of :func:`run_kernel_batch`'s outputs' bytes (with dtype and shape):
    equal digests are equal arrays, bit for bit."""
    out = {}
    for name, a in zip(OUTPUT_NAMES, outputs):
        a = np.ascontiguousarray(a)
        h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
        out[name] = h.hexdigest()
    return out


RK4_DT_S = 0.002
"""Step of the naive RK4 (s)."""


# --------------------------------------------------------------------------- the naive RK4
@njit(cache=True, error_model="numpy")
def _rk4(x, y, vx, vy, h, k, c, l0, m, g, push):
    a1x, a1y, _, _, _ = K.stance_accel(x, y, vx, vy, k, c, l0, m, g, push, 0.0)
    h2 = 0.5 * h
    v2x = vx + h2 * a1x
    v2y = vy + h2 * a1y
    a2x, a2y, _, _, _ = K.stance_accel(x + h2 * vx, y + h2 * vy, v2x, v2y, k, c, l0, m, g, push, 0.0)
    v3x = vx + h2 * a2x
    v3y = vy + h2 * a2y
    a3x, a3y, _, _, _ = K.stance_accel(x + h2 * v2x, y + h2 * v2y, v3x, v3y, k, c, l0, m, g, push, 0.0)
    v4x = vx + h * a3x
    v4y = vy + h * a3y
    a4x, a4y, _, _, _ = K.stance_accel(x + h * v3x, y + h * v3y, v4x, v4y, k, c, l0, m, g, push, 0.0)
    return (x + h / 6.0 * (vx + 2.0 * v2x + 2.0 * v3x + v4x), y + h / 6.0 * (vy + 2.0 * v2y + 2.0 * v3y + v4y),
            vx + h / 6.0 * (a1x + 2.0 * a2x + 2.0 * a3x + a4x), vy + h / 6.0 * (a1y + 2.0 * a2y + 2.0 * a3y + a4y))


@njit(cache=True, error_model="numpy")
def rk4_stance(x0, y0, vx0, vy0, k, c, l0, m, g, f_in, dt, takeoff_rule, floor_y, max_st, res):
    """The stance by classical RK4 at the fixed step ``dt``; an event (maximum compression, take-off,
    lowest point) is placed at the cubic Hermite root of its function over the step in which it fires,
    and the state there is one RK4 step from the step's start. Same ``res`` and statuses as
    ``kernel.stance``."""
    x, y, vx, vy = x0, y0, vx0, vy0
    t = 0.0
    ymin = y0
    t_mc = 0.0
    phase, push, _, f_along, _, to_kind, g0, d0, _, ay = K.stance_begin(x, y, vx, vy, k, c, l0, m, g, f_in,
                                                                        takeoff_rule, 0.0)
    while True:
        kind = K.EV_MAXCOMP if phase == 0 else to_kind
        h = dt
        xn, yn, vxn, vyn = _rk4(x, y, vx, vy, h, k, c, l0, m, g, push)
        g1, d1, _, ayn = K.stance_event(kind, xn, yn, vxn, vyn, k, c, l0, m, g, push, 0.0)
        fired = g1 >= 0.0
        if fired:
            h = K.hermite_root(h, g0, d0, g1, d1)
            xn, yn, vxn, vyn = _rk4(x, y, vx, vy, h, k, c, l0, m, g, push)
            _, _, _, ayn = K.stance_event(kind, xn, yn, vxn, vyn, k, c, l0, m, g, push, 0.0)
        if K.lowest_point_in_step(vy, vyn, h):
            tv = K.hermite_root(h, vy, ay, vyn, ayn)
            ymin = min(ymin, _rk4(x, y, vx, vy, tv, k, c, l0, m, g, push)[1])
        # the new state, the phase change and the checks: the exact scheme's rules
        status, x, y, vx, vy, _, ay, t, phase, push, _, g0, d0, ymin, t_mc = K.stance_finish(
            xn, yn, vxn, vyn, 0.0, ayn, h, fired, t, phase, push, 0.0, f_along, 0.0, to_kind, g0, d0, g1, d1,
            ymin, t_mc, k, c, l0, m, g, floor_y, max_st)
        if status != K.STANCE_GOES_ON:
            break
    if status != K.ST_OK:
        return status
    return K.stance_result(res, t, x, y, vx, vy, t_mc, ymin)


@njit(cache=True)
def rk4_run_batch(params, states, max_steps, summaries, records, store):
    """``kernel.run_batch`` (serially) with :func:`rk4_stance` at RK4_DT_S for every stance."""
    n_runs = params.shape[0]
    nsteps = np.zeros(n_runs, dtype=np.int64)
    buf = np.empty(K.NTD + K.NTO)
    td = buf[:K.NTD]
    res = buf[K.NTD:]
    for i in range(n_runs):
        par = params[i]
        state = states[i]
        recs = records[i] if store else np.empty((max_steps, K.NR))
        n = 0
        status = K.ST_OK
        while n < max_steps and state[K.S_T] < par[K.P_DUR]:
            K.update_controls(state, par)
            rec = recs[n]
            n += 1
            status = K.pre_stance(state, par, rec, td)
            if status != K.ST_OK:
                break
            status = rk4_stance(td[K.TD_XREL], td[K.TD_Y], td[K.TD_VX], td[K.TD_VY], state[K.S_K], par[K.P_C],
                                par[K.P_L0], par[K.P_M], par[K.P_G], state[K.S_F], RK4_DT_S, int(par[K.P_TAKEOFF]),
                                par[K.P_FLOOR], par[K.P_MAXST], res)
            if status != K.ST_OK:
                state[K.S_STATUS] = status
                break
            status = K.post_stance(state, par, rec, td, res)
            if status != K.ST_OK:
                break
        nsteps[i] = n
        K.summarize(recs, n, status, par, state, summaries[i])
    return nsteps
