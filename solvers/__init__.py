"""The reference governor's problem (22) and its solvers; knows nothing of vehicles.

``Problem`` validates the data, every back-end sits behind one ``solve`` signature, and every
answer passes the project's own check (:mod:`solvers.check`) before a caller sees its status.
The packed layout of (22) (:mod:`solvers.packed`) is the contract with compiled callers.

>>> from solvers import Problem, solve
>>> p = Problem(1, 0, 1, 0, u_c=3, u=0, q_c=4, q=0, lo_u=-10, hi_u=10, lo_q=-10, hi_q=10,
...             m_u=2, m_q=2, e_max=1)
>>> solve(p, "exact").status.value
'optimal'
"""

from solvers._version import code_version, configure_numba_cache

configure_numba_cache()  # before any kernel is defined  # noqa: E402

from solvers import packed  # noqa: E402
from solvers.check import verdict  # noqa: E402
from solvers.errors import (  # noqa: E402
    BatchError,
    InvalidProblem,
    InvalidSettings,
    SolverPackageError,
    UnknownSolver,
)
from solvers.problem import FIELDS, KKTResiduals, Problem, Solution, Status  # noqa: E402
from solvers.registry import (  # noqa: E402
    SOLVER_NAMES,
    available_solvers,
    make_solver,
    register_solver,
    solve,
    unregister_solver,
)

__version__ = "0.2.0"

__all__ = [
    "FIELDS",
    "SOLVER_NAMES",
    "BatchError",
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
    "make_solver",
    "packed",
    "register_solver",
    "solve",
    "unregister_solver",
    "verdict",
]
