"""Clarabel's own Python API on the second-order-cone form of problem (22).

Variables ``x = rho``. Objective ``1/2 x' diag(L) x - a' x``. Constraints, as Clarabel's
``b - A x in K``:

* the box (21): ``hi - x >= 0`` and ``x - lo >= 0`` (nonnegative cone, 4 rows);
* the energy ellipse as a rotated cone, ``2 (k e_max) (1 / (2k)) >= ||W x||^2`` with
  ``W = diag(sqrt(m / 2))``, written as the standard cone ``(s_0, W x, s_3)`` in SOC(4) with
  ``s_0 = (k e_max + 1/(2k)) / sqrt 2`` and ``s_3 = (k e_max - 1/(2k)) / sqrt 2``. The scale
  ``k = 1 / sqrt(2 e_max)`` (1 when ``e_max <= 0``) balances the two rotated coordinates, so for
  ``e_max > 0`` the cone is the plain ``sqrt(e_max) >= ||W x||``.

This form keeps ``e_max`` in ``b`` only, so a negative ``e_max`` is an infeasible cone program
that Clarabel detects itself, and the structure (sparsity of P and A) is the same for every
instance: one solver object serves every call through ``DefaultSolver.update``. Infinite box
bounds are replaced by bounds the ellipse already implies (:func:`solvers.base.finite_box`).
The energy multiplier is recovered from the cone dual: ``y = z_0 / (2 s_0)``.

Clarabel is handed the nondimensional problem of :mod:`solvers.scaling` and its answer is
mapped back: its tolerances are absolute, and on unscaled data with weights of 1e-8 it
reported ``Solved`` far from the optimum and ``PrimalInfeasible`` on feasible problems.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy import sparse

from solvers.base import failed, finite_box, infeasible, result
from solvers.errors import InvalidSettings
from solvers.packed import A_U, E_MAX, L_U, M_U
from solvers.problem import Problem, Solution, Status
from solvers.scaling import Scales

__all__ = ["ClarabelSolver"]

_SQRT2 = math.sqrt(2.0)


def _status(name: str) -> Status:
    if name == "Solved":
        return Status.OPTIMAL
    if name in ("PrimalInfeasible", "AlmostPrimalInfeasible"):
        return Status.INFEASIBLE
    if name == "AlmostSolved":
        return Status.INACCURATE
    if name in ("MaxIterations", "MaxTime"):
        return Status.MAX_ITERATIONS
    return Status.ERROR


class ClarabelSolver:
    """Problem (22) through ``clarabel.DefaultSolver``, reused across calls with ``update()``.

    Parameters
    ----------
    reuse : bool
        Keep one solver object and ``update()`` its data (default). ``False`` builds a new solver
        per call (for measuring what the reuse buys).
    **settings
        Any ``clarabel.DefaultSettings`` attribute (``tol_gap_abs``, ``max_iter``, ...).
        ``presolve_enable`` and ``input_sparse_dropzeros`` are forced off so updates stay allowed.
        ``equilibrate_enable`` defaults to off: ``update()`` keeps the equilibration computed for
        the *first* problem, so with it on the answer depends on the solver's history (seen: rho
        off by 2.8e-3 from a fresh solve, still "Solved"). Off, the reused solver gives the same
        answers as a fresh one, bit for bit, at the same accuracy on data spread over six decades.

    Raises
    ------
    InvalidSettings
        For a setting Clarabel does not have.
    """

    name = "clarabel"

    def __init__(self, reuse: bool = True, **settings) -> None:
        import clarabel  # deferred: the package imports without the back-end installed

        self._clarabel = clarabel
        self.reuse = bool(reuse)
        self._settings = clarabel.DefaultSettings()
        self._settings.verbose = False
        self._settings.equilibrate_enable = False
        for key, value in settings.items():
            if not hasattr(self._settings, key):
                raise InvalidSettings(f"clarabel has no setting {key!r}")
            setattr(self._settings, key, value)
        self._settings.presolve_enable = False
        self._settings.input_sparse_dropzeros = False
        self._solver = None
        # A in CSC order: column 0 holds rows (0: hi_u, 2: -lo_u, 5: -W_u), column 1 rows
        # (1: hi_q, 3: -lo_q, 6: -W_q); the cone rows 4 and 7 have no entries.
        self._A_rows = np.array([0, 2, 5, 1, 3, 6])
        self._A_cols = np.array([0, 0, 0, 1, 1, 1])
        self._cones = [clarabel.NonnegativeConeT(4), clarabel.SecondOrderConeT(4)]

    @staticmethod
    def _data(d: np.ndarray):
        """P's diagonal, q, A's values and b of the cone program for packed (scaled) data."""
        lo, hi = finite_box(d)
        w = np.sqrt(0.5 * d[M_U : M_U + 2])
        q = -d[A_U : A_U + 2].copy()
        A_vals = np.array([1.0, -1.0, -w[0], 1.0, -1.0, -w[1]])
        e = d[E_MAX]
        k = 1.0 / math.sqrt(2.0 * e) if e > 0.0 else 1.0
        s0 = (k * e + 0.5 / k) / _SQRT2
        s3 = (k * e - 0.5 / k) / _SQRT2
        b = np.array([hi[0], hi[1], -lo[0], -lo[1], s0, 0.0, 0.0, s3])
        return d[L_U : L_U + 2].copy(), q, A_vals, b

    def solve(self, problem: Problem, warm_start=None) -> Solution:  # noqa: ARG002
        """Solve ``problem``; Clarabel has no warm start, so ``warm_start`` is ignored."""
        t0 = time.perf_counter()
        try:
            sc = Scales(problem.packed)
            P_diag, q, A_vals, b = self._data(sc.packed)
            if self._solver is None or not self.reuse:
                P = sparse.csc_matrix((P_diag, ([0, 1], [0, 1])), shape=(2, 2))
                A = sparse.csc_matrix((A_vals, (self._A_rows, self._A_cols)), shape=(8, 2))
                self._solver = self._clarabel.DefaultSolver(P, q, A, b, self._cones,
                                                            self._settings)  # fmt: skip
            else:
                self._solver.update(P=P_diag, q=q, A=A_vals, b=b)
            t1 = time.perf_counter()
            sol = self._solver.solve()
            t2 = time.perf_counter()
        except Exception as exc:  # a third-party failure is a result, not a crash
            self._solver = None
            return failed(self.name, Status.ERROR, f"clarabel: {exc}",
                          solve_time_s=time.perf_counter() - t0)  # fmt: skip
        status = _status(str(sol.status).split(".")[-1])
        if status is Status.INFEASIBLE:
            return infeasible(self.name, f"clarabel: {sol.status}", iterations=sol.iterations,
                              build_time_s=t1 - t0, solve_time_s=t2 - t1)  # fmt: skip
        z = np.asarray(sol.z)
        rho, y = sc.to_problem_units(np.asarray(sol.x), z[4] / (2.0 * b[4]))
        return result(self.name, rho, y, status, iterations=sol.iterations,
                      build_time_s=t1 - t0, solve_time_s=t2 - t1,
                      message="" if status is Status.OPTIMAL else f"clarabel: {sol.status}",
                      extras={"z_hi": z[0:2].copy(), "z_lo": z[2:4].copy()})  # fmt: skip
