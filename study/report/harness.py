"""The cross-validation's Markdown and files: ``auv-study compare``'s ``summary.md`` and tables.

:func:`render_summary` turns the harness's tables (:mod:`study.experiments.harness`) into the
summary: is each solver right, how accurate, how fast, does it fit the period, is the loop the
same. :func:`write_comparison` writes a :class:`~study.experiments.compare.Comparison` into
its folder. ``success_rate`` is :func:`study.experiments.scoring.succeeded`'s share.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from solvers.registry import solver_key
from study.experiments.compare import Comparison
from study.experiments.harness import offline_table
from study.experiments.scoring import SGM_SHIFT_US, SUCCESS_DEFINITION, TIME_LIMIT_S
from study.files import write_csv, write_text
from study.report.tables import fmt, markdown_table

__all__ = ["inloop_summary", "render_comparison", "render_summary", "write_comparison"]

# printed names of the timing columns: the external wall time first, the solver's own beside it
TIME_LABELS = {
    "time_p50_us": "external p50 µs",
    "time_p99_us": "external p99 µs",
    "time_sgm_us": "external sgm µs",
    "reported_p50_us": "solver-reported p50 µs",
}
_LOOP_LABELS = {"time_p50_us": "in-loop p50 µs", "time_p99_us": "in-loop p99 µs"}


def inloop_summary(loop: pd.DataFrame) -> pd.DataFrame:
    """Per solver over scenarios: largest deviation, median p50, largest p99, fits everywhere."""
    return (
        loop.groupby("solver", sort=False)
        .agg(
            scenarios=("scenario", "count"),
            max_deviation_m=("max_deviation_m", "max"),
            time_p50_us=("time_p50_us", "median"),
            time_p99_us=("time_p99_us", "max"),
            fits_1kHz=("fits_1kHz", "all"),
            fits_100Hz=("fits_100Hz", "all"),
            timing_reliable=("timing_reliable", "all"),
        )
        .reset_index()
    )


def render_summary(
    results: pd.DataFrame,
    loop: pd.DataFrame,
    eps: pd.DataFrame,
    dt: float,
    level: int = 1,
    width: int | None = None,
) -> str:
    """summary.md: is each solver right, how accurate, how fast, does it fit, same loop?

    Parameters
    ----------
    results, loop, eps : pandas.DataFrame
        :func:`~study.experiments.harness.offline` rows, :func:`~study.experiments.harness.in_loop`
        rows and :func:`~study.experiments.harness.eps_sweep`'s table.
    dt : float
        The control period (s).
    level : int
        Heading level of the title.
    width : int, optional
        Cut tables to this width (the terminal's).
    """
    h = "#" * level
    off = offline_table(results)
    default = off[(off.profile == "default")]
    narrow = default[
        [
            "solver",
            "mode",
            "success_rate",
            "status_right",
            "rel_gap_max",
            "time_p50_us",
            "time_p99_us",
            "reported_p50_us",
            "time_sgm_us",
        ]
    ].rename(columns=TIME_LABELS)
    loop_sum = inloop_summary(loop)
    unreliable = not bool(loop["timing_reliable"].all()) if len(loop) else False
    n_sc = results["scenario"].nunique()
    parts = [
        f"{h} Governor solvers: cross-validation",
        "",
        f"{len(results)} offline solves over {n_sc} scenario{'s' if n_sc != 1 else ''}; the "
        f"control period is {dt * 1e3:g} ms.",
        "",
        *([key, ""] if (key := solver_key(results["solver"].unique())) else []),
        f"{h}# Offline, default profile (tolerance 1e-6)",
        markdown_table(narrow, max_width=width, full="results.csv"),
        "",
        f"{SUCCESS_DEFINITION}; "
        "status_right: optimal on a feasible instance or infeasible on an infeasible one; "
        "external: the wall time of each solve call measured around it (the project's check "
        "excluded); solver-reported: the solver's own build + solve time, never trusted alone; "
        f"external sgm µs: shifted geometric mean (shift {SGM_SHIFT_US:g} µs), failures "
        f"charged {TIME_LIMIT_S * 1e3:g} ms.",
        "",
        f"{h}# Offline, every profile and mode",
        markdown_table(
            off[
                [
                    "solver",
                    "profile",
                    "mode",
                    "success_rate",
                    "status_right",
                    "time_p50_us",
                    "reported_p50_us",
                    "time_sgm_us",
                ]
            ].rename(columns=TIME_LABELS),
            max_width=width,
            full="results.csv",
        ),
        "",
        f"{h}# In the loop: same trajectory, fits the period (over scenarios)",
        markdown_table(
            loop_sum.drop(columns=["timing_reliable"]).rename(columns=_LOOP_LABELS),
            max_width=width,
            full="inloop.csv",
        ),
        "",
    ]
    if unreliable:
        parts += [
            "The machine's load exceeded its core count during some in-loop timings: "
            "the fits_* verdicts above are unreliable.",
            "",
        ]
    parts += [
        f"{h}# The PNN's real-time question: epsilon, warm against cold",
        markdown_table(
            eps[
                [
                    "epsilon",
                    "start",
                    "budget_steps",
                    "gap_p99",
                    "gap_max",
                    "budget_exhausted_share",
                    "final_norm",
                ]
            ],
            max_width=width,
            full="eps.csv",
        ),
        "",
        f"budget_steps: Euler steps of h = 0.5 that one control period gives the network "
        f"(dt / epsilon / h); the paper's epsilon is {fmt(1e-4)}.",
    ]
    return "\n".join(parts) + "\n"


def render_comparison(c: Comparison, level: int = 1, width: int | None = None) -> str:
    """:func:`render_summary` of a :class:`~study.experiments.compare.Comparison`."""
    return render_summary(c.offline, c.inloop, c.eps, c.dt, level, width)


def write_comparison(out: Path, c: Comparison, level: int = 1, width: int | None = None) -> str:
    """``results.csv``, ``inloop.csv``, ``eps.csv`` and ``summary.md`` into ``out``.

    Returns the summary's Markdown.
    """
    out = Path(out)
    write_csv(out / "results.csv", c.offline)
    write_csv(out / "inloop.csv", c.inloop)
    write_csv(out / "eps.csv", c.eps)
    text = render_comparison(c, level, width)
    write_text(out / "summary.md", text)
    return text
