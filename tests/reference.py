"""An independent reference for problem (22), written without the solvers' code.

Feasibility in rational arithmetic; the energy multiplier by bisection in long double on the
monotone curve ``phi(y) = g(r(y))``; the answer ``r(y)`` and its objective in long double; the
Lagrangian dual bound at that multiplier. Scalar and slow on purpose: it is the yardstick of the
oracle's tests, not a solver.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from solvers import Problem

LD = np.longdouble


@dataclass(frozen=True)
class Ref:
    feasible: bool
    borderline: bool  # within 1e-14 relative of the feasibility boundary
    rho: tuple[float, float]
    y: float
    objective: float  # J at rho, long double rounded to float
    dual: float  # the Lagrangian dual at y (plus J's constant): a lower bound on J*
    scale: float  # magnitude of J's terms: the unit of the objective's rounding


def feasibility(p: Problem) -> tuple[bool, bool]:
    """(feasible, borderline), exactly."""
    if p.lo_u > p.hi_u or p.lo_q > p.hi_q or p.e_max < 0:
        return False, False
    cu, cq = min(max(0.0, p.lo_u), p.hi_u), min(max(0.0, p.lo_q), p.hi_q)
    energy = (Fraction(p.m_u) * Fraction(cu) ** 2 + Fraction(p.m_q) * Fraction(cq) ** 2) / 2
    g = energy - Fraction(p.e_max)
    border = g != 0 and abs(g) <= Fraction(1, 10**14) * (energy + Fraction(p.e_max))
    return g <= 0, bool(border)


def _r(p: Problem, y):
    out = []
    for lam1, lam2, c, v, m, lo, hi in (
        (p.lam1_u, p.lam2_u, p.u_c, p.u, p.m_u, p.lo_u, p.hi_u),
        (p.lam1_q, p.lam2_q, p.q_c, p.q, p.m_q, p.lo_q, p.hi_q),
    ):
        a = LD(lam1) * LD(c) + LD(lam2) * LD(v)
        f = a / (LD(lam1) + LD(lam2) + y * LD(m))
        out.append(min(max(f, LD(lo)), LD(hi)))
    return out


def _phi(p: Problem, y) -> LD:
    ru, rq = _r(p, y)
    return (LD(p.m_u) * ru * ru + LD(p.m_q) * rq * rq) / 2 - LD(p.e_max)


def _objective(p: Problem, ru, rq) -> LD:
    return (
        LD(p.lam1_u) * (ru - LD(p.u_c)) ** 2
        + LD(p.lam2_u) * (ru - LD(p.u)) ** 2
        + LD(p.lam1_q) * (rq - LD(p.q_c)) ** 2
        + LD(p.lam2_q) * (rq - LD(p.q)) ** 2
    ) / 2


def objective_scale(p: Problem, rho) -> float:
    """Magnitude of the terms of J at rho (``lam (|c| + |rho|)^2`` summed, halved)."""
    ru, rq = abs(float(rho[0])), abs(float(rho[1]))
    return 0.5 * (
        p.lam1_u * (abs(p.u_c) + ru) ** 2
        + p.lam2_u * (abs(p.u) + ru) ** 2
        + p.lam1_q * (abs(p.q_c) + rq) ** 2
        + p.lam2_q * (abs(p.q) + rq) ** 2
    )


def reference(p: Problem) -> Ref:
    feasible, border = feasibility(p)
    nan = math.nan
    if not feasible:
        return Ref(False, border, (nan, nan), nan, nan, nan, nan)
    if _phi(p, LD(0)) <= 0:
        y = LD(0)
    else:
        cu, cq = min(max(0.0, p.lo_u), p.hi_u), min(max(0.0, p.lo_q), p.hi_q)
        if (Fraction(p.m_u) * Fraction(cu) ** 2 + Fraction(p.m_q) * Fraction(cq) ** 2) / 2 == (
            Fraction(p.e_max)
        ):
            y = LD(math.inf)
        else:
            lo, hi = LD(-745.0), LD(745.0)  # log y
            for _ in range(200):
                mid = (lo + hi) / 2
                if _phi(p, np.exp(mid)) > 0:
                    lo = mid
                else:
                    hi = mid
            y = np.exp(hi)  # the feasible side of the root
    if np.isinf(y):
        ru, rq = LD(min(max(0.0, p.lo_u), p.hi_u)), LD(min(max(0.0, p.lo_q), p.hi_q))
    else:
        ru, rq = _r(p, y)
    j = _objective(p, ru, rq)
    if np.isinf(y):
        dual = j  # the feasible set is the single point clip(0)
    else:
        dual = j + y * ((LD(p.m_u) * ru * ru + LD(p.m_q) * rq * rq) / 2 - LD(p.e_max))
    rho = (float(ru), float(rq))
    return Ref(True, border, rho, float(y), float(j), float(dual), objective_scale(p, rho))
