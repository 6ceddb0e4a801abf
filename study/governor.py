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

from solvers import Problem, Status, make_solver
from solvers.exact import exact_kernel, infeasible_kernel
from solvers.pnn import PNNSolver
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
        p = Problem(s.lam1_u, s.lam2_u, s.lam1_q, s.lam2_q, u_c, u, q_c, q,
                    lo_u, hi_u, lo_q, hi_q, self.m_u, self.m_q, s.e_max)  # (22) fmt: skip
        if infeasible_kernel(p.packed):
            self.state = None
            rho_u, rho_q = min(max(0.0, lo_u), hi_u), min(max(0.0, lo_q), hi_q)
            return rho_u, rho_q, "relaxed_energy", math.nan, 0
        if self.is_pnn:
            sol = self.solver.solve(p, warm_start=self.state if s.warm else None,
                                    max_iter=self.budget)  # fmt: skip
            self.last_time_s = sol.build_time_s + sol.solve_time_s
            if sol.status in (Status.OPTIMAL, Status.MAX_ITERATIONS):
                self.state = (sol.rho, sol.y)
                # the running network's output is its state, converged or not: project it on
                # the box so the inputs stay admissible (the projection is the network's own)
                rho = (min(max(sol.rho[0], lo_u), hi_u), min(max(sol.rho[1], lo_q), hi_q))
            else:
                rho = None
        else:
            sol = self.solver.solve(p)
            self.last_time_s = sol.build_time_s + sol.solve_time_s
            rho = (sol.rho[0], sol.rho[1]) if sol.status is Status.OPTIMAL else None
        if self.capture is not None:
            self.capture.append((p, rho, sol.status.value, sol.iterations, self.last_time_s))
        eu, eq, _, _, _ = exact_kernel(p.packed)  # the oracle on the same instance, for the log
        if rho is None:
            return eu, eq, f"fallback_exact({sol.status.value})", 0.0, sol.iterations
        j_star = p.objective((eu, eq))
        gap = abs(p.objective(rho) - j_star) / max(1.0, abs(j_star))
        if sol.status is Status.MAX_ITERATIONS and status == "optimal":
            status = "budget"
        return rho[0], rho[1], status, gap, sol.iterations
