"""The project's own verdict on an answer: a back-end's status is evidence, not proof.

Every solver's answer passes :func:`verdict` before it leaves :mod:`solvers`:

* ``infeasible`` stands only when the exact certificate (:meth:`Problem.infeasibility`) agrees;
  a back-end that calls a feasible problem infeasible gets ``error``;
* ``optimal`` stands only when the point is finite, violates no constraint by more than
  :data:`FEAS_RTOL` of the problem's own scale (the box of a channel against the extent of its
  feasible range, :func:`solvers.packed.rho_scales`; the ellipse against
  ``max(e_max, energy at the point)``), and its objective exceeds a certified lower bound by at
  most :data:`GAP_RTOL`, channel by channel, of the scale of each part of the gap
  (:func:`check_kernel`). Otherwise it becomes ``inaccurate``, with the measured figures in the
  :class:`~solvers.problem.Solution`.

The lower bound is the Lagrangian dual ``D(y)`` (:func:`solvers.packed.dual_function`) at the
best of the solver's own multiplier, the oracle's and zero. Weak duality makes ``D(y) <= J*`` for
every ``y >= 0`` whoever computed it, so the bound is certified even if the oracle were wrong:
a wrong oracle multiplier only weakens it.
"""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np

from solvers import packed as pk
from solvers.exact import NO_SLATER, exact_kernel
from solvers.problem import Problem, Solution, Status

__all__ = ["FEAS_RTOL", "GAP_RTOL", "check_kernel", "verdict"]

# An optimal answer violates no constraint by more than this fraction of the problem's scale.
# Interior-point methods at their default tolerances (1e-8) stay well below it after prescaling.
FEAS_RTOL = 1e-7
# ... and is within this fraction of the magnitude of J's terms above the certified bound: the
# default accuracy profile of the comparison (1e-6).
GAP_RTOL = 1e-6


@numba.njit(cache=True, error_model="numpy")
def _gap_at(d: np.ndarray, r: tuple, y: float, s: tuple, no_slater: bool, c: tuple) -> float:
    """The largest relative part of ``J(rho) - D(y)`` (see :func:`check_kernel`)."""
    gap = 0.0
    total = 0.0
    for i in range(2):
        L, a, m = d[pk.L_U + i], d[pk.A_U + i], d[pk.M_U + i]
        k = L + y * m
        best = c[i] if no_slater else pk.clip(a / k, d[pk.LO_U + i], d[pk.HI_U + i])
        part = (0.5 * k * r[i] * r[i] - a * r[i]) - (0.5 * k * best * best - a * best)
        scale = 0.5 * k * s[i] * s[i] + abs(a) * s[i] + 0.5 * a * (a / L)
        total += scale
        gap = max(gap, part / max(scale, pk.TINY))
    g = pk.energy(d, r[0], r[1])
    return max(gap, -y * g / max(total, pk.TINY))


@numba.njit(cache=True, error_model="numpy")
def check_kernel(
    d: np.ndarray, r0: float, r1: float, y_claim: float, y_ref: float
) -> tuple[float, float, float]:
    """``(rel_violation, rel_gap, lower_bound)`` of the point (r0, r1) for packed problem d.

    For any ``y >= 0`` the gap ``J(rho) - D(y)`` over the Lagrangian dual splits exactly into
    nonnegative parts, one per channel, ``l_i(rho_i) - min l_i`` with
    ``l_i = 1/2 (L_i + y m_i) r^2 - a_i r`` the channel's Lagrangian, plus the complementarity
    ``-y g(rho)``, and bounds ``J(rho) - J*`` (weak duality): every y gives a certificate.
    ``rel_gap`` is the largest part relative to its own scale (the channel's Lagrangian over its
    feasible range, ``1/2 (L_i + y m_i) s_i^2 + |a_i| s_i + a_i^2 / (2 L_i)``, and for the
    complementarity the sum of the two), at the best of y = 0, the solver's and the oracle's.
    Part by part, a channel whose terms are 1e20 times smaller than the other's is still held to
    the tolerance, and no rounding of the large channel hides it. ``lower_bound`` is ``D`` at
    the oracle's multiplier, on the reduced objective (J without its constant); a non-finite
    point gives ``(inf, inf, -inf)``.
    """
    if not (math.isfinite(r0) and math.isfinite(r1)):
        return math.inf, math.inf, -math.inf
    s = pk.rho_scales(d)
    r = (r0, r1)
    viol = 0.0
    for i in range(2):
        v = max(d[pk.LO_U + i] - r[i], r[i] - d[pk.HI_U + i], 0.0)
        viol = max(viol, v / max(s[i], pk.TINY))
    g = pk.energy(d, r0, r1)
    viol = max(viol, max(g, 0.0) / max(pk.energy_scale(d, r0, r1), pk.TINY))
    c = (pk.clip(0.0, d[pk.LO_U], d[pk.HI_U]), pk.clip(0.0, d[pk.LO_Q], d[pk.HI_Q]))
    if pk.energy(d, c[0], c[1]) >= 0.0:
        # no Slater point: the feasible set is the single point clip(0), its J is the optimum
        return viol, max(_gap_at(d, r, 0.0, s, True, c), 0.0), pk.reduced_objective(d, c[0], c[1])
    gap = _gap_at(d, r, 0.0, s, False, c)
    for y in (y_claim, y_ref):
        if y >= 0.0 and math.isfinite(y):
            gap = min(gap, _gap_at(d, r, y, s, False, c))
    lb = pk.dual_function(d, y_ref) if y_ref >= 0.0 else pk.dual_function(d, 0.0)
    return viol, max(gap, 0.0), lb


def verdict(problem: Problem, sol: Solution) -> Solution:
    """The project's status for ``sol``, with the measured figures filled in.

    ``sol.status`` is taken as the back-end's claim (kept in ``raw_status``); ``objective``,
    ``max_violation``, ``rel_violation`` and ``rel_gap`` are computed here the same way for every
    solver.
    """
    raw = sol.status
    claim = sol.raw_status or raw.value
    reason = problem.infeasibility()
    rho = np.asarray(sol.rho, dtype=float).reshape(2)
    finite = bool(np.all(np.isfinite(rho)))
    nan2 = np.array([math.nan, math.nan])
    fields = dict(raw_status=claim)
    if reason is not None:  # the problem has no feasible point: only "infeasible" is right
        if raw is Status.INFEASIBLE or raw is Status.OPTIMAL:
            msg = reason if raw is Status.INFEASIBLE else f"solver said optimal; {reason}"
            return dataclasses.replace(
                sol,
                status=Status.INFEASIBLE,
                rho=nan2,
                y=math.nan,
                objective=math.nan,
                max_violation=math.nan,
                message=msg,
                **fields,
            )
        return dataclasses.replace(sol, rho=rho, **fields)
    if raw is Status.INFEASIBLE:
        return dataclasses.replace(
            sol,
            status=Status.ERROR,
            rho=nan2,
            y=math.nan,
            message=f"solver said infeasible, but the problem is feasible ({sol.message})"
            if sol.message
            else "solver said infeasible, but the problem is feasible",
            **fields,
        )
    if not finite:
        status = Status.INACCURATE if raw is Status.OPTIMAL else raw
        return dataclasses.replace(
            sol,
            status=status,
            rho=rho,
            objective=math.nan,
            max_violation=math.inf,
            rel_violation=math.inf,
            rel_gap=math.inf,
            message=_join(sol.message, "no finite point"),
            **fields,
        )
    d = problem.packed
    _, _, y_ref, code, _ = exact_kernel(d)
    y_ref = math.inf if code == NO_SLATER else y_ref
    y_claim = float(sol.y) if sol.y is not None else math.nan
    viol, gap, _ = check_kernel(d, float(rho[0]), float(rho[1]), y_claim, y_ref)
    status, message = raw, sol.message
    if raw is Status.OPTIMAL and not (viol <= FEAS_RTOL and gap <= GAP_RTOL):
        status = Status.INACCURATE
        message = _join(
            message,
            f"check: relative violation {viol:.3g} (tol {FEAS_RTOL:g}), "
            f"relative gap {gap:.3g} (tol {GAP_RTOL:g})",
        )
    return dataclasses.replace(
        sol,
        status=status,
        rho=rho,
        objective=problem.objective(rho),
        max_violation=problem.max_violation(rho),
        rel_violation=viol,
        rel_gap=gap,
        message=message,
        **fields,
    )


def _join(a: str, b: str) -> str:
    return f"{a}; {b}" if a else b
