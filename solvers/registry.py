"""Solver names to solver objects: the one place the CLI, the governor and the harness look."""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

from solvers.base import Solver
from solvers.errors import InvalidSettings, UnknownSolver
from solvers.exact import ExactSolver
from solvers.pnn import PNNReferenceSolver, PNNSolver
from solvers.problem import Problem, Solution

__all__ = ["SOLVER_NAMES", "available_solvers", "make_solver", "solve"]


def _clarabel(**settings) -> Solver:
    from solvers.clarabel_solver import ClarabelSolver

    return ClarabelSolver(**settings)


def _cvxpy(backend: str, defaults: dict, **options) -> Solver:
    from solvers.cvxpy_solver import CvxpySolver

    return CvxpySolver(backend, **{**defaults, **options})


# SCS is a first-order method whose default accuracy (1e-4) leaves violations far above 1e-7,
# so every answer would be "inaccurate"; 1e-8 makes it comparable. The others keep their defaults.
_FACTORIES: dict[str, Callable[..., Solver]] = {
    "exact": ExactSolver,
    "pnn": PNNSolver,
    "pnn-reference": PNNReferenceSolver,
    "clarabel": _clarabel,
    "cvxpy-clarabel": partial(_cvxpy, "CLARABEL", {}),
    "cvxpy-ecos": partial(_cvxpy, "ECOS", {}),
    "cvxpy-scs": partial(_cvxpy, "SCS", {"eps_abs": 1e-8, "eps_rel": 1e-8}),
}

SOLVER_NAMES: tuple[str, ...] = tuple(_FACTORIES)


def available_solvers() -> list[str]:
    """Registry names whose back-end is installed here, in registry order."""
    names = ["exact", "pnn", "pnn-reference"]
    try:
        import clarabel  # noqa: F401

        names.append("clarabel")
    except ImportError:
        pass
    try:
        from solvers.cvxpy_solver import installed_cvxpy_solvers

        installed = installed_cvxpy_solvers()
    except ImportError:
        installed = []
    names += [f"cvxpy-{b.lower()}" for b in ("CLARABEL", "ECOS", "SCS") if b in installed]
    return names


def make_solver(name: str, **settings) -> Solver:
    """A new solver object for the registry name ``name``.

    Parameters
    ----------
    name : str
        One of :func:`available_solvers`.
    **settings
        Passed to the back-end (``step``, ``max_iter``, ``tol``, ``scaling`` for ``pnn``; solver
        options for the conic ones).

    Raises
    ------
    UnknownSolver
        If ``name`` is not a registry name or its back-end is not installed.
    InvalidSettings
        If a setting is not accepted by the back-end.

    Examples
    --------
    >>> make_solver("pnn", step=0.5).name
    'pnn'
    """
    if name not in _FACTORIES:
        raise UnknownSolver(
            f"unknown solver {name!r}; available: {', '.join(available_solvers())}"
        )
    if name not in available_solvers():
        raise UnknownSolver(f"solver {name!r} is not installed here")
    try:
        return _FACTORIES[name](**settings)
    except TypeError as exc:
        raise InvalidSettings(f"{name}: {exc}") from None


_DEFAULT_INSTANCES: dict[str, Solver] = {}


def solve(problem: Problem, solver: str = "exact", warm_start=None, **settings) -> Solution:
    """Solve ``problem`` with the named solver (one cached instance per name without settings).

    Examples
    --------
    >>> from solvers import Problem, solve
    >>> p = Problem(1, 0, 1, 0, u_c=3, u=0, q_c=4, q=0, lo_u=-10, hi_u=10, lo_q=-10, hi_q=10,
    ...             m_u=2, m_q=2, e_max=1)
    >>> abs(solve(p, "exact").objective - solve(p, "pnn").objective) < 1e-9
    True
    """
    if settings:
        return make_solver(solver, **settings).solve(problem, warm_start)
    if solver not in _DEFAULT_INSTANCES:
        _DEFAULT_INSTANCES[solver] = make_solver(solver)
    return _DEFAULT_INSTANCES[solver].solve(problem, warm_start)
