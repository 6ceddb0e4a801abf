"""How a solve is scored: the one definition of success, and qpbenchmark's time statistic.

Success follows qpbenchmark (a solver "solves" a problem when it returns a solution whose
residuals and duality gap are within the settings' tolerances), judged by the project's own
check (:mod:`solvers.check`) rather than by the back-end's word:

    a solve **succeeds** at tolerance ``tol`` when its status, after the project's check, is
    ``optimal`` or ``inaccurate`` (it returned a point) and that point's relative violation
    and relative gap (:class:`solvers.problem.Solution` ``rel_violation``, ``rel_gap``) are
    both at most ``tol``.

An instance without a feasible point can therefore never be a success (as in qpbenchmark, whose
success rate counts solutions found); whether a solver's status was right, infeasibility
included, is a separate column (``status_right``) where a table shows it. Every table's
``success_rate`` is the share of solves that succeed by this rule.

Times: the shifted geometric mean charges every failed solve the time limit
:data:`TIME_LIMIT_S` (qpbenchmark's convention), with shift :data:`SGM_SHIFT_US`.
"""

from __future__ import annotations

import numpy as np

from solvers import Solution, Status

__all__ = [
    "SGM_SHIFT_US",
    "SUCCESS_DEFINITION",
    "TIME_LIMIT_S",
    "shifted_geomean",
    "status_right",
    "succeeded",
]

# A failed solve is charged this much time in the shifted geometric mean: the control period,
# since an answer that never comes is as useless as one that takes the whole period.
TIME_LIMIT_S = 0.01
# qpbenchmark's shift, in the unit of the times (here microseconds).
SGM_SHIFT_US = 10.0
# The rule in one sentence, for table captions.
SUCCESS_DEFINITION = (
    "success: the solver returned a point (status optimal or inaccurate after the project's "
    "check) whose relative violation and relative gap are both within the profile's tolerance; "
    "an infeasible instance is never a success"
)


def succeeded(sol: Solution, tol: float) -> bool:
    """Whether ``sol`` is a success at tolerance ``tol`` (the module's definition)."""
    got = sol.status in (Status.OPTIMAL, Status.INACCURATE)
    return bool(got and sol.rel_violation <= tol and sol.rel_gap <= tol)


def status_right(sol: Solution, feasible: bool) -> bool:
    """``optimal`` on a feasible instance, or ``infeasible`` on one without a feasible point."""
    return (sol.status is Status.OPTIMAL and feasible) or (
        sol.status is Status.INFEASIBLE and not feasible
    )


def shifted_geomean(x: np.ndarray, shift: float) -> float:
    """exp(mean(log(x + shift))) - shift, as qpbenchmark computes it (shift in x's units)."""
    x = np.asarray(x, float)
    return float(np.exp(np.mean(np.log(x + shift))) - shift)
