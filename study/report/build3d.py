"""``auv-study report --scenario <3-D scenario>``: the 3-D study of one scenario, in a folder.

The vertical report (:mod:`study.report.build`) runs the shipped 3-D scenarios in its section
11; this one runs one 3-D scenario (``helix-3d``, ``survey-3d`` or a user's file, ``--set``
applied) on its own, in the same three steps:

* :func:`compute3d` runs every part and writes the figures and tables into a working folder,
  returning a :class:`Report3D` of numbers (no text): the scenario as run, its shipped set-up
  under every 3-D controller (:data:`study.sim.loop3d.CONTROLLER_NAMES3D`; the MPC only where
  :func:`~study.control.mpc3d.check_mpc3d_available` passes, else the reason), the 3-D claims
  over draws (:func:`study.experiments.study3d.run_study3d`), the loops' speed
  (:func:`study.sim.loop3d.loop_speed`) and the environment;
* :func:`render3d` turns it into the Markdown of ``index.md``, every sentence from the numbers
  it states (the paragraphs it shares with section 11 come from :mod:`study.report.three_d`);
* :func:`study.report.build.publish` writes ``index.md`` and ``index.html``.

:func:`build_report3d` does all three in a folder built aside and swapped in
(:func:`study.files.replace_folder`) under the vertical report's marker: a failure leaves the
previous report as it was, and a folder that is not an earlier report is never replaced.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import pandas as pd

from study.errors import StudyError
from study.experiments.claims import RATE_HOLDS_LOW, RATE_RULE, wilson
from study.experiments.study3d import CLAIMS3D, MPC, MPC_DRAWS, Study3D
from study.files import replace_folder, write_csv, write_text
from study.model.scenario3d import Scenario3D
from study.report.build import MARKER, REPORT_3D_DRAWS, environment_table, publish
from study.report.progress import Progress
from study.report.tables import fmt, interval_text, markdown_table
from study.report.three_d import (
    CONTROLLER_LABELS_3D,
    claims3d_lines,
    controllers3d_lines,
    figure_lines,
    mpc3d_lines,
    speed_lines,
    vehicle3d_text,
)
from study.sim.loop3d import CONTROLLER_NAMES3D, LoopSpeed

__all__ = [
    "QUICK_DURATION",
    "STAGES3D",
    "Plan3D",
    "Report3D",
    "build_report3d",
    "compute3d",
    "mpc_missing",
    "render3d",
]

STAGES3D = ("shipped set-up", "claims over draws", "loop speed", "document")
QUICK_DURATION = 60.0  # s, every run of --quick (the vertical report's section 11 too)
# raw per-run tables with timings: regenerated, not committed
_IGNORED3D = ("claims/runs.csv",)


@dataclass(frozen=True)
class Plan3D:
    """How much the report runs: draws, the MPC's draws, run length, loop-speed runs.

    Attributes
    ----------
    draws : int
        Draws of the scenario for the claims (:func:`~study.experiments.study3d.run_study3d`).
    mpc_draws : int
        Of them, how many run the MPC too (0 where it cannot run here).
    duration : float or None
        Every run's length in s (None: the scenario's own).
    speed_seconds, speed_repeats : float, int
        :func:`~study.sim.loop3d.loop_speed`'s run length and repeats.
    """

    draws: int
    mpc_draws: int
    duration: float | None
    speed_seconds: float
    speed_repeats: int

    @classmethod
    def of(cls, quick: bool, mpc: bool) -> Plan3D:
        """The report's plan (``quick``: 2 draws of 60 s, 1 of them with the MPC, short
        loop-speed runs); ``mpc`` False: no MPC draw."""
        if quick:
            return cls(2, 1 if mpc else 0, QUICK_DURATION, 10.0, 1)
        return cls(REPORT_3D_DRAWS, MPC_DRAWS if mpc else 0, None, 100.0, 5)


@dataclass(frozen=True)
class Report3D:
    """The numbers of one 3-D report (all that :func:`render3d` needs).

    Attributes
    ----------
    quick : bool
        Shortened runs (``--quick``).
    ref : str
        The scenario as given (a shipped name or a ``.toml`` file).
    overrides : dict
        The ``--set`` keys and values applied.
    scenario : Scenario3D
        The scenario as run (``--set`` applied, the plan's duration).
    plan : Plan3D
        Draws, MPC draws, run length, loop-speed runs.
    shipped : pandas.DataFrame
        One row per controller on the scenario's own set-up (seed 0):
        :func:`~study.experiments.study3d.run_figures3d`'s figures with ``controller``.
    mpc_missing : str or None
        Why the MPC did not run (None: it ran).
    study : Study3D
        The claims over draws.
    figures : tuple of (str, str)
        The shipped runs' figures, ``(file, caption)``.
    speed : LoopSpeed or None
        The loops' speed; ``speed_figure`` its figure.
    environment : pandas.DataFrame
        :func:`study.report.build.environment_table`.
    """

    quick: bool
    ref: str
    overrides: dict[str, Any]
    scenario: Scenario3D
    plan: Plan3D
    shipped: pd.DataFrame
    mpc_missing: str | None
    study: Study3D
    figures: tuple[tuple[str, str], ...]
    speed: LoopSpeed | None
    speed_figure: tuple[str, str] | None
    environment: pd.DataFrame


def mpc_missing(sc: Scenario3D) -> str | None:
    """Why the 3-D MPC cannot run here (None: it can)."""
    from study.control.mpc3d import check_mpc3d_available

    try:
        check_mpc3d_available(sc.mpc)
    except StudyError as exc:
        return str(exc)
    return None


def compute3d(
    work: Path,
    ref: str,
    overrides: Mapping[str, Any] | None = None,
    quick: bool = False,
    progress: Progress | None = None,
    workers: int | None = None,
) -> Report3D:
    """Run the 3-D report's parts on scenario ``ref``; figures and tables go into ``work``.

    ``overrides`` are dotted keys (``--set``, parsed); ``workers`` the Dask workers of the
    claims over draws (default: one per core).
    """
    from study.experiments.study3d import run_figures3d, run_study3d
    from study.model.scenario3d import dump_toml3d, load_scenario3d
    from study.report.figures3d import plot_loop_speed, plot_runs3d
    from study.sim.loop3d import loop_speed, simulate3d

    prog = progress or Progress("report 3-D", STAGES3D, enabled=False)
    sets = dict(overrides or {})
    sc = load_scenario3d(ref, sets)
    missing = mpc_missing(sc)
    plan = Plan3D.of(quick, missing is None)
    if plan.duration is not None:
        sc = dataclasses.replace(
            sc, simulation=dataclasses.replace(sc.simulation, duration=plan.duration)
        )
    header = f"{ref} as the report ran it" + (
        " (--set " + ", ".join(f"{k} = {v!r}" for k, v in sets.items()) + ")" if sets else ""
    )
    write_text(work / "scenario.toml", dump_toml3d(sc, header))
    with prog.stage("shipped set-up"):
        shown = [c for c in CONTROLLER_NAMES3D if c != MPC or missing is None]
        runs = {c: simulate3d(sc, c) for c in shown}
        shipped = pd.DataFrame([{"controller": c} | run_figures3d(sc, r) for c, r in runs.items()])
        write_csv(work / "shipped.csv", shipped)
        figs = plot_runs3d(sc, runs, work / "figures", sc.name)
    with prog.stage("claims over draws"):
        st = run_study3d(
            [ref],
            draws=plan.draws,
            duration=plan.duration,
            workers=workers,
            overrides=sets,
            mpc_draws=plan.mpc_draws,
        )
        (work / "claims").mkdir()
        write_csv(work / "claims" / "runs.csv", st.runs)
        write_csv(work / "claims" / "claims.csv", st.claims)
    with prog.stage("loop speed"):
        speed = loop_speed(seconds=plan.speed_seconds, repeats=plan.speed_repeats)
        write_text(work / "loop_speed.json", json.dumps(dataclasses.asdict(speed), indent=2) + "\n")
        speed_fig = plot_loop_speed(speed, work / "figures")
    return Report3D(
        quick=quick,
        ref=ref,
        overrides=sets,
        scenario=sc,
        plan=plan,
        shipped=shipped,
        mpc_missing=missing,
        study=st,
        figures=tuple(figs),
        speed=speed,
        speed_figure=speed_fig,
        environment=environment_table(tuple(sys.argv[1:])),
    )


# -- render ---------------------------------------------------------------------------------
def _with_set(d: Report3D) -> str:
    if not d.overrides:
        return ""
    return " with `--set " + " ".join(f"{k}={v!r}" for k, v in d.overrides.items()) + "`"


def _decided(d: Report3D) -> pd.DataFrame:
    """The claims with at least one decided draw (M1-M3 have none without the MPC)."""
    c = d.study.claims
    return c[c["n"] > 0]


def _draws_for_holds() -> int:
    """The fewest draws, all holding, for which the rate rule can say holds."""
    return next(n for n in range(1, 10_000) if wilson(n, n)[0] >= RATE_HOLDS_LOW)


def _verdict_counts(c: pd.DataFrame) -> str:
    by = {v: list(c.loc[c["verdict"] == v, "claim"]) for v in ("holds", "partly", "depends")}
    by["fails"] = list(c.loc[c["verdict"] == "fails", "claim"])
    words = {
        "holds": "hold",
        "partly": "hold partly",
        "depends": "depend on the draw",
        "fails": "fail",
    }
    return ", ".join(
        f"{len(ids)} {words[v]}" + (f" ({', '.join(ids)})" if ids else "") for v, ids in by.items()
    )


def _time_to_band(v: float) -> str:
    return "never" if math.isnan(v) else f"{fmt(v)} s"


def _shipped_sentence(d: Report3D) -> str:
    """The proposed controller's run on the shipped set-up against the others, in words."""
    sh = d.shipped.set_index("controller")
    p = sh.loc["proposed"]
    band = fmt(d.scenario.simulation.band)
    best = sh["final_error"].idxmin()
    out = (
        f"On the scenario's own set-up the proposed controller ends "
        f"{fmt(float(p.final_error))} m from the path, "
        + (
            f"inside the {band} m band from {fmt(float(p.time_to_band))} s on"
            if not math.isnan(p.time_to_band)
            else f"never staying inside the {band} m band"
        )
        + f", with its inputs inside the bounds (4) in {p.inputs_kept:.1%} of the periods"
    )
    if best != "proposed":
        out += (
            f"; the {CONTROLLER_LABELS_3D.get(best, best)} controller ends closest, "
            f"{fmt(float(sh.loc[best, 'final_error']))} m"
        )
    broke = [CONTROLLER_LABELS_3D.get(c, c) for c in sh.index if sh.loc[c, "inputs_kept"] < 1.0]
    if broke:
        out += f"; {', '.join(broke)} demand inputs outside (4) in some periods"
    return out + "."


def _first_screen(d: Report3D) -> list[str]:
    """Title, what was run, the headline verdicts and their table."""
    sc, plan = d.scenario, d.plan
    title = f"# 6-DOF path following in 3-D: the {sc.name} scenario"
    if d.quick:
        title += " (QUICK CHECK: shortened runs, not the study's numbers)"
    shown = list(d.shipped["controller"])
    decided = _decided(d)
    n = int(decided["n"].max()) if len(decided) else 0
    labels = ", ".join(CONTROLLER_LABELS_3D.get(c, c) for c in shown)
    ran = (
        f"REMUS 100, an autonomous underwater vehicle, modelled in six degrees of freedom, "
        f"follows the path of the **{sc.name}** scenario ({_path_words(sc)}){_with_set(d)} "
        f"in an ocean current. Every 3-D controller "
        f"({labels}) ran the scenario's own set-up for "
        f"{fmt(sc.simulation.duration)} s at {fmt(1 / sc.simulation.dt)} Hz (section 2); then "
        f"{n} draws of it, each with the start moved and a fresh current and disturbance, "
        f"decided the claims carried over from the paper (section 3)."
    )
    if d.mpc_missing is not None:
        ran += f" The MPC did not run: {d.mpc_missing}."
    claims = decided[~decided["claim"].str.startswith("K") & (decided["claim"] != "E")]
    checks = decided[decided["claim"].str.startswith("K") | (decided["claim"] == "E")]
    verdicts = (
        f"Of the {len(claims)} claims, each decided on every draw by the rule beside it and "
        f"judged on its hold rate ({RATE_RULE}): {_verdict_counts(claims)}. The checks of what "
        f"holds by construction (K1, K2, E): {_verdict_counts(checks)}."
    )
    if n < _draws_for_holds():
        verdicts += (
            f" With {n} draws no rate can be called holds: that takes {_draws_for_holds()} "
            "draws that all hold."
        )
    rows = pd.DataFrame(
        [
            {
                "claim": f"{r.claim}: {CLAIMS3D.get(r.claim, r.text)}",
                "verdict": f"**{r.verdict}**",
                "draws": int(r.n),
                "hold rate [95 %]": interval_text(r.rate, r.ci_low, r.ci_high),
                "holds / partly / fails": f"{r.holds} / {r.partly} / {r.fails}",
            }
            for r in decided.itertuples()
        ]
    )
    return [
        title,
        "",
        ran,
        "",
        _shipped_sentence(d),
        "",
        verdicts,
        "",
        markdown_table(rows),
        "",
        f"Regenerated by `auv-study report --scenario {d.ref}"
        + "".join(f" --set {k}={v!r}" for k, v in d.overrides.items())
        + (" --quick` (shortened runs: the numbers are not the study's)" if d.quick else "`")
        + f"; {plan.draws} draws, {plan.mpc_draws} of them with the MPC. Sections: 1 the "
        "scenario, 2 the scenario's own set-up per controller, 3 the claims over draws, "
        "4 the loops' speed, 5 environment.",
        "",
    ]


def _path_words(sc: Scenario3D) -> str:
    p = sc.path
    if hasattr(p, "radius"):
        turn = "clockwise" if p.turn > 0 else "anticlockwise"
        return (
            f"a helix of radius {fmt(p.radius)} m about the vertical through "
            f"({fmt(p.x_c)}, {fmt(p.y_c)}), descending {fmt(p.pitch)} m per turn {turn} seen "
            f"from above, from {fmt(p.z0)} m depth"
        )
    return (
        f"{len(p.waypoints)} waypoints joined by straight legs, corners rounded with a "
        f"{fmt(p.turn_radius)} m radius"
    )


def _record_table(obj: Any, units: Mapping[str, str] | None = None) -> pd.DataFrame:
    """One frozen record as a one-row table, a column per field (``units`` in headers)."""
    units = units or {}
    row = {}
    for f in fields(obj):
        if not f.init:
            continue
        v = getattr(obj, f.name)
        head = f"{f.name} ({units[f.name]})" if f.name in units else f.name
        row[head] = fmt(v) if isinstance(v, float | int | bool) else str(v)
    return pd.DataFrame([row])


def _pairs_table(obj: Any) -> pd.DataFrame:
    """One frozen record as rows of (key, value)."""
    return pd.DataFrame(
        [{"key": f.name, "value": fmt(getattr(obj, f.name))} for f in fields(obj) if f.init]
    )


def _section_scenario(d: Report3D) -> list[str]:
    """Section 1. The scenario's values, from the record that ran."""
    sc = d.scenario
    p = sc.path
    if hasattr(p, "radius"):
        path = _record_table(p, {"radius": "m", "pitch": "m/turn", "x_c": "m", "y_c": "m",
                                 "z0": "m", "a0": "rad"})  # fmt: skip
    else:
        path = pd.DataFrame(
            [
                {
                    "waypoint": i,
                    "north (m)": fmt(w[0]),
                    "east (m)": fmt(w[1]),
                    "depth (m)": fmt(w[2]),
                }  # fmt: skip
                for i, w in enumerate(p.waypoints)
            ]
        )
    m = {"x": "m", "y": "m", "z": "m", "phi": "rad", "theta": "rad", "psi": "rad", "u": "m/s",
         "v": "m/s", "w": "m/s", "p": "rad/s", "q": "rad/s", "r": "rad/s", "s0": "m"}  # fmt: skip
    cur = {k: "m/s" for k in ("north", "east", "down", "step_north", "step_east", "step_down")}
    bounds = {"tau_u_min": "N", "tau_u_max": "N", "fin_gain": "N m s²/m²", "speed_floor": "m/s",
              "u_lower": "m/s", "u_upper": "m/s", "q_max": "rad/s", "r_max": "rad/s"}  # fmt: skip
    dist = {k: "N" for k in ("force_u", "step_u", "sigma_u")}
    dist |= {k: "N m" for k in ("force_q", "force_r", "step_q", "step_r", "sigma_q", "sigma_r")}
    dist |= {"step_start": "s", "step_end": "s", "tau_gm": "s"}
    sim = {"duration": "s", "dt": "s", "band": "m"}
    source = f"`{d.ref}`" + _with_set(d)
    return [
        "## 1. The scenario",
        "",
        f"Every value below is read from the scenario that ran ({source}"
        + (f"; every run cut to {fmt(d.plan.duration)} s by --quick" if d.quick else "")
        + "); the whole of it, gains included, is in [scenario.toml](scenario.toml). "
        "Positions are north, east and depth (NED, metres), angles in radians.",
        "",
        "**Path** (" + _path_words(sc) + "):",
        "",
        markdown_table(path),
        "",
        "**Start**: position, Euler angles (roll phi, pitch theta, heading psi) and body "
        "velocities (s0, the starting path parameter, – : the path point nearest the start):",
        "",
        markdown_table(_record_table(sc.initial, m)),
        "",
        "**Current** (over ground, NED), and its sudden change at step_time:",
        "",
        markdown_table(_record_table(sc.current, cur | {"step_time": "s"})),
        "",
        "**Disturbance**: body forces on the surge, pitch and yaw channels beside the current "
        "(a constant part, a step from step_start to step_end, Gauss-Markov noise):",
        "",
        markdown_table(_record_table(sc.disturbance, dist)),
        "",
        "**Bounds**: the input bounds (4) (thrust, and fin moments of at most fin_gain "
        "max(u, speed_floor)²) and the speed bounds (20) the governor keeps:",
        "",
        markdown_table(_record_table(sc.bounds, bounds)),
        "",
        "**Governor** (22): the weights of each channel's two terms and the energy bound "
        "e_max (J):",
        "",
        markdown_table(_record_table(sc.governor, {"e_max": "J"})),
        "",
        "**Simulation**: run length, control period, substeps of the plant's integrator and "
        "the band the error must enter and stay in:",
        "",
        markdown_table(_record_table(sc.simulation, sim)),
        "",
        "**MPC** (`[mpc]`: horizon, weights and solver settings of the 3-D MPC):",
        "",
        markdown_table(_pairs_table(sc.mpc)),
        "",
    ]


def _shipped_table(d: Report3D) -> pd.DataFrame:
    rows = []
    for r in d.shipped.to_dict("records"):
        row = {
            "controller": CONTROLLER_LABELS_3D.get(r["controller"], r["controller"]),
            "final error (m)": fmt(r["final_error"]),
            "time to band": _time_to_band(r["time_to_band"]),
            "RMS error, last 20 % (m)": fmt(r["rms_last20"]),
            "periods inside (4)": f"{r['inputs_kept']:.2%}",
            "periods inside the ellipse": f"{r['energy_kept']:.2%}",
            "diverged": fmt(bool(r["diverged"])),
            "wall time (s)": fmt(r["wall_s"]),
        }
        mp = r.get("mpc_feedback_p50_s", math.nan)
        if isinstance(mp, float) and not math.isnan(mp):
            row |= {
                "MPC feedback p50 (ms)": fmt(1e3 * mp),
                "MPC preparation p50 (ms)": fmt(1e3 * r["mpc_prep_p50_s"]),
                "MPC periods solved": f"{r['mpc_solved']:.2%}",
            }
        rows.append(row)
    return pd.DataFrame(rows).fillna("–")


def _section_shipped(d: Report3D) -> list[str]:
    """Section 2. The scenario's own set-up under every controller."""
    sc = d.scenario
    doc = [
        "## 2. The scenario's own set-up, every controller",
        "",
        vehicle3d_text(),
        "",
        f"Each controller ran the scenario as it stands (its start and current, disturbance "
        f"seed 0) for {fmt(sc.simulation.duration)} s. Time to band: from when the distance "
        f"to the path, the norm of the along-, cross- and vertical-track errors, stays inside "
        f"the {fmt(sc.simulation.band)} m band to the end. Inside (4): the inputs the "
        "controller demands (before the actuator clips them) lie inside the input bounds. "
        "The ellipse: the governor's energy bound on the reference speeds.",
        "",
    ]
    if d.mpc_missing is not None:
        doc += [f"The MPC is missing from this section and the next: {d.mpc_missing}.", ""]
    doc += [
        markdown_table(_shipped_table(d)),
        "",
        _shipped_sentence(d),
        "",
        "([shipped.csv](shipped.csv))",
        "",
        *figure_lines(d.figures),
    ]
    return doc


def _section_claims(d: Report3D) -> list[str]:
    """Section 3. The claims over draws (the paragraphs of section 11 of the vertical report)."""
    st = d.study
    # the claims no draw decided (M1-M3 without the MPC) are said in words, not as 0 of 0
    shown = dataclasses.replace(st, claims=_decided(d))
    doc = ["## 3. The claims over draws", "", *claims3d_lines(shown)]
    if d.mpc_missing is not None:
        doc += [f"M1-M3 are not decided (no draw ran the MPC): {d.mpc_missing}.", ""]
    doc += mpc3d_lines(st)
    doc += controllers3d_lines(st, "claims", f"the scenario's, {fmt(d.scenario.simulation.band)} m")
    return doc


def _section_speed(d: Report3D) -> list[str]:
    """Section 4. The loops' speed (always on helix-3d and the vertical paper scenario)."""
    doc = [
        "## 4. How fast the loops run",
        "",
        "Measured on the shipped helix-3d scenario and the vertical plane's paper scenario, "
        "whichever scenario this report is about: the speed of a loop hardly depends on the "
        "path.",
        "",
    ]
    lines = speed_lines(d.speed)
    if lines is not None:
        doc += [*lines, "", "([loop_speed.json](loop_speed.json))", ""]
    if d.speed_figure is not None:
        doc += figure_lines((d.speed_figure,))
    return doc


def _section_environment(d: Report3D) -> list[str]:
    """Section 5. Environment."""
    return ["## 5. Environment", "", markdown_table(d.environment), ""]


_PARTS3D = (_first_screen, _section_scenario, _section_shipped, _section_claims, _section_speed,
            _section_environment)  # fmt: skip


def render3d(d: Report3D) -> str:
    """The Markdown of index.md, from the numbers of ``d`` only (one function per section)."""
    return "\n".join(line for part in _PARTS3D for line in part(d)) + "\n"


def build_report3d(
    target: Path,
    ref: str,
    overrides: Mapping[str, Any] | None = None,
    quick: bool = False,
    workers: int | None = None,
) -> Path:
    """The 3-D report of scenario ``ref`` into ``target`` (replaced only as
    :func:`~study.files.replace_folder` allows, under the vertical report's marker)."""
    prog = Progress("report 3-D" + (" --quick" if quick else ""), STAGES3D)

    def build(work: Path) -> None:
        data = compute3d(work, ref, overrides, quick=quick, progress=prog, workers=workers)
        with prog.stage("document"):
            publish(work, render3d(data), ignored=_IGNORED3D)

    out = replace_folder(
        target, build, MARKER, marker_text=f"auv-study report (3-D), pid {os.getpid()}\n"
    )
    prog.finish()
    return out
