"""What every back-end shares: the solver protocol and the way a result becomes a Solution."""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np

from solvers.problem import Problem, Solution, Status

__all__ = ["VIOLATION_TOL", "Solver", "failed", "finish", "finite_box", "infeasible"]

# An answer violating a constraint by more than this is never called optimal (absolute units of
# the problem: m/s for the box, J for the energy). Conic solvers at their default tolerances
# stay well below it; above it the answer is "inaccurate".
VIOLATION_TOL = 1e-7


@runtime_checkable
class Solver(Protocol):
    """One signature for every back-end."""

    name: str

    def solve(self, problem: Problem, warm_start: tuple | None = None) -> Solution:
        """Solve ``problem``; ``warm_start = (rho0, y0)`` where the method can use it."""
        ...


def finish(
    name: str, problem: Problem, rho, y: float, status: Status, *, iterations: int = 0,
    build_time_s: float = 0.0, solve_time_s: float = 0.0, message: str = "",
    extras: dict | None = None,
) -> Solution:  # fmt: skip
    """A Solution with the objective and violation computed the same way for every solver.

    An ``optimal`` status is demoted to ``infeasible`` when the exact certificate says the
    problem has no feasible point (a solver may accept a point within its tolerance of a
    problem infeasible by less), and to ``inaccurate`` when the answer is non-finite or violates
    a constraint by more than :data:`VIOLATION_TOL`. ``extras["raw_status"]`` keeps what the
    solver itself said.
    """
    from solvers.exact import infeasible_kernel

    extras = {**(extras or {}), "raw_status": status.value}
    if status is Status.OPTIMAL and infeasible_kernel(problem.packed):
        return Solution(name, Status.INFEASIBLE, np.array([math.nan, math.nan]), math.nan,
                        iterations=int(iterations), build_time_s=build_time_s,
                        solve_time_s=solve_time_s, extras=extras,
                        message=f"solver said optimal; {problem.infeasibility()}")  # fmt: skip
    rho = np.asarray(rho, dtype=float).reshape(2)
    if np.all(np.isfinite(rho)):
        viol = problem.max_violation(rho)
        obj = problem.objective(rho)
    else:
        viol, obj = math.inf, math.nan
    if status is Status.OPTIMAL and not viol <= VIOLATION_TOL:
        status = Status.INACCURATE
        message = (message + "; " if message else "") + f"violation {viol:.3g} > {VIOLATION_TOL}"
    return Solution(name, status, rho, float(y), iterations=int(iterations),
                    build_time_s=build_time_s, solve_time_s=solve_time_s, objective=obj,
                    max_violation=viol, message=message, extras=extras)  # fmt: skip


def infeasible(name: str, reason: str, *, solve_time_s: float = 0.0, iterations: int = 0,
               build_time_s: float = 0.0) -> Solution:  # fmt: skip
    """An ``infeasible`` Solution (no point, no multiplier)."""
    return Solution(name, Status.INFEASIBLE, np.array([math.nan, math.nan]), math.nan,
                    iterations=iterations, build_time_s=build_time_s, solve_time_s=solve_time_s,
                    message=reason)  # fmt: skip


def failed(name: str, status: Status, message: str, *, build_time_s: float = 0.0,
           solve_time_s: float = 0.0, iterations: int = 0) -> Solution:  # fmt: skip
    """A Solution without an answer (``error``, or a solver-side failure)."""
    return Solution(name, status, np.array([math.nan, math.nan]), math.nan,
                    iterations=iterations, build_time_s=build_time_s, solve_time_s=solve_time_s,
                    message=message)  # fmt: skip


def finite_box(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """The box with each infinite bound replaced by one the energy ellipse already implies.

    ``|rho_i| <= sqrt(2 max(e_max, 0) / m_i)`` on the ellipse, so a bound one unit beyond that
    leaves the feasible set unchanged while giving conic solvers finite data.
    """
    reach = np.sqrt(2.0 * max(problem.e_max, 0.0) / problem.mass) + 1.0
    return (np.where(np.isfinite(problem.lo), problem.lo, -reach),
            np.where(np.isfinite(problem.hi), problem.hi, reach))  # fmt: skip
