"""Cross-validation harness: the governor problem across solvers, offline and in the loop.

* capture: every governor instance of a closed-loop run (proposed controller, PNN governor);
* offline: captured instances solved by every solver, cold and (PNN) warm-started from the
  previous step's solution, under three accuracy profiles;
* in the loop: each scenario run with each solver as the governor's;
* the PNN's real-time question: the loop run for epsilon from 1e-2 to 1e-5, warm and cold.

Results are long-format tables; :func:`summary_markdown` turns them into ``summary.md``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable

import numpy as np
import pandas as pd

from solvers import Status, make_solver
from study.metrics import summarise_run
from study.scenario import Scenario
from study.simulate import simulate

__all__ = ["PROFILES", "RESULT_DTYPES", "capture", "closed_loop_benchmark", "eps_sweep",
           "in_loop", "offline", "shifted_geomean", "summary_markdown"]  # fmt: skip

def _conic_settings(t: float, pnn_tol: float) -> dict:
    """Each solver's settings for a target tolerance t (the PNN's residual tolerance apart)."""
    clarabel = {"tol_gap_abs": t, "tol_gap_rel": t, "tol_feas": t}
    return {"pnn": {"tol": pnn_tol}, "clarabel": clarabel, "cvxpy-clarabel": clarabel,
            "cvxpy-ecos": {"abstol": t, "reltol": t, "feastol": t},
            "cvxpy-scs": {"eps_abs": t, "eps_rel": t}}  # fmt: skip


# Accuracy profiles: the tolerance a success must meet (primal, dual, objective gap) and each
# solver's settings mapped to it (solvers asked for 10x tighter than the high target).
PROFILES: dict[str, dict] = {
    "default": {"tol": 1e-6, "settings": {}},
    "high": {"tol": 1e-9, "settings": _conic_settings(1e-10, pnn_tol=1e-13)},
    "low": {"tol": 1e-3, "settings": _conic_settings(1e-3, pnn_tol=1e-4)},
}

HARNESS_SOLVERS = ("exact", "pnn", "clarabel", "cvxpy-clarabel", "cvxpy-ecos", "cvxpy-scs")

RESULT_DTYPES = {
    "scenario": "string", "solver": "string", "profile": "string", "mode": "string",
    "instance": "int64", "status": "string", "status_right": "bool", "success": "bool",
    "objective_gap": "float64", "primal_residual": "float64", "dual_residual": "float64",
    "complementarity": "float64", "iterations": "int64", "solve_time_s": "float64",
}  # fmt: skip


def capture(sc: Scenario) -> list:
    """Every governor instance of the scenario's closed loop with the PNN governor."""
    instances: list = []
    simulate(sc, "proposed", solver="pnn", capture=instances)
    return instances


def offline(sc_name: str, instances: list, solvers: Iterable[str], stride: int,
            progress: Callable | None = None) -> pd.DataFrame:  # fmt: skip
    """Every ``stride``-th captured instance solved by every solver under every profile."""
    exact = make_solver("exact")
    picks = list(range(stride, len(instances), stride))
    refs = {k: exact.solve(instances[k][0]) for k in picks}
    prev = {k: exact.solve(instances[k - 1][0]) for k in picks}
    rows = []
    plan = [(s, pr) for s in solvers for pr in PROFILES]
    for name, profile in (progress(plan) if progress else plan):
        tol = PROFILES[profile]["tol"]
        solver = make_solver(name, **PROFILES[profile]["settings"].get(name, {}))
        solver.solve(instances[0][0])
        modes = ("cold", "warm") if name == "pnn" else ("cold",)
        for mode in modes:
            for k in picks:
                p, ref = instances[k][0], refs[k]
                w = (prev[k].rho, prev[k].y) if mode == "warm" and prev[k].ok else None
                s = solver.solve(p, w) if w is not None else solver.solve(p)
                ok = s.status is Status.OPTIMAL
                if ok:
                    r = p.kkt_residuals(s.rho, s.y if math.isfinite(s.y) else 0.0)
                    gap = abs(s.objective - ref.objective) / max(1.0, abs(ref.objective))
                    prim, dual, comp = r.primal, r.dual, r.complementarity
                else:
                    gap = prim = dual = comp = math.nan
                right = (ok and ref.ok and gap <= tol) or (
                    s.status is Status.INFEASIBLE and not ref.ok)
                success = bool(ok and gap <= tol and prim <= tol and dual <= tol)
                rows.append((sc_name, name, profile, mode, k, s.status.value, right, success,
                             gap, prim, dual, comp, s.iterations,
                             s.build_time_s + s.solve_time_s))  # fmt: skip
    return pd.DataFrame(rows, columns=list(RESULT_DTYPES)).astype(RESULT_DTYPES)


def in_loop(sc: Scenario, solvers: Iterable[str]) -> pd.DataFrame:
    """The scenario run with each solver as the governor's; deviation from the exact run."""
    # the exact-governor run is the reference trajectory (run once even if listed)
    logs = {name: simulate(sc, "proposed", solver=name)
            for name in dict.fromkeys(("exact", *solvers))}
    ref = logs["exact"][["x", "z"]].to_numpy()
    rows = []
    for name in solvers:
        log = logs[name]
        s = summarise_run(log, sc.name, "proposed", sc.disturbance.seed)
        t = log["governor_time_s"].dropna().to_numpy()[1:]  # the first call loads kernels
        dev = float(np.nanmax(np.abs(log[["x", "z"]].to_numpy() - ref)))
        rows.append({"scenario": sc.name, "solver": name, "max_deviation_m": dev,
                     "final_norm": s["tracking"]["final_norm"],
                     "max_input_excess_feasible": s["governor"]["max_input_excess_when_feasible"],
                     "gap_to_exact_max": s["governor"]["gap_to_exact_max"],
                     "time_p50_us": float(np.percentile(t, 50) * 1e6),
                     "time_p99_us": float(np.percentile(t, 99) * 1e6),
                     "time_max_us": float(t.max() * 1e6),
                     "fits_1kHz": bool(np.percentile(t, 99) <= 1e-3),
                     "fits_100Hz": bool(np.percentile(t, 99) <= 1e-2)})  # fmt: skip
    return pd.DataFrame(rows)


def eps_sweep(sc: Scenario, eps_values=(1e-2, 1e-3, 1e-4, 1e-5)) -> pd.DataFrame:
    """The loop with the PNN for each epsilon, warm (the paper's running network) and cold."""
    rows = []
    for eps in eps_values:
        for warm in (True, False):
            run = dataclasses.replace(sc, governor=dataclasses.replace(
                sc.governor, epsilon=eps, warm=warm, solver="pnn"))  # fmt: skip
            log = simulate(run, "proposed")
            s = summarise_run(log, sc.name, "proposed", sc.disturbance.seed)
            gap = log["governor_gap"].to_numpy()
            st = log["governor_status"]
            budget = max(1, round(sc.simulation.dt / eps / 0.5))
            rows.append({"epsilon": eps, "start": "warm" if warm else "cold",
                         "budget_steps": budget,
                         "gap_median": float(np.nanmedian(gap)),
                         "gap_p99": float(np.nanpercentile(gap, 99)),
                         "gap_max": float(np.nanmax(gap)),
                         "budget_exhausted_share": float((st == "budget").mean()),
                         "iterations_p99": float(np.percentile(log["governor_iterations"], 99)),
                         "final_norm": s["tracking"]["final_norm"],
                         "max_input_excess_feasible":
                             s["governor"]["max_input_excess_when_feasible"]})  # fmt: skip
    return pd.DataFrame(rows)


def closed_loop_benchmark(sc: Scenario, repeat: int = 3) -> dict:
    """The proposed loop (PNN governor) against the ESO-only loop, in the same process.

    Fastest of ``repeat`` runs each; the governor's overhead is the ratio of wall times.
    """
    import time

    best = {}
    for controller in ("proposed", "eso"):
        simulate(sc, controller)  # load compiled kernels outside the timing
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            simulate(sc, controller)
            times.append(time.perf_counter() - t0)
        best[controller] = min(times)
    d = sc.simulation.duration
    return {"scenario": sc.name, "duration_s": d, "proposed_wall_s": best["proposed"],
            "eso_wall_s": best["eso"], "overhead_ratio": best["proposed"] / best["eso"],
            "proposed_sim_s_per_s": d / best["proposed"], "eso_sim_s_per_s": d / best["eso"]}


def shifted_geomean(x: np.ndarray, shift: float) -> float:
    """exp(mean(log(x + shift))) - shift, as qpbenchmark computes it (shift in x's units)."""
    x = np.asarray(x, float)
    return float(np.exp(np.mean(np.log(x + shift))) - shift)


def offline_table(results: pd.DataFrame) -> pd.DataFrame:
    """Per solver, profile and mode (over all scenarios): the headline offline figures."""
    rows = []
    for (solver, profile, mode), g in results.groupby(["solver", "profile", "mode"], sort=False):
        t = g["solve_time_s"].to_numpy() * 1e6
        rows.append({"solver": solver, "profile": profile, "mode": mode, "instances": len(g),
                     "success_rate": g["success"].mean(), "status_right": g["status_right"].mean(),
                     "gap_max": g["objective_gap"].max(), "primal_max": g["primal_residual"].max(),
                     "dual_max": g["dual_residual"].max(),
                     "complementarity_max": g["complementarity"].max(),
                     "iterations_median": g["iterations"].median(),
                     "time_median_us": np.median(t), "time_p95_us": np.percentile(t, 95),
                     "time_max_us": t.max(), "time_sgm_us": shifted_geomean(t, 1.0)})  # fmt: skip
    return pd.DataFrame(rows)


def summary_markdown(results: pd.DataFrame, loop: pd.DataFrame, eps: pd.DataFrame,
                     dt: float) -> str:  # fmt: skip
    """summary.md: is each solver right, how accurate, how fast, does it fit, same loop?"""
    off = offline_table(results)
    mapping = pd.DataFrame([{"profile": p, "tolerance": v["tol"],
                             **{s: str(v["settings"].get(s, "defaults")) for s in HARNESS_SOLVERS
                                if s != "exact"}} for p, v in PROFILES.items()])  # fmt: skip
    loop_sum = loop.groupby("solver", sort=False).agg(
        scenarios=("scenario", "count"), max_deviation_m=("max_deviation_m", "max"),
        worst_final_norm=("final_norm", "max"),
        max_input_excess=("max_input_excess_feasible", "max"),
        time_p50_us=("time_p50_us", "median"), time_p99_us=("time_p99_us", "max"),
        time_max_us=("time_max_us", "max"), fits_1kHz=("fits_1kHz", "all"),
        fits_100Hz=("fits_100Hz", "all")).reset_index()  # fmt: skip
    parts = [
        "# Governor solvers: cross-validation", "",
        f"{len(results)} offline solves over {results['scenario'].nunique()} scenarios; the "
        f"control period is {dt * 1e3:g} ms.", "",
        "## Accuracy profiles and each solver's settings", mapping.to_markdown(index=False), "",
        "## Offline: right, accurate, fast (per solver, profile and start)",
        off.to_markdown(index=False, floatfmt=".3g"), "",
        "success: optimal with objective gap, primal and dual residual within the profile's "
        "tolerance; status_right: optimal within tolerance, or infeasible where exact says so; "
        "time_sgm_us: shifted geometric mean, shift 1 us.", "",
        "## In the loop: same trajectory, fits the period (over scenarios)",
        loop_sum.to_markdown(index=False, floatfmt=".3g"), "",
        "## In the loop, per scenario", loop.to_markdown(index=False, floatfmt=".3g"), "",
        "## The PNN's real-time question: epsilon, warm against cold (paper scenario)",
        eps.to_markdown(index=False, floatfmt=".3g"), "",
        "budget_steps: Euler steps of h = 0.5 that one control period gives the network "
        "(dt / epsilon / h).",
    ]
    return "\n".join(parts) + "\n"
