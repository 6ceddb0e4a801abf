"""The semi-analytic oracle for problem (22).

For a fixed energy multiplier y >= 0 the Lagrangian is separable and its minimiser over the box is
a clip per channel, ``r_i(y) = clip(a_i / (L_i + y m_i), lo_i, hi_i)``. Along that curve
``phi(y) = g(r(y))`` is continuous and nonincreasing (each ``r_i(y)`` moves monotonically towards
the box point nearest 0). So:

1. infeasible iff the box is empty or ``g(clip(0)) > 0`` (g is smallest there);
2. if ``phi(0) <= 0`` the answer is ``r(0)`` with ``y = 0``;
3. otherwise ``phi`` has a root. The breakpoints where a channel enters or leaves its bounds split
   ``[0, inf)`` into at most five pieces; on the piece holding the root the clamped channels are
   constant and each free channel contributes ``m a^2 / (2 (L + y m)^2)``. One free channel gives
   the root in closed form; two give it by a safeguarded Newton method on ``S(y)^(-1/2)`` (S the
   free channels' energy), which is linear for one channel and nearly linear for two.

The result satisfies the KKT conditions to rounding error, which is why it is the oracle.
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np

from solvers.problem import Problem, Solution, Status

__all__ = ["ExactSolver", "exact_kernel", "infeasible_kernel"]

# Newton on the two-free-channel piece: stop when F is this close to its target (a few ulps).
_NEWTON_RTOL = 8e-16
_NEWTON_MAX = 200


@numba.njit(cache=True, error_model="numpy")
def _clip(v: float, lo: float, hi: float) -> float:
    return min(max(v, lo), hi)


@numba.njit(cache=True, error_model="numpy")
def _phi(y, L0, L1, a0, a1, lo0, lo1, hi0, hi1, m0, m1, e):
    r0 = _clip(a0 / (L0 + y * m0), lo0, hi0)
    r1 = _clip(a1 / (L1 + y * m1), lo1, hi1)
    return 0.5 * (m0 * r0 * r0 + m1 * r1 * r1) - e


@numba.njit(cache=True, error_model="numpy")
def infeasible_kernel(d: np.ndarray) -> bool:
    """The exact infeasibility certificate on packed data: empty box, or g(clip(0)) > 0."""
    if d[4] > d[6] or d[5] > d[7] or d[10] < 0.0:
        return True
    c0 = _clip(0.0, d[4], d[6])
    c1 = _clip(0.0, d[5], d[7])
    return 0.5 * (d[8] * c0 * c0 + d[9] * c1 * c1) - d[10] > 0.0


@numba.njit(cache=True, error_model="numpy")
def exact_kernel(d: np.ndarray) -> tuple[float, float, float, int, int]:
    """Solve (22) from the packed data ``d = [L(2), a(2), lo(2), hi(2), m(2), e_max]``.

    Returns
    -------
    (u_o, q_o, y, code, iterations)
        ``code`` is 0 for optimal, 1 for infeasible, 2 for optimal without a finite multiplier
        (the feasible set touches the ellipse at a single point: no Slater point).
    """
    L0, L1, a0, a1 = d[0], d[1], d[2], d[3]
    lo0, lo1, hi0, hi1 = d[4], d[5], d[6], d[7]
    m0, m1, e = d[8], d[9], d[10]
    nan = math.nan
    if lo0 > hi0 or lo1 > hi1 or e < 0.0:
        return nan, nan, nan, 1, 0
    c0 = _clip(0.0, lo0, hi0)
    c1 = _clip(0.0, lo1, hi1)
    g_min = 0.5 * (m0 * c0 * c0 + m1 * c1 * c1) - e
    if g_min > 0.0:
        return nan, nan, nan, 1, 0
    r0 = _clip(a0 / L0, lo0, hi0)
    r1 = _clip(a1 / L1, lo1, hi1)
    if 0.5 * (m0 * r0 * r0 + m1 * r1 * r1) - e <= 0.0:
        return r0, r1, 0.0, 0, 0
    if g_min == 0.0:
        return c0, c1, math.inf, 2, 0

    # Breakpoints y > 0 where a channel's free value a/(L + y m) reaches a finite bound.
    bp = np.empty(6)
    n = 0
    for a, L, m, lo, hi in ((a0, L0, m0, lo0, hi0), (a1, L1, m1, lo1, hi1)):
        for b in (lo, hi):
            if b != 0.0 and math.isfinite(b) and a / b > L:
                bp[n] = (a / b - L) / m
                n += 1
    bp[n] = 0.0
    n += 1
    pts = np.sort(bp[:n])
    # Left end of the piece holding the root: the last breakpoint where phi is still positive.
    left = 0.0
    right = math.inf
    for k in range(n):
        if _phi(pts[k], L0, L1, a0, a1, lo0, lo1, hi0, hi1, m0, m1, e) > 0.0:
            left = pts[k]
        else:
            right = pts[k]
            break
    # Which channels are free on (left, right), and the energy left for them.
    mid = left + 1.0 if math.isinf(right) else 0.5 * (left + right)
    rest = e
    free0 = False
    free1 = False
    f = a0 / (L0 + mid * m0)
    if lo0 < f < hi0:
        free0 = True
    else:
        v = _clip(f, lo0, hi0)
        rest -= 0.5 * m0 * v * v
    f = a1 / (L1 + mid * m1)
    if lo1 < f < hi1:
        free1 = True
    else:
        v = _clip(f, lo1, hi1)
        rest -= 0.5 * m1 * v * v
    it = 0
    if free0 and free1:
        # F(y) = S(y)^(-1/2) with S the free channels' energy is linear in y for one channel
        # and close to linear for two, so Newton on F = rest^(-1/2) converges in a few steps
        # where Newton on S itself crawls (S ~ 1/y^2 when a curvature is tiny). Safeguarded by
        # the bracket [lo_b, hi_b] (F < target left of the root).
        target = 1.0 / math.sqrt(rest)
        lo_b = left
        hi_b = right
        y = left
        while it < _NEWTON_MAX:
            it += 1
            s0 = L0 + y * m0
            s1 = L1 + y * m1
            # through the free values f = a/s: a^2 alone underflows for tiny weights
            f0 = a0 / s0
            f1 = a1 / s1
            S = 0.5 * (m0 * f0 * f0 + m1 * f1 * f1)
            F = 1.0 / math.sqrt(S)
            if F < target:
                lo_b = y
            else:
                hi_b = y
            dF = 0.5 * (m0 * m0 * f0 * f0 / s0 + m1 * m1 * f1 * f1 / s1) * F * F * F
            y_new = y - (F - target) / dF
            if not (lo_b < y_new < hi_b):  # outside the bracket: bisect (or grow it)
                y_new = 0.5 * (lo_b + hi_b) if math.isfinite(hi_b) else 2.0 * y_new + 1.0
            # stop on the value, not the step: where F is steep a tiny step is still far away
            if abs(F - target) <= _NEWTON_RTOL * target or hi_b - lo_b <= (
                _NEWTON_RTOL * (1.0 + abs(y))
            ):
                break
            y = y_new
    elif free0:
        y = (abs(a0) * math.sqrt(m0 / (2.0 * rest)) - L0) / m0
    elif free1:
        y = (abs(a1) * math.sqrt(m1 / (2.0 * rest)) - L1) / m1
    else:  # phi is flat on the piece: the root is its left end (reached only through rounding)
        y = left
    y = max(y, left)
    if y > right:
        y = right
    return _clip(a0 / (L0 + y * m0), lo0, hi0), _clip(a1 / (L1 + y * m1), lo1, hi1), y, 0, it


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
        if code == 1:
            return Solution(
                self.name, Status.INFEASIBLE, np.array([math.nan, math.nan]), math.nan,
                iterations=it, solve_time_s=t1 - t0, message=problem.infeasibility() or "",
            )  # fmt: skip
        rho = np.array([u_o, q_o])
        msg = "no Slater point: the feasible set meets the ellipse only on its boundary" * (
            code == 2
        )
        return Solution(
            self.name, Status.OPTIMAL, rho, y, iterations=it, solve_time_s=t1 - t0,
            objective=problem.objective(rho), max_violation=problem.max_violation(rho),
            message=msg,
        )  # fmt: skip
