"""The expert's compiled cost: every rollout of a PSO evaluation in one loop instead of numpy calls.

:meth:`formpursuit.policies.cost.Rollout.cost` on ``kernel="compiled"`` (and an eq. 1 attacker model,
:class:`~formpursuit.world.attacker.AnalyticAttackerModel`) hands a whole evaluation to
:func:`rollout_costs`: for every problem (episode, defender) and every particle, the theta trajectory
under the held controls, and for each of the ``N_p`` steps the predicted slots, the attacker's step by
eq. 1 against the nearest of them, the step terms and the step cost.  :func:`attacker_starts` is the
attacker's first step, which no particle changes (:meth:`~formpursuit.policies.cost.Rollout.start`).  The
loops only order the work: each equation is the scalar form written beside its array form
(:func:`~formpursuit.world.control.open_loop_scalar`, :func:`~formpursuit.world.formation.slots_scalar`,
:func:`~formpursuit.world.attacker.nearest_scalar`, :func:`~formpursuit.world.attacker.complex_step_scalar`,
:func:`~formpursuit.policies.cost.terms_scalar`, :func:`~formpursuit.policies.cost.covered_scalar`).

Why a loop: one PSO decision is ~600 numpy calls on arrays of at most a few hundred numbers, so its time
is numpy's per-call overhead; the loop touches each number once.  The two kernels agree to rounding, not
bit for bit: numpy's ``arctan2``, ``arcsin`` and complex ``abs`` are its own vectorised functions where
the loop calls libm's, the array form's matrix products go through BLAS, and the array form's projection
of theta switches to its step-by-step form for a whole batch at once (:func:`open_loop_scalar`).
``tests/test_cost_kernel.py`` holds the costs to 1e-9 relative and the decisions to each other.

The distances from the attacker to the slots of a step serve both its step cost and its next prediction
(the same pair of points), so they are computed once.
"""

from __future__ import annotations

import numpy as np

from formpursuit.policies.cost import terms_scalar
from formpursuit.world.attacker import complex_step_scalar, nearest_scalar
from formpursuit.world.compiled import scalar
from formpursuit.world.control import open_loop_scalar
from formpursuit.world.dynamics import wrap_scalar
from formpursuit.world.formation import slots_scalar


@scalar
def attacker_starts(
    theta0: np.ndarray,  # [C, 5] each problem's estimate
    sa0: np.ndarray,  # [C, 4] the attacker's state
    coeff_c: np.ndarray,  # [n-1] the formation's segment coefficients (empty for n = 1)
    coeff_m: np.ndarray,  # [n, n-1] its centring matrix
    attacker: np.ndarray,  # [10] ComplexAttacker.consts
    out: np.ndarray,  # [C, 4] the attacker after the first step
) -> None:
    n = coeff_m.shape[0]
    xs = np.empty(n)
    ys = np.empty(n)
    r = np.empty(n)
    for b in range(theta0.shape[0]):
        slots_scalar(theta0[b], coeff_c, coeff_m, xs, ys)
        j = nearest_scalar(sa0[b, 0], sa0[b, 1], xs, ys, r)
        out[b, 0], out[b, 1], out[b, 2], out[b, 3] = complex_step_scalar(
            sa0[b, 0], sa0[b, 1], sa0[b, 2], sa0[b, 3], xs[j], ys[j], r[j], attacker
        )


@scalar
def rollout_costs(
    theta0: np.ndarray,  # [C, 5] each problem's estimate
    start: np.ndarray,  # [C, 4] the attacker after the first step (attacker_starts)
    controls: np.ndarray,  # [C, P, N_c * 5] the particles
    hold: np.ndarray,  # [N_p] int: the control of each step (the last one held)
    coeff_c: np.ndarray,  # [n-1]
    coeff_m: np.ndarray,  # [n, n-1]
    estimates: np.ndarray,  # [9] OpenLoopEstimates.constants()
    geometry: np.ndarray,  # [3]: r_cap, rho_p, the half-width's added angle
    weights: np.ndarray,  # [4]: k_cap, k_pro, k_dis / r_cap^2, k_ali
    k_ene: np.ndarray,  # [5]: k_ene / a_max^2
    attacker: np.ndarray,  # [10] ComplexAttacker.consts
    out: np.ndarray,  # [C, P] the rollout costs
) -> None:
    n = coeff_m.shape[0]
    n_p = hold.shape[0]
    k_cap, k_pro, k_dis, k_ali = weights[0], weights[1], weights[2], weights[3]
    th = np.empty((n_p + 1, 5))
    xs = np.empty(n)
    ys = np.empty(n)
    r = np.empty(n)
    scratch = np.empty((5, n))
    for b in range(theta0.shape[0]):
        for p in range(controls.shape[1]):
            x = controls[b, p]
            open_loop_scalar(theta0[b], x, hold, estimates, th)
            pax, pay, vax, vay = start[b, 0], start[b, 1], start[b, 2], start[b, 3]
            total = 0.0
            for m in range(n_p):
                slots_scalar(th[m + 1], coeff_c, coeff_m, xs, ys)
                j = nearest_scalar(pax, pay, xs, ys, r)
                phi_cap, phi_pro, phi_da, mean = terms_scalar(
                    pax, pay, xs, ys, r, th[m + 1, 0], th[m + 1, 1], geometry, scratch
                )
                ali = wrap_scalar(th[m + 1, 2] - phi_da)
                cost = k_pro * (phi_pro * phi_pro) - k_cap * (phi_cap * phi_cap)
                cost = cost + k_dis * (mean * mean) + k_ali * (ali * ali)
                ene = 0.0
                for q in range(5):
                    a = x[5 * hold[m] + q]
                    ene += (a * a) * k_ene[q]
                total += cost + ene
                if m < n_p - 1:  # the attacker reacts to these slots during the next step
                    pax, pay, vax, vay = complex_step_scalar(pax, pay, vax, vay, xs[j], ys[j], r[j], attacker)
            out[b, p] = total
