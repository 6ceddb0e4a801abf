"""Timing and accuracy of every solver on the seeded instance set of :mod:`solvers.instances`.

For each solver and instance the solve is repeated and the fastest repetition kept (the least
disturbed by a shared machine). Time (``time_us``) is measured from outside: the wall time of
the back-end's ``solve()`` call (:attr:`~solvers.problem.Solution.wall_time_s`,
``time.perf_counter_ns`` around it), from a validated :class:`~solvers.problem.Problem` to the
answer, excluding the project's check. ``reported_us`` is the solver's own ``build_time_s +
solve_time_s``, shown beside it and never trusted alone (a plugin may report 0);
``call_us`` is the wall time of the whole checked call, the check included.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

import numpy as np
import pandas as pd

from solvers.instances import instance_set
from solvers.problem import Status
from solvers.registry import available_solvers, make_solver

__all__ = ["BENCH_VARIANTS", "run_benchmark", "summarise"]

# Rows of the benchmark beyond the registry defaults: (label, registry name, settings).
BENCH_VARIANTS: tuple[tuple[str, str, dict], ...] = (
    ("pnn-unscaled", "pnn", {"scaling": False, "max_iter": 20_000}),
)

# The reference integrator costs milliseconds to seconds a solve: it runs on a subset.
_SLOW = {"pnn-reference": 8}


def run_benchmark(
    n_per_case: int = 100,
    seed: int = 0,
    repeat: int = 3,
    solvers: Iterable[str] | None = None,
    progress: Callable[[Iterable], Iterable] | None = None,
) -> pd.DataFrame:
    """Solve the instance set with every solver; one long-format row per (solver, instance).

    Returns
    -------
    pandas.DataFrame
        Columns ``solver, case, instance, status, rel_gap, rel_violation, feasible,
        iterations, time_us, reported_us, call_us`` (module docstring): the check's relative
        gap and violation (where the status is optimal), and whether the oracle finds the
        instance feasible.
    """
    instances = instance_set(n_per_case, seed)
    labels = list(solvers) if solvers is not None else available_solvers()
    plan = [(name, name, {}) for name in labels]
    if solvers is None:
        plan += [v for v in BENCH_VARIANTS if v[1] in labels]
    exact = make_solver("exact")
    reference = [exact.solve(p) for _, p in instances]
    rows = []
    steps = progress(plan) if progress is not None else plan
    for label, name, settings in steps:
        solver = make_solver(name, **settings)
        solver.solve(instances[0][1])  # compile / canonicalise outside the timing
        keep = _SLOW.get(label)
        for k, (case, p) in enumerate(instances):
            if keep is not None and k % n_per_case >= keep:
                continue
            best, best_reported, best_call, sol = np.inf, np.inf, np.inf, None
            for _ in range(1 if keep else repeat):
                t0 = time.perf_counter_ns()
                sol = solver.solve(p)
                best_call = min(best_call, (time.perf_counter_ns() - t0) * 1e-9)
                best = min(best, sol.wall_time_s)
                best_reported = min(best_reported, sol.build_time_s + sol.solve_time_s)
            ref = reference[k]
            ok = sol.status is Status.OPTIMAL
            rows.append(
                (
                    label,
                    case,
                    k,
                    sol.status.value,
                    sol.rel_gap if ok else np.nan,
                    sol.rel_violation if ok else np.nan,
                    ref.ok,
                    sol.iterations,
                    best * 1e6,
                    best_reported * 1e6,
                    best_call * 1e6,
                )
            )
    return pd.DataFrame(
        rows,
        columns=[
            "solver",
            "case",
            "instance",
            "status",
            "rel_gap",
            "rel_violation",
            "feasible",
            "iterations",
            "time_us",
            "reported_us",
            "call_us",
        ],
    )


def summarise(results: pd.DataFrame) -> pd.DataFrame:
    """One row per solver: timing percentiles, accuracy, status correctness, ratios.

    ``median_us``, ``p95_us``, ``max_us`` are of the external time ``time_us``;
    ``reported_median_us`` is the median of the solver's own figure, beside it.

    ``x_pnn`` and ``x_cvxpy_clarabel`` are the median time of the PNN (of cvxpy-clarabel)
    over this solver's, measured in the same run: above 1 this solver is faster.
    ``status_right`` is the fraction of instances whose status is right: ``infeasible`` on
    infeasible ones, ``optimal`` (after the project's check) otherwise.
    """
    out = []
    for label, g in results.groupby("solver", sort=False):
        f = g[g["feasible"]]
        inf = g[~g["feasible"]]
        opt = g[g["status"] == "optimal"]
        right = (inf["status"] == "infeasible").sum() + (f["status"] == "optimal").sum()
        out.append(
            {
                "solver": label,
                "instances": len(g),
                "median_us": g["time_us"].median(),
                "p95_us": g["time_us"].quantile(0.95),
                "max_us": g["time_us"].max(),
                "reported_median_us": g["reported_us"].median(),
                "call_median_us": g["call_us"].median(),
                "iterations_median": g["iterations"].median(),
                "optimal_rate": (f["status"] == "optimal").mean() if len(f) else np.nan,
                "infeasible_detected": (inf["status"] == "infeasible").mean()
                if len(inf)
                else np.nan,
                "status_right": right / len(g),
                "max_rel_gap": opt["rel_gap"].max() if len(opt) else np.nan,
                "max_rel_violation": opt["rel_violation"].max() if len(opt) else np.nan,
            }
        )
    table = pd.DataFrame(out)
    for col, ref_name in (("x_pnn", "pnn"), ("x_cvxpy_clarabel", "cvxpy-clarabel")):
        base = table.loc[table["solver"] == ref_name, "median_us"]
        ref = float(base.iloc[0]) if len(base) else np.nan
        table[col] = ref / table["median_us"]
    return table
