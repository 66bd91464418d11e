"""The batched simulator's compiled kernel: one loop over episodes instead of numpy calls.

:func:`formpursuit.sim.batched.step` with ``kernel="compiled"`` hands everything after the policy and the
attacker's input to :func:`advance`: for every active episode, the defender step
(:func:`formpursuit.world.defence.defend_scalar`: the same stages as the numpy form ``defend``, last line
and collision filter included), the attacker's own filter (:mod:`formpursuit.world.bodies`), the exact
step of each defender's double integrator and the wall; then the attacker's step and wall, and the outcome
(the scalar form beside :func:`formpursuit.sim.batched.judge`).  The loop only orders the work;
``tests/test_kernels.py`` holds the two kernels to each other, ``tests/test_defence.py`` the
two forms of the defender step.

Why a loop: at ``B = 1000`` a numpy step is ~100 calls on arrays of a few thousand numbers, so its time is
numpy's per-call overhead (``bench/bench_sim.py --traffic``: ~20x above the memory floor).  One pass over
the episodes touches each number once.  The scalar forms keep the references' order of operations, so
the two kernels give the same states bit for bit where numpy and numba call the same libm (this project's
machines; the tests allow 1e-9 for another platform's ``cos``).  ``auto``, the default, takes this kernel
where numba is installed.
"""

from __future__ import annotations

import math

import numpy as np

from formpursuit.sim.batched import judge_scalar
from formpursuit.world.bodies import filter_attacker_scalar
from formpursuit.world.compiled import scalar
from formpursuit.world.defence import R_DRAG, WORK_COLS, defend_scalar
from formpursuit.world.dynamics import clamp_scalar, integrate_scalar


@scalar
def advance(
    idx: np.ndarray,  # [Ba] int: the active episodes, in the order of ``rates`` and ``ua``
    theta: np.ndarray,  # [B, n, 5] estimates before the step
    rates: np.ndarray,  # [Ba, n, 5] the policy's rates
    dp: np.ndarray,  # [B, n, 2] defender positions before the step
    dv: np.ndarray,  # [B, n, 2]
    ap: np.ndarray,  # [B, 2] attacker position before the step
    av: np.ndarray,  # [B, 2]
    ua: np.ndarray,  # [Ba, 2] the attacker's input
    world: np.ndarray,  # [8]: dt, walls, half_x, half_y, r_cap, rho_p, max_steps, step
    rules: np.ndarray,  # world.defence.DefenceRules.packed()
    gains: np.ndarray,  # [4]: the defenders' and the attacker's decay and b_v (world.dynamics.step_gains)
    attacker_drag: float,
    attacker_limits: np.ndarray,  # [1 + BARRIER_SIZE]: the attacker's u_max, then its packed filter
    coeff_c: np.ndarray,  # [n-1] the formation's segment coefficients
    coeff_m: np.ndarray,  # [n, n-1] its centring matrix
    fractions: np.ndarray,  # world.intercept.FRACTIONS
    started: np.ndarray,  # [B] int: each episode's start step
    theta_out: np.ndarray,  # [B, n, 5] written for the active episodes
    dp_out: np.ndarray,
    dv_out: np.ndarray,
    ap_out: np.ndarray,
    av_out: np.ndarray,
    outcome_out: np.ndarray,  # [B] int
    end_step_out: np.ndarray,  # [B] int
    last_line_out: np.ndarray,  # [Ba, n] bool: who took the last line
) -> None:
    dt, walls, half_x, half_y = world[0], world[1] != 0.0, world[2], world[3]
    r_cap, rho_p, max_steps, k_step = world[4], world[5], world[6], world[7]
    drag = rules[R_DRAG]
    n = theta.shape[1]
    d_decay, d_bv, a_decay, a_bv = gains[0], gains[1], gains[2], gains[3]
    u = np.empty((n, 2))
    work = np.empty((n, WORK_COLS))
    scratch = np.empty(5 * n + 5)
    fs = np.empty((n + 4, 6))
    fon = np.zeros(n + 4, dtype=np.bool_)
    a_u_max, a_barrier = attacker_limits[0], attacker_limits[1:]
    for k in range(idx.shape[0]):
        b = idx[k]
        nearest = math.inf
        defend_scalar(theta[b], rates[k], dp[b], dv[b], ap[b, 0], ap[b, 1], dt, rules, coeff_c, coeff_m,
                      fractions, theta_out[b], u, last_line_out[k], work, scratch, fs, fon)
        uax, uay = ua[k, 0], ua[k, 1]
        if a_barrier[0] != 0.0:  # the attacker's own filter, knowing the defenders' filtered inputs
            uax, uay = filter_attacker_scalar(ap[b, 0], ap[b, 1], av[b, 0], av[b, 1], uax, uay, a_u_max,
                                              dp[b], dv[b], u, a_barrier, fs, fon)
        # the attacker's step first: the defenders' positions after theirs are then judged against it
        ax, avx = integrate_scalar(ap[b, 0], av[b, 0], uax, attacker_drag, dt, a_decay, a_bv)
        ay, avy = integrate_scalar(ap[b, 1], av[b, 1], uay, attacker_drag, dt, a_decay, a_bv)
        if walls:
            ax, avx = clamp_scalar(ax, avx, half_x)
            ay, avy = clamp_scalar(ay, avy, half_y)
        ap_out[b, 0], ap_out[b, 1], av_out[b, 0], av_out[b, 1] = ax, ay, avx, avy
        for i in range(n):
            px, vx2 = integrate_scalar(dp[b, i, 0], dv[b, i, 0], u[i, 0], drag, dt, d_decay, d_bv)
            py, vy2 = integrate_scalar(dp[b, i, 1], dv[b, i, 1], u[i, 1], drag, dt, d_decay, d_bv)
            if walls:
                px, vx2 = clamp_scalar(px, vx2, half_x)
                py, vy2 = clamp_scalar(py, vy2, half_y)
            dp_out[b, i, 0], dp_out[b, i, 1], dv_out[b, i, 0], dv_out[b, i, 1] = px, py, vx2, vy2
            ex, ey = px - ax, py - ay
            nearest = min(nearest, math.sqrt(ex * ex + ey * ey))
        outcome_out[b] = judge_scalar(nearest, ax, ay, r_cap, rho_p, k_step - started[b] >= max_steps)
        end_step_out[b] = int(k_step)
