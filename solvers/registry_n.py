"""n-channel solver names to solver objects, every answer checked (:mod:`solvers.registry`).

Built-ins: ``exact`` (:func:`solvers.nchannel.exact_packed_n`), ``pnn`` and ``pnn-paper``
(:mod:`solvers.pnn_n`), ``clarabel`` and ``qoco`` (their own APIs) and ``cvxpy-clarabel``,
``cvxpy-ecos``, ``cvxpy-scs`` (:mod:`solvers.conic_n`), the same names, settings and defaults
as the 2-channel registry's (SCS at 1e-8). A back-end takes a
:class:`~solvers.nchannel.ProblemN` and returns a :class:`~solvers.nchannel.SolutionN`; every
one :func:`make_solver_n` returns, user-registered ones included, is wrapped in
:class:`CheckedSolverN`: its status becomes the verdict of :func:`solvers.check_n.verdict_n`,
an exception becomes an ``error``, and a solve over its time limit an ``error`` with
``raw_status = "timeout"`` (the time limit of :class:`solvers.registry.CheckedSolver`, whose
machinery it inherits: none for the built-ins, :data:`~solvers.registry.DEFAULT_SOLVE_TIMEOUT`
for user solvers).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import replace
from functools import partial

import numpy as np

from solvers.check_n import verdict_n
from solvers.errors import InvalidSettings, UnknownSolver
from solvers.names import unknown_solver_message
from solvers.nchannel import (
    INFEASIBLE,
    NO_SLATER,
    ProblemN,
    SolutionN,
    exact_packed_n,
    exact_work_size,
)
from solvers.problem import Status
from solvers.registry import (
    DEFAULT_SOLVE_TIMEOUT,
    CheckedSolver,
    SolveTimeout,
    _installed,
    check_new_name,
)

__all__ = [
    "SOLVER_NAMES_N",
    "CheckedSolverN",
    "ExactSolverN",
    "available_solvers_n",
    "make_solver_n",
    "register_solver_n",
    "solve_n",
    "unregister_solver_n",
]


class ExactSolverN:
    """The oracle for (22n) (:func:`solvers.nchannel.exact_packed_n`); it has no settings."""

    name = "exact"

    def solve(self, problem: ProblemN, warm_start=None) -> SolutionN:  # noqa: ARG002
        """Solve ``problem``; ``warm_start`` is accepted for a uniform signature and ignored."""
        rho = np.empty(problem.n)
        mu, code, it = exact_packed_n(problem.packed, rho, np.empty(exact_work_size(problem.n)))
        if code == INFEASIBLE:
            return SolutionN(
                Status.INFEASIBLE, rho, math.nan, int(it), solver=self.name,
                raw_status="infeasible", message="exact infeasibility certificate",
            )  # fmt: skip
        msg = "no Slater point: the feasible set is a single point on the ellipse"
        return SolutionN(
            Status.OPTIMAL, rho, float(mu), int(it), solver=self.name, raw_status="optimal",
            message=msg if code == NO_SLATER else "",
        )  # fmt: skip


def _pnn(**settings):
    from solvers.pnn_n import PNNSolverN

    return PNNSolverN(**settings)


def _paper(**settings):
    from solvers.pnn_n import PNNPaperSolverN

    return PNNPaperSolverN(**settings)


def _clarabel(**settings):
    from solvers.conic_n import ClarabelSolverN

    return ClarabelSolverN(**settings)


def _qoco(**settings):
    from solvers.conic_n import QocoSolverN

    return QocoSolverN(**settings)


def _cvxpy(backend: str, defaults: dict, **options):
    from solvers.conic_n import CvxpySolverN

    return CvxpySolverN(backend, **{**defaults, **options})


_BUILTIN: dict[str, Callable] = {
    "exact": ExactSolverN,
    "pnn": _pnn,
    "pnn-paper": _paper,
    "clarabel": _clarabel,
    "qoco": _qoco,
    "cvxpy-clarabel": partial(_cvxpy, "CLARABEL", {}),
    "cvxpy-ecos": partial(_cvxpy, "ECOS", {}),
    "cvxpy-scs": partial(_cvxpy, "SCS", {"eps_abs": 1e-8, "eps_rel": 1e-8}),
}
_USER: dict[str, Callable] = {}

SOLVER_NAMES_N: tuple[str, ...] = tuple(_BUILTIN)  # == solvers.names.BUILTIN_SOLVER_NAMES_N


def available_solvers_n() -> list[str]:
    """n-channel registry names usable here: installed built-ins, then user solvers."""
    return [n for n in _BUILTIN if _installed(n)] + list(_USER)


def register_solver_n(name: str, factory: Callable, *, replace: bool = False) -> None:
    """Make a user's n-channel solver available by ``name`` (:func:`solvers.register_solver`).

    ``factory(**settings)`` returns an object with ``solve(problem: ProblemN, warm_start=None)
    -> SolutionN``; its answers are checked like every built-in's.

    Raises
    ------
    InvalidSettings
        If ``name`` is empty, a built-in, or taken without ``replace``; or ``factory`` is not
        callable.
    """
    check_new_name(name, factory, _BUILTIN, _USER, replace)
    _USER[name] = factory


def unregister_solver_n(name: str) -> None:
    """Remove a user n-channel solver (no-op for an unknown name)."""
    _USER.pop(name, None)
    _DEFAULT_INSTANCES.pop(name, None)


def _failed(name: str, n: int, message: str, raw: str, wall: float) -> SolutionN:
    return SolutionN(
        Status.ERROR, np.full(n, math.nan), math.nan, 0, solver=name, raw_status=raw,
        message=message, wall_time_s=wall,
    )  # fmt: skip


class CheckedSolverN(CheckedSolver):
    """An n-channel solver whose answers pass :func:`solvers.check_n.verdict_n`.

    The time-limit machinery is :class:`solvers.registry.CheckedSolver`'s; only the records
    differ (:class:`~solvers.nchannel.SolutionN`).
    """

    def solve(self, problem: ProblemN, warm_start=None, **kwargs) -> SolutionN:
        """The inner solver's answer, checked; an exception becomes an ``error``."""
        t0 = time.perf_counter_ns()
        try:
            sol = self._call_timed(problem, warm_start, kwargs)
        except SolveTimeout:
            wall = (time.perf_counter_ns() - t0) * 1e-9
            msg = f"{self.name} exceeded its time limit of {self.solve_timeout:g} s per solve"
            return _failed(self.name, problem.n, msg, "timeout", wall)
        except Exception as exc:  # a back-end's failure is a result, not a crash of the caller
            wall = (time.perf_counter_ns() - t0) * 1e-9
            msg = f"{self.name} raised {type(exc).__name__}: {exc}"
            return _failed(self.name, problem.n, msg, "exception", wall)
        wall = (time.perf_counter_ns() - t0) * 1e-9
        out = verdict_n(problem, sol, self.name)
        return replace(out, wall_time_s=wall)


def make_solver_n(
    name: str, *, solve_timeout: float | None | str = "default", **settings
) -> CheckedSolverN:
    """A new, checked n-channel solver for the registry name ``name``.

    Parameters
    ----------
    name : str
        One of :func:`available_solvers_n`.
    solve_timeout : float, None or "default"
        As :func:`solvers.registry.make_solver`.
    **settings
        Passed to the back-end.

    Raises
    ------
    UnknownSolver
        If ``name`` is unknown or its back-end is not installed.
    InvalidSettings
        If a setting is not accepted.
    """
    factory = _USER.get(name) or _BUILTIN.get(name)
    if factory is None:
        raise UnknownSolver(unknown_solver_message(name, available_solvers_n()))
    if name in _BUILTIN and not _installed(name):
        raise UnknownSolver(f"solver {name!r} is not installed here")
    try:
        inner = factory(**settings)
    except TypeError as exc:
        raise InvalidSettings(f"{name}: {exc}") from None
    if isinstance(solve_timeout, str):
        if solve_timeout != "default":
            raise InvalidSettings(f"solve_timeout must be a number or None, got {solve_timeout!r}")
        solve_timeout = DEFAULT_SOLVE_TIMEOUT if name in _USER else None
    return CheckedSolverN(inner, name, solve_timeout)


_DEFAULT_INSTANCES: dict[str, CheckedSolverN] = {}


def solve_n(problem: ProblemN, solver: str = "exact", warm_start=None, **settings) -> SolutionN:
    """Solve the n-channel ``problem`` with the named solver, checked.

    Examples
    --------
    >>> from solvers.nchannel import ProblemN
    >>> p = ProblemN([1, 1, 1], [0, 0, 0], [3, 4, 0], [0, 0, 0], [-9] * 3, [9] * 3,
    ...              [2, 2, 2], 1.0)
    >>> s = solve_n(p)
    >>> s.status.value, [round(float(v), 12) for v in s.rho], round(s.multiplier, 12)
    ('optimal', [0.6, 0.8, 0.0], 2.0)
    """
    if settings:
        return make_solver_n(solver, **settings).solve(problem, warm_start)
    if solver not in _DEFAULT_INSTANCES or solver in _USER:
        _DEFAULT_INSTANCES[solver] = make_solver_n(solver)
    return _DEFAULT_INSTANCES[solver].solve(problem, warm_start)
