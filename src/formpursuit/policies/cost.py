"""The expert's step cost (eq. 4, Fig. 3 reconstructed, docs/paper.md #6) and its batched N_p-step rollout.

Geometry (every function is vectorised over any leading batch shape; bearings are in the world frame):

- *capture interval* of defender ``i``: the attacker headings that defender can still intercept, centred on
  the bearing from the attacker to the defender.  Half-width (``expert.capture_model``):
  ``capture_disk``: ``asin(min(1, r_cap / r))``, the angle the capture disk subtends at the attacker;
  ``speed_ratio`` (default): ``asin(lambda) + asin(min(1, r_cap / r))`` with ``lambda = v_d_max / v_a_max``,
  capped at ``pi``.  A defender at distance ``r`` intercepts an attacker that runs straight at heading offset
  ``alpha`` from the defender's bearing iff ``r sin(alpha - asin(lambda)) <= r_cap``.  ``r <= r_cap`` is a
  full circle (``pi``).
- ``phi_cap``: the measure of the union of the defenders' capture intervals [rad, in ``[0, 2 pi]``].
- ``phi_pro``: the part of the angle that the protected disk (centre origin, radius ``rho_p``) subtends at
  the attacker that no capture interval covers: ``2 h_p - covered``, ``h_p = asin(min(1, rho_p / |p_a|))``
  around the bearing from the attacker to the origin.
- ``phi_da``: bearing from the defenders' centroid to the attacker; the alignment error is
  ``wrap(phi - phi_da)``.

Step cost, with the rates normalised by their bounds ``a_max = cfg.rates.a_max`` so that the energy term is
dimensionless and treats the five rates alike:

    f = -k_cap phi_cap^2 + k_pro phi_pro^2 + k_dis (mean_i r_ai / r_cap)^2 + k_ali wrap(phi - phi_da)^2
        + k_ene |a / a_max|^2

Every term is scale-free (angles, distances in units of ``r_cap``, rates in units of their bounds), so the
expert behaves alike in dynamically similar worlds (:mod:`formpursuit.settings.units`).

Rollout (:class:`Rollout`, :func:`rollout_cost`): ``theta_{m+1} = project(theta_m + a_m h)`` with the
prediction step ``h`` (``expert.step_s``, by default the decision period ``dt``); the predicted
defenders sit at the slots ``F(theta_m, n)`` (perfect tracking); the attacker steps from ``s_a,m`` to
``s_a,m+1`` with ``model.predict(s_a,m, s_d,m)`` against the slot nearest to it at step ``m`` (the simulator's
order: the attacker reacts to the defenders' positions at the start of the step), the slot's velocity is
``dF/dtheta a_m``; the cost of step ``m`` is ``f(a_m, s_{m+1})`` with the defenders at ``F(theta_{m+1}, n)``;
the rollout cost is the sum over the ``N_p`` steps.  The theta trajectory and every formation point are
computed for all steps at once; only the attacker recursion is sequential.  Internally planar points are
complex numbers (``x + i y``), which halves the count of numpy calls: at the sizes of one PSO decision the
time is numpy's per-call overhead, not arithmetic.  The world's equations on that path are the fast forms
the world modules keep beside their references (:class:`~formpursuit.world.formation.ComplexFormation`,
:class:`~formpursuit.world.attacker.ComplexAttacker`, :class:`~formpursuit.world.control.OpenLoopEstimates`);
nothing here re-derives them.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from formpursuit.settings.config import CaptureModel, Config
from formpursuit.world.attacker import AnalyticAttackerModel, AttackerModel, ComplexAttacker, nearest_defender
from formpursuit.world.compiled import scalar
from formpursuit.world.control import OpenLoopEstimates
from formpursuit.world.dynamics import EPS, Array, wrap_angle
from formpursuit.world.formation import ComplexFormation, _coefficients, reference_velocity

CArray = NDArray[np.complex128]

PI = math.pi
TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------------------------------
# Interval unions on the circle
# --------------------------------------------------------------------------------------------------


def _covered(start: Array, length: Array, width: Array) -> Array:
    """Measure of the union of circle intervals within the window ``[0, width]``, in window coordinates.

    Interval ``k`` covers ``[start_k, start_k + length_k]`` modulo ``2 pi``, with ``start [..., K]`` in
    ``[0, 2 pi]`` (measured from the window's start) and ``length`` (broadcast against it) in ``[0, 2 pi]``;
    ``width [...]`` in ``[0, 2 pi]``.  Cut at the window's start, interval ``k`` is the line piece
    ``[s_k, e_k]`` (``e_k = s_k + l_k``, possibly beyond ``2 pi``) whose part beyond ``2 pi`` wraps to
    ``[0, e_k - 2 pi]``.  All wrapped parts start at 0, so together they are ``[0, M]`` with
    ``M = clip(max_k e_k - 2 pi, 0, width)``; the rest of the covered window is the union of the pieces
    ``[s_k, e_k]`` clipped to ``[M, width]``.

    The union of line pieces does not depend on which start goes with which end (a point is covered iff
    more starts than ends lie left of it), so starts and ends are sorted independently; paired that way the
    ends are monotone, so the running maximum of the ends is the previous end and
    ``union = sum_j max(0, E_j - max(S_j, E_{j-1}))``.  Clipping to ``[M, width]`` is monotone, so it is
    applied after sorting, and ``max_k e_k`` is the last sorted end: two sorts of K numbers per row.
    """
    s = np.sort(start, axis=-1)
    e = np.sort(start + length, axis=-1)
    w = width[..., None]
    m = np.minimum(np.maximum(e[..., -1:] - TWO_PI, 0.0), w)
    s = np.minimum(np.maximum(s, m), w)
    e = np.minimum(np.maximum(e, m), w)
    gaps = np.maximum(e[..., 1:] - np.maximum(s[..., 1:], e[..., :-1]), 0.0)
    return np.add.reduce(gaps, axis=-1) + (e[..., 0] - s[..., 0]) + m[..., 0]


@scalar
def covered_scalar(start: Array, length: Array, width: float, s: Array, e: Array) -> float:
    """:func:`_covered` of one row: ``start, length [K]``, window ``width``; ``s, e [K]`` scratch space.

    The same steps in the same order: the starts and the ends sorted (insertion sort, K is the team
    size), the wrapped part ``M``, the clip to ``[M, width]``, the gaps summed in order, then the first
    piece and ``M``.
    """
    k_count = start.shape[0]
    for k in range(k_count):
        s[k] = start[k]
        e[k] = start[k] + length[k]
    for k in range(1, k_count):  # insertion sorts: stable, and exact (they only move numbers)
        a = s[k]
        j = k - 1
        while j >= 0 and s[j] > a:
            s[j + 1] = s[j]
            j -= 1
        s[j + 1] = a
        a = e[k]
        j = k - 1
        while j >= 0 and e[j] > a:
            e[j + 1] = e[j]
            j -= 1
        e[j + 1] = a
    m = min(max(e[k_count - 1] - TWO_PI, 0.0), width)
    for k in range(k_count):
        s[k] = min(max(s[k], m), width)
        e[k] = min(max(e[k], m), width)
    gaps = 0.0
    for k in range(1, k_count):
        gaps += max(e[k] - max(s[k], e[k - 1]), 0.0)
    return gaps + (e[0] - s[0]) + m


def window_measure(b: Array, w: Array, c: Array | float, h: Array | float) -> Array:
    """Measure [rad] of the union of circle intervals ``[b_k - w_k, b_k + w_k]`` within ``[c - h, c + h]``.

    ``b, w [..., K]`` (any angles, half-widths in ``[0, pi]``); ``c, h`` broadcast against ``[...]``,
    ``0 <= h <= pi``.  Wrap-around at ``+-pi`` is exact.  The result lies in ``[0, 2 h]``.
    """
    b = np.asarray(b, dtype=np.float64)
    w = np.asarray(w, dtype=np.float64)
    c = np.asarray(c, dtype=np.float64)
    h = np.asarray(h, dtype=np.float64)
    start = np.mod(b - w - (c - h)[..., None], TWO_PI)  # in [0, 2 pi]
    width = np.broadcast_to(2.0 * h, np.broadcast_shapes(start.shape[:-1], h.shape))
    return _covered(start, np.broadcast_to(2.0 * w, start.shape), width)


def union_measure(b: Array, w: Array) -> Array:
    """Measure [rad] of the union of circle intervals ``[b_k - w_k, b_k + w_k]``: ``[..., K]`` -> ``[...]``.

    ``b`` any angles [rad], ``w`` half-widths in ``[0, pi]``.  The result lies in ``[0, 2 pi]``.
    """
    return window_measure(b, w, 0.0, PI)


# --------------------------------------------------------------------------------------------------
# Step-cost terms
# --------------------------------------------------------------------------------------------------


def speed_ratio(cfg: Config) -> float:
    """``lambda = v_d_max / v_a_max`` (below 1 in every valid configuration)."""
    return cfg.defender.v_max / cfg.attacker.v_max


def capture_half_width(r: Array, r_cap: float, model: CaptureModel | str, lam: float = 0.0) -> Array:
    """Half-width [rad] of the headings a defender at distance ``r`` [m] can still intercept (module doc).

    ``model`` is ``"capture_disk"`` or ``"speed_ratio"`` (which needs ``lam = v_d_max / v_a_max``).
    """
    r = np.asarray(r, dtype=np.float64)
    base = np.arcsin(np.minimum(1.0, r_cap / np.maximum(r, EPS)))
    if CaptureModel(model) is CaptureModel.SPEED_RATIO:
        base = np.minimum(base + math.asin(min(1.0, lam)), PI)
    return np.where(r <= r_cap, PI, base)


class StepTerms(NamedTuple):
    """The geometric quantities of one step cost, each ``[...]``."""

    phi_cap: Array
    """Measure of the union of the capture intervals [rad]."""
    phi_pro: Array
    """Uncovered part of the protected angle [rad]."""
    phi_da: Array
    """Bearing from the defenders' centroid to the attacker [rad]."""
    mean_dist: Array
    """Mean defender-attacker distance [m]."""


def _terms_complex(pa: CArray, pd: CArray, pc: CArray, r_cap: float, rho_p: float, add: float) -> StepTerms:
    """:func:`step_terms` on complex points: ``pa [...]``, ``pd [..., n]``, centroid ``pc [...]``.

    ``add = asin(lambda)`` for ``speed_ratio``, 0 for ``capture_disk``.  ``pc`` is passed in because the
    rollout knows it exactly (the slots' centroid is ``p_c``).
    """
    rel = pd - pa[..., None]  # attacker -> defender
    r = np.abs(rel)
    bearing = np.arctan2(rel.imag, rel.real)
    half = np.arcsin(np.minimum(r_cap / np.maximum(r, EPS), 1.0))
    if add:
        half = np.minimum(half + add, PI)
    half = np.where(r <= r_cap, PI, half)  # inside the capture disk: every heading
    to_p = np.arctan2(-pa.imag, -pa.real)  # attacker -> protected disk
    h_p = np.arcsin(np.minimum(rho_p / np.maximum(np.abs(pa), EPS), 1.0))
    # Both measures in one pass: row 0 the whole circle (window start -pi, width 2 pi), row 1 the
    # protected window (start to_p - h_p, width 2 h_p).  ``bearing - half - window start`` lies in
    # [-3 pi, 2.5 pi]; shifted by 4 pi it is positive and ``fmod`` (exact, cheaper than ``mod``) wraps it.
    win = np.empty((*h_p.shape, 2))
    win[..., 0] = -PI - 2 * TWO_PI
    np.subtract(to_p, h_p + 2 * TWO_PI, out=win[..., 1])
    start = np.fmod((bearing - half)[..., None, :] - win[..., None], TWO_PI)  # [..., 2, n]
    width = np.empty_like(win)
    width[..., 0] = TWO_PI
    np.multiply(h_p, 2.0, out=width[..., 1])
    cov = _covered(start, (2.0 * half)[..., None, :], width)
    phi_pro = np.maximum(width[..., 1] - cov[..., 1], 0.0)
    da = pa - pc
    phi_da = np.arctan2(da.imag, da.real)
    return StepTerms(cov[..., 0], phi_pro, phi_da, np.add.reduce(r, axis=-1) * (1.0 / rel.shape[-1]))


@scalar
def fmod_two_pi(x: float) -> float:
    """``fmod(x, TWO_PI)``, the same number: for ``0 <= x < 4 TWO_PI`` (every start of
    :func:`_terms_complex`) by at most two subtractions, each exact (Sterbenz: ``x - y`` is exact for
    ``y / 2 <= x <= 2 y``), so the remainder is fmod's exact one at a fraction of its time."""
    if not 0.0 <= x < 4.0 * TWO_PI:
        return float(np.fmod(x, TWO_PI))
    if x >= 2.0 * TWO_PI:
        x -= 2.0 * TWO_PI
    if x >= TWO_PI:
        x -= TWO_PI
    return x


@scalar
def terms_scalar(pax: float, pay: float, xs: Array, ys: Array, r: Array, pcx: float, pcy: float,
                 geometry: Array, scratch: Array) -> tuple[float, float, float, float]:
    """:func:`_terms_complex` of one step: the attacker at ``(pax, pay)``, the defenders at ``xs, ys [n]``
    at distances ``r [n]`` from it (:func:`~formpursuit.world.attacker.nearest_scalar`), their centroid
    ``(pcx, pcy)``; ``geometry = [r_cap, rho_p, add]``; ``scratch [5, n]``.  Returns
    ``(phi_cap, phi_pro, phi_da, mean_dist)`` (:class:`StepTerms`), each quantity formed in the same order
    as the array form; its transcendental functions are libm's where numpy has its own, so the two agree
    to rounding.
    """
    r_cap, rho_p, add = geometry[0], geometry[1], geometry[2]
    n = xs.shape[0]
    start0, start1, length, s, e = scratch[0], scratch[1], scratch[2], scratch[3], scratch[4]
    to_p = math.atan2(-pay, -pax)
    h_p = math.asin(min(rho_p / max(math.sqrt(pax * pax + pay * pay), EPS), 1.0))
    win0 = -PI - 2 * TWO_PI
    win1 = to_p - (h_p + 2 * TWO_PI)
    total = 0.0
    for i in range(n):
        bearing = math.atan2(ys[i] - pay, xs[i] - pax)
        half = math.asin(min(r_cap / max(r[i], EPS), 1.0))
        if add:
            half = min(half + add, PI)
        if r[i] <= r_cap:
            half = PI
        start0[i] = fmod_two_pi((bearing - half) - win0)
        start1[i] = fmod_two_pi((bearing - half) - win1)
        length[i] = 2.0 * half
        total += r[i]
    width1 = h_p * 2.0
    phi_cap = covered_scalar(start0, length, TWO_PI, s, e)
    phi_pro = max(width1 - covered_scalar(start1, length, width1, s, e), 0.0)
    return phi_cap, phi_pro, math.atan2(pay - pcy, pax - pcx), total * (1.0 / n)


def _half_width_add(cfg: Config) -> float:
    """The constant added to the capture-disk half-width: ``asin(lambda)`` for ``speed_ratio``, else 0."""
    if cfg.expert.capture_model is CaptureModel.SPEED_RATIO:
        return math.asin(min(1.0, speed_ratio(cfg)))
    return 0.0


def _to_complex(p: Array) -> CArray:
    return p[..., 0] + 1j * p[..., 1]


def step_terms(p_a: Array, p_d: Array, cfg: Config) -> StepTerms:
    """Cost geometry for attacker positions ``p_a [..., 2]`` and defenders ``p_d [..., n, 2]`` [m]."""
    p_a = np.asarray(p_a, dtype=np.float64)
    p_d = np.asarray(p_d, dtype=np.float64)
    pd = _to_complex(p_d)
    w = cfg.world
    return _terms_complex(_to_complex(p_a), pd, pd.mean(axis=-1), w.r_cap, w.rho_p, _half_width_add(cfg))


def step_cost(p_a: Array, p_d: Array, phi: Array, action: Array, cfg: Config) -> Array:
    """``f`` of one step: attacker ``[..., 2]``, defenders ``[..., n, 2]``, formation direction ``phi [...]``,
    rate ``action [..., 5]`` (normalised by ``cfg.rates.a_max`` inside)."""
    e = cfg.expert
    t = step_terms(p_a, p_d, cfg)
    ene = ((np.asarray(action) / np.asarray(cfg.rates.a_max)) ** 2).sum(axis=-1)
    ali = wrap_angle(np.asarray(phi) - t.phi_da)
    return (
        -e.k_cap * t.phi_cap**2
        + e.k_pro * t.phi_pro**2
        + e.k_dis * (t.mean_dist / cfg.world.r_cap) ** 2
        + e.k_ali * ali**2
        + e.k_ene * ene
    )


# --------------------------------------------------------------------------------------------------
# Rollout
# --------------------------------------------------------------------------------------------------


class Start(NamedTuple):
    """The predicted attacker after the first step (complex position, velocity): :meth:`Rollout.start`."""

    pa: CArray
    va: CArray


class Rollout:
    """Precomputed constants for rollouts of a team of ``n`` defenders; :meth:`cost` evaluates a batch.

    ``model`` predicts the attacker (default: the analytic model of ``cfg.attacker``).  For the analytic
    model (exactly that class) the recursion runs its complex-number fast path
    (:class:`~formpursuit.world.attacker.ComplexAttacker`); any other model is called through the
    :class:`AttackerModel` protocol with the nearest slot's ``[p, v]``.  ``kernel="compiled"`` (resolved
    by :func:`formpursuit.world.compiled.resolve`) adds :meth:`start_compiled` and :meth:`cost_compiled`,
    the same costs from one compiled loop (:mod:`formpursuit.policies.cost_kernel`), for the analytic
    model only.
    """

    def __init__(
        self, cfg: Config, n: int, model: AttackerModel | None = None, kernel: str = "numpy"
    ) -> None:
        if n < 1:
            raise ValueError(f"need at least one defender, got n={n}")
        self.cfg = cfg
        self.n = n
        e, f, w = cfg.expert, cfg.formation, cfg.world
        step = e.prediction_step(w.dt)
        if isinstance(model, AnalyticAttackerModel) and model.dt != step:
            model = dataclasses.replace(model, dt=step)  # its 4 numbers, predicted over the expert's step
        self.model: AttackerModel = model or AnalyticAttackerModel.from_config(cfg.attacker, step)
        self.n_p, self.n_c = e.n_p, e.n_c
        self.dt = step
        self.hold = np.minimum(np.arange(e.n_p), e.n_c - 1)
        self.a_max = np.asarray(cfg.rates.a_max, dtype=np.float64)
        self.k_ene_a2 = e.k_ene / self.a_max**2
        self.estimates = OpenLoopEstimates(step, f.zeta_min, f.zeta_max, f.beta_max)
        self.r_cap, self.rho_p = w.r_cap, w.rho_p
        self.add = _half_width_add(cfg)
        self.k = (e.k_cap, e.k_pro, e.k_dis / w.r_cap**2, e.k_ali)  # distances in units of r_cap
        self.slots = ComplexFormation(n)
        """Formation points ``F(theta, n)`` and the centroid ``p_c`` as complex numbers:
        ``th [..., 5]`` -> ``([..., n], [...])``."""
        self._analytic = type(self.model) is AnalyticAttackerModel
        if self._analytic:
            assert isinstance(self.model, AnalyticAttackerModel)
            self.attacker = ComplexAttacker(self.model, n)
        if kernel not in ("numpy", "compiled"):
            raise ValueError(f"kernel must be 'numpy' or 'compiled' (resolved), got {kernel!r}")
        self.kernel = kernel if self._analytic else "numpy"
        """``compiled`` where it was asked for and the attacker model is eq. 1's; every other model's
        prediction goes through numpy (:meth:`cost`)."""
        if self.kernel == "compiled":
            c, m = _coefficients(n) if n > 1 else (np.zeros(0), np.zeros((1, 0)))
            self._loop_args = (
                np.ascontiguousarray(c), np.ascontiguousarray(m), self.estimates.constants(),
                np.array([self.r_cap, self.rho_p, self.add]), np.array(self.k), np.array(self.k_ene_a2),
                np.array(self.attacker.consts),
            )
            self._hold = self.hold.astype(np.int64)

    def expand(self, controls: Array) -> Array:
        """``[..., N_c, 5]`` control rates -> ``[..., N_p, 5]`` actions (the last one held,
        docs/paper.md #5)."""
        return controls[..., self.hold, :]

    def theta_trajectory(self, theta0: Array, actions: Array) -> Array:
        """``[theta_0 .. theta_Np]`` ``[..., N_p + 1, 5]``; zeta and beta projected after every step.

        ``phi`` is left unwrapped (every use is periodic or wrapped).
        """
        return self.estimates(theta0, actions)

    def start(self, theta0: Array, s_a0: Array) -> Start | None:
        """The attacker after the first step, which no action changes (it reacts to ``F(theta_0)``).

        Only for the analytic model (a learned one may read the slot's velocity, which depends on the
        first action); ``None`` otherwise.  Reuse it for every evaluation from the same ``(theta0, s_a0)``.
        """
        if not self._analytic:
            return None
        s_a0 = np.asarray(s_a0, dtype=np.float64)
        pd0, _ = self.slots(np.asarray(theta0, dtype=np.float64)[..., None, :])
        pa, va = self.attacker.steps(
            s_a0[..., 0] + 1j * s_a0[..., 1], s_a0[..., 2] + 1j * s_a0[..., 3], pd0, 1
        )
        return Start(pa, va)

    def start_compiled(self, theta0: Array, s_a0: Array) -> Array:
        """:meth:`start` by the compiled kernel: ``theta0 [C, 5]``, ``s_a0 [C, 4]`` -> the attacker's state
        ``[C, 4]`` after the first step."""
        from formpursuit.policies import cost_kernel

        c, m, *_, att = self._loop_args
        out = np.empty((theta0.shape[0], 4))
        cost_kernel.attacker_starts(
            np.ascontiguousarray(theta0, dtype=np.float64), np.ascontiguousarray(s_a0, dtype=np.float64),
            c, m, att, out,
        )
        return out

    def cost_compiled(self, theta0: Array, start: Array, controls: Array) -> Array:
        """:meth:`cost` by the compiled kernel (``kernel="compiled"``): ``theta0 [C, 5]``, ``start [C, 4]``
        (:meth:`start_compiled`), ``controls [C, P, N_c, 5]`` (or ``[C, P, N_c * 5]``; held over the
        ``N_p`` steps inside) -> ``[C, P]``."""
        from formpursuit.policies import cost_kernel

        count, particles = controls.shape[:2]
        flat = np.ascontiguousarray(controls, dtype=np.float64).reshape(count, particles, -1)
        out = np.empty((count, particles))
        cost_kernel.rollout_costs(
            np.ascontiguousarray(theta0, dtype=np.float64), np.ascontiguousarray(start, dtype=np.float64),
            flat, self._hold, *self._loop_args, out,
        )
        return out

    def _predict_model(self, sa0: Array, th: Array, actions: Array, pd: CArray) -> CArray:
        """Attacker positions after each step through ``model.predict`` (nearest slot's ``[p, v]``)."""
        vel = reference_velocity(th[..., :-1, :], actions, self.n)  # [..., N_p, n, 2]
        pos = np.stack([pd.real, pd.imag], axis=-1)
        sa = np.broadcast_to(np.asarray(sa0, dtype=np.float64), (*actions.shape[:-2], 4))
        out = []
        for m in range(self.n_p):
            pm = pos[..., m, :, :]
            idx = nearest_defender(sa[..., :2], pm)[0][..., None, None]
            sd = np.concatenate(
                [
                    np.take_along_axis(pm, idx, axis=-2)[..., 0, :],
                    np.take_along_axis(vel[..., m, :, :], idx, axis=-2)[..., 0, :],
                ],
                axis=-1,
            )
            sa = self.model.predict(sa, sd)
            out.append(sa[..., 0] + 1j * sa[..., 1])
        return np.stack(out, axis=-1)

    def cost(self, theta0: Array, s_a0: Array, actions: Array, start: Start | None = None) -> Array:
        """Rollout cost ``[...]`` of ``actions [..., N_p, 5]`` from ``theta0 [..., 5]``, ``s_a0 [..., 4]``.

        ``theta0`` and ``s_a0`` broadcast against the batch shape of ``actions``; ``start`` is
        :meth:`start` of the same ``(theta0, s_a0)``, computed here if not given.
        """
        batch = actions.shape[:-2]
        th = self.estimates(theta0, actions)  # = self.theta_trajectory, one call less on the hot path
        if self._analytic:
            st = start if start is not None else self.start(theta0, s_a0)
            assert st is not None
            pd, pc = self.slots(th[..., 1:, :])  # [..., N_p, n], [..., N_p]: the slots of steps 1..N_p
            pa = np.empty((*batch, self.n_p), dtype=np.complex128)
            pa[..., 0] = st.pa
            self.attacker.steps(st.pa, st.va, pd, self.n_p - 1, out=pa, first=1)
        else:
            pd_all, pc_all = self.slots(th)
            pa = self._predict_model(s_a0, th, actions, pd_all)
            pd, pc = pd_all[..., 1:, :], pc_all[..., 1:]
        t = _terms_complex(pa, pd, pc, self.r_cap, self.rho_p, self.add)
        ali = wrap_angle(th[..., 1:, 2] - t.phi_da)
        k_cap, k_pro, k_dis, k_ali = self.k
        per_step = k_pro * t.phi_pro**2 - k_cap * t.phi_cap**2 + k_dis * t.mean_dist**2 + k_ali * ali**2
        per_step += (actions * actions) @ self.k_ene_a2  # k_ene |a / a_max|^2
        return np.add.reduce(per_step, axis=-1)


def rollout_cost(
    theta0: Array, s_a0: Array, actions: Array, n: int, model: AttackerModel | None, cfg: Config
) -> Array:
    """Sum over the ``N_p`` steps of the step cost (module doc): ``theta0 [..., 5]``, ``s_a0 [..., 4]``,
    ``actions [..., N_p, 5]`` -> ``[...]``.  ``model=None`` uses the analytic attacker of ``cfg``."""
    actions = np.asarray(actions, dtype=np.float64)
    if actions.shape[-2] != cfg.expert.n_p:
        raise ValueError(f"actions must have N_p = {cfg.expert.n_p} steps, got shape {actions.shape}")
    return Rollout(cfg, n, model).cost(np.asarray(theta0, np.float64), np.asarray(s_a0, np.float64), actions)
