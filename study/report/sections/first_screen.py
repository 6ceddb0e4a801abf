"""The report's opening: the first screen (the question, the answer in plain words, the
methods' times and the claims' verdicts) and the colophon with the list of sections.

The first screen summarises other sections: :func:`compute` reads their data through the
context (the timing, the closed loops and MPC, the claims, the test set, the shipped
scenarios) and runs nothing itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pandas as pd

from solvers.registry import HISTORY_DEPENDENT
from study.experiments.claimrun import ClaimsResult
from study.experiments.claims import CLAIMS, Kind
from study.experiments.headline import Headline, fastest_mpc
from study.report.figures import CONTROLLER_NAMES
from study.report.section import Context, Section
from study.report.sections.mpc import MPC_NAMES
from study.report.tables import fmt, interval_text, markdown_table, times_slower

__all__ = ["COLOPHON", "GLOSSARY", "SECTION", "FirstScreen"]

# Abbreviations and symbols of the first screen, spelled out there once
GLOSSARY = (
    "PNN: projection neural network, the paper's solver of the governor's problem (22); "
    "ESO: extended state observer (12), which estimates the lumped disturbance sigma; "
    "MPC: model predictive control; (4): the input bounds on the thrust tau_u and the "
    "pitch moment tau_q; (20): the bounds on the surge speed and pitch rate the governor "
    "gives the inner loop; ||e||: the size of the path errors (x_e, z_e, theta_e) of (5); "
    "the band: ||e|| <= {band:g}; the window: the sudden changes of the disturbance, "
    "{w0:g}-{w1:g} s."
)
# the methods of the first screen's table, in its order (those the headline timed)
_FIRST_METHODS = (
    "pnn",
    "pnn-paper",
    "exact",
    "clarabel-reuse",
    "ecosgen",
    "rti",
    "fatrop",
    "acados",
    "realtime",
)


@dataclass(frozen=True)
class FirstScreen:
    """What the first screen states, gathered from the other sections' data.

    Attributes
    ----------
    headline : Headline
        The timing section's headline: every method in the same loop.
    solve : dict
        Method -> the test set's median solve time (µs) of the first screen's methods the
        headline timed (None for the in-loop variants that keep one object).
    summaries : dict
        Controller -> summary of the closed loops and the MPC.
    rates : ClaimsResult
        The claims over the seeds.
    failing : tuple of str
        Shipped scenarios where the proposed controller does not end in the band, in words.
    """

    headline: Headline
    solve: dict[str, float | None]
    summaries: dict
    rates: ClaimsResult
    failing: tuple[str, ...]

    def pnn_row(self) -> pd.Series:
        """The headline table's row of the PNN governor."""
        h = self.headline.table
        return h[h.which == "pnn"].iloc[0]


def _failing_scenarios(s: pd.DataFrame, band: float) -> list[str]:
    """Shipped scenarios where the proposed controller does not end in the band, in words."""
    out = []
    for r in s[s.controller == CONTROLLER_NAMES["proposed"]].itertuples():
        if isinstance(r.diverged_at_s, float) and math.isfinite(r.diverged_at_s):
            out.append(f"{r.scenario} (diverged at {fmt(r.diverged_at_s)} s)")
        elif not (isinstance(r.time_to_band_s, float) and math.isfinite(r.time_to_band_s)):
            why = "" if r.possible else "; holding its path is physically impossible"
            out.append(f"{r.scenario} (never in the band, ends at ||e|| {fmt(r.final_norm)}{why})")
        elif r.final_norm > band:
            out.append(f"{r.scenario} (ends at ||e|| {fmt(r.final_norm)})")
    return out


def compute(ctx: Context) -> FirstScreen:
    """The first screen's numbers from the sections it summarises (nothing is run again)."""
    from study.report.sections.closed_loops import all_summaries
    from study.report.sections.setup import Claims
    from study.report.sections.solvers import Testset
    from study.report.sections.timing import Timing

    head = ctx.get("timing", Timing).headline
    h = head.table
    ts = ctx.get("testset", Testset).run.results
    ts = ts[(ts.profile == "default") & (ts["mode"] == "cold")].set_index("solver")

    def solve_us(which):
        """The test set's offline time; none for the in-loop variants that keep one object
        (their figure is the loop time, like the MPC's)."""
        if which in HISTORY_DEPENDENT:
            return None
        return float(ts.loc[which, "p50_us"]) if which in ts.index else None

    present = [w for w in _FIRST_METHODS if (h.which == w).any()]
    summaries = all_summaries(ctx)
    band = summaries["proposed"].tracking.band
    failing = _failing_scenarios(ctx.get("scenarios", pd.DataFrame), band)
    return FirstScreen(
        headline=head,
        solve={w: solve_us(w) for w in present},
        summaries=summaries,
        rates=ctx.get("claims", Claims).rates,
        failing=tuple(failing),
    )


def _paper_network(h: pd.DataFrame, solve: float | None) -> str:
    """The paper's network (23) itself, in the loop and offline: one sentence."""
    r = h[h.which == "pnn-paper"]
    if not len(r):
        return ""
    r = r.iloc[0]
    from solvers.pnn_paper import STEP

    return (
        f"The paper's network (23) itself (D = I on the raw data, RK4 at h = {STEP:g}) takes "
        f"{fmt(solve)} µs a problem, ends {int(r.budget_periods)} of {int(r.periods)} loop "
        f"periods out of budget and its answers are within {fmt(r.max_rel_gap)}."
    )


def _answer(d: FirstScreen, ctx: Context) -> str:
    """The first screen's answer in plain words: what to deploy and why, from the data."""
    h = d.headline.table
    pnn_row = d.pnn_row()
    offline = {w: t for w, t in d.solve.items() if t is not None and math.isfinite(t)}
    best = min(offline, key=offline.get)
    best_row = h[h.which == best].iloc[0]
    exactish = {w for w in offline if float(h[h.which == w].max_rel_gap.iloc[0]) < 1e-9}
    budget = 1.0 / ctx.settings.scenario.simulation.dt  # Hz of the paper's loop
    gov = h[h.controller == "proposed"]  # every governor solver timed in the loop
    fits_loop = int((gov.p99_us <= 1e6 / budget).sum())
    fits_khz = int((gov.p99_us <= 1e3).sum())
    names = {
        str(r.which): ("the " if str(r.method)[:1].islower() else "") + str(r.method)
        for r in h.itertuples()
    }
    reliable = bool(d.headline.timing["reliable"])
    sm = d.summaries
    pu = sm["proposed"].input_violations
    base_u = max(sm[c].input_violations.u.all.largest for c in ("eso", "pi"))
    base_q = max(sm[c].input_violations.q.all.largest for c in ("eso", "pi"))
    settle = {c: sm[c].tracking.settle_transient_s for c in ("proposed", "eso", "pi")}
    sooner = [
        CONTROLLER_NAMES[c]
        for c in ("eso", "pi")
        if settle[c] is not None and (settle["proposed"] is None or settle[c] < settle["proposed"])
    ]
    parts = [
        f"**Deploy {names[best]}** for the governor's problem: it takes {fmt(offline[best])} µs "
        "a problem (median over the test set), the fastest of the methods here"
        + (
            f", and its answers are exact to {fmt(float(best_row.max_rel_gap))} (relative gap "
            "to the certified optimum)"
            if best in exactish
            else ""
        )
        + f"; the PNN is {fmt(offline['pnn'] / offline[best])}x slower and within "
        f"{fmt(float(pnn_row.max_rel_gap))} of the optimum.",
        (
            f"{fits_loop} of the {len(gov)} governor solvers timed in the loop fit the paper's "
            f"{fmt(budget)} Hz loop and {fits_khz} fit a 1 kHz one, by the p99 of a whole "
            "control period."
            if reliable
            else f"The machine was loaded while the {len(gov)} governor solvers were timed in "
            "the loop, so their p99s are unreliable and no count of those that fit the "
            f"{fmt(budget)} Hz loop is given (the medians stand)."
        ),
        "**The governor is worth its cost in the bounds it keeps**: with it the inputs stay "
        f"within (4) (largest excess {fmt(pu.u.all.largest)} N, "
        f"{fmt(pu.q.all.largest)} N m), which the ESO-based and PI controllers "
        + (
            f"command beyond by up to {fmt(base_u)} N and {fmt(base_q)} N m (their actuators "
            "clip it: the baselines as deployed); "
            if ctx.settings.scenario.bounds.saturate
            else f"break by up to {fmt(base_u)} N and {fmt(base_q)} N m (applied unsaturated); "
        )
        + (
            f"the price is a slower transient than {' and '.join(sooner)}'s"
            if sooner
            else "its transient is no slower"
        )
        + f" (it settles at {fmt(settle['proposed'])} s, the ESO-based at "
        f"{fmt(settle['eso'])} s, PI at {fmt(settle['pi'])} s).",
    ]
    mpc_best = fastest_mpc(h)
    if mpc_best:
        r = h[h.which == mpc_best].iloc[0]
        parts.append(
            f"Nonlinear MPC, the practitioner's alternative at its best here "
            f"({MPC_NAMES.get(mpc_best, mpc_best)}), keeps the bounds too but its control period "
            f"takes {fmt(float(r.p50_us))} µs, {fmt(float(r.p50_us) / float(pnn_row.p50_us))}x "
            "slower than the proposed controller's with the PNN (both in the Python loop)."
        )
    scenarios = ctx.ref("scenarios")
    if ctx.settings.quick:  # shortened runs: not ending in the band is not yet a failure
        from study.report.sections.settings import QUICK_DURATION

        parts.append(
            (
                f"In the shortened runs of this quick check ({fmt(QUICK_DURATION)} s) the "
                "proposed controller does not end in the band on: "
                + "; ".join(d.failing)
                + f"; a shortened run is not a failure, the full report runs them whole "
                f"({scenarios})."
            )
            if d.failing
            else f"In the shortened runs of this quick check the proposed controller ends in "
            f"the band on every shipped scenario ({scenarios})."
        )
    else:
        parts.append(
            (
                "**Where the proposed controller fails** among the shipped scenarios: "
                + "; ".join(d.failing)
                + f" ({scenarios})."
            )
            if d.failing
            else f"The proposed controller ends in the band on every shipped scenario "
            f"({scenarios})."
        )
    # the answer and the worth of the governor in one paragraph, the rest as a list
    return (
        " ".join(parts[:1] + parts[2:3])
        + "\n\n"
        + "\n".join(f"- {p}" for p in parts[1:2] + parts[3:])
    )


def _claims_sentence(rates: ClaimsResult, ctx: Context) -> str:
    """How the paper's claims fare over the set-ups, in sentences from the rates."""
    from study.report.claims import decidable_text

    claims = [r for r in rates.rates if r.kind is Kind.CLAIM]
    words = {
        "holds": "hold",
        "partly": "hold on some set-ups or in part",
        "fails": "fail",
        "undecided": "are undecided at the cap",
        "not applicable": "never had their premise",
    }
    parts = []
    for v, w in words.items():
        ids = [r.id for r in claims if r.verdict == v]
        if ids or v in ("holds", "fails"):
            parts.append(f"{len(ids)} {w}" + (f" ({', '.join(ids)})" if ids else ""))
    pop = rates.population
    n = pop.n if pop else 0
    z = pop.z if pop else math.nan
    rules = ctx.ref("claims")
    flips = [f"{r.id} {r.conditions[0]}" for r in claims if r.conditions]
    # decided both ways and not alike (an undecided sample says nothing either way)
    moved = [
        r.id
        for r in claims
        if r.noise
        and "undecided" not in (r.noise.get("verdict"), r.verdict)
        and r.noise.get("verdict") != r.verdict
    ]
    sc = ctx.settings.scenario
    d, b = sc.disturbance, sc.bounds
    from study.report.sections.closed_loops import ClosedLoops

    gov = ctx.get("closed-loops", ClosedLoops).summaries["proposed"].governor
    energy_share = gov.energy_active_share if gov is not None else 0.0
    table = rates.campaign.table
    diverged = (
        {c: int(((table["controller"] == c) & (table["status"] == "diverged")).sum())
         for c in ("proposed", "eso", "pi")}
        if not table.empty
        else {}
    )  # fmt: skip
    gone = [f"{CONTROLLER_NAMES.get(c, c)} on {k}" for c, k in diverged.items() if k]
    out = [
        f"Of the paper's {len(claims)} claims, each decided on {n} set-ups drawn around this "
        f"scenario (start, path.chi0, the sudden changes, trim, E_max, disturbance intensity, "
        f"nominal masses; {rules}) by stated rules, with family-wise intervals (Bonferroni, "
        f"z = {z:.2f}): " + ", ".join(parts) + f". {decidable_text(n, z)}.",
        "Where both samples decide, the verdicts over seeds alone (the scenario as given) "
        + ("differ for " + ", ".join(moved) if moved else "agree with those over the set-ups")
        + (": robustness to noise is not robustness to the set-up." if moved else ".")
        + (
            f" **Diverged** over the set-ups (a defect of the controller, not a data point): "
            f"{', '.join(gone)} of the {n} draws."
            if gone
            else f" No controller diverged on any of the {n} set-ups."
        )
        + (" Where a claim flips: " + "; ".join(flips) + "." if flips else ""),
        f"What the scenario's own verdicts rest on: the trim B_G W = {fmt(sc.vehicle.BG_W)} "
        f"N m, E_max = {fmt(sc.governor.e_max)} J (binding in {fmt(100 * energy_share)} % of "
        "this run's periods), sudden "
        f"changes of {fmt(d.step_u)} N and {fmt(d.step_q)} N m "
        f"({'nose-up' if d.step_q > 0 else 'nose-down' if d.step_q < 0 else 'no pitch step'}) "
        f"over {fmt(d.step_start)}-{fmt(d.step_end)} s with a {fmt(d.step_ramp)} s ramp, and "
        + (
            "baselines that saturate at (4)"
            if b.saturate
            else "baselines applied unsaturated (bounds.saturate = false: their excess is the "
            "paper's Figs. 8-9)"
        )
        + ". A claim holds when what the paper says is borne out, whichever controller that "
        f"favours (the table says whose side each takes). What holds by construction is "
        f"checked apart (K1-K3, {rules}).",
    ]
    return " ".join(out)  # one paragraph: the first screen is counted in lines


def _claims_rows(rates: ClaimsResult) -> pd.DataFrame:
    """The first screen's claims: over the set-ups and over seeds, where it flips, whose side
    it takes."""
    from study.report.claims import verdict_text

    rows = []
    for r in rates.rates:
        if r.kind is not Kind.CLAIM:
            continue
        nz = r.noise or {}
        info = CLAIMS.get(r.id)
        rows.append(
            {
                "claim": f"{r.id}: {info.short if info else r.text}",
                f"over {r.population or r.n} set-ups": verdict_text(r.verdict, r.n),
                "hold rate [family-wise]": interval_text(r.rate, r.ci_low, r.ci_high)
                if math.isfinite(r.rate)
                else "–",
                "over seeds alone": verdict_text(nz.get("verdict", "–"), nz.get("n", 0)),
                "all tuned": verdict_text(r.tuned["verdict"], r.tuned["n"]) if r.tuned else "–",
                "where it flips": "; ".join(r.conditions) or "–",
                "favours": info.favours if info else "–",
                f"seed {rates.own_seed} rests on": r.seed_figure or "–",
            }
        )
    return pd.DataFrame(rows)


def render(d: FirstScreen, ctx: Context) -> list[str]:
    """Title, the answer in plain words, the terms, the methods' table and the claims."""
    h, tw = d.headline.table, d.headline.timing
    reliable = bool(tw["reliable"])
    solve = d.solve
    solve_min = min((t for t in solve.values() if t is not None), default=math.nan)
    loop_min = float(h[h.which.isin(list(solve))].p50_us.min())
    rows = []
    for which, sol in solve.items():
        r = h[h.which == which].iloc[0]
        rows.append(
            {
                "method": r.method,
                "solve p50 (µs)": sol,
                "solve": times_slower(sol, solve_min) if sol is not None else "–",
                "period p50 (µs)": r.p50_us,
                "period": times_slower(float(r.p50_us), loop_min),
                "fits 100 Hz": bool(r.fits_100Hz) if reliable else "unreliable",
                "fits 1 kHz": bool(r.fits_1kHz) if reliable else "unreliable",
                "max rel. gap": r.max_rel_gap,
            }
        )
    sc = ctx.settings.scenario
    band = d.summaries["proposed"].tracking.band
    title = "# What is a neural-network governor worth? AUV path following under constraints"
    if ctx.settings.quick:
        title += " (QUICK CHECK: shortened runs, not the study's numbers)"
    return [
        title,
        f"The question of Peng, Wang and Han (2019), tested in the {fmt(sc.simulation.dt * 1e3)} "
        f"ms loop of the **{sc.name}** scenario" + ". " + _answer(d, ctx),
        "",
        "*Terms.* "
        + GLOSSARY.format(band=band, w0=sc.disturbance.step_start, w1=sc.disturbance.step_end),
        "",
        "Solve: the median time of one problem over the test set, each call timed from "
        "outside (the solver's own figure is in the test set's table). "
        "Period: the median time of a whole control period in the Python loop, every method "
        f"measured the same way in one run on {tw['cpu']} ({tw['cores']} cores, load "
        f"{fmt(tw['load_before'])} -> {fmt(tw['load_after'])}"
        + ("" if reliable else ": the fit verdicts are unreliable")
        + "). A ratio reads 'N times slower than the fastest' of its column. "
        + _paper_network(h, solve.get("pnn-paper")),
        "",
        markdown_table(pd.DataFrame(rows)),
        "",
        _claims_sentence(d.rates, ctx),
        "",
        markdown_table(_claims_rows(d.rates)),
    ]


def _colophon(data: None, ctx: Context) -> list[str]:
    """How the report was made, and its sections."""
    s = ctx.settings
    sc = s.scenario
    return [
        "",
        "Regenerated by `auv-study report`"
        + (" --quick (shortened runs: numbers are not the study's)" if s.quick else "")
        + f"; {sc.name} scenario "
        f"{sc.simulation.duration:g} s at {1 / sc.simulation.dt:g} Hz, disturbance seed "
        f"{sc.disturbance.seed} (every value in [scenario.toml](scenario.toml)). Sections: "
        f"{ctx.contents()}.",
        "",
    ]


SECTION = Section(
    key="first-screen",
    compute=compute,
    render=render,
    needs=("timing", "closed-loops", "mpc", "claims", "testset", "scenarios"),
)
COLOPHON = Section(key="colophon", render=_colophon)
