"""Solver names to solver objects: the one place the CLI, the governor and the harness look.

Every solver :func:`make_solver` returns, built-in or registered with :func:`register_solver`,
is wrapped in :class:`CheckedSolver`: its answers pass the project's check
(:func:`solvers.check.verdict`) and an exception it raises becomes an ``error`` Solution.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from functools import partial

from solvers.base import Solver, failed
from solvers.check import verdict
from solvers.errors import InvalidSettings, UnknownSolver
from solvers.exact import ExactSolver
from solvers.pnn import PNNReferenceSolver, PNNSolver
from solvers.problem import Problem, Solution, Status

__all__ = [
    "SOLVER_NAMES",
    "CheckedSolver",
    "available_solvers",
    "make_solver",
    "register_solver",
    "solve",
    "unregister_solver",
]


def _clarabel(**settings) -> Solver:
    from solvers.clarabel_solver import ClarabelSolver

    return ClarabelSolver(**settings)


def _cvxpy(backend: str, defaults: dict, **options) -> Solver:
    from solvers.cvxpy_solver import CvxpySolver

    return CvxpySolver(backend, **{**defaults, **options})


def _qoco(**settings) -> Solver:
    from solvers.qoco_solver import QocoSolver

    return QocoSolver(**settings)


def _codegen(**settings) -> Solver:
    from solvers.codegen_solver import CodegenSolver

    return CodegenSolver(**settings)


def _explicit(**settings) -> Solver:
    from solvers.explicit import ExplicitSolver

    return ExplicitSolver(**settings)


# SCS is a first-order method whose default accuracy (1e-4) leaves violations far above the
# check's tolerance, so every answer would be "inaccurate"; 1e-8 makes it comparable. The others
# keep their defaults.
_BUILTIN: dict[str, Callable[..., Solver]] = {
    "exact": ExactSolver,
    "explicit": _explicit,
    "pnn": PNNSolver,
    "pnn-reference": PNNReferenceSolver,
    "clarabel": _clarabel,
    "qoco": _qoco,
    "ecosgen": _codegen,
    "cvxpy-clarabel": partial(_cvxpy, "CLARABEL", {}),
    "cvxpy-ecos": partial(_cvxpy, "ECOS", {}),
    "cvxpy-scs": partial(_cvxpy, "SCS", {"eps_abs": 1e-8, "eps_rel": 1e-8}),
}
_USER: dict[str, Callable[..., Solver]] = {}

SOLVER_NAMES: tuple[str, ...] = tuple(_BUILTIN)


def _installed(name: str) -> bool:
    """Whether a built-in back-end's package can be imported here."""
    module = {"clarabel": "clarabel", "qoco": "qoco"}.get(name)
    if name == "ecosgen":
        import importlib.util
        import shutil

        need = ("cvxpygen", "pybind11", "scikit_build_core", "ecos")
        cmake = shutil.which("cmake") is not None or importlib.util.find_spec("cmake")
        return all(importlib.util.find_spec(m) for m in need) and bool(cmake)
    if module is None:
        return True
    import importlib.util

    return importlib.util.find_spec(module) is not None


def available_solvers() -> list[str]:
    """Registry names usable here: installed built-ins in registry order, then user solvers."""
    return [n for n in _BUILTIN if _installed(n)] + list(_USER)


def register_solver(name: str, factory: Callable[..., Solver], *, replace: bool = False) -> None:
    """Make a user's solver available by ``name`` to every part of the toolkit.

    Parameters
    ----------
    name : str
        The registry name (``make_solver``, the governor, ``solve``, ``bench``, ``compare``,
        ``verify``, ``testset run``).
    factory : callable
        Called with the settings given to :func:`make_solver`; returns an object with a
        ``solve(problem, warm_start=None) -> Solution`` method. Its answers are checked like
        every built-in solver's.
    replace : bool
        Allow replacing a user solver of the same name (built-ins are never replaced).

    Raises
    ------
    InvalidSettings
        If ``name`` is empty, names a built-in solver, or is taken and ``replace`` is false.

    Examples
    --------
    >>> from solvers import Problem, Solution, Status, make_solver, register_solver
    >>> class Origin:  # a deliberately poor solver: always answers (0, 0)
    ...     name = "origin"
    ...     def solve(self, problem, warm_start=None):
    ...         return Solution(self.name, Status.OPTIMAL, [0.0, 0.0], 0.0)
    >>> register_solver("origin", Origin, replace=True)
    >>> p = Problem(1, 0, 1, 0, u_c=0.5, u=0, q_c=0, q=0, lo_u=-1, hi_u=1, lo_q=-1, hi_q=1,
    ...             m_u=2, m_q=2, e_max=1)
    >>> s = make_solver("origin").solve(p)
    >>> s.raw_status, s.status.value  # its claim, and the project's verdict
    ('optimal', 'inaccurate')
    """
    if not isinstance(name, str) or not name or name != name.strip():
        raise InvalidSettings(f"solver name must be a non-empty string, got {name!r}")
    if name in _BUILTIN:
        raise InvalidSettings(f"{name!r} is a built-in solver and cannot be replaced")
    if name in _USER and not replace:
        raise InvalidSettings(f"solver {name!r} is already registered (pass replace=True)")
    if not callable(factory):
        raise InvalidSettings(f"factory for {name!r} is not callable")
    _USER[name] = factory


def unregister_solver(name: str) -> None:
    """Remove a user solver (no-op for an unknown name)."""
    _USER.pop(name, None)


class CheckedSolver:
    """A solver whose answers pass the project's check before they are returned.

    Attributes of the wrapped solver (``step``, ``tol``, ``solve_packed``, ...) are reachable
    through the wrapper; ``inner`` is the wrapped object.
    """

    def __init__(self, inner: Solver, name: str) -> None:
        self.inner = inner
        self.name = name

    def __getattr__(self, key: str):
        return getattr(self.inner, key)

    def solve(self, problem: Problem, warm_start=None, **kwargs) -> Solution:
        """The inner solver's answer, checked; an exception becomes an ``error`` Solution."""
        t0 = time.perf_counter()
        try:
            sol = (
                self.inner.solve(problem, warm_start, **kwargs)
                if (warm_start is not None or kwargs)
                else self.inner.solve(problem)
            )
        except Exception as exc:  # a back-end's failure is a result, not a crash of the caller
            out = failed(
                self.name,
                Status.ERROR,
                f"{self.name} raised {type(exc).__name__}: {exc}",
                solve_time_s=time.perf_counter() - t0,
            )
            out.extras["exception"] = repr(exc)
            return out
        if not isinstance(sol, Solution):
            return failed(
                self.name,
                Status.ERROR,
                f"{self.name} returned {type(sol).__name__}, not a Solution",
            )
        if not isinstance(sol.status, Status):
            try:
                sol.status = Status(sol.status)
            except ValueError:
                return failed(
                    self.name, Status.ERROR, f"{self.name}: unknown status {sol.status!r}"
                )
        return verdict(problem, sol)


def make_solver(name: str, **settings) -> CheckedSolver:
    """A new, checked solver object for the registry name ``name``.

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
    factory = _USER.get(name) or _BUILTIN.get(name)
    if factory is None:
        raise UnknownSolver(f"unknown solver {name!r}; available: {', '.join(available_solvers())}")
    if name in _BUILTIN and not _installed(name):
        raise UnknownSolver(f"solver {name!r} is not installed here")
    try:
        inner = factory(**settings)
    except TypeError as exc:
        raise InvalidSettings(f"{name}: {exc}") from None
    return CheckedSolver(inner, name)


_DEFAULT_INSTANCES: dict[str, CheckedSolver] = {}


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
    if solver not in _DEFAULT_INSTANCES or solver in _USER:
        _DEFAULT_INSTANCES[solver] = make_solver(solver)
    return _DEFAULT_INSTANCES[solver].solve(problem, warm_start)
