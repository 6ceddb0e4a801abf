"""The conic back-ends for problem (22n): Clarabel's own API, cvxpy (Clarabel, ECOS, SCS), QOCO.

Each is the 2-channel back-end (:mod:`solvers.clarabel_solver`, :mod:`solvers.cvxpy_solver`,
:mod:`solvers.qoco_solver`) with n columns, behind one signature,
``solve(problem: ProblemN, warm_start=None) -> SolutionN``, the status its own word (the
registry's :func:`solvers.check_n.verdict_n` judges it). Every back-end is handed the
nondimensional problem of :func:`solvers.packed_n.prescale_n` and its answer mapped back
(``rho_i = s_i x_i``, ``y = y' c_J / c_E``), with infinite bounds replaced by ones the ellipse
implies (:func:`finite_box_n`, :func:`solvers.base.finite_box` for n channels). The cone form is
:mod:`solvers.conic`'s with n columns: ``h - G x`` in ``K`` with rows ``hi - x`` (n),
``x - lo`` (n), then the ellipse as ``(s_0, W x, s_last)`` in SOC(n + 2),
``W = diag(sqrt(m / 2))``, ``s_0 = (k e + 1/(2k)) / sqrt 2``, ``s_last = (k e - 1/(2k)) / sqrt 2``,
``k = 1 / sqrt(2 e)`` (1 for ``e <= 0``); the multiplier is the cone dual's entry ``2n`` over
``2 s_0``. At n = 2 these are exactly the 2-channel back-ends' data. Settings are validated by
the 2-channel classes themselves (the same names and defaults).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace

import numpy as np

from solvers.nchannel import ProblemN, SolutionN
from solvers.packed_n import infeasible_n, prescale_n
from solvers.problem import Status

__all__ = [
    "ClarabelSolverN",
    "ConeFormN",
    "CvxpySolverN",
    "QocoSolverN",
    "cone_form_n",
    "finite_box_n",
]

_SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True)
class _Scaled:
    """A problem in nondimensional units and the way back."""

    d: np.ndarray
    s: np.ndarray
    c_j: float
    c_e: float

    def back(self, x, y_scaled: float) -> tuple[np.ndarray, float]:
        return np.asarray(x, dtype=float) * self.s, float(y_scaled) * self.c_j / self.c_e


def _scaled(p: ProblemN) -> _Scaled:
    ds, s = np.empty(p.packed.size), np.empty(p.n)
    c_j, c_e = prescale_n(p.packed, ds, s)
    return _Scaled(ds, s, c_j, c_e)


def finite_box_n(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The box of packed ``d`` with infinite bounds at ``sqrt(2 max(e, 0) / m_i) + 1``."""
    n = (d.size - 1) // 5
    lo, hi, m = d[2 * n : 3 * n], d[3 * n : 4 * n], d[4 * n : 5 * n]
    reach = np.sqrt(2.0 * max(d[5 * n], 0.0) / m) + 1.0
    return np.where(np.isfinite(lo), lo, -reach), np.where(np.isfinite(hi), hi, reach)


@dataclass(frozen=True)
class ConeFormN:
    """The cone data of one packed problem (module docstring)."""

    P_diag: np.ndarray  # (n,)
    c: np.ndarray  # (n,)
    G_vals: np.ndarray  # (3n,) column by column: +1 (hi row), -1 (lo row), -w_i (cone row)
    h: np.ndarray  # (3n + 2,)

    @property
    def n(self) -> int:
        return self.P_diag.size

    def multiplier(self, z: np.ndarray) -> float:
        """The (nondimensional) energy multiplier from the cone dual."""
        return float(z[2 * self.n]) / (2.0 * self.h[2 * self.n])

    def matrices(self):
        """``(P, G)`` as new SciPy CSC matrices."""
        from scipy import sparse

        n = self.n
        rows = np.stack([np.arange(n), n + np.arange(n), 2 * n + 1 + np.arange(n)], axis=1)
        P = sparse.csc_matrix((self.P_diag.copy(), np.arange(n), np.arange(n + 1)), shape=(n, n))
        G = sparse.csc_matrix(
            (self.G_vals.copy(), rows.reshape(-1), 3 * np.arange(n + 1)), shape=(3 * n + 2, n)
        )
        return P, G


def cone_form_n(d: np.ndarray) -> ConeFormN:
    """The cone data of packed (nondimensional) problem ``d``."""
    n = (d.size - 1) // 5
    lo, hi = finite_box_n(d)
    w = np.sqrt(0.5 * d[4 * n : 5 * n])
    e = d[5 * n]
    k = 1.0 / math.sqrt(2.0 * e) if e > 0.0 else 1.0
    s0 = (k * e + 0.5 / k) / _SQRT2
    s_last = (k * e - 0.5 / k) / _SQRT2
    g = np.stack([np.ones(n), -np.ones(n), -w], axis=1).reshape(-1)
    h = np.concatenate([hi, -lo, [s0], np.zeros(n), [s_last]])
    return ConeFormN(d[0:n].copy(), -d[n : 2 * n].copy(), g, h)


def _error(name: str, n: int, message: str, iterations: int = 0) -> SolutionN:
    return SolutionN(
        Status.ERROR,
        np.full(n, math.nan),
        math.nan,
        iterations,
        solver=name,
        raw_status=Status.ERROR.value,
        message=message,
    )


def _infeasible(name: str, n: int, message: str, iterations: int = 0) -> SolutionN:
    return SolutionN(
        Status.INFEASIBLE,
        np.full(n, math.nan),
        math.nan,
        iterations,
        solver=name,
        raw_status=Status.INFEASIBLE.value,
        message=message,
    )


def _answer(name, status, rho, y, iterations, message="") -> SolutionN:
    return SolutionN(
        status, rho, y, int(iterations), solver=name, raw_status=status.value, message=message
    )


class ClarabelSolverN:
    """Problem (22n) through ``clarabel.DefaultSolver``, a new one per call.

    Parameters
    ----------
    **settings
        As :class:`solvers.clarabel_solver.ClarabelSolver` (``clarabel.DefaultSettings``
        attributes; equilibration off by default, presolve off).

    Raises
    ------
    InvalidSettings
        For a setting Clarabel does not have.
    """

    name = "clarabel"

    def __init__(self, **settings) -> None:
        from solvers.clarabel_solver import ClarabelSolver

        two = ClarabelSolver(**settings)  # validates and fills the settings
        self._clarabel, self._settings = two._clarabel, two._settings

    def solve(self, problem: ProblemN, warm_start=None) -> SolutionN:  # noqa: ARG002
        """Solve ``problem``; Clarabel has no warm start."""
        from solvers.clarabel_solver import _status

        clarabel, n = self._clarabel, problem.n
        try:
            sc = _scaled(problem)
            cf = cone_form_n(sc.d)
            P, G = cf.matrices()
            cones = [clarabel.NonnegativeConeT(2 * n), clarabel.SecondOrderConeT(n + 2)]
            sol = clarabel.DefaultSolver(P, cf.c, G, cf.h, cones, self._settings).solve()
        except Exception as exc:  # a third-party failure is a result, not a crash
            return _error(self.name, n, f"clarabel: {exc}")
        status = _status(str(sol.status).split(".")[-1])
        if status is Status.INFEASIBLE:
            return _infeasible(self.name, n, f"clarabel: {sol.status}", sol.iterations)
        rho, y = sc.back(sol.x, cf.multiplier(np.asarray(sol.z)))
        msg = "" if status is Status.OPTIMAL else f"clarabel: {sol.status}"
        return _answer(self.name, status, rho, y, sol.iterations, msg)


class QocoSolverN:
    """Problem (22n) through ``qoco.QOCO``, a new object per call.

    Parameters
    ----------
    **settings
        As :class:`solvers.qoco_solver.QocoSolver` (Ruiz equilibration off by default).

    Raises
    ------
    InvalidSettings
        For a setting QOCO does not have.
    """

    name = "qoco"

    def __init__(self, **settings) -> None:
        from solvers.qoco_solver import QocoSolver

        two = QocoSolver(**settings)
        self._qoco, self.settings = two._qoco, two.settings

    def solve(self, problem: ProblemN, warm_start=None) -> SolutionN:  # noqa: ARG002
        """Solve ``problem``; the exact certificate first (QOCO detects no infeasibility)."""
        from solvers.qoco_solver import _STATUS

        n = problem.n
        if infeasible_n(problem.packed, np.empty(n)):
            return _infeasible(
                self.name,
                n,
                "exact infeasibility certificate (QOCO has no infeasibility detection)",
            )
        try:
            sc = _scaled(problem)
            cf = cone_form_n(sc.d)
            P, G = cf.matrices()
            s = self._qoco.QOCO()
            m = 3 * n + 2
            s.setup(n, m, 0, P, cf.c, None, None, G, cf.h, 2 * n, 1, np.array([n + 2]),
                    **self.settings)  # fmt: skip
            sol = s.solve()
        except Exception as exc:  # a third-party failure is a result, not a crash
            return _error(self.name, n, f"qoco: {exc}")
        status = _STATUS.get(sol.status, Status.ERROR)
        x = np.asarray(sol.x, dtype=float)
        if status is Status.ERROR and not np.all(np.isfinite(x)):
            return _error(self.name, n, f"qoco: {sol.status}", int(sol.iters))
        rho, y = sc.back(x, cf.multiplier(np.asarray(sol.z, dtype=float)))
        msg = "" if status is Status.OPTIMAL else f"qoco: {sol.status}"
        return _answer(self.name, status, rho, y, sol.iters, msg)


class CvxpySolverN:
    """Problem (22n) as one cvxpy model with Parameters (DPP) per n, any installed back-end.

    Parameters
    ----------
    backend : str
        A cvxpy solver name (``"CLARABEL"``, ``"ECOS"``, ``"SCS"``).
    **options
        Passed to ``Problem.solve`` (``warm_start=False`` unless given, as
        :class:`solvers.cvxpy_solver.CvxpySolver`).

    Raises
    ------
    UnknownSolver
        If cvxpy cannot call ``backend`` here.
    """

    def __init__(self, backend: str = "CLARABEL", **options) -> None:
        from solvers.cvxpy_solver import CvxpySolver

        two = CvxpySolver(backend, **options)  # validates the back-end
        self._cp, self.backend, self.name, self.options = (
            two._cp,
            two.backend,
            two.name,
            two.options,
        )
        self._models: dict[int, tuple] = {}

    def _model(self, n: int):
        if n not in self._models:
            cp = self._cp
            x = cp.Variable(n)
            L, a = cp.Parameter(n, nonneg=True), cp.Parameter(n)
            lo, hi = cp.Parameter(n), cp.Parameter(n)
            m, e = cp.Parameter(n, nonneg=True), cp.Parameter()
            objective = 0.5 * cp.sum(cp.multiply(L, cp.square(x))) - a @ x
            cons = [x >= lo, x <= hi, 0.5 * cp.sum(cp.multiply(m, cp.square(x))) <= e]
            prob = cp.Problem(cp.Minimize(objective), cons)
            self._models[n] = (prob, x, (L, a, lo, hi, m, e), cons)
        return self._models[n]

    def solve(self, problem: ProblemN, warm_start=None) -> SolutionN:  # noqa: ARG002
        """Solve ``problem``; ``warm_start`` is ignored."""
        cp, n = self._cp, problem.n
        prob, x, (L, a, lo, hi, m, e), cons = self._model(n)
        sc = _scaled(problem)
        d = sc.d
        lo_f, hi_f = finite_box_n(d)
        L.value, a.value = d[0:n].copy(), d[n : 2 * n].copy()
        lo.value, hi.value = lo_f, hi_f
        m.value, e.value = d[4 * n : 5 * n].copy(), float(d[5 * n])
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                prob.solve(solver=self.backend, **self.options)
        except Exception as exc:  # cvxpy.error.SolverError and anything a back-end raises
            return _error(self.name, n, f"{self.name}: {exc}")
        st = prob.status
        stats = prob.solver_stats
        its = int(stats.num_iters or 0) if stats is not None else 0
        if st in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            return _infeasible(self.name, n, f"{self.name}: {st}", its)
        status = {
            cp.OPTIMAL: Status.OPTIMAL,
            cp.OPTIMAL_INACCURATE: Status.INACCURATE,
            cp.USER_LIMIT: Status.MAX_ITERATIONS,
        }.get(st, Status.ERROR)
        if x.value is None:
            out = _error(self.name, n, f"{self.name}: {st}", its)
            if status is Status.OPTIMAL:
                return out
            return replace(out, status=status, raw_status=status.value)
        y = cons[2].dual_value
        rho, yy = sc.back(x.value, float(y) if y is not None else math.nan)
        msg = "" if status is Status.OPTIMAL else f"{self.name}: {st}"
        return _answer(self.name, status, rho, yy, its, msg)
