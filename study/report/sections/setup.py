"""The set-up (vehicle, governor) and the claims as verdicts: on the scenario's own seed and
over many seeds, with the checks that hold by construction."""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from study.experiments.claimrun import ClaimsResult
from study.experiments.claims import RATE_RULE, Claim, Kind, evaluate_claims
from study.files import write_csv
from study.report.section import Context, Section
from study.report.sections.settings import QUICK_DURATION
from study.report.tables import fmt, markdown_table

__all__ = ["REPORT_CLAIM_SEEDS", "SECTION", "Claims"]

# The caps of the report's two claim samples (as auv-study claims); --quick: 10 set-ups and
# 5 seeds, which decide little (the claims section says what)
REPORT_CLAIM_SEEDS = 200
REPORT_CLAIM_DRAWS = 200
QUICK_CLAIM_DRAWS, QUICK_CLAIM_SEEDS = 10, 5
QUICK_TUNE = 2  # trials per controller in --quick (the study's: tuning.DEFAULT_TRIALS)


@dataclass(frozen=True)
class Claims:
    """The section's data.

    Attributes
    ----------
    own : tuple of Claim
        :func:`study.experiments.claims.evaluate_claims`'s verdicts on the scenario's own
        seed: C1 to C11 and the checks K1 to K3.
    rates : ClaimsResult
        :func:`study.experiments.claimrun.run_claims`: the same over many seeds.
    """

    own: tuple[Claim, ...]
    rates: ClaimsResult


def compute(ctx: Context) -> Claims:
    """The verdicts of this run (``claims.csv``) and over the seeds (``claims/``)."""
    from study.experiments.claimrun import run_claims
    from study.experiments.tuning import DEFAULT_TRIALS
    from study.report.claims import write_claims
    from study.report.sections.analyses import Analyses
    from study.report.sections.closed_loops import all_summaries

    s = ctx.settings
    record = ctx.get("analyses", Analyses).analysis.record
    own = evaluate_claims(all_summaries(ctx), record)
    write_csv(ctx.work / "claims.csv", pd.DataFrame([c.__dict__ for c in own]))
    folder = ctx.work / "claims"
    over = list(s.overrides)
    if s.quick:  # settings_for refused a --set simulation.duration beside --quick
        over.append(f"simulation.duration={QUICK_DURATION!r}")
    rates = run_claims(
        s.ref,
        folder,
        over,
        seeds=QUICK_CLAIM_SEEDS if s.quick else REPORT_CLAIM_SEEDS,
        draws=QUICK_CLAIM_DRAWS if s.quick else REPORT_CLAIM_DRAWS,
        tune=QUICK_TUNE if s.quick else DEFAULT_TRIALS,
    )
    write_claims(folder, rates)
    return Claims(tuple(own), rates)


def _checks_rows(rates: ClaimsResult) -> pd.DataFrame:
    from study.experiments.claims import CHECK_WHY

    return pd.DataFrame(
        [
            {
                "check": f"{r.id}: {r.text}",
                "why by construction": CHECK_WHY.get(r.id, ""),
                "rule": r.rule,
                f"over {r.n} set-ups": f"{r.holds} / {r.partly} / {r.fails} (holds / partly / "
                "fails)",
                f"seed {rates.own_seed}": r.seed_figure or "–",
            }
            for r in rates.rates
            if r.kind is Kind.CHECK
        ]
    )


def render(d: Claims, ctx: Context) -> list[str]:
    """The vehicle, the governor, this run's verdicts and the checks over the seeds."""
    from study.report.sections.analyses import Analyses
    from study.report.sections.closed_loops import ClosedLoops

    sc = ctx.settings.scenario
    analysis = ctx.get("analyses", Analyses).analysis
    veh = analysis.vehicle
    g = ctx.get("closed-loops", ClosedLoops).summaries["proposed"].governor
    ch = analysis.channels
    return [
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
        f"**Claims.** Each claim is decided per draw by the rule beside it; below, the "
        f"verdicts of this run (seed {sc.disturbance.seed}; [claims.csv](claims.csv)). Over "
        f"{d.rates.population.n if d.rates.population else 0} set-ups and {d.rates.seeds} "
        "seeds ([claims/claims.md](claims/claims.md), [claims/claims.json](claims/claims.json))"
        f" a claim's verdict is read from family-wise intervals: {RATE_RULE}.",
        "",
        markdown_table(
            pd.DataFrame(
                [
                    {"claim": c.id, "rule": c.rule, "verdict": c.verdict, "figure": c.figure}
                    for c in d.own
                    if c.kind is Kind.CLAIM
                ]
            )
        ),
        "",
        "**Checks that hold by construction.** Counted over the same seeds so that a broken "
        "construction shows; they are not evidence for the paper's claims.",
        "",
        markdown_table(_checks_rows(d.rates)),
        "",
    ]


SECTION = Section(
    key="claims",
    title="The set-up, and the claims as verdicts",
    short="set-up and claims",
    compute=compute,
    render=render,
    stage="claims over set-ups and seeds",
    needs=("closed-loops", "mpc", "analyses"),
)
