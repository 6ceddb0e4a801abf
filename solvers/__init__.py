"""The reference governor's problem (22) and its solvers; knows nothing of vehicles.

``Problem`` validates the data, every back-end sits behind one ``solve`` signature, and every
answer passes the project's own check (:mod:`solvers.check`) before a caller sees its status.
The packed layout of (22) (:mod:`solvers.packed`) is the contract with compiled callers.

The public names are imported on first use (PEP 562), so ``import solvers`` costs no numpy or
numba: a command line that only parses its arguments stays fast.

>>> from solvers import Problem, solve
>>> p = Problem(1, 0, 1, 0, u_c=3, u=0, q_c=4, q=0, lo_u=-10, hi_u=10, lo_q=-10, hi_q=10,
...             m_u=2, m_q=2, e_max=1)
>>> solve(p, "exact").status.value
'optimal'
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from solvers._version import code_version, configure_numba_cache

configure_numba_cache()  # before any kernel is defined (every kernel module imports solvers)

__version__ = "0.2.0"

__all__ = [
    "FIELDS",
    "SOLVER_NAMES",
    "BatchError",
    "ChannelTiming",
    "ProblemN",
    "SolutionN",
    "InvalidProblem",
    "InvalidSettings",
    "KKTResiduals",
    "Problem",
    "Solution",
    "SolverPackageError",
    "Status",
    "UnknownSolver",
    "__version__",
    "code_version",
    "available_solvers",
    "available_solvers_n",
    "bench_channels",
    "make_solver",
    "make_solver_n",
    "packed",
    "register_solver",
    "register_solver_n",
    "solve",
    "solve_n",
    "unregister_solver",
    "unregister_solver_n",
    "verdict",
    "verdict_n",
]

# public name -> the module that defines it (imported on first use)
_LAZY = {
    "packed": "solvers.packed",
    "verdict": "solvers.check",
    "BatchError": "solvers.errors",
    "InvalidProblem": "solvers.errors",
    "InvalidSettings": "solvers.errors",
    "SolverPackageError": "solvers.errors",
    "UnknownSolver": "solvers.errors",
    "FIELDS": "solvers.problem",
    "KKTResiduals": "solvers.problem",
    "Problem": "solvers.problem",
    "Solution": "solvers.problem",
    "Status": "solvers.problem",
    "SOLVER_NAMES": "solvers.registry",
    "available_solvers": "solvers.registry",
    "make_solver": "solvers.registry",
    "register_solver": "solvers.registry",
    "solve": "solvers.registry",
    "unregister_solver": "solvers.registry",
    # the n-channel problem (22n)
    "ProblemN": "solvers.nchannel",
    "SolutionN": "solvers.nchannel",
    "verdict_n": "solvers.check_n",
    "available_solvers_n": "solvers.registry_n",
    "make_solver_n": "solvers.registry_n",
    "register_solver_n": "solvers.registry_n",
    "solve_n": "solvers.registry_n",
    "unregister_solver_n": "solvers.registry_n",
    "ChannelTiming": "solvers.bench_n",
    "bench_channels": "solvers.bench_n",
}


def __getattr__(name: str) -> Any:
    """Import a public name's module on first use (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'solvers' has no attribute {name!r}")
    mod = importlib.import_module(module)
    value = mod if name == "packed" else getattr(mod, name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # what type checkers and IDEs see
    from solvers import packed
    from solvers.bench_n import ChannelTiming, bench_channels
    from solvers.check import verdict
    from solvers.check_n import verdict_n
    from solvers.errors import (
        BatchError,
        InvalidProblem,
        InvalidSettings,
        SolverPackageError,
        UnknownSolver,
    )
    from solvers.nchannel import ProblemN, SolutionN
    from solvers.problem import FIELDS, KKTResiduals, Problem, Solution, Status
    from solvers.registry import (
        SOLVER_NAMES,
        available_solvers,
        make_solver,
        register_solver,
        solve,
        unregister_solver,
    )
    from solvers.registry_n import (
        available_solvers_n,
        make_solver_n,
        register_solver_n,
        solve_n,
        unregister_solver_n,
    )
