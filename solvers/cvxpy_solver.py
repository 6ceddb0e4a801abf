"""Problem (22) as one cvxpy model with Parameters (DPP), solved by any installed conic solver.

The model is built once::

    minimise  1/2 sum(L * x^2) - a' x
    s.t.      lo <= x <= hi,   1/2 sum(m * x^2) <= e_max

with ``L, m`` nonnegative Parameters, so the problem is DPP and cvxpy caches its canonicalisation:
each call only sets parameter values and re-solves. The energy constraint's dual value is the
multiplier y directly. Infinite bounds are replaced by bounds the ellipse already implies
(:func:`solvers.base.finite_box`), since parameters must be finite. The parameters hold the
nondimensional problem of :mod:`solvers.scaling`; the answer is mapped back.

What is reused is the structure only: every solve passes ``warm_start=False`` (cvxpy's default
is True, which hands the back-end the previous solution, or for Clarabel the previous solver
object), so the same instance gets the same answer whatever was solved before it.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from solvers.base import failed, finite_box, infeasible, result
from solvers.errors import UnknownSolver
from solvers.packed import A_U, E_MAX, L_U, M_U
from solvers.problem import Problem, Solution, Status
from solvers.scaling import Scales

__all__ = ["CvxpySolver"]


class CvxpySolver:
    """Problem (22) through a cvxpy model built once with Parameters.

    Parameters
    ----------
    backend : str
        A cvxpy solver name (``"CLARABEL"``, ``"ECOS"``, ``"SCS"``).
    **options
        Passed to ``Problem.solve`` (solver options such as ``eps_abs`` for SCS).

    Raises
    ------
    UnknownSolver
        If cvxpy cannot call ``backend`` here.
    """

    def __init__(self, backend: str = "CLARABEL", **options) -> None:
        import cvxpy as cp

        backend = backend.upper()
        if backend not in cp.installed_solvers():
            raise UnknownSolver(f"cvxpy has no installed solver {backend!r}")
        self._cp = cp
        self.backend = backend
        self.name = f"cvxpy-{backend.lower()}"
        self.options = {"warm_start": False, **options}
        self._x = cp.Variable(2)
        self._L = cp.Parameter(2, nonneg=True)
        self._a = cp.Parameter(2)
        self._lo = cp.Parameter(2)
        self._hi = cp.Parameter(2)
        self._m = cp.Parameter(2, nonneg=True)
        self._e = cp.Parameter()
        x = self._x
        objective = 0.5 * cp.sum(cp.multiply(self._L, cp.square(x))) - self._a @ x
        self._constraints = [
            x >= self._lo,
            x <= self._hi,
            0.5 * cp.sum(cp.multiply(self._m, cp.square(x))) <= self._e,
        ]
        self._problem = cp.Problem(cp.Minimize(objective), self._constraints)
        assert self._problem.is_dpp()

    def solve(self, problem: Problem, warm_start=None) -> Solution:  # noqa: ARG002
        """Solve ``problem``; ``warm_start`` is ignored (the conic solvers here have none)."""
        cp = self._cp
        t0 = time.perf_counter()
        sc = Scales(problem.packed)
        d = sc.packed
        lo, hi = finite_box(d)
        self._L.value = d[L_U : L_U + 2].copy()
        self._a.value = d[A_U : A_U + 2].copy()
        self._lo.value, self._hi.value = lo, hi
        self._m.value = d[M_U : M_U + 2].copy()
        self._e.value = float(d[E_MAX])
        t1 = time.perf_counter()
        try:
            with warnings.catch_warnings():  # "may be inaccurate" is reported by the status
                warnings.simplefilter("ignore")
                self._problem.solve(solver=self.backend, **self.options)
        except Exception as exc:  # cvxpy.error.SolverError and anything a back-end raises
            return failed(
                self.name,
                Status.ERROR,
                f"{self.name}: {exc}",
                build_time_s=t1 - t0,
                solve_time_s=time.perf_counter() - t1,
            )
        t2 = time.perf_counter()
        st = self._problem.status
        stats = self._problem.solver_stats
        its = int(stats.num_iters or 0) if stats is not None else 0
        if st in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            return infeasible(
                self.name,
                f"{self.name}: {st}",
                iterations=its,
                build_time_s=t1 - t0,
                solve_time_s=t2 - t1,
            )
        status = {
            cp.OPTIMAL: Status.OPTIMAL,
            cp.OPTIMAL_INACCURATE: Status.INACCURATE,
            cp.USER_LIMIT: Status.MAX_ITERATIONS,
        }.get(st, Status.ERROR)
        if self._x.value is None:
            return failed(
                self.name,
                Status.ERROR if status is Status.OPTIMAL else status,
                f"{self.name}: {st}",
                build_time_s=t1 - t0,
                solve_time_s=t2 - t1,
                iterations=its,
            )
        y = self._constraints[2].dual_value
        rho, y = sc.to_problem_units(self._x.value, float(y) if y is not None else np.nan)
        return result(
            self.name,
            rho,
            y,
            status,
            iterations=its,
            build_time_s=t1 - t0,
            solve_time_s=t2 - t1,
            message="" if status is Status.OPTIMAL else f"{self.name}: {st}",
        )
