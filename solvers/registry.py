"""Solver names to solver objects: the one place the CLI, the governor and the harness look.

Every solver :func:`make_solver` returns, built-in or registered with :func:`register_solver`,
is wrapped in :class:`CheckedSolver`: its answers pass the project's check
(:func:`solvers.check.verdict`), an exception it raises, or a record of the wrong shape, becomes
an ``error`` Solution, and a solve that runs longer than its wall-clock limit becomes an
``error`` with ``raw_status = "timeout"``.

**Channels.** Every solver takes problems with any number of channels, unless it declares the
ones it takes (``channels = (2,)`` on its class, or ``register_solver(..., channels=(2,))``):
the built-ins ``explicit`` and ``ecosgen`` are written for the paper's two. Such a solver
asked for another problem is refused in one line (:class:`~solvers.errors.UnsupportedChannels`,
before the back-end is called), and :func:`available_solvers` with ``channels`` leaves it out.

**Time limit.** User-registered solvers and ``pnn-reference`` get :data:`DEFAULT_SOLVE_TIMEOUT`
seconds per solve unless ``make_solver(..., solve_timeout=...)`` says otherwise (``None``: no
limit); the compiled and conic built-ins have none by default (their own iteration limits bound
them, and a timer would cost more than some of their solves). In the main thread the limit is a
``SIGALRM`` interval timer (the previous handler and timer are restored afterwards), which
interrupts Python code; elsewhere, or where ``SIGALRM`` does not exist, the solve runs in a
helper thread that is abandoned at the limit (it cannot be stopped, only no longer waited for).
Neither interrupts a C extension that never returns to the interpreter.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Callable
from functools import partial

import numpy as np

from solvers.base import Solver, failed
from solvers.check import verdict
from solvers.errors import InvalidSettings, UnknownSolver, UnsupportedChannels
from solvers.exact import ExactSolver
from solvers.names import BUILTIN_CHANNELS, unknown_solver_message, unsupported_channels_message
from solvers.origin import current_plugin
from solvers.pnn import PNNReferenceSolver, PNNSolver
from solvers.pnn_paper import PNNPaperSolver
from solvers.problem import Problem, Solution, Status

__all__ = [
    "DEFAULT_SOLVE_TIMEOUT",
    "SOLVER_NAMES",
    "CheckedSolver",
    "SOLVER_LABELS",
    "SOLVER_SUMMARIES",
    "available_solvers",
    "make_solver",
    "solver_channels",
    "solver_key",
    "solver_plugin",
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
    # the project's preconditioned network (a redesign of (23)) and the paper's network itself
    "pnn": PNNSolver,
    "pnn-paper": PNNPaperSolver,
    "pnn-reference": PNNReferenceSolver,
    "clarabel": _clarabel,
    "qoco": _qoco,
    # one object updated solve after solve: how a control loop deploys them, fastest; answers
    # may depend on the solves before, and are judged one by one like every other solver's
    "clarabel-reuse": partial(_clarabel, reuse=True),
    "qoco-reuse": partial(_qoco, reuse=True),
    "ecosgen": _codegen,
    "cvxpy-clarabel": partial(_cvxpy, "CLARABEL", {}),
    "cvxpy-ecos": partial(_cvxpy, "ECOS", {}),
    "cvxpy-scs": partial(_cvxpy, "SCS", {"eps_abs": 1e-8, "eps_rel": 1e-8}),
}
_USER: dict[str, Callable[..., Solver]] = {}
# the plug-in module that registered each user solver (None: the caller's own code)
_ORIGIN: dict[str, str | None] = {}


def solver_plugin(name: str) -> str | None:
    """The plug-in module that registered the solver ``name`` (None: a built-in, or one
    registered outside a plug-in's import); :mod:`solvers.origin`."""
    return _ORIGIN.get(name) if name in _USER else None


# the channels a solver takes (names.BUILTIN_CHANNELS and the user's declarations); none: any
_CHANNELS: dict[str, tuple[int, ...]] = dict(BUILTIN_CHANNELS)

SOLVER_NAMES: tuple[str, ...] = tuple(_BUILTIN)
# What the two networks are, for every table whose rows are registry names (solver_key)
SOLVER_LABELS: dict[str, str] = {
    "pnn": "the project's preconditioned network (design: metric, multiplier gain, prescaling)",
    "pnn-paper": "the paper's network (23) as printed (D = I on the raw data, RK4)",
}
# Every built-in in one line (`auv-study list solvers`; a test checks each has one)
SOLVER_SUMMARIES: dict[str, str] = {
    "exact": "the semi-analytic oracle: a box clip per channel along the energy multiplier",
    "explicit": "an explicit solution by active sets, each in closed form (2 channels)",
    "pnn": SOLVER_LABELS["pnn"],
    "pnn-paper": SOLVER_LABELS["pnn-paper"],
    "pnn-reference": "the continuous network (23) by SciPy's adaptive solve_ivp (slow; a judge)",
    "clarabel": "Clarabel's interior point on the conic form, a new object each solve",
    "qoco": "QOCO's interior point on the conic form, a new object each solve",
    "clarabel-reuse": "Clarabel, one object updated solve after solve (how a loop deploys it)",
    "qoco-reuse": "QOCO, one object updated solve after solve",
    "ecosgen": "ECOS code generated by CVXPYgen and compiled (needs cmake)",
    "cvxpy-clarabel": "CVXPY's model of the problem, solved by Clarabel",
    "cvxpy-ecos": "CVXPY's model of the problem, solved by ECOS",
    "cvxpy-scs": "CVXPY's model of the problem, solved by SCS (eps 1e-8)",
}
# the in-loop variants whose answers depend on history: not in the default offline batches
HISTORY_DEPENDENT: tuple[str, ...] = ("clarabel-reuse", "qoco-reuse")

# Wall-clock seconds per solve for user solvers and pnn-reference (module docstring): a
# thousand times the slowest built-in conic solve seen, and far below a stuck run's minutes.
DEFAULT_SOLVE_TIMEOUT = 10.0
_TIMED_BUILTINS = ("pnn-reference",)


class SolveTimeout(BaseException):
    """Raised inside a solve by the time limit's timer (a BaseException: a plugin's
    ``except Exception`` does not swallow it)."""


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


def solver_key(names) -> str:
    """One line naming what the labelled solvers among ``names`` are ('' if none is)."""
    shown = [n for n in SOLVER_LABELS if n in set(names)]
    return "; ".join(f"{n}: {SOLVER_LABELS[n]}" for n in shown)


def solver_channels(name: str) -> tuple[int, ...] | None:
    """The numbers of channels the solver ``name`` takes; ``None``: any (module docstring)."""
    return _CHANNELS.get(name)


def _takes(name: str, n: int) -> bool:
    channels = _CHANNELS.get(name)
    return channels is None or n in channels


def available_solvers(channels: int | None = None) -> list[str]:
    """Registry names usable here: installed built-ins in registry order, then user solvers.

    Parameters
    ----------
    channels : int, optional
        Only the solvers that take problems with this number of channels.

    Returns
    -------
    list of str
        The names, for :func:`make_solver`.
    """
    names = [n for n in _BUILTIN if _installed(n)] + list(_USER)
    return names if channels is None else [n for n in names if _takes(n, channels)]


def _channels_of(value) -> tuple[int, ...] | None:
    """A declared ``channels`` as a sorted tuple of positive ints (``None``: any)."""
    if value is None:
        return None
    try:
        items = tuple(value)
    except TypeError:
        items = (value,)

    def whole(k) -> bool:
        return isinstance(k, int | np.integer) and not isinstance(k, bool) and k >= 1

    if not items or not all(whole(k) for k in items):
        raise InvalidSettings(f"channels must be positive integers or None, got {value!r}")
    return tuple(sorted({int(k) for k in items}))


def register_solver(
    name: str,
    factory: Callable[..., Solver],
    *,
    replace: bool = False,
    channels: int | tuple[int, ...] | None = None,
) -> None:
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
    channels : int, tuple of int or None
        The numbers of channels the solver takes (a solver written for the paper's problem:
        ``2``); ``None`` takes the factory's own ``channels`` attribute if it has one, else any
        number. Another problem is refused in one line (module docstring).

    Raises
    ------
    InvalidSettings
        If ``name`` is empty, names a built-in solver, is taken and ``replace`` is false, the
        factory cannot be called or ``channels`` is not positive integers.

    Examples
    --------
    >>> from solvers import Problem, Solution, Status, make_solver, register_solver
    >>> class Origin:  # a deliberately poor solver: always answers (0, 0)
    ...     name = "origin"
    ...     def solve(self, problem, warm_start=None):
    ...         return Solution(self.name, Status.OPTIMAL, [0.0, 0.0], 0.0)
    >>> register_solver("origin", Origin, replace=True)
    >>> p = Problem.two_channel(1, 0, 1, 0, u_c=0.5, u=0, q_c=0, q=0, lo_u=-1, hi_u=1,
    ...                         lo_q=-1, hi_q=1, m_u=2, m_q=2, e_max=1)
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
    declared = _channels_of(getattr(factory, "channels", None) if channels is None else channels)
    _USER[name] = factory
    _ORIGIN[name] = current_plugin()
    _CHANNELS.pop(name, None)
    if declared is not None:
        _CHANNELS[name] = declared


def unregister_solver(name: str) -> None:
    """Remove a user solver (no-op for an unknown name).

    Parameters
    ----------
    name : str
        The name it was registered under; built-ins cannot be removed.
    """
    if name in _USER:
        _USER.pop(name)
        _ORIGIN.pop(name, None)
        _CHANNELS.pop(name, None)
        _DEFAULT_INSTANCES.pop(name, None)


class CheckedSolver:
    """A solver whose answers pass the project's check before they are returned.

    Parameters
    ----------
    inner : Solver
        The back-end.
    name : str
        Its registry name (the ``solver`` of every Solution returned).
    solve_timeout : float or None
        Wall-clock limit of one solve in seconds (module docstring); ``None`` for none.
    channels : tuple of int or None
        The numbers of channels the solver takes; ``None``: any (module docstring).

    Attributes of the wrapped solver (``step``, ``tol``, ...) are reachable through the
    wrapper; ``inner`` is the wrapped object.
    """

    def __init__(
        self,
        inner: Solver,
        name: str,
        solve_timeout: float | None = None,
        channels: tuple[int, ...] | None = None,
    ) -> None:
        if solve_timeout is not None and not (solve_timeout > 0.0 and math.isfinite(solve_timeout)):
            raise InvalidSettings(f"solve_timeout must be a positive number, got {solve_timeout}")
        self.inner = inner
        self.name = name
        self.solve_timeout = solve_timeout
        self.channels = channels

    def supports(self, n: int) -> bool:
        """Whether the solver takes problems with ``n`` channels."""
        return self.channels is None or n in self.channels

    def check_channels(self, n: int) -> None:
        """Refuse ``n`` channels in one line (:class:`UnsupportedChannels`) if not taken."""
        if not self.supports(n):
            raise UnsupportedChannels(unsupported_channels_message(self.name, self.channels, n))

    def __getattr__(self, key: str):
        if key == "inner":  # not set yet (copy, pickle): no recursion
            raise AttributeError(key)
        return getattr(self.inner, key)

    def _call(self, problem: Problem, warm_start, kwargs: dict):
        if warm_start is not None or kwargs:
            return self.inner.solve(problem, warm_start, **kwargs)
        return self.inner.solve(problem)

    def _call_timed(self, problem: Problem, warm_start, kwargs: dict):
        limit = self.solve_timeout
        if limit is None:
            return self._call(problem, warm_start, kwargs)
        if hasattr(signal, "SIGALRM") and threading.current_thread() is threading.main_thread():

            def alarm(_signum, _frame):
                raise SolveTimeout

            previous = signal.signal(signal.SIGALRM, alarm)
            old_delay, _ = signal.setitimer(signal.ITIMER_REAL, limit)
            t0 = time.perf_counter()
            try:
                return self._call(problem, warm_start, kwargs)
            finally:
                signal.setitimer(signal.ITIMER_REAL, 0.0)
                signal.signal(signal.SIGALRM, previous)
                if old_delay > 0.0:  # someone else's timer: give it back what is left of it
                    signal.setitimer(
                        signal.ITIMER_REAL, max(old_delay - (time.perf_counter() - t0), 1e-6)
                    )
        box: dict = {}

        def run():
            try:
                box["out"] = self._call(problem, warm_start, kwargs)
            except BaseException as exc:  # noqa: BLE001 - handed to the caller below
                box["exc"] = exc

        worker = threading.Thread(target=run, name=f"solve-{self.name}", daemon=True)
        worker.start()
        worker.join(limit)
        if worker.is_alive():
            raise SolveTimeout
        if "exc" in box:
            raise box["exc"]
        return box["out"]

    def solve(self, problem: Problem, warm_start=None, **kwargs) -> Solution:
        """The inner solver's answer, checked; an exception becomes an ``error`` Solution.

        ``wall_time_s`` of the answer is the inner call's wall time, measured here.

        Raises
        ------
        UnsupportedChannels
            If the solver does not take problems with ``problem.n`` channels (before it runs).
        """
        self.check_channels(problem.n)
        t0 = time.perf_counter_ns()
        try:
            sol = self._call_timed(problem, warm_start, kwargs)
        except SolveTimeout:
            wall = (time.perf_counter_ns() - t0) * 1e-9
            out = failed(
                self.name,
                Status.ERROR,
                f"{self.name} exceeded its time limit of {self.solve_timeout:g} s per solve",
                problem.n,
                solve_time_s=wall,
            )
            out.raw_status, out.wall_time_s = "timeout", wall
            return out
        # a back-end's failure is a result, not a crash of the caller: a plug-in's sys.exit()
        # too (it would end the command with no word); KeyboardInterrupt still stops it
        except (Exception, SystemExit) as exc:
            wall = (time.perf_counter_ns() - t0) * 1e-9
            out = failed(
                self.name,
                Status.ERROR,
                f"{self.name} raised {type(exc).__name__}: {exc}",
                problem.n,
                solve_time_s=wall,
            )
            out.extras["exception"], out.wall_time_s = repr(exc), wall
            return out
        wall = (time.perf_counter_ns() - t0) * 1e-9
        out = verdict(problem, sol, self.name)  # a new Solution: setting its field is safe
        out.wall_time_s = wall
        return out


def make_solver(
    name: str, *, solve_timeout: float | None | str = "default", **settings
) -> CheckedSolver:
    """A new, checked solver object for the registry name ``name``.

    Parameters
    ----------
    name : str
        One of :func:`available_solvers`.
    solve_timeout : float, None or "default"
        Wall-clock limit of one solve in seconds; ``None`` for none. ``"default"``:
        :data:`DEFAULT_SOLVE_TIMEOUT` for user solvers and ``pnn-reference``, none for the other
        built-ins (module docstring).
    **settings
        Passed to the back-end (``step``, ``max_iter``, ``tol``, ``scaling`` for ``pnn``;
        ``step``, ``max_iter``, ``tol`` for ``pnn-paper``; solver options for the conic ones).

    Returns
    -------
    CheckedSolver
        Its ``solve(problem, warm_start=None)`` returns a :class:`~solvers.problem.Solution`
        whose status is the project's verdict (:func:`solvers.check.verdict`).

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
        raise UnknownSolver(unknown_solver_message(name, available_solvers()))
    if name in _BUILTIN and not _installed(name):
        raise UnknownSolver(f"solver {name!r} is not installed here")
    try:
        inner = factory(**settings)
    except TypeError as exc:
        raise InvalidSettings(f"{name}: {exc}") from None
    if isinstance(solve_timeout, str):
        if solve_timeout != "default":
            raise InvalidSettings(f"solve_timeout must be a number or None, got {solve_timeout!r}")
        timed = name in _USER or name in _TIMED_BUILTINS
        solve_timeout = DEFAULT_SOLVE_TIMEOUT if timed else None
    return CheckedSolver(inner, name, solve_timeout, _CHANNELS.get(name))


_DEFAULT_INSTANCES: dict[str, CheckedSolver] = {}


def solve(problem: Problem, solver: str = "exact", warm_start=None, **settings) -> Solution:
    """Solve ``problem`` with the named solver (one cached instance per name without settings).

    Parameters
    ----------
    problem : Problem
        The governor's problem, any number of channels the solver takes.
    solver : str
        A registry name (:func:`available_solvers`).
    warm_start : tuple, optional
        ``(rho, y)`` from an earlier solve; solvers without warm starts ignore it.
    **settings
        As :func:`make_solver`'s (a fresh instance is made with them).

    Returns
    -------
    Solution
        The answer and its status, checked (:func:`solvers.check.verdict`).

    Examples
    --------
    >>> from solvers import Problem, solve
    >>> p = Problem.two_channel(1, 0, 1, 0, u_c=3, u=0, q_c=4, q=0, lo_u=-10, hi_u=10,
    ...                         lo_q=-10, hi_q=10, m_u=2, m_q=2, e_max=1)
    >>> abs(solve(p, "exact").objective - solve(p, "pnn").objective) < 1e-9
    True
    >>> q = Problem([1, 1, 1], [0, 0, 0], [3, 4, 0], [0, 0, 0], [-9] * 3, [9] * 3, [2] * 3, 1.0)
    >>> s = solve(q, "pnn")
    >>> s.status.value, [round(float(v), 9) for v in s.rho], round(s.y, 9)
    ('optimal', [0.6, 0.8, 0.0], 2.0)
    """
    if settings:
        return make_solver(solver, **settings).solve(problem, warm_start)
    if solver not in _DEFAULT_INSTANCES or solver in _USER:
        _DEFAULT_INSTANCES[solver] = make_solver(solver)
    return _DEFAULT_INSTANCES[solver].solve(problem, warm_start)
