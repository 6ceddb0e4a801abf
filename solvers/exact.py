"""The semi-analytic oracle for problem (22), exact at every scale the problem admits.

For a fixed energy multiplier y >= 0 the Lagrangian is separable and its minimiser over the box
is a clip per channel, ``r_i(y) = clip(a_i / (L_i + y m_i), lo_i, hi_i)``. Along that curve
``phi(y) = g(r(y))`` is continuous and nonincreasing (each ``r_i(y)`` moves monotonically towards
the box point nearest 0). So:

1. infeasible iff the box is empty or ``g(clip(0)) > 0`` (g is smallest there);
2. if ``phi(0) <= 0`` the answer is ``r(0)`` with ``y = 0``;
3. if ``g(clip(0)) = 0`` (both signs here are exact, :func:`solvers.packed.energy_sign`: a
   single feasible point on the ellipse, ``lo == hi`` or an edge tangent to it, is feasible
   whatever the rounding of g says) the feasible set is that single point (no Slater point,
   ``y = inf``);
4. otherwise ``phi`` has a root. The breakpoints where a channel's free value reaches a bound
   split ``[0, inf)`` into at most five pieces; on the piece holding the root the clamped
   channels are constant and each free channel contributes ``m a^2 / (2 (L + y m)^2)``. One free
   channel gives the root in closed form. Two give it by Newton on ``F(y) = S(y)^(-1/2)`` (S the
   free channels' energy; F is linear for one channel and nearly linear for two), safeguarded by
   a bracket whose right end is always finite: ``S(y) <= sum a_i^2 / (2 m_i y^2)`` bounds the
   root by ``sqrt(sum a_i^2 / (2 m_i) / rest)``. Bisection steps are geometric when the bracket
   spans more than a factor of four, so a root near 1e16 is reached as surely as one near 1.

The result satisfies the KKT conditions to rounding error, which is why it is the oracle; the
project's status check (:mod:`solvers.check`) holds it to the same certified bound as every
other solver.
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np

from solvers.packed import (
    A_U,
    E_MAX,
    HI_U,
    L_U,
    LO_U,
    M_U,
    clip,
    energy,
    energy_sign,
    infeasible,
)
from solvers.problem import Problem, Solution, Status

__all__ = ["ExactSolver", "exact_kernel", "solve_packed"]

# Newton on the two-free-channel piece: stop when F is this close to its target (a few ulps).
_NEWTON_RTOL = 4e-16
_NEWTON_MAX = 300

# Codes returned by the kernel.
OPTIMAL, INFEASIBLE, NO_SLATER = 0, 1, 2


@numba.njit(cache=True, error_model="numpy")
def _free_value(d: np.ndarray, i: int, y: float) -> float:
    return d[A_U + i] / (d[L_U + i] + y * d[M_U + i])


@numba.njit(cache=True, error_model="numpy")
def _phi(d: np.ndarray, y: float) -> float:
    return energy(
        d,
        clip(_free_value(d, 0, y), d[LO_U], d[HI_U]),
        clip(_free_value(d, 1, y), d[LO_U + 1], d[HI_U + 1]),
    )


@numba.njit(cache=True, error_model="numpy")
def exact_kernel(d: np.ndarray) -> tuple[float, float, float, int, int]:
    """Solve (22) from packed data (layout of :mod:`solvers.packed`).

    Returns
    -------
    (u_o, q_o, y, code, iterations)
        ``code`` is :data:`OPTIMAL`, :data:`INFEASIBLE` (NaN point) or :data:`NO_SLATER` (the
        feasible set is a single point on the ellipse; ``y = inf``).
    """
    nan = math.nan
    if infeasible(d):
        return nan, nan, nan, INFEASIBLE, 0
    c0 = clip(0.0, d[LO_U], d[HI_U])
    c1 = clip(0.0, d[LO_U + 1], d[HI_U + 1])
    r0 = clip(_free_value(d, 0, 0.0), d[LO_U], d[HI_U])
    r1 = clip(_free_value(d, 1, 0.0), d[LO_U + 1], d[HI_U + 1])
    # both signs exact: a point exactly on the ellipse is on it, whatever g's rounding says
    if energy_sign(d, r0, r1) <= 0:
        return r0, r1, 0.0, OPTIMAL, 0
    if energy_sign(d, c0, c1) == 0:
        return c0, c1, math.inf, NO_SLATER, 0

    # Breakpoints y > 0 where a channel's free value a/(L + y m) reaches a finite bound.
    bp = np.empty(5)
    n = 0
    for i in range(2):
        a, L, m = d[A_U + i], d[L_U + i], d[M_U + i]
        for b in (d[LO_U + i], d[HI_U + i]):
            if b != 0.0 and math.isfinite(b):
                q = a / b
                if q > L:
                    y_b = (q - L) / m
                    if math.isfinite(y_b):
                        bp[n] = y_b
                        n += 1
    bp[n] = 0.0
    n += 1
    pts = np.sort(bp[:n])
    # The piece holding the root: the last breakpoint where phi is still positive, and the next.
    left = 0.0
    right = math.inf
    for k in range(n):
        if _phi(d, pts[k]) > 0.0:
            left = pts[k]
        else:
            right = pts[k]
            break
    # Which channels are free inside (left, right), and the energy left for them.
    mid = 2.0 * left + 1.0 if right == math.inf else left + 0.5 * (right - left)
    rest = d[E_MAX]
    free = np.zeros(2, dtype=np.bool_)
    for i in range(2):
        f = _free_value(d, i, mid)
        lo, hi = d[LO_U + i], d[HI_U + i]
        if lo < f < hi:
            free[i] = True
        else:
            v = clip(f, lo, hi)
            rest -= 0.5 * d[M_U + i] * v * v
    it = 0
    if rest <= 0.0:  # only through rounding at a breakpoint: the root is the piece's left end
        y = left
    elif free[0] and free[1]:
        # F(y) = S^(-1/2) rises towards target = rest^(-1/2); bracket [lo_b, hi_b] always finite
        target = 1.0 / math.sqrt(rest)
        up = 0.0
        for i in range(2):
            a, m = d[A_U + i], d[M_U + i]
            up += 0.5 * (a / m) * a
        lo_b = left
        hi_b = min(right, math.sqrt(up / rest) * (1.0 + 1e-12))
        y = lo_b
        while it < _NEWTON_MAX:
            it += 1
            s0 = d[L_U] + y * d[M_U]
            s1 = d[L_U + 1] + y * d[M_U + 1]
            f0 = d[A_U] / s0  # through the free values: a^2 alone underflows for tiny weights
            f1 = d[A_U + 1] / s1
            S = 0.5 * (d[M_U] * f0 * f0 + d[M_U + 1] * f1 * f1)
            F = 1.0 / math.sqrt(S)
            err = F - target
            if err < 0.0:
                lo_b = y
            else:
                hi_b = y
            # stop on the value, not the step: where F is steep a tiny step is still far away
            if abs(err) <= _NEWTON_RTOL * target or hi_b - lo_b <= 4e-16 * hi_b:
                break
            dF = (
                0.5
                * (d[M_U] * d[M_U] * f0 * f0 / s0 + d[M_U + 1] * d[M_U + 1] * f1 * f1 / s1)
                * F
                * F
                * F
            )
            y_new = y - err / dF
            if not (lo_b < y_new < hi_b):
                if lo_b > 0.0 and hi_b > 4.0 * lo_b:
                    y_new = math.sqrt(lo_b) * math.sqrt(hi_b)  # geometric: decades at a time
                else:
                    y_new = lo_b + 0.5 * (hi_b - lo_b)
            y = y_new
    elif free[0] or free[1]:
        i = 0 if free[0] else 1
        a, L, m = d[A_U + i], d[L_U + i], d[M_U + i]
        y = (abs(a) * math.sqrt(m / (2.0 * rest)) - L) / m
    else:  # phi is flat on the piece: the root is its left end (reached only through rounding)
        y = left
    y = min(max(y, left), right)
    return (
        clip(_free_value(d, 0, y), d[LO_U], d[HI_U]),
        clip(_free_value(d, 1, y), d[LO_U + 1], d[HI_U + 1]),
        y,
        OPTIMAL,
        it,
    )


@numba.njit(cache=True, error_model="numpy")
def solve_packed(d: np.ndarray) -> tuple[float, float, float, int, int]:
    """The compiled fast path (same as :func:`exact_kernel`): for the governor and the loop."""
    return exact_kernel(d)


class ExactSolver:
    """The semi-analytic oracle (see the module docstring). It has no settings.

    Examples
    --------
    >>> from solvers import Problem
    >>> p = Problem(1, 0, 1, 0, u_c=3, u=0, q_c=4, q=0, lo_u=-10, hi_u=10, lo_q=-10, hi_q=10,
    ...             m_u=2, m_q=2, e_max=1)
    >>> s = ExactSolver().solve(p)
    >>> s.status.value, round(s.u_o, 12), round(s.q_o, 12), round(s.y, 12)
    ('optimal', 0.6, 0.8, 2.0)
    """

    name = "exact"

    def solve(self, problem: Problem, warm_start=None) -> Solution:  # noqa: ARG002
        """Solve ``problem``; ``warm_start`` is accepted for a uniform signature and ignored."""
        t0 = time.perf_counter()
        u_o, q_o, y, code, it = exact_kernel(problem.packed)
        t1 = time.perf_counter()
        if code == INFEASIBLE:
            return Solution(
                self.name,
                Status.INFEASIBLE,
                np.array([math.nan, math.nan]),
                math.nan,
                iterations=it,
                solve_time_s=t1 - t0,
                message="exact infeasibility certificate",
            )
        msg = (
            "no Slater point: the feasible set is a single point on the ellipse"
            if (code == NO_SLATER)
            else ""
        )
        return Solution(
            self.name,
            Status.OPTIMAL,
            np.array([u_o, q_o]),
            y,
            iterations=it,
            solve_time_s=t1 - t0,
            message=msg,
        )
