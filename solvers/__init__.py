"""The reference governor's problem (22) and its solvers; knows nothing of vehicles.

>>> from solvers import Problem, solve
>>> p = Problem(1, 0, 1, 0, u_c=3, u=0, q_c=4, q=0, lo_u=-10, hi_u=10, lo_q=-10, hi_q=10,
...             m_u=2, m_q=2, e_max=1)
>>> solve(p, "exact").status.value
'optimal'
"""

from solvers.errors import (
    BatchError,
    InvalidProblem,
    InvalidSettings,
    SolverPackageError,
    UnknownSolver,
)
from solvers.problem import FIELDS, KKTResiduals, Problem, Solution, Status
from solvers.registry import SOLVER_NAMES, available_solvers, make_solver, solve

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
    "available_solvers",
    "make_solver",
    "solve",
]
