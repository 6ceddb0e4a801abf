"""The reference governor: the box (20)-(21) and problem (22) from measurements and estimates.

It sees only the measured u, q, the ESO's sigma_hat, the commands, the nominal masses and the
bounds, and solves (22) with any solver of :mod:`solvers`. With the PNN and ``warm=True`` the
network's state (rho, y) carries over from step to step and runs for the fast time ``dt/eps``
one control period gives it (or to its tolerance), as the paper's running network does.

Infeasibility policy (logged in ``status``), actuator bounds first:

1. a channel whose velocity box (20) and actuator box (from (4) and (17)) do not meet keeps the
   actuator box only (``relaxed_velocity``);
2. if the box then misses the energy ellipse, rho is the box point nearest the origin, the
   admissible reference of least energy (``relaxed_energy``): the vehicle slows down as fast as
   its actuators allow and the problem becomes feasible again (dropping the energy constraint
   instead kept rho at the command and the problem infeasible for 27 s of tight-energy);
3. if the actuator box itself is empty (bounds as printed at u < 0), rho holds the current
   speeds (``unsolvable``): the law then only cancels sigma_hat.
"""

from __future__ import annotations

import math
import time

import numpy as np

from solvers import Problem, Status, make_solver
from solvers.exact import ExactSolver, exact_kernel, infeasible_kernel
from solvers.pnn import PNNSolver, euler_kernel
from solvers.problem import objective_constant, reduced_objective
from study.scenario import Bounds, Gains, GovernorSettings

__all__ = ["Governor", "speed_bounds"]


def speed_bounds(b: Bounds, u: float) -> tuple[float, float, float, float]:
    """(q_lower, q_upper, tau_q_min, tau_q_max) at surge speed u (Sec. IV).

    As printed, ``q_upper = q_gain (u^2 + u)`` and ``tau_q_max = tau_q_gain (u^2 + u)``: both
    vanish at rest and change sign for u < 0. Unless ``as_printed``, s = max(|u|, speed_floor)
    replaces u, which keeps the pitch authority positive and grows with speed as printed.
    """
    s = u if b.as_printed else max(abs(u), b.speed_floor)
    r = s * s + s
    return -b.q_gain * r, b.q_gain * r, -b.tau_q_gain * r, b.tau_q_gain * r


class Governor:
    """Builds and solves (22) once per control period."""

    def __init__(self, settings: GovernorSettings, gains: Gains, bounds: Bounds,
                 m_u: float, m_q: float, dt: float, solver: str | None = None) -> None:  # fmt: skip
        self.s, self.g, self.b, self.m_u, self.m_q = settings, gains, bounds, m_u, m_q
        name = solver or settings.solver
        self.solver = make_solver(name)
        self.is_pnn = isinstance(self.solver, PNNSolver)
        self.fast = self.is_pnn or isinstance(self.solver, ExactSolver)
        self.budget = (max(1, round(dt / settings.epsilon / self.solver.step))
                       if self.is_pnn else 0)  # fmt: skip
        self.state: tuple | None = None
        # Optional capture of every instance posed, for the harness: (step, Problem, u_o, q_o,
        # solver status value, iterations, solve time s).
        self.capture: list | None = None
        self.last_time_s = math.nan

    def __call__(self, u, q, sig_u, sig_q, u_c, q_c, tau_q_min, tau_q_max, q_lo, q_hi):
        """(u_o, q_o, status, gap_to_exact, iterations) for this period."""
        g, b = self.g, self.b
        a_lo_u = u + sig_u / g.k_u + b.tau_u_min / (self.m_u * g.k_u)  # (21)
        a_hi_u = u + sig_u / g.k_u + b.tau_u_max / (self.m_u * g.k_u)
        a_lo_q = q + sig_q / g.k_q + tau_q_min / (self.m_q * g.k_q)
        a_hi_q = q + sig_q / g.k_q + tau_q_max / (self.m_q * g.k_q)
        if a_lo_u > a_hi_u or a_lo_q > a_hi_q:
            return u, q, "unsolvable", math.nan, 0
        status = "optimal"
        lo_u, hi_u = max(b.u_lower, a_lo_u), min(b.u_upper, a_hi_u)
        lo_q, hi_q = max(q_lo, a_lo_q), min(q_hi, a_hi_q)
        if lo_u > hi_u:
            lo_u, hi_u, status = a_lo_u, a_hi_u, "relaxed_velocity"
        if lo_q > hi_q:
            lo_q, hi_q, status = a_lo_q, a_hi_q, "relaxed_velocity"
        s = self.s
        # packed data of (22) in the layout of Problem.packed: L, a, lo, hi, m, e_max
        d = np.array((s.lam1_u + s.lam2_u, s.lam1_q + s.lam2_q,
                      s.lam1_u * u_c + s.lam2_u * u, s.lam1_q * q_c + s.lam2_q * q,
                      lo_u, lo_q, hi_u, hi_q, self.m_u, self.m_q, s.e_max))  # (22) fmt: skip
        if not math.isfinite(d[2] + d[3] + d[4] + d[5] + d[6] + d[7]):
            return u, q, "unsolvable", math.nan, 0  # a diverging loop: nothing to optimise
        if infeasible_kernel(d):
            self.state = None
            rho_u, rho_q = min(max(0.0, lo_u), hi_u), min(max(0.0, lo_q), hi_q)
            return rho_u, rho_q, "relaxed_energy", math.nan, 0
        p = None
        if self.capture is not None or not self.fast:
            p = Problem(s.lam1_u, s.lam2_u, s.lam1_q, s.lam2_q, u_c, u, q_c, q,
                        lo_u, hi_u, lo_q, hi_q, self.m_u, self.m_q, s.e_max)  # fmt: skip
        if self.is_pnn:
            # the fast path: the compiled network on the packed data, no Problem/Solution
            if s.warm and self.state is not None:
                r0, r1, y0 = self.state
            else:
                r0, r1, y0 = min(max(0.0, lo_u), hi_u), min(max(0.0, lo_q), hi_q), 0.0
            pnn = self.solver
            t0 = time.perf_counter()
            u_o, q_o, y, its, res = euler_kernel(d, r0, r1, max(y0, 0.0), pnn.step,
                                                 self.budget, pnn.tol, pnn.scaling)  # fmt: skip
            self.last_time_s = time.perf_counter() - t0
            converged = res <= pnn.tol
            sol_status = Status.OPTIMAL if converged else Status.MAX_ITERATIONS
            if math.isfinite(u_o + q_o + y):
                self.state = (u_o, q_o, y)
                # the running network's output is its state, converged or not: project it on
                # the box so the inputs stay admissible (the projection is the network's own)
                rho = (min(max(u_o, lo_u), hi_u), min(max(q_o, lo_q), hi_q))
            else:
                self.state, rho, sol_status = None, None, Status.ERROR
        elif self.fast:  # exact
            t0 = time.perf_counter()
            eu, eq, _, _, its = exact_kernel(d)
            self.last_time_s = time.perf_counter() - t0
            rho, sol_status = (eu, eq), Status.OPTIMAL
        else:
            sol = self.solver.solve(p)
            self.last_time_s = sol.build_time_s + sol.solve_time_s
            rho = (sol.rho[0], sol.rho[1]) if sol.status is Status.OPTIMAL else None
            sol_status, its = sol.status, sol.iterations
        if self.capture is not None:
            self.capture.append((p, rho, sol_status.value, its, self.last_time_s))
        eu, eq, _, _, _ = exact_kernel(d)  # the oracle on the same instance, for the log
        if rho is None:
            return eu, eq, f"fallback_exact({sol_status.value})", 0.0, its
        # the constant of J cancels in the difference and enters only the relative scale
        const = objective_constant(s.lam1_u, s.lam2_u, s.lam1_q, s.lam2_q, u_c, u, q_c, q)
        j_star = reduced_objective(d, eu, eq)
        gap = abs(reduced_objective(d, rho[0], rho[1]) - j_star) / max(1.0, abs(j_star + const))
        if sol_status is Status.MAX_ITERATIONS and status == "optimal":
            status = "budget"
        return rho[0], rho[1], status, gap, its
