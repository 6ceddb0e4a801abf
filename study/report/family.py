"""The report layer's part of each model family (:mod:`study.family`): how its runs and
campaigns are drawn and told.

A :class:`ReportPart` gives ``plot``/:func:`study.report.runplots.plot_run` the family's
figures of runs, ``simulate`` its one-line account of a run, a campaign's ``summary.md`` and
figures (:mod:`study.report.campaign`) what differs in them, and ``report --scenario`` the
family's report of one scenario. The vertical plane's is :data:`VERTICAL_REPORT`, 6-DOF's
:data:`SIXDOF_REPORT`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from study.errors import StudyError

if TYPE_CHECKING:  # the command line asks a family before any heavy import
    import numpy as np
    import pandas as pd


__all__ = ["SIXDOF_REPORT", "VERTICAL_REPORT", "CampaignFigures", "ReportPart", "ReportRequest"]


@dataclass(frozen=True)
class ReportRequest:
    """What ``auv-study report`` asks of a family.

    Attributes
    ----------
    out : Path
        The report's folder.
    scenario : str
        The scenario the study runs on (a shipped name or a file).
    sets : tuple of str
        ``--set`` overrides as ``KEY=VALUE``.
    controllers : tuple of str
        Registered controllers to run beside the family's own.
    quick : bool
        Shortened runs (its title says so).
    """

    out: Path
    scenario: str
    sets: tuple[str, ...] = ()
    controllers: tuple[str, ...] = ()
    quick: bool = False


@dataclass(frozen=True)
class CampaignFigures:
    """What a campaign's figures draw of a family's rows.

    Attributes
    ----------
    final : str
        The column of the run's final error.
    final_label : str
        Its axis label in the ECDF.
    samples_label : str
        Its axis label against the sampled numbers.
    excess : callable
        ``excess(rows) -> array``: the input-bound figure of each run of one controller.
    excess_label : str
        Its axis label.
    excess_log : bool
        A log axis for it (the largest excess spans decades; a share does not).
    excess_axes : tuple of (str, callable)
        The input-bound figures of one unit each, as ``(axis label, excess)`` pairs: one ECDF
        panel per pair (empty: ``excess`` and ``excess_label`` are the one panel). A family
        whose inputs carry several units (N and N m) gives one pair per unit, never a mixed
        axis.
    captions : dict
        Figure name to caption (``ecdf``, ``final_norm_vs_samples``).
    failure : str
        What a failure is, in words (the sentence's start).
    """

    final: str
    final_label: str
    samples_label: str
    excess: Callable[[pd.DataFrame], np.ndarray]
    excess_label: str
    excess_log: bool
    captions: dict[str, str]
    failure: str
    excess_axes: tuple[tuple[str, Callable[[pd.DataFrame], np.ndarray]], ...] = ()

    def excess_panels(self) -> tuple[tuple[str, Callable[[pd.DataFrame], np.ndarray]], ...]:
        """The ECDF's input-bound panels, one unit each: ``(label, excess)`` pairs."""
        return self.excess_axes or ((self.excess_label, self.excess),)


class ReportPart(Protocol):
    """What a family's report layer offers the spine."""

    family: str
    campaign_figures: CampaignFigures

    def figure_names(self) -> tuple[str, ...]:
        """The figures :meth:`plot_run` draws."""

    def check_figures(self, names: Iterable[str] | None) -> tuple[str, ...]:
        """The figure names asked for (all for None); one line for an unknown one."""

    def plot_run(self, runs: Any, figures: Iterable[str] | None, out: Path | None) -> list:
        """The figures of runs of this family (:class:`~study.report.runplots.RunFigure`)."""

    def describe_run(self, run: Any) -> str:
        """One line: how the run went (``simulate`` prints it)."""

    def campaign_lines(self, spec: Any, stats: dict) -> dict[str, list[str]]:
        """The family's paragraphs of a campaign's ``summary.md``, by where they go
        (``base``, ``setup``, ``outcomes``, ``hold_rates``, ``claims_title``, ``claims``)."""

    # the files ``claims --out`` writes
    claims_files: tuple[str, ...]

    def write_claims(self, out: Path, outcome: Any) -> str:
        """The claims' files into ``out`` (a :class:`~study.experiments.family.ClaimsOutcome`);
        returns the Markdown."""

    # the options of ``report`` besides --scenario, --set, --quick and --out
    report_options: frozenset[str]

    def check_report(self, req: ReportRequest) -> None:
        """Every check of a report before any work (the scenario, the folder)."""

    def build_report(self, req: ReportRequest) -> Path:
        """Build the family's report of ``req.scenario``; returns its folder."""


def _column(g: pd.DataFrame, c: str) -> np.ndarray:
    import pandas as pd

    return pd.to_numeric(g.get(c), errors="coerce").fillna(0).to_numpy()


def _vertical_excess(g: pd.DataFrame) -> np.ndarray:
    import numpy as np

    cols = ("m.input_violations.u.all.largest", "m.input_violations.q.all.largest")
    return np.maximum(*(_column(g, c) for c in cols))


def _excess_u(g: pd.DataFrame) -> np.ndarray:
    return _column(g, "m.input_violations.u.all.largest")


def _excess_q(g: pd.DataFrame) -> np.ndarray:
    return _column(g, "m.input_violations.q.all.largest")


def _sixdof_excess(g: pd.DataFrame) -> np.ndarray:
    import pandas as pd

    kept = pd.to_numeric(g.get("m.inputs_kept"), errors="coerce").dropna().to_numpy()
    return 1.0 - kept  # drawn as the share of periods outside (4)


@dataclass(frozen=True)
class _VerticalReport:
    family: str = "vertical"
    campaign_figures: CampaignFigures = CampaignFigures(
        final="m.tracking.final_norm",
        final_label=r"final $\|e\|$ (m, rad)",
        samples_label=r"final $\|e\|$",
        excess=_vertical_excess,
        excess_label="largest input excess (N, N m)",
        excess_log=True,
        # one unit per axis: the thrust's excess in N, the moment's in N m
        excess_axes=(
            (r"largest $\tau_u$ excess over (4) (N)", _excess_u),
            (r"largest $\tau_q$ excess over (4) (N m)", _excess_q),
        ),
        captions={
            "ecdf": "Share of runs (empirical CDF) of the largest excess over (4) of the thrust "
            "tau_u (N) and of the pitch moment tau_q (N m), each on its own axis, and of the "
            "final error norm, per controller.",
            "final_norm_vs_samples": "The final error norm of every run against each sampled "
            "number, per controller.",
        },
        failure="A failure, by the controller's contract (under the run outcomes): the run "
        "errored, diverged or did not track (never entered the band, or left it), or, for a "
        "controller bound to keep (4) (the proposed one, on the steps its governor solved; "
        "the MPC), broke an input bound.",
    )

    def figure_names(self) -> tuple[str, ...]:
        from study.report.runplots import FIGURES

        return tuple(FIGURES)

    def check_figures(self, names: Iterable[str] | None) -> tuple[str, ...]:
        from study.report.runplots import check_figures

        return check_figures(names)

    def plot_run(self, runs: Any, figures: Iterable[str] | None, out: Path | None) -> list:
        from study.report.runplots import plot_run

        return plot_run(runs, figures, out)

    def describe_run(self, run: Any) -> str:
        s = run.summary
        tr, vi = s.tracking, s.input_violations
        return (
            f"{run.scenario.name}/{run.controller}: {s.steps} steps ({run.loop} loop); final "
            f"error norm {tr.final_norm:.3g}; input excess tau_u "
            f"{vi.u.all.largest:.3g} N, tau_q {vi.q.all.largest:.3g} N m"
        )

    def campaign_lines(self, spec: Any, stats: dict) -> dict[str, list[str]]:
        from study.experiments.claims import RATE_RULE

        return {
            "claims_title": ["## The paper's claims, decided per draw"],
            "claims": [
                "Each draw's proposed, ESO-based and PI runs decide C1-C11 and the checks K1-K3 "
                f"by the rules of `auv-study claims`; the verdict on the rate: {RATE_RULE}."
            ],
        }

    @property
    def claims_files(self) -> tuple[str, ...]:
        """The files of a claims folder (:data:`study.experiments.claimrun.CLAIMS_OUTPUTS`,
        imported on use: this module stays light for the command line)."""
        from study.experiments.claimrun import CLAIMS_OUTPUTS

        return CLAIMS_OUTPUTS

    def write_claims(self, out: Path, outcome: Any) -> str:
        from study.report.claims import write_claims

        return write_claims(out, outcome.result)

    report_options: frozenset[str] = frozenset({"controllers"})

    def check_report(self, req: ReportRequest) -> None:
        from study.model.scenario import load_scenario, parse_overrides
        from study.report.section import check_quick_duration
        from study.report.sections.settings import QUICK_DURATION
        from study.sim.family import check_controllers

        # one line naming a bad key or controller, before the heavy imports below
        sets = parse_overrides(req.sets)
        check_quick_duration(req.quick, sets, QUICK_DURATION)
        sc = load_scenario(req.scenario, sets)
        check_controllers(self.family, req.controllers, sc)
        from study.files import folder_target
        from study.report.build import MARKER, campaign_specs

        folder_target(req.out, MARKER)  # refuse a folder we did not write, before any work
        # the campaigns' draws fit the scenario (with --set), their solvers can run
        campaign_specs(req.scenario, req.quick, sets)
        from study.model.scenario import scenario_names

        for name in scenario_names():  # the table of shipped scenarios runs each with --set
            try:
                load_scenario(name, sets)
            except StudyError as exc:
                raise StudyError(
                    f"--set does not fit the shipped scenario {name}, which the report's table "
                    f"of scenarios runs with it: {exc}"
                ) from None

    def build_report(self, req: ReportRequest) -> Path:
        from study.report.build import build_report

        return build_report(
            req.out,
            quick=req.quick,
            overrides=list(req.sets),
            controllers=list(req.controllers),
            scenario=req.scenario,
        )


@dataclass(frozen=True)
class _SixDofReport:
    family: str = "6dof"
    campaign_figures: CampaignFigures = CampaignFigures(
        final="m.final_error",
        final_label=r"final $\|(x_e, y_e, z_e)\|$ (m)",
        samples_label=r"final $\|(x_e, y_e, z_e)\|$ (m)",
        excess=_sixdof_excess,
        excess_label="share of periods with inputs outside (4)",
        excess_log=False,
        captions={
            "ecdf": "Share of runs (empirical CDF) of the share of periods whose demanded "
            "inputs lie outside (4), and of the final error (m), per controller.",
            "final_norm_vs_samples": "The final error (m) of every run against each sampled "
            "number, per controller.",
        },
        failure="A failure, by the controller's contract (under the run outcomes): the run "
        "errored, diverged or did not track (never entered the band, or left it), or, for a "
        "controller bound to keep (4) (the proposed one, the MPC), demanded inputs outside "
        "(4) in some period (the ungoverned baselines are expected to: C9, a rate).",
    )

    def figure_names(self) -> tuple[str, ...]:
        from study.report.figures3d import FIGURES3D

        return tuple(FIGURES3D)

    def check_figures(self, names: Iterable[str] | None) -> tuple[str, ...]:
        from study.report.figures3d import check_figures3d

        return check_figures3d(names)

    def plot_run(self, runs: Any, figures: Iterable[str] | None, out: Path | None) -> list:
        from study.report.figures3d import plot_run3d

        return plot_run3d(runs, figures, out)

    def describe_run(self, run: Any) -> str:
        s = run.summary
        band = "never" if math.isnan(s.time_to_band) else f"from {s.time_to_band:g} s"
        line = (
            f"{run.scenario.name}/{run.controller}: {len(run.log)} steps (6-DOF, {run.loop} "
            f"loop); final error {s.final_error:.3g} m, in the band {band}; inputs inside (4) "
            f"in {s.inputs_kept:.1%} of the periods"
        )
        lg = run.log
        if "mpc_feedback_time_s" in lg:
            line += (
                f"\n  MPC ({run.scenario.mpc.solver}): per period feedback p50 "
                f"{1e3 * lg.mpc_feedback_time_s.median():.3g} ms, preparation p50 "
                f"{1e3 * lg.mpc_prep_time_s.median():.3g} ms; "
                f"{int((lg.mpc_status == 200).sum())} of {len(lg)} periods solved"
            )
        return line

    def campaign_lines(self, spec: Any, stats: dict) -> dict[str, list[str]]:
        from study.experiments.claims import RATE_RULE
        from study.report.campaign import describe_sample
        from study.report.tables import fmt

        fixed = ", ".join(f"{k} = {fmt(v)}" for k, v in spec.fixed.items())
        setup = (
            "Each run is one draw: the base scenario with "
            + (f"{fixed}; " if fixed else "")
            + f"{describe_sample(spec.sample) or 'nothing sampled'}"
            + (
                " (`disturbance.seed`: the seed of the disturbance noise)"
                if "disturbance.seed" in spec.sample
                else ""
            )
            + ". The 6-DOF loop's governor is the exact three-channel solve (solver `exact`)."
        )
        claims = stats.get("claims") or []
        undecided = stats.get("claims_undecided", 0)
        decided = max((r["n"] for r in claims), default=0)
        from study.report.campaign import few_draws

        return {
            "base": [f"the 3-D scenario {spec.base} (the 6-DOF loop)"],
            "setup": [setup],
            "outcomes": ["``tracked``: entered the band and stayed to the end"],
            "hold_rates": [
                "Per run: ``tracked`` entered the band (``simulation.band``) and stayed; "
                "``settled_small`` its largest error over the last 20 % is within a fifth of "
                "the band; ``input_bounds_kept`` the demanded inputs lie inside (4) in every "
                "period; ``energy_kept`` the reference lies inside the energy ellipse in every "
                "period; ``speed_bounds_kept`` it keeps the speed bounds (20) in every period."
            ],
            "claims_title": ["## The 3-D claims, decided per draw"],
            "claims": [
                "Each draw's proposed, ESO-based, PI and ALOS runs decide the claims by the rules "
                "of `auv-study claims --scenario helix-3d` (study.experiments.study3d.decide_draw)"
                + (
                    ", and its MPC run decides M1-M3"
                    if any(r["id"].startswith("M") for r in claims)
                    else ""
                )
                + (f"; {undecided} draws with an errored run are left out" if undecided else "")
                + f". The verdict on the rate: {RATE_RULE}."
                + (few_draws(decided, claims[0].get("z")) if decided else " No draw was decided.")
            ],
        }

    claims_files: tuple[str, ...] = ("claims.md", "claims.csv", "runs.csv", "scenario.toml")

    def write_claims(self, out: Path, outcome: Any) -> str:
        from study.files import write_csv, write_text
        from study.report.tables import markdown_table
        from study.report.three_d import claims3d_table, controllers3d_table

        st = outcome.result
        write_csv(out / "runs.csv", st.runs)
        write_csv(out / "claims.csv", st.claims)
        sets = outcome.sets
        if outcome.scenario is not None:
            head = "the scenario the claims' draws start from" + (
                f" (with --set {', '.join(f'{k} = {v!r}' for k, v in sets.items())})"
                if sets
                else ""
            )
            write_text(out / "scenario.toml", outcome.scenario.dump(head + ": every value"))
        with_set = (
            (" with --set " + ", ".join(f"{k} = {v!r}" for k, v in sets.items())) if sets else ""
        )
        scen = st.draws[0].scenario if st.draws else "?"
        text = "\n".join(
            [
                f"# The 3-D claims on {scen}{with_set}, {len(st.draws)} draws",
                "",
                markdown_table(claims3d_table(st)),
                "",
                markdown_table(controllers3d_table(st)),
                "",
            ]
        )
        write_text(out / "claims.md", text)
        return text

    report_options: frozenset[str] = frozenset()

    def check_report(self, req: ReportRequest) -> None:
        from study.model.scenario import load_scenario, parse_overrides, scenario_files
        from study.report.section import check_quick_duration
        from study.report.sections3d.settings import QUICK_DURATION

        sets = parse_overrides(req.sets)
        check_quick_duration(req.quick, sets, QUICK_DURATION)
        load_scenario(req.scenario, sets)  # one line naming a bad key
        from study.files import OutputError, folder_target
        from study.report.build import MARKER

        target = folder_target(req.out, MARKER)  # refuse a folder we did not write
        for src in scenario_files(req.scenario):
            if src.is_relative_to(target):
                raise OutputError(
                    f"{req.out}: holds the scenario file {req.scenario}, which replacing the "
                    "report would delete; write the report elsewhere"
                )

    def build_report(self, req: ReportRequest) -> Path:
        from study.model.scenario import parse_overrides
        from study.report.build3d import build_report3d

        sets = parse_overrides(req.sets)
        return build_report3d(req.out, req.scenario, sets, quick=req.quick)


VERTICAL_REPORT = _VerticalReport()
SIXDOF_REPORT = _SixDofReport()
