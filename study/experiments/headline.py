"""The study's answer in numbers: every method's per-period computation in the same loop.

Each method runs the same stretch of the paper scenario in the Python loop, so every one is
timed the same way: one Python call per control period, the controller's whole computation
(guidance, governor and law, or the MPC's solve) between two clock reads. Each runs ``repeat``
times; per repeat the p50 and p99 of the per-period times are taken, and across repeats their
median and spread (min to max). The machine's load before and after decides whether the
timing verdicts (fits 100 Hz, fits 1 kHz: p99 within the period) can be trusted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from study.experiments.machine import timing_window
from study.model.scenario import Scenario
from study.sim.metrics import summarise_run
from study.sim.simulate import simulate
from study.sim.timing import control_time_stats

__all__ = ["METHODS", "MPC_CONFIGS", "Headline", "fastest_mpc", "measure"]

# (label, controller, governor solver or MPC configuration)
METHODS = (
    # the project's redesign of (23) (metric, multiplier gain, prescaling: solvers.pnn) and
    # the paper's network itself (D = I on the raw data, RK4: solvers.pnn_paper)
    ("PNN, the project's preconditioned network (design)", "proposed", "pnn"),
    ("the paper's network (23), D = I, RK4", "proposed", "pnn-paper"),
    ("exact oracle", "proposed", "exact"),
    # the conic solvers as a loop deploys them: one object, its data updated each period
    ("Clarabel, own API, object reused", "proposed", "clarabel-reuse"),
    ("QOCO, own API, object reused", "proposed", "qoco-reuse"),
    ("ECOS, generated code", "proposed", "ecosgen"),
    ("cvxpy + Clarabel", "proposed", "cvxpy-clarabel"),
    # the MPC as deployed (one Gauss-Newton QP per period, HPIPM), FATROP capped at [mpc]
    # fatrop_max_iter, acados's RTI (where `make acados` installed it) and the earlier
    # deployment (IPOPT capped at [mpc] rt_max_iter iterations), all on the same problem
    ("MPC, SQP real-time iteration (HPIPM)", "mpc", "rti"),
    ("MPC, FATROP capped at 10 iterations", "mpc", "fatrop"),
    ("MPC, acados SQP-RTI (HPIPM)", "mpc", "acados"),
    ("MPC, IPOPT capped at 10 iterations (earlier)", "mpc", "realtime"),
)
# the MPC configurations :func:`fastest_mpc` chooses among (the fastest that keeps the bounds
# and tracks as well); those this machine cannot run are left out of the table
MPC_CONFIGS = ("rti", "fatrop", "acados", "realtime")


@dataclass(frozen=True)
class Headline:
    """Every method's per-period times (:func:`measure`).

    Attributes
    ----------
    table : pandas.DataFrame
        One row per method: ``method``, ``controller``, ``which`` (solver or MPC
        configuration), ``p50_us``, ``p50_min_us``, ``p50_max_us``, ``p99_us``,
        ``p99_min_us``, ``p99_max_us`` (median, min and max over repeats of each repeat's
        :func:`~study.sim.timing.control_time_stats`), ``max_us``, ``max_rel_gap``,
        ``input_excess``, ``final_norm``, ``periods`` and ``budget_periods`` (the governor's
        periods, and those its network ended out of budget; NaN for the MPC), ``x_pnn`` (p50
        over the PNN's), ``fits_100Hz`` and ``fits_1kHz`` (p99 within the period, within 1 ms).
    timing : dict
        :func:`~study.experiments.machine.timing_window`'s record: cpu, cores, loads, reliable.
    duration_s : float
        Simulated seconds per repeat.
    repeat : int
        Repeats per method.
    """

    table: pd.DataFrame
    timing: dict
    duration_s: float
    repeat: int


def measure(sc: Scenario, duration: float = 20.0, repeat: int = 3, methods=METHODS) -> Headline:
    """Time every available method on ``duration`` s of ``sc``, ``repeat`` times each."""
    from solvers import available_solvers

    sc = sc.with_overrides({"simulation.duration": duration})
    have = set(available_solvers())
    rows = []
    with timing_window() as tw:
        for label, controller, which in methods:
            if controller == "proposed" and which not in have:
                continue
            if controller == "mpc":
                from study.control.mpc import check_mpc_available
                from study.errors import StudyError

                run_sc = sc.with_overrides({"mpc.solver": which})
                try:
                    check_mpc_available(run_sc)  # casadi, its plugins, acados's wheel
                except StudyError:
                    continue
                kw = {}
            else:
                run_sc, kw = sc, {"solver": which}
            p50s, p99s, maxs, gap, summary = [], [], [], math.nan, None
            periods = budget = math.nan
            for _ in range(repeat):
                run = simulate(run_sc, controller, loop="python", **kw)
                ct = control_time_stats(run.log)
                p50s.append(ct.p50_s)
                p99s.append(ct.p99_s)
                maxs.append(ct.max_s)
                summary = summarise_run(run)
            if controller == "proposed":
                gap = summary.governor.gap_max
                periods = len(run.log)
                budget = summary.governor.status_counts.get("budget", 0)
            exc = max(
                summary.input_violations.u.all.largest,
                summary.input_violations.q.all.largest,
            )
            rows.append(
                {
                    "method": label,
                    "controller": controller,
                    "which": which,
                    "p50_us": float(np.median(p50s) * 1e6),
                    "p50_min_us": float(np.min(p50s) * 1e6),
                    "p50_max_us": float(np.max(p50s) * 1e6),
                    "p99_us": float(np.median(p99s) * 1e6),
                    "p99_min_us": float(np.min(p99s) * 1e6),
                    "p99_max_us": float(np.max(p99s) * 1e6),
                    "max_us": float(np.max(maxs) * 1e6),
                    "max_rel_gap": gap,
                    "input_excess": exc,
                    "final_norm": summary.tracking.final_norm,
                    "periods": periods,
                    "budget_periods": budget,
                }
            )
    table = pd.DataFrame(rows)
    dt = sc.simulation.dt
    base = table.loc[table.which == "pnn", "p50_us"]
    ref = float(base.iloc[0]) if len(base) else math.nan
    table["x_pnn"] = table["p50_us"] / ref  # how many times the PNN's time
    table["fits_100Hz"] = table["p99_us"] <= dt * 1e6
    table["fits_1kHz"] = table["p99_us"] <= 1e3
    return Headline(table, tw, duration, repeat)


def fastest_mpc(table: pd.DataFrame, tol: float = 1e-9) -> str | None:
    """The MPC configuration of ``table`` with the smallest p50 among those that keep the
    input bounds (4) (largest excess within ``tol``) and end on the path as well as the best
    of them (final ||e|| within 10 %); None without an MPC row."""
    rows = table[table.which.isin(MPC_CONFIGS) & (table.controller == "mpc")]
    rows = rows[rows.input_excess <= tol]
    if not len(rows):
        return None
    best = float(rows.final_norm.min())
    rows = rows[rows.final_norm <= 1.1 * best]
    return str(rows.sort_values("p50_us").which.iloc[0])
