"""``auv-study report``: the whole study regenerated into a folder (``reports/`` by default).

Three steps, each testable on its own:

* :func:`compute` runs every part of the study and writes its figures and tables into a working
  folder, returning a :class:`ReportData` of numbers (no text);
* :func:`render` turns a ReportData into the Markdown of ``index.md``: every sentence is built
  from the numbers it states, every verdict from a stated rule;
* :func:`publish` writes ``index.md``, ``index.html`` (Python-Markdown) and the folder's
  ``.gitignore`` (per-solve and per-run raw tables stay out of version control: they change with
  every run's timings).

:func:`build_report` does all three in a folder built aside and swapped in
(:func:`study.files.replace_folder`): a failure leaves the previous report as it was, and a
folder that is not an earlier report is never replaced.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import platform
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import pandas as pd

from solvers.registry import HISTORY_DEPENDENT, solver_key
from solvers.verify import VerifyResult
from study.experiments.campaign import CampaignResult
from study.experiments.claimrun import ClaimsResult
from study.experiments.claims import RATE_RULE, Claim, Kind, evaluate_claims
from study.experiments.compare import Comparison
from study.experiments.headline import Headline, fastest_mpc
from study.experiments.sensitivity import Sensitivity
from study.experiments.testset import TestSet, TestsetRun
from study.files import replace_folder, write_csv, write_text
from study.model.scenario import Scenario
from study.report.analysis_figures import Analysis
from study.report.campaign import claims_table, hold_rates, write_campaign
from study.report.figures import COLOURS, CONTROLLER_NAMES, new_figure, save, style
from study.report.harness import render_comparison, write_comparison
from study.report.progress import Progress
from study.report.sensitivity import render_body as render_sensitivity_body
from study.report.sensitivity import write_sensitivity
from study.report.tables import fmt, interval_text, markdown_table
from study.report.testset import render_export, render_run, write_testset
from study.sim.metrics import error_norm, jsonable, summarise_run
from study.sim.simulate import simulate

__all__ = [
    "MARKER",
    "STAGES",
    "Figures",
    "ReportData",
    "build_report",
    "compute",
    "publish",
    "render",
]

MARKER = ".auv-study-report"
NOTES_FILE = Path(__file__).resolve().parents[1] / "reproduction_notes.md"
STAGES = (
    "closed loops",
    "MPC",
    "analyses",
    "claims over seeds",
    "headline timing",
    "solver benchmark",
    "verify",
    "cross-validation",
    "campaigns",
    "sensitivity",
    "test set",
    "scenarios",
    "document",
)
# raw tables: per solve or per run, with timings: regenerated, not committed
_IGNORED = (
    "compare/results.csv",
    "compare/units/",
    "campaigns/*/runs.parquet/",
    "testset/instances.csv",
    "solver_benchmark_long.csv",
    "sensitivity/sensitivity.csv",
    "claims/runs.parquet/",
)
# Seeds of the report's claims (auv-study claims defaults to 100 as well) and of each
# sensitivity cell; --quick uses a few of each.
# The sensitivity study costs cells x seeds draws (0.2-0.3 s each here): the report runs 5
# seeds per cell on a 3-point grid (ends and middle) and bisects from there, to stay near its
# 10 minutes (10 seeds took 4.4 min alone); `auv-study sensitivity` defaults to 20 seeds on a
# 5-point grid (19 min here).
REPORT_CLAIM_SEEDS = 100
REPORT_SENSITIVITY_SEEDS = 5
REPORT_SENSITIVITY_GRID = 3


@dataclass(frozen=True)
class Figures:
    """The figures drawn into the report's folder: ``(name, caption)`` each, by section."""

    paper: tuple[tuple[str, str], ...]  # section 4: the paper's Figs. 3-9
    analysis: tuple[tuple[str, str], ...]  # section 7: python-control's analyses
    mpc: tuple[tuple[str, str], ...]  # section 6: against MPC (empty without CasADi)


@dataclass(frozen=True)
class ReportData:
    """The numbers of one report (all that :func:`render` needs), one record per part.

    Attributes
    ----------
    quick : bool
        Shortened runs (``--quick``).
    scenario : Scenario
        The paper scenario as run (``--set`` applied; 40 s with ``quick``).
    summaries : dict
        Controller -> :func:`study.sim.metrics.summarise_run` record (JSON-ready): proposed,
        eso, pi, and mpc and mpc-oracle when CasADi is installed.
    claims : tuple of Claim
        :func:`study.experiments.claims.evaluate_claims`'s verdicts on the scenario's own
        seed: C1 to C11 and the checks K1 to K3.
    claim_rates : ClaimsResult
        :func:`study.experiments.claimrun.run_claims`: the same over many seeds.
    analysis : Analysis
        :func:`study.report.analysis_figures.analyse_scenario` of the scenario.
    figures : Figures
        Every figure drawn, by section.
    headline : Headline
        :func:`study.experiments.headline.measure`: every method in the same loop.
    bench : pandas.DataFrame
        :func:`solvers.benchmark.summarise` of the seeded instance set.
    loop_bench : dict
        :func:`study.experiments.harness.closed_loop_benchmark`'s record.
    verify : VerifyResult
        :func:`solvers.verify.run_verify` on random and adversarial problems.
    comparison : Comparison
        :func:`study.experiments.compare.run_compare` (cross-validation).
    campaigns : dict
        Campaign name -> :class:`~study.experiments.campaign.CampaignResult`.
    sensitivity : Sensitivity
        :func:`study.experiments.sensitivity.run_sensitivity`.
    testset : TestSet
        :func:`study.experiments.testset.export`: the instances exported.
    testset_run : TestsetRun
        :func:`study.experiments.testset.run` on them with the default solvers.
    scenarios : pandas.DataFrame
        Every shipped scenario with the proposed and ESO-based controllers (scenarios.csv).
    environment : pandas.DataFrame
        ``item``, ``value``: Python, platform, CPU, load, date, command, package versions.
    mpc_ipopt : dict or None
        The IPOPT reference run's summary (None without CasADi).
    argv : tuple of str
        The command's arguments.
    """

    quick: bool
    scenario: Scenario
    summaries: dict[str, dict]
    claims: tuple[Claim, ...]
    claim_rates: ClaimsResult
    analysis: Analysis
    figures: Figures
    headline: Headline
    bench: pd.DataFrame
    loop_bench: dict
    verify: VerifyResult
    comparison: Comparison
    campaigns: dict[str, CampaignResult]
    sensitivity: Sensitivity
    testset: TestSet
    testset_run: TestsetRun
    scenarios: pd.DataFrame
    environment: pd.DataFrame
    mpc_ipopt: dict | None = None
    argv: Sequence[str] = field(default=())


# -- figures ------------------------------------------------------------------------------------
def _window(ax, sc) -> None:
    d = sc.disturbance
    if d.step_end > d.step_start:
        ax.axvspan(d.step_start, d.step_end, color="0.88", zorder=0, label="sudden changes")


def _paper_figures(sc, runs: dict, folder: Path) -> list[tuple[str, str]]:
    out = []
    p = runs["proposed"].log
    with style():
        fig, ax = new_figure(6.4, 3.4)
        ax.plot(p.x_d, p.z_d, "k--", lw=1, label="desired path")
        for c, run in runs.items():
            ax.plot(run.log.x, run.log.z, color=COLOURS[c], label=CONTROLLER_NAMES[c])
        ax.invert_yaxis()
        ax.set(xlabel=r"$x$ (m)", ylabel=r"$z$ (m, down)", title="Fig. 3: path following")
        ax.legend()
        save(fig, folder, "fig3_path")
    x0, z0 = float(p.x.iloc[0]), float(p.z.iloc[0])
    xd, zd = float(p.x_d.iloc[0]), float(p.z_d.iloc[0])
    gap = math.hypot(x0 - xd, z0 - zd)
    th = math.degrees(float(p.theta_e.iloc[0]))
    out.append(
        (
            "fig3_path",
            "The vehicle's path with each controller against the desired path "
            f"({sc.path.kind}; the paper's Fig. 3). Every run starts at x = {x0:.3g} m, "
            f"z = {z0:.3g} m; the path starts at x = {xd:.3g} m, z = {zd:.3g} m, "
            f"{gap:.2g} m away, with a pitch error of {th:.2g} degrees.",
        )
    )
    with style():
        fig, axs = new_figure(6.4, 4.8, rows=3, sharex=True)
        for ax, col, lab in zip(
            axs,
            ("x_e", "z_e", "theta_e"),
            (r"$x_e$ (m)", r"$z_e$ (m)", r"$\theta_e$ (rad)"),
            strict=True,
        ):
            _window(ax, sc)
            ax.plot(p.t, p[col])
            ax.set(ylabel=lab)
        axs[-1].set(xlabel=r"$t$ (s)")
        axs[0].set_title("Fig. 4: path-following errors (proposed)")
        save(fig, folder, "fig4_errors")
    s = summarise_run(runs["proposed"])
    out.append(
        (
            "fig4_errors",
            f"Errors of the proposed controller (Fig. 4). ||e|| enters the "
            f"{s.tracking.band} band at {fmt(s.tracking.time_to_band_s)} s and "
            f"ends at {fmt(s.tracking.final_norm)}; the grey band is the sudden-change "
            f"window.",
        )
    )
    with style():
        fig, axs = new_figure(6.4, 4.0, rows=2, sharex=True)
        for ax, ch, lab in zip(
            axs, ("u", "q"), (r"$\sigma_u$ (m/s$^2$)", r"$\sigma_q$ (rad/s$^2$)"), strict=True
        ):
            _window(ax, sc)
            ax.plot(p.t, p[f"sigma_{ch}"], label=r"$\sigma$ (true, nominal masses)")
            ax.plot(p.t, p[f"sigma_{ch}_hat"], "--", label=r"$\hat\sigma$ (ESO)")
            ax.set(ylabel=lab)
        axs[0].legend(loc="upper right")
        axs[-1].set(xlabel=r"$t$ (s)")
        axs[0].set_title("Fig. 5: total uncertainty and its estimate")
        save(fig, folder, "fig5_sigma")
    out.append(
        (
            "fig5_sigma",
            f"The total uncertainty (12), with the nominal masses, against "
            f"the ESO's estimate (Fig. 5): relative RMS error after 5 s "
            f"{fmt(s.eso.u.relative)} (surge), {fmt(s.eso.q.relative)} "
            f"(pitch).",
        )
    )
    with style():
        fig, axs = new_figure(6.4, 4.4, rows=2, sharex=True)
        for ax, ch, lab in zip(axs, ("u", "q"), (r"$u$ (m/s)", r"$q$ (rad/s)"), strict=True):
            _window(ax, sc)
            ax.plot(p.t, p[f"{ch}_c"], lw=0.8, label="commanded (9)")
            ax.plot(p.t, p[f"{ch}_o"], label="governor output")
            ax.plot(p.t, p[ch], label="actual")
            if ch == "u":
                ax.axhline(sc.bounds.u_upper, color="r", ls=":", label="bounds (20)")
                ax.axhline(sc.bounds.u_lower, color="r", ls=":")
            else:
                ax.plot(p.t, p.q_upper, "r:", label="bounds (20)")
                ax.plot(p.t, p.q_lower, "r:")
            ax.set(ylabel=lab)
        axs[0].legend(ncol=2, loc="lower right")
        axs[-1].set(xlabel=r"$t$ (s)")
        axs[0].set_title("Fig. 6: commanded, optimal and actual speeds")
        save(fig, folder, "fig6_speeds")
    v, gov = s.velocity, s.governor
    cmd_excess = max(v.u_c.transient.largest, v.q_c.transient.largest)
    gov_excess = max(gov.max_u_o_excess_of_20_when_feasible, gov.max_q_o_excess_of_20_when_feasible)
    out.append(
        (
            "fig6_speeds",
            f"Commanded (9), governor and actual speeds (Fig. 6). The "
            f"commands leave the velocity bounds (20) by up to {fmt(cmd_excess)}"
            f" in the first 10 s; the governor's output by {fmt(gov_excess)}"
            f" on solved steps.",
        )
    )
    with style():
        fig, ax = new_figure(6.4, 3.4)
        _window(ax, sc)
        for c, run in runs.items():
            L = run.log
            ax.semilogy(
                L.t,
                error_norm(L.x_e, L.z_e, L.theta_e) + 1e-12,
                color=COLOURS[c],
                label=CONTROLLER_NAMES[c],
            )
        ax.axhline(0.05, color="k", lw=0.6, ls=":", label="band 0.05")
        ax.set(xlabel=r"$t$ (s)", ylabel=r"$\|e\|$ (m, rad)", title="Fig. 7: error norms")
        ax.legend(ncol=2)
        save(fig, folder, "fig7_error_norms")
    tb = {c: summarise_run(r).tracking.time_to_band_s for c, r in runs.items()}
    out.append(
        (
            "fig7_error_norms",
            "Error norms of the three controllers (Fig. 7); time to "
            "the band: "
            + ", ".join(f"{CONTROLLER_NAMES[c]} {fmt(t)} s" for c, t in tb.items())
            + ".",
        )
    )
    for no, ch, unit in ((8, "u", "N"), (9, "q", "N m")):
        with style():
            fig, axs = new_figure(6.4, 4.8, rows=2, sharex=True)
            for k, ax in enumerate(axs):
                _window(ax, sc)
                for c, run in runs.items():
                    ax.plot(
                        run.log.t,
                        run.log[f"tau_{ch}"],
                        color=COLOURS[c],
                        lw=0.8,
                        label=CONTROLLER_NAMES[c],
                    )
                ax.plot(p.t, p[f"tau_{ch}_max"], "r:", label="bounds (4)")
                ax.plot(p.t, p[f"tau_{ch}_min"], "r:")
                if k == 1:  # zoom on the bounds: the lower panel keeps the detail
                    lim = 1.6 * max(abs(p[f"tau_{ch}_max"]).max(), abs(p[f"tau_{ch}_min"]).max())
                    ax.set_ylim(-lim, lim)
                ax.set(ylabel=rf"$\tau_{ch}$ ({unit})")
            axs[0].set_title(
                f"Fig. {no}: input " + rf"$\tau_{ch}$" + " (top: full range; "
                "bottom: near the bounds)"
            )
            axs[0].legend(ncol=2, loc="upper right")
            axs[-1].set(xlabel=r"$t$ (s)")
            save(fig, folder, f"fig{no}_tau_{ch}")
        exc = {
            c: getattr(summarise_run(r).input_violations, ch).all.largest for c, r in runs.items()
        }
        out.append(
            (
                f"fig{no}_tau_{ch}",
                f"The {'surge' if ch == 'u' else 'pitch'} input of "
                f"the three controllers (Fig. {no}), with the bounds (4). The upper panel "
                f"shows the whole excursion, the lower one the bounds: largest excess "
                + ", ".join(f"{CONTROLLER_NAMES[c]} {fmt(x)} {unit}" for c, x in exc.items())
                + ".",
            )
        )
    return out


def _mpc_figure(sc, runs: dict, folder: Path) -> tuple[str, str]:
    with style():
        fig, axs = new_figure(6.4, 4.4, rows=2, sharex=True)
        for c, run in runs.items():
            L = run.log
            axs[0].semilogy(
                L.t,
                error_norm(L.x_e, L.z_e, L.theta_e) + 1e-12,
                color=COLOURS.get(c),
                label=CONTROLLER_NAMES.get(c, c),
            )
            axs[1].plot(L.t, L.tau_q, color=COLOURS.get(c), lw=0.8)
        p = runs["proposed"].log
        axs[1].plot(p.t, p.tau_q_max, "r:", label="bounds (4)")
        axs[1].plot(p.t, p.tau_q_min, "r:")
        axs[0].set(ylabel=r"$\|e\|$ (m, rad)", title="Governor and network against MPC")
        axs[1].set(xlabel=r"$t$ (s)", ylabel=r"$\tau_q$ (N m)")
        axs[0].legend()
        save(fig, folder, "mpc_vs_governor")
    return (
        "mpc_vs_governor",
        "Error norm and pitch input of the proposed controller, the MPC "
        "(real-time configuration) and the MPC predicting with the true model.",
    )


# -- compute --------------------------------------------------------------------------------
def _env(extra: dict) -> pd.DataFrame:
    from study.experiments.machine import machine

    m = machine()
    rows = [
        ("python", sys.version.split()[0]),
        ("platform", platform.platform()),
        ("cpu", m["cpu"]),
        ("cores", str(m["cores"])),
        ("load average (1 min) at the end", fmt(m["load_1min"])),
        ("date (UTC)", _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M")),
        ("command", " ".join(["auv-study", *extra.get("argv", [])])),
    ]
    for pkg in (
        "numpy",
        "scipy",
        "pandas",
        "control",
        "cvxpy",
        "clarabel",
        "qoco",
        "ecos",
        "scs",
        "cvxpygen",
        "casadi",
        "numba",
        "dask",
        "distributed",
        "pyarrow",
        "matplotlib",
        "markdown",
    ):
        try:
            rows.append((pkg, metadata.version(pkg)))
        except metadata.PackageNotFoundError:
            rows.append((pkg, "not installed"))
    return pd.DataFrame(rows, columns=["item", "value"])


def _closed_loops(sc: Scenario, work: Path, extra: Sequence[str] = ()) -> tuple[dict, dict, list]:
    """The paper's three controllers (and any ``extra`` registered ones) on the scenario:
    runs, summaries, the figures of Sec. IV (the three)."""
    paper = ("proposed", "eso", "pi")
    runs = {c: simulate(sc, c) for c in dict.fromkeys((*paper, *extra))}
    summaries = {c: summarise_run(r) for c, r in runs.items()}
    figs = _paper_figures(sc, {c: runs[c] for c in paper}, work)
    write_csv(work / "controllers.csv", _controllers_table(summaries), float_format="%.6g")
    return runs, summaries, figs


def _mpc(sc: Scenario, proposed, work: Path, quick: bool) -> tuple[dict, dict | None, list]:
    """The MPC and its oracle (summaries), IPOPT's reference, the figure; none without CasADi."""
    summaries: dict = {}
    mpc_runs = {}
    try:
        import casadi  # noqa: F401

        msc = sc.with_overrides({"simulation.duration": 5.0}) if quick else sc
        for c in ("mpc", "mpc-oracle"):
            mpc_runs[c] = simulate(msc, c)
            summaries[c] = summarise_run(mpc_runs[c])
        isc = msc.with_overrides(
            {
                "mpc.solver": "ipopt",
                "simulation.duration": min(msc.simulation.duration, 2.0 if quick else 30.0),
            }
        )
        ipopt = summarise_run(simulate(isc, "mpc"))
        mpc_fig = [_mpc_figure(sc, {"proposed": proposed, **mpc_runs}, work)]
    except ImportError:
        ipopt, mpc_fig = None, []
    return summaries, ipopt, mpc_fig


def _analyses(sc: Scenario, summaries: dict, work: Path, quick: bool):
    """python-control's analyses (and their figures) and the claims' verdicts."""
    from study.report.analysis_figures import analyse_scenario, write_figures

    an = analyse_scenario(sc, quick=quick)
    an_figs = write_figures(an, work)
    write_text(work / "analysis.json", json.dumps(an.record, indent=2) + "\n")
    claims = evaluate_claims(summaries, an.record)
    write_csv(work / "claims.csv", pd.DataFrame([c.__dict__ for c in claims]))
    return an, an_figs, claims


def _claim_rates(overrides: Sequence[str], work: Path, quick: bool) -> ClaimsResult:
    """The claims over seeds (``auv-study claims``) into ``work/claims``."""
    from study.experiments.claimrun import run_claims
    from study.report.claims import write_claims

    folder = work / "claims"
    folder.mkdir()
    over = list(overrides)
    if quick:
        over.append("simulation.duration=40.0")
    result = run_claims("paper", folder, over, seeds=5 if quick else REPORT_CLAIM_SEEDS)
    write_claims(folder, result)
    return result


def _headline(sc: Scenario, work: Path, quick: bool) -> Headline:
    from study.experiments.headline import measure

    # 10 s (the transient, where the governor works hardest) x 2 repeats: at 20 s x 3 the MPC
    # rows alone cost a minute of wall time
    head = measure(sc, duration=2.0 if quick else 10.0, repeat=2)
    write_csv(work / "timing.csv", head.table, float_format="%.6g")
    return head


def _solver_benchmark(sc: Scenario, work: Path, quick: bool) -> tuple[pd.DataFrame, dict]:
    """The seeded instance set's benchmark, and the closed-loop benchmark."""
    from solvers.benchmark import run_benchmark, summarise
    from study.experiments.harness import closed_loop_benchmark

    long = run_benchmark(20 if quick else 100, 0, 1 if quick else 3)
    bench = summarise(long)
    write_csv(work / "solver_benchmark.csv", bench, float_format="%.6g")
    write_csv(work / "solver_benchmark_long.csv", long)
    loop = closed_loop_benchmark(sc, repeat=2 if quick else 5)
    write_text(work / "loop_benchmark.json", json.dumps(jsonable(loop), indent=2) + "\n")
    return bench, loop


def _verify(work: Path, quick: bool):
    from solvers.verify import run_verify
    from study.experiments.harness import HARNESS_SOLVERS

    ver = run_verify(
        1000 if quick else 10_000, 0, [s for s in HARNESS_SOLVERS], 200 if quick else 1000
    )
    write_csv(work / "verify.csv", ver.table, float_format="%.6g")
    return ver


def _cross_validation(work: Path, sets: dict, quick: bool) -> Comparison:
    from study.experiments.compare import run_compare
    from study.experiments.harness import HARNESS_SOLVERS
    from study.model.scenario import load_scenario

    # one scenario, its first 40 s (the transient and the sudden changes), keeps the report
    # near 10 minutes; `auv-study compare` runs every scenario in full
    names = ["paper"]
    scen = [load_scenario(n, {**sets, "simulation.duration": 40.0}) for n in names]
    result = run_compare(work / "compare", scen, list(HARNESS_SOLVERS), quick, True)
    write_comparison(work / "compare", result, level=3)
    return result


def _campaigns(work: Path, quick: bool) -> dict[str, CampaignResult]:
    from study.experiments.campaign import load_spec, run_campaign

    camps = {}
    for name, runs_n in (
        ("paper-mc", 8 if quick else 300),  # the spec's 1000 with `auv-study campaign`
        ("paths-and-bounds", 6 if quick else 150),  # the spec's 300
    ):
        spec = load_spec(name, runs=runs_n)
        folder = work / "campaigns" / name
        folder.mkdir(parents=True)
        camps[name] = run_campaign(spec, folder)
        write_campaign(folder, camps[name])
    return camps


def _sensitivity(sc: Scenario, sets: dict, work: Path, quick: bool) -> Sensitivity:
    from study.experiments.sensitivity import run_sensitivity
    from study.model.scenario import load_scenario

    (work / "sensitivity").mkdir()
    result = run_sensitivity(
        sc if not quick else load_scenario("paper", sets),
        quick=quick,
        seeds=2 if quick else REPORT_SENSITIVITY_SEEDS,
        grid_points=REPORT_SENSITIVITY_GRID,
    )
    write_sensitivity(work / "sensitivity", result)
    return result


def _testset(work: Path, quick: bool) -> tuple[TestSet, TestsetRun]:
    from study.experiments import testset

    folder = work / "testset"
    folder.mkdir()
    # one period in 20 keeps the report near 10 minutes; `testset export` keeps one in 10
    exported = testset.export(quick=quick, stride=None if quick else 20)
    write_testset(folder, exported)
    solved = testset.run(folder, testset.DEFAULT_SOLVERS)
    write_csv(folder / "results.csv", solved.results, float_format="%.6g")
    return exported, solved


def _scenarios(sets: dict, work: Path, quick: bool) -> pd.DataFrame:
    """Every shipped scenario with the proposed and ESO-based controllers."""
    from study.experiments.analysis import vehicle_at_cruise
    from study.model.scenario import load_scenario, scenario_names

    scen_rows = []
    for name in scenario_names():
        s_ = load_scenario(name, sets)
        if quick:
            s_ = s_.with_overrides({"simulation.duration": 20.0})
        possible = vehicle_at_cruise(s_)["physically_possible"]
        for c in ("proposed", "eso"):
            sm = summarise_run(simulate(s_, c))
            scen_rows.append(
                {
                    "scenario": name,
                    "controller": CONTROLLER_NAMES[c],
                    "possible": possible,
                    "final_norm": sm.tracking.final_norm,
                    "time_to_band_s": sm.tracking.time_to_band_s,
                    "tau_u_excess_N": sm.input_violations.u.all.largest,
                    "tau_q_excess_Nm": sm.input_violations.q.all.largest,
                    "diverged_at_s": sm.diverged_at_s,
                }
            )
    scen_df = pd.DataFrame(scen_rows)
    write_csv(work / "scenarios.csv", scen_df, float_format="%.6g")
    return scen_df


def compute(
    work: Path,
    quick: bool = False,
    overrides: Sequence[str] = (),
    progress: Progress | None = None,
    controllers: Sequence[str] = (),
) -> ReportData:
    """Run every part of the study, stage by stage; figures and tables go into ``work``.

    ``controllers`` are registered controllers run beside the paper's three on the scenario
    (section 5's table and ``controllers.csv``).
    """
    from study.model.scenario import load_scenario, parse_overrides

    prog = progress or Progress("report", STAGES, enabled=False)
    sets = parse_overrides(overrides)
    sc = load_scenario("paper", sets)
    if quick:
        sc = sc.with_overrides({"simulation.duration": 40.0})
    with prog.stage("closed loops"):
        runs, summaries, figs = _closed_loops(sc, work, controllers)
    with prog.stage("MPC"):
        mpc_summaries, ipopt, mpc_fig = _mpc(sc, runs["proposed"], work, quick)
        summaries.update(mpc_summaries)
    with prog.stage("analyses"):
        an, an_figs, claims = _analyses(sc, summaries, work, quick)
    with prog.stage("claims over seeds"):
        rates = _claim_rates(overrides, work, quick)
    with prog.stage("headline timing"):
        head = _headline(sc, work, quick)
    with prog.stage("solver benchmark"):
        bench, loop = _solver_benchmark(sc, work, quick)
    with prog.stage("verify"):
        ver = _verify(work, quick)
    with prog.stage("cross-validation"):
        comparison = _cross_validation(work, sets, quick)
    with prog.stage("campaigns"):
        camps = _campaigns(work, quick)
    with prog.stage("sensitivity"):
        sens = _sensitivity(sc, sets, work, quick)
    with prog.stage("test set"):
        exported, solved = _testset(work, quick)
    with prog.stage("scenarios"):
        scen_df = _scenarios(sets, work, quick)
    argv = tuple(sys.argv[1:])
    return ReportData(
        quick=quick,
        scenario=sc,
        summaries=summaries,
        claims=tuple(claims),
        claim_rates=rates,
        analysis=an,
        figures=Figures(paper=tuple(figs), analysis=tuple(an_figs), mpc=tuple(mpc_fig)),
        headline=head,
        bench=bench,
        loop_bench=loop,
        verify=ver,
        comparison=comparison,
        campaigns=camps,
        sensitivity=sens,
        testset=exported,
        testset_run=solved,
        scenarios=scen_df,
        environment=_env({"argv": list(argv)}),
        mpc_ipopt=ipopt,
        argv=argv,
    )


def _controllers_table(summaries: dict) -> pd.DataFrame:
    rows = []
    for c, s in summaries.items():
        tr, v, a = s.tracking, s.input_violations, s.actuator
        rows.append(
            {
                "controller": CONTROLLER_NAMES.get(c, c),
                "final_norm": tr.final_norm,
                "time_to_band_s": tr.time_to_band_s,
                "norm_iae": tr.norm_iae,
                "tau_u_excess_N": v.u.all.largest,
                "tau_q_excess_Nm": v.q.all.largest,
                "tau_u_excess_window_N": v.u.window.largest,
                "tau_q_excess_window_Nm": v.q.window.largest,
                "tau_q_rms_above_1hz_Nm": a.q.rms_above_1hz,
                "tau_q_rms_slew_Nm_s": a.q.rms_slew,
                "tau_q_at_bound_share": a.q.at_bound_share,
                "eso_rel_error_u": s.eso.u.relative,
                "eso_rel_error_q": s.eso.q.relative,
                "control_time_p50_us": (s.control_time.p50_s or 0) * 1e6,
                "control_time_p99_us": (s.control_time.p99_s or 0) * 1e6,
            }
        )
    return pd.DataFrame(rows)


# -- render ---------------------------------------------------------------------------------
_SHORT = {
    "C1": "path tracked",
    "C2": "errors to a small neighbourhood",
    "C3": "ESO estimates sigma, also in 20-30 s",
    "C4": "commands break (20) in the transient",
    "C5": "governor acts in 20-30 s",
    "C6": "PI, ESO-based faster transients",
    "C7": "ESO-based beats PI",
    "C8": "steady states alike",
    "C9": "PI, ESO-based break (4)",
    "C10": "computation affordable",
    "C11": "Theorem 1 bounds hold",
    "K1": "governor output inside (20)",
    "K2": "proposed inputs inside (4)",
    "K3": "gains follow the guideline",
}


def _images(items) -> list[str]:
    out = []
    for name, caption in items:
        out += [f"![{name}]({name}.png)", "", f"*{caption}* ([SVG]({name}.svg))", ""]
    return out


def _timing(d: ReportData):
    """The headline table, the timing window's record, whether it is reliable, the PNN's row."""
    h = d.headline.table
    tw = d.headline.timing
    return h, tw, bool(tw["reliable"]), h[h.which == "pnn"].iloc[0]


def _paper_network(h: pd.DataFrame, solve: float | None) -> str:
    """The paper's network (23) itself, in the loop and offline: one clause of the answer."""
    r = h[h.which == "pnn-paper"]
    if not len(r):
        return ""
    r = r.iloc[0]
    from solvers.pnn_paper import STEP

    return (
        f"; the paper's network (23) itself (D = I on the raw data, RK4 at h = {STEP:g}) takes "
        f"{fmt(solve)} us a problem, ends {int(r.budget_periods)} of {int(r.periods)} loop "
        f"periods out of budget and its answers are within {fmt(r.max_rel_gap)}"
    )


def _first_screen(d: ReportData) -> list[str]:
    """Title, the answer in one paragraph, the methods' table and the claims: 26 lines."""
    h, tw, reliable, pnn = _timing(d)
    ts = d.testset_run.results
    ts = ts[(ts.profile == "default") & (ts["mode"] == "cold")].set_index("solver")
    solve_pnn = float(ts.loc["pnn", "p50_us"]) if "pnn" in ts.index else float("nan")

    def solve_us(which):
        """The test set's offline time; none for the in-loop variants that keep one object
        (their figure is the loop time, like the MPC's)."""
        if which in HISTORY_DEPENDENT:
            return None
        return float(ts.loc[which, "p50_us"]) if which in ts.index else None

    def versus(which, label):
        """'Nx faster than X' or 'N times X's time', from the same run's solver times."""
        r = h[h.which == which]
        if not len(r):
            return None
        theirs = solve_us(which)
        mine = solve_pnn
        if theirs is None:  # the MPC: its per-period time against the PNN's, in the loop
            theirs, mine = float(r.p50_us.iloc[0]), float(pnn.p50_us)
        q = theirs / mine
        return f"{fmt(q)}x faster than {label}" if q >= 1 else f"{fmt(1 / q)}x {label}'s time"

    # the governor against the fastest MPC that keeps the bounds and tracks as well, named
    mpc_best = fastest_mpc(h)
    rows = []
    for which in ("pnn", "pnn-paper", "exact", "clarabel-reuse", "ecosgen", "rti", "realtime"):
        r = h[h.which == which]
        if not len(r):
            continue
        r = r.iloc[0]
        sol = solve_us(which)
        rows.append(
            {
                "method": r.method,
                "solve p50 (µs)": sol,
                "loop p50 (us)": r.p50_us,
                "loop p99 (us)": r.p99_us,
                "time / PNN's": (sol / solve_pnn) if sol is not None else r.p50_us / pnn.p50_us,
                "fits 100 Hz": bool(r.fits_100Hz) if reliable else "unreliable",
                "fits 1 kHz": bool(r.fits_1kHz) if reliable else "unreliable",
                "max rel. gap": r.max_rel_gap,
            }
        )
    comparisons = [
        c
        for c in (
            versus("exact", "the exact oracle"),
            versus("clarabel-reuse", "Clarabel's own API (one object updated, whole periods)"),
            versus("ecosgen", "ECOS generated code"),
            versus("cvxpy-clarabel", "cvxpy"),
            *(
                [versus(mpc_best, f"nonlinear MPC ({MPC_NAMES.get(mpc_best, mpc_best)})")]
                if mpc_best
                else []
            ),
        )
        if c
    ]
    return [
        "# What is a neural-network governor worth? AUV path following under constraints",
        "The question of Peng, Wang and Han (2019), tested in the 10 ms loop of the paper "
        "scenario: the PNN governor (the project's preconditioned network, a redesign of the "
        f"paper's (23)) solves a period's problem in {fmt(solve_pnn)} us (p50 "
        f"over the test set; a whole control period takes {fmt(pnn.p50_us)} us, p99 "
        f"{fmt(pnn.p99_us)} us, in the Python loop), its answers within "
        f"{fmt(pnn.max_rel_gap)} of the certified optimum: "
        + ", ".join(comparisons)
        + _paper_network(h, solve_us("pnn-paper"))
        + "; solve times are each solver's call timed from outside (its own figure is in "
        "the test set's table) on the same instances, loop times every "
        f"method's whole period measured the same way in one run on {tw['cpu']} "
        f"({tw['cores']} cores, load {fmt(tw['load_before'])} -> {fmt(tw['load_after'])}"
        f"{'' if reliable else ': timing verdicts unreliable'}). " + _claims_sentence(d),
        "",
        markdown_table(pd.DataFrame(rows)),
        "",
        markdown_table(_claims_rows(d)),
    ]


def _claims_sentence(d: ReportData) -> str:
    """How the paper's claims fare over the seeds, in one sentence from the rates."""
    cr = d.claim_rates
    rates = [r for r in cr.rates if r.kind is Kind.CLAIM]
    n = {
        v: [r.id for r in rates if r.verdict == v] for v in ("holds", "partly", "depends", "fails")
    }
    parts = [
        f"{len(n['holds'])} hold",
        f"{len(n['partly'])} hold partly on nearly every seed"
        + (f" ({', '.join(n['partly'])})" if n["partly"] else ""),
        f"{len(n['depends'])} depend on the seed"
        + (f" ({', '.join(n['depends'])})" if n["depends"] else ""),
        f"{len(n['fails'])} fail" + (f" ({', '.join(n['fails'])})" if n["fails"] else ""),
    ]
    return (
        f"Of the paper's {len(rates)} claims, each decided on {cr.seeds} disturbance seeds by "
        f"the rules of section 3 and judged on its hold rate ({RATE_RULE}): "
        + ", ".join(parts)
        + ". What holds by construction is checked apart (K1-K3, section 3)."
    )


def _claims_rows(d: ReportData) -> pd.DataFrame:
    """The first screen's claims: the verdict over the seeds, the rate, the own seed."""
    return pd.DataFrame(
        [
            {
                "claim": f"{r.id}: {_SHORT.get(r.id, r.text)}",
                f"over {r.n} seeds": r.verdict,
                "hold rate [95 %]": interval_text(r.rate, r.ci_low, r.ci_high),
                f"seed {d.claim_rates.own_seed}": r.seed_verdict or "–",
                "rests on (that seed)": r.seed_figure or "–",
            }
            for r in d.claim_rates.rates
            if r.kind is Kind.CLAIM
        ]
    )


def _colophon(d: ReportData) -> list[str]:
    """How the report was made, and its sections."""
    sc = d.scenario
    return [
        "",
        "Regenerated by `auv-study report`"
        + (" --quick (shortened runs: numbers are not the study's)" if d.quick else "")
        + f"; paper scenario "
        f"{sc.simulation.duration:g} s at {1 / sc.simulation.dt:g} Hz, disturbance seed "
        f"{sc.disturbance.seed}. Sections: 1 timing, 2 reproduction notes, 3 set-up and "
        "claims, 4 figures of Sec. IV, 5 controllers, 6 against MPC, 7 analyses, "
        "8 solvers, 9 campaigns, 10 sensitivity, 11 scenarios, 12 environment.",
        "",
    ]


def _section_timing(d: ReportData) -> list[str]:
    """Section 1. How the timings were taken."""
    h, tw, reliable, pnn = _timing(d)
    doc: list[str] = []
    t = h.copy()
    t["p50 spread (us)"] = [
        f"{fmt(a)}-{fmt(b)}" for a, b in zip(t.p50_min_us, t.p50_max_us, strict=True)
    ]
    t["p99 spread (us)"] = [
        f"{fmt(a)}-{fmt(b)}" for a, b in zip(t.p99_min_us, t.p99_max_us, strict=True)
    ]
    compiled_us = d.loop_bench["per_period"]["proposed"]["p50_us"]
    doc += [
        "## 1. How the timings were taken",
        "",
        f"Each method ran {fmt(d.headline.duration_s)} s of the paper scenario "
        f"{d.headline.repeat} times in the Python loop (one call per control period, the "
        "controller's whole computation between two clock reads); per repeat the p50 and "
        "p99 of the per-period times, across repeats their median (first screen) and "
        f"range (below). CPU: {tw['cpu']}, {tw['cores']} cores; 1-minute load "
        f"{fmt(tw['load_before'])} before, {fmt(tw['load_after'])} after. "
        + (
            "The load stayed within the core count: the fits verdicts stand."
            if reliable
            else "The load exceeded the core count: the fits verdicts are "
            "unreliable and shown as such."
        ),
        "",
        markdown_table(
            t[
                [
                    "method",
                    "p50 spread (us)",
                    "p99 spread (us)",
                    "max_us",
                    "input_excess",
                    "final_norm",
                    "budget_periods",
                ]
            ]
        ),
        "",
        f"([timing.csv](timing.csv)) In the compiled loop the PNN governor's whole step "
        f"costs {fmt(compiled_us)} us (p50), {fmt(float(pnn.p50_us) / compiled_us)}x less "
        "than in the Python loop above; the compiled proposed loop runs "
        f"{fmt(d.loop_bench['proposed_compiled_sim_s_per_s'])} simulated s per wall s, "
        f"{fmt(d.loop_bench['compiled_speedup'])}x the Python loop.",
        "",
    ]
    return doc


def _section_notes(d: ReportData) -> list[str]:
    """Section 2. Reproduction notes."""
    doc: list[str] = []
    doc += ["## 2. Reproduction notes", "", NOTES_FILE.read_text().split("-->\n", 1)[1], ""]
    return doc


def _section_setup(d: ReportData) -> list[str]:
    """Section 3. The set-up, and the claims as verdicts."""
    sc = d.scenario
    doc: list[str] = []
    veh = d.analysis.vehicle
    g = d.summaries["proposed"].governor
    ch = d.analysis.channels
    doc += [
        "## 3. The set-up, and the claims as verdicts",
        "",
        f"**Vehicle.** {veh['label']}: at the path speed {fmt(veh['path_speed_mps'])} m/s "
        f"its pitch dynamics are {'stable' if veh['pitch_stable'] else 'unstable'} "
        f"(damping ratio {fmt(veh['pitch_damping_ratio'])}, period "
        f"{fmt(veh['pitch_period_s'])} s); holding the path needs up to "
        f"{fmt(veh['path_moment_max_Nm'])} N m, and in the sudden-change window, with the "
        f"pitch step to cancel too, {fmt(veh['window_moment_max_Nm'])} N m "
        f"({veh['window_moment_share_of_bound']:.0%} of it), against tau_q_max = "
        f"{fmt(veh['tau_q_max_at_cruise_Nm'])} N m: the scenario is "
        f"{'physically possible' if veh['physically_possible'] else 'not physically possible'}"
        ".",
        "",
        f"**Governor.** Weights lam1/lam2 = {fmt(sc.governor.lam1_q / sc.governor.lam2_q)}: "
        f"the proposed law acts with k_u = {fmt(ch['u']['effective_gain'])} and k_q = "
        f"{fmt(ch['q']['effective_gain'])} when nothing binds (nominal "
        f"{fmt(ch['u']['gain'])}, {fmt(ch['q']['gain'])}). The energy bound "
        f"{fmt(sc.governor.e_max)} J is active in {fmt(100 * g.energy_active_share)} % of "
        f"the periods; some constraint moves the answer in "
        f"{fmt(100 * g.constraint_active_share)} %. Statuses: "
        + ", ".join(f"{k} {v}" for k, v in g.status_counts.items())
        + ".",
        "",
        f"**Claims.** Each claim is decided per disturbance seed by the rule beside it; "
        f"below, the verdicts of this run (seed {sc.disturbance.seed}; "
        "[claims.csv](claims.csv)). Over "
        f"{d.claim_rates.seeds} seeds ([claims/claims.md](claims/claims.md), "
        "[claims/claims.json](claims/claims.json)) a claim holds if the Wilson 95 % interval "
        "of its hold rate starts at 0.9 or above, holds partly if that of its rate of holds "
        "or partly does, fails if the latter ends at 0.5 or below, and otherwise depends on "
        "the seed.",
        "",
        markdown_table(
            pd.DataFrame(
                [
                    {"claim": c.id, "rule": c.rule, "verdict": c.verdict, "figure": c.figure}
                    for c in d.claims
                    if c.kind is Kind.CLAIM
                ]
            )
        ),
        "",
        "**Checks that hold by construction.** Counted over the same seeds so that a broken "
        "construction shows; they are not evidence for the paper's claims.",
        "",
        markdown_table(_checks_rows(d)),
        "",
    ]
    return doc


def _checks_rows(d: ReportData) -> pd.DataFrame:
    from study.experiments.claims import CHECK_WHY

    return pd.DataFrame(
        [
            {
                "check": f"{r.id}: {r.text}",
                "why by construction": CHECK_WHY.get(r.id, ""),
                "rule": r.rule,
                f"over {r.n} seeds": f"{r.holds} / {r.partly} / {r.fails} (holds / partly / fails)",
                f"seed {d.claim_rates.own_seed}": r.seed_figure or "–",
            }
            for r in d.claim_rates.rates
            if r.kind is Kind.CHECK
        ]
    )


def _section_figures(d: ReportData) -> list[str]:
    """Section 4. The figures of Sec. IV."""
    doc: list[str] = []
    doc += ["## 4. The figures of Sec. IV", "", *_images(d.figures.paper)]
    return doc


def _section_controllers(d: ReportData) -> list[str]:
    """Section 5. The controllers side by side."""
    doc: list[str] = []
    ctab = _controllers_table(d.summaries)
    doc += [
        "## 5. The controllers side by side",
        "",
        markdown_table(
            ctab[
                [
                    "controller",
                    "final_norm",
                    "time_to_band_s",
                    "tau_u_excess_N",
                    "tau_q_excess_Nm",
                    "tau_q_rms_above_1hz_Nm",
                    "eso_rel_error_q",
                ]
            ]
        ),
        "",
        "Actuator realism is measured after the transient and the sudden changes: RMS of "
        "the pitch moment above 1 Hz, RMS slew and the share of time on a bound are in "
        "[controllers.csv](controllers.csv) with the other columns.",
        "",
    ]
    return doc


# the MPC back-ends as the report names them
MPC_NAMES = {
    "rti": "SQP real-time iteration, HPIPM",
    "realtime": "IPOPT capped at 10 iterations",
    "ipopt": "IPOPT to convergence",
}


def _section_mpc(d: ReportData) -> list[str]:
    """Section 6. Governor and network against MPC (when CasADi is installed)."""
    sc = d.scenario
    doc: list[str] = []
    if "mpc" in d.summaries:
        m, mo = d.summaries["mpc"], d.summaries["mpc-oracle"]
        p = d.summaries["proposed"]
        rows = []
        for label, s, tuning in (
            ("proposed (governor + PNN)", p, "lam1, lam2, E_max, epsilon"),
            (
                f"MPC ({MPC_NAMES.get(sc.mpc.solver, sc.mpc.solver)})",
                m,
                "9 weights, horizon, grid, solver settings ([mpc] of paper.toml)",
            ),
            ("MPC with the true model (oracle)", mo, "as MPC"),
        ):
            rows.append(
                {
                    "method": label,
                    "final ||e||": s.tracking.final_norm,
                    "to band (s)": s.tracking.time_to_band_s,
                    "input excess": max(
                        s.input_violations.u.all.largest,
                        s.input_violations.q.all.largest,
                    ),
                    "velocity excess": max(s.velocity.u.all.largest, s.velocity.q.all.largest),
                    "p99 time (ms)": (s.control_time.p99_s or 0) * 1e3,
                    "tuning values": tuning,
                }
            )
        mp = m.mpc
        doc += [
            "## 6. Governor and network against MPC",
            "",
            "The MPC follows the path by multiple shooting with the same knowledge as the "
            "proposed controller (nominal masses, the ESO's sigma_hat held over the "
            "horizon) and the same bounds: (4), (20) and the energy bound of (22), the "
            "velocity and energy bounds softened by an exact penalty; its cost penalises "
            "the inputs against the steady input that holds the path (offset-free). "
            f"{sc.mpc.horizon} x {sc.mpc.dt_pred:g} s horizon; back-end "
            f"{MPC_NAMES.get(sc.mpc.solver, sc.mpc.solver)}. The oracle variant predicts "
            "with the hidden hydrodynamics and masses plus an offset-free disturbance "
            "estimate (the ESO's sigma_hat less what the true model explains): what a "
            "perfect model would buy, not a practical controller. Times are per "
            f"period, against the {sc.simulation.dt * 1e3:g} ms period.",
            "",
            markdown_table(pd.DataFrame(rows)),
            "",
            f"The MPC's slacks were active in {mp.slack_active_steps} periods "
            f"(largest {fmt(mp.slack_max)}); statuses "
            + ", ".join(f"{k} {v}" for k, v in mp.status_counts.items())
            + f"; iterations p50 {fmt(mp.iterations_p50)}, at most {mp.iterations_max}"
            + (
                f"; preparation p50 {fmt(mp.prep_time_p50_s * 1e3)} ms, feedback p50 "
                f"{fmt(mp.feedback_time_p50_s * 1e3)} ms (p99 "
                f"{fmt(mp.feedback_time_p99_s * 1e3)} ms)"
                if mp.prep_time_p50_s is not None and mp.feedback_time_p50_s is not None
                else ""
            )
            + f"; kinetic energy above E_max in {mp.energy_excess_steps} periods (largest "
            f"{fmt(mp.energy_max)} J)."
            + (
                f" IPOPT to convergence on the same problem (the reference, "
                f"{fmt(d.mpc_ipopt.steps * sc.simulation.dt)} s): p99 "
                f"{fmt((d.mpc_ipopt.control_time.p99_s or 0) * 1e3)} ms per period."
                if d.mpc_ipopt
                else ""
            ),
            "",
            *_images(d.figures.mpc),
        ]
    return doc


def _section_analyses(d: ReportData) -> list[str]:
    """Section 7. python-control analyses."""
    doc: list[str] = []
    from study.report.analysis_figures import format_analysis

    doc += [
        "## 7. python-control analyses",
        "",
        format_analysis(d.analysis, level=3, wide=True),
        "",
        *_images(d.figures.analysis),
    ]
    return doc


def _section_solvers(d: ReportData) -> list[str]:
    """Section 8. The governor problem across solvers."""
    doc: list[str] = []
    b = d.bench
    v = d.verify.table
    doc += [
        "## 8. The governor problem across solvers",
        "",
        "### Benchmark on a seeded instance set",
        "",
        "Median wall time of each solver's call, measured around it (the project's check "
        "excluded), over 600 instances (100 per active-set case, infeasible and badly "
        "scaled ones included), the solver's own reported median beside it; x_pnn is the "
        "PNN's median over this solver's, from the same run."
        + "".join(f" {k}." for k in [solver_key(b["solver"])] if k),
        "",
        markdown_table(
            b[
                [
                    "solver",
                    "median_us",
                    "p95_us",
                    "reported_median_us",
                    "x_pnn",
                    "max_rel_gap",
                    "optimal_rate",
                    "infeasible_detected",
                ]
            ].rename(
                columns={
                    "median_us": "external p50 µs",
                    "p95_us": "external p95 µs",
                    "reported_median_us": "solver-reported p50 µs",
                }
            )
        ),
        "",
        "([solver_benchmark.csv](solver_benchmark.csv))",
        "",
        "### verify: random and adversarial problems, judged independently",
        "",
        f"{d.verify.instances} problems (governor-like, badly scaled, every field from "
        "1e-12 to 1e12, degenerate, infeasible); the slower solvers get the first "
        f"{int(v.instances.min())}. A wrong 'optimal' is an answer the independent judge "
        "finds infeasible or suboptimal beyond twice the check's tolerance.",
        "",
        markdown_table(
            v[
                [
                    "solver",
                    "instances",
                    "optimal",
                    "wrong_optimal",
                    "false_infeasible",
                    "borderline",
                    "crashes",
                ]
            ]
        ),
        "",
        render_comparison(d.comparison, level=3),
        "",
        "### The public test set",
        "",
        render_export(d.testset, "testset") + ".",
        "",
        render_run(d.testset_run, "testset", level=4),
        "",
    ]
    return doc


def _section_campaigns(d: ReportData) -> list[str]:
    """Section 9. Campaigns under uncertainty."""
    doc: list[str] = []
    doc += ["## 9. Campaigns under uncertainty", ""]
    for name, result in d.campaigns.items():
        stats = result.statistics
        doc += [
            f"### {name}: {stats['runs']} runs",
            "",
            markdown_table(hold_rates(stats, display_names=True)),
            "",
            *(
                [
                    "The paper's claims decided on each draw (the rules of section 3; "
                    "verdict on the rate as on the first screen):",
                    "",
                    markdown_table(ct),
                    "",
                ]
                if (ct := claims_table(stats)) is not None
                else []
            ),
            f"Details, quantiles and the parameters tied to failures: "
            f"[campaigns/{name}/summary.md](campaigns/{name}/summary.md).",
            "",
            f"![{name} ECDF](campaigns/{name}/ecdf.png)",
            "",
            f"*Empirical CDFs of the largest input excess and the final error over the "
            f"{stats['runs']} runs of {name}, per controller.*",
            "",
        ]
    return doc


def _section_sensitivity(d: ReportData) -> list[str]:
    """Section 10. Which conclusions hinge on which choice."""
    doc: list[str] = []
    doc += [
        "## 10. Which conclusions hinge on which choice",
        "",
        render_sensitivity_body(d.sensitivity),
        "",
    ]
    return doc


def _section_scenarios(d: ReportData) -> list[str]:
    """Section 11. Every shipped scenario."""
    doc: list[str] = []
    doc += [
        "## 11. Every shipped scenario",
        "",
        markdown_table(d.scenarios),
        "",
        "([scenarios.csv](scenarios.csv))",
        "",
    ]
    return doc


def _section_environment(d: ReportData) -> list[str]:
    """Section 12. Environment."""
    doc: list[str] = []
    doc += ["## 12. Environment", "", markdown_table(d.environment), ""]
    return doc


# The document, in order: the first screen, then one function per numbered section.
_PARTS = (
    _first_screen,
    _colophon,
    _section_timing,
    _section_notes,
    _section_setup,
    _section_figures,
    _section_controllers,
    _section_mpc,
    _section_analyses,
    _section_solvers,
    _section_campaigns,
    _section_sensitivity,
    _section_scenarios,
    _section_environment,
)


def render(d: ReportData) -> str:
    """The Markdown of index.md, from the numbers of ``d`` only (one function per section)."""
    return "\n".join(line for part in _PARTS for line in part(d)) + "\n"


# -- publish ----------------------------------------------------------------------------------
_HTML = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<style>
body {{ font-family: system-ui, sans-serif; max-width: 60rem; margin: 2rem auto;
        padding: 0 1rem; line-height: 1.45; color: #222; }}
table {{ border-collapse: collapse; margin: 1rem 0; font-size: 0.9rem; display: block;
         overflow-x: auto; }}
th, td {{ border: 1px solid #ccc; padding: 0.25rem 0.5rem; }}
th {{ background: #f3f3f3; }}
img {{ max-width: 100%; }}
code {{ background: #f5f5f5; padding: 0 0.2rem; }}
</style></head><body>
{body}
</body></html>
"""


def publish(work: Path, text: str) -> None:
    """index.md, index.html and the folder's .gitignore."""
    import markdown

    write_text(work / "index.md", text)
    body = markdown.markdown(text, extensions=["tables", "fenced_code"], output_format="html")
    title = text.splitlines()[0].lstrip("# ").strip()
    write_text(work / "index.html", _HTML.format(title=title, body=body))
    write_text(
        work / ".gitignore",
        "# raw per-solve and per-run tables: regenerated by "
        "`auv-study report`, not committed\n" + "\n".join(_IGNORED) + "\n",
    )


def build_report(
    target: Path,
    quick: bool = False,
    overrides: Sequence[str] = (),
    controllers: Sequence[str] = (),
) -> Path:
    """Regenerate the study into ``target`` (replaced only as :func:`replace_folder` allows)."""
    prog = Progress("report" + (" --quick" if quick else ""), STAGES)

    def build(work: Path) -> None:
        data = compute(
            work, quick=quick, overrides=overrides, progress=prog, controllers=controllers
        )
        with prog.stage("document"):
            publish(work, render(data))

    out = replace_folder(
        target, build, MARKER, marker_text=f"auv-study report, pid {os.getpid()}\n"
    )
    prog.finish()
    return out
