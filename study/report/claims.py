"""The claims over a population of set-ups (``auv-study claims``, the report's first screen and
claims section).

:func:`rates_table` is the table of :class:`~study.experiments.claims.ClaimRate` records (claims
or checks), :func:`effects_table` the paired effects, :func:`render_claims` the Markdown of a
:class:`~study.experiments.claimrun.ClaimsResult`, and :func:`write_claims` writes
``claims.json`` (one record per claim), ``claims.csv`` (one row per sample, draw and claim),
``population.csv`` (the draws' factor values) and ``claims.md`` into its folder.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from study.experiments.claimrun import CLAIMS_OUTPUTS, ClaimsResult
from study.experiments.claims import (
    CHECK_WHY,
    FAMILY_ALPHA,
    FAMILY_INTERVALS,
    RATE_RULE,
    ClaimRate,
    Kind,
    draws_to_hold,
)
from study.files import write_text
from study.report.tables import fmt, interval_text, markdown_table
from study.sim.metrics import jsonable

__all__ = [
    "CLAIMS_FILES",
    "decidable_text",
    "effects_table",
    "rates_table",
    "render_claims",
    "tuning_table",
    "verdict_text",
    "write_claims",
]

CLAIMS_FILES = CLAIMS_OUTPUTS


def _interval(rate: float, lo: float, hi: float) -> str:
    return "–" if not math.isfinite(rate) else interval_text(rate, lo, hi)


def verdict_text(verdict: str, n: int) -> str:
    """A rate's verdict as printed: ``undecided at n = 200`` names the n."""
    return f"undecided at n = {n}" if verdict == "undecided" else verdict


def rates_table(rates: Sequence[ClaimRate], kind: Kind = Kind.CLAIM) -> pd.DataFrame:
    """One row per claim (or check): the verdict over the population with its counts and
    family-wise interval, the same over seeds alone, and where it flips."""
    rows = []
    for r in rates:
        if r.kind is not kind:
            continue
        nz = r.noise or {}
        row = {
            "": r.id,
            "the paper says" if kind is Kind.CLAIM else "checked": r.text,
            "over the set-ups": verdict_text(r.verdict, r.n),
            "holds / partly / fails (n/a)": f"{r.holds} / {r.partly} / {r.fails}"
            + (f" ({r.not_applicable})" if r.not_applicable else ""),
            "hold rate [family-wise]": _interval(r.rate, r.ci_low, r.ci_high),
            "over seeds alone": verdict_text(nz.get("verdict", "–"), nz.get("n", 0)),
            "seeds' hold rate": _interval(
                nz.get("rate", math.nan), nz.get("ci_low", math.nan), nz.get("ci_high", math.nan)
            ),
        }
        if r.tuned is not None:
            row["tuned controllers"] = verdict_text(r.tuned["verdict"], r.tuned["n"])
        if kind is Kind.CLAIM:
            row["where it flips"] = "; ".join(r.conditions) or "–"
        else:
            row["why it holds by construction"] = CHECK_WHY.get(r.id, "")
        rows.append(row)
    return pd.DataFrame(rows)


_NAMES = {"eso": "ESO-based", "pi": "PI", "mpc": "MPC"}


def effects_table(rates: Sequence[ClaimRate]) -> pd.DataFrame:
    """The paired effects (the same for every claim of a run): one row per metric and
    baseline, the median difference (proposed minus baseline) with its bootstrap interval."""
    effects = next((r.effects for r in rates if r.effects), ())
    return pd.DataFrame(
        [
            {
                "metric": e.metric,
                "proposed minus": _NAMES.get(e.versus, e.versus),
                "median over the draws": fmt(e.median),
                "95 % bootstrap interval": f"[{fmt(e.ci_low)}, {fmt(e.ci_high)}]",
                "draws": e.n,
            }
            for e in effects
        ]
    )


def tuning_table(tuning: Sequence) -> pd.DataFrame:
    """One row per controller and parameter: the untuned and the tuned value, and the
    controller's mean IAE of ||e|| on the tuning draws before and after."""
    return pd.DataFrame(
        [
            {
                "controller": _NAMES.get(t.controller, t.controller),
                "parameter": k
                + (" (range widened to the untuned value)" if k in t.widened else ""),
                "untuned": fmt(t.untuned[k]),
                "tuned": fmt(t.tuned[k]),
                "mean IAE (m s)": f"{fmt(t.untuned_score)} -> {fmt(t.tuned_score)}",
            }
            for t in tuning
            for k in t.tuned
        ]
    )


def decidable_text(n: int, z: float) -> str:
    """What a sample of ``n`` draws can decide at the quantile ``z``."""
    need = draws_to_hold(z)
    if n >= need:
        return (
            f"{n} draws can decide every verdict whose rate is clear of the thresholds; 'holds' "
            f"needs at least {need} draws that all hold"
        )
    return (
        f"{n} draws cannot say 'holds' for any claim (a claim that holds on every draw needs "
        f"{need} for its interval to start at 0.9); they can say 'fails' or 'partly' where the "
        "rate is far from the thresholds"
    )


def render_claims(result: ClaimsResult) -> str:
    """``claims.md``: both tables, the effects, the population and the rules."""
    sets = f" with {', '.join(result.overrides)}" if result.overrides else ""
    pop, noise, spec = result.population, result.noise, result.spec
    z = pop.z if pop else float("nan")
    lines = [
        f"# Claims over {pop.n if pop else 0} set-ups and {result.seeds} seeds: scenario "
        f"{result.scenario}{sets}",
        "",
        "Each claim is decided on every draw by the rule under **Rules** (the proposed, "
        "ESO-based and PI controllers on the same set-up). **Over the set-ups**: draw i is "
        f"the scenario moved by the i-th point of a {spec.design if spec else ''} design over "
        "the factors listed under **The population**, each with a fresh disturbance seed. "
        f"**Over seeds alone**: the scenario as given with the disturbance seed "
        f"{result.own_seed} + i (i = 0 is its own seed). A claim's verdict over a sample: "
        f"{RATE_RULE}. Each sample grows in looks "
        f"({', '.join(map(str, pop.looks)) if pop else ''} set-ups; "
        f"{', '.join(map(str, noise.looks)) if noise else ''} seeds) until every verdict is "
        f"decided or the cap ({pop.cap if pop else 0} set-ups, {noise.cap if noise else 0} "
        f"seeds) is reached. The intervals are Wilson's at z = {z:.2f}: family-wise "
        f"{1 - FAMILY_ALPHA:.0%} by Bonferroni over the {FAMILY_INTERVALS} claims and checks "
        "and the looks planned.",
        "",
    ]
    if pop is not None:
        lines += [f"What the samples can decide: {decidable_text(pop.n, z)}.", ""]
    if result.undecided:
        lines += [
            f"**{result.undecided} draws were not decided** (a run failed; "
            "`population/runs.parquet` and `noise/runs.parquet` have the messages).",
            "",
        ]
    lines += ["## The paper's claims", "", markdown_table(rates_table(result.rates)), ""]
    eff = effects_table(result.rates)
    if not eff.empty:
        lines += [
            "## Effects behind the verdicts",
            "",
            "Per set-up, the proposed controller's figure minus the baseline's on the same "
            "draw; the median over the draws and its bootstrap 95 % interval (negative: the "
            "proposed controller is lower). A run that never enters the band counts as "
            "entering at its end; a draw where either run diverged is left out (the draws "
            "column counts those kept). The largest bound excess is the larger of the surge "
            "(N) and pitch (N m) inputs' excess over (4).",
            "",
            markdown_table(eff),
            "",
        ]
    if result.tuning:
        t0 = result.tuning[0]
        lines += [
            "## Every controller tuned with the same budget",
            "",
            f"Optuna's TPE sampler (seeded) gave each controller {t0.trials} trials on the same "
            f"{t0.draws} tuning draws (the population's design under another seed: none of the "
            "verdicts' draws), minimising its mean IAE of ||e||; the first trial is the "
            "untuned choice. Ranges: the proposed and ESO-based gains within the guideline "
            "[omega_o/10, omega_o/5], Delta 0.5-8 m, PI's gains from a quarter (a tenth, "
            "integral) to four (ten) times the paper's. The column *tuned controllers* above "
            "is every claim over the same set-ups with these values.",
            "",
            markdown_table(tuning_table(result.tuning)),
            "",
        ]
    lines += [
        "## Checks that hold by construction",
        "",
        "Counted over the same draws, so that a broken construction shows.",
        "",
        markdown_table(rates_table(result.rates, Kind.CHECK)),
        "",
    ]
    if spec is not None:
        lines += [
            "## The population",
            "",
            f"From `{Path(spec.source).name}` (seed {spec.seed}); the draws' values are in "
            "[population.csv](population.csv). A flip point names the scenario key of a "
            "one-key factor, in that key's own units (path.chi0 = -11.3); a factor that moves "
            "several keys (the window's onset, the intensity) is named by the factor, in its "
            "own terms (a shift or a scale of the scenario's values).",
            "",
            markdown_table(
                pd.DataFrame([{"factor": f.describe(), "why": f.why or "–"} for f in spec.factors])
            ),
            "",
        ]
    lines += ["## Rules", ""]
    lines += [f"- **{r.id}**: {r.rule}." for r in result.rates]
    return "\n".join(lines) + "\n"


def _scenario_head(result: ClaimsResult) -> str:
    sets = f" with --set {' '.join(result.overrides)}" if result.overrides else ""
    return (
        f"the scenario of the claims ({result.scenario}{sets}): every value that ran; noise "
        f"run i takes disturbance.seed = {result.own_seed} + i, a set-up draw the values in "
        "population.csv"
    )


def write_claims(folder: Path, result: ClaimsResult) -> str:
    """Write the files into ``folder`` (atomically), with ``scenario.toml`` (every value of
    the scenario as given); returns ``claims.md``'s text."""
    folder = Path(folder)
    if result.resolved is not None:
        write_text(folder / "scenario.toml", result.resolved.dump(_scenario_head(result)))
    write_text(folder / "claims.json", json.dumps(jsonable(result.record()), indent=2) + "\n")
    write_text(folder / "claims.csv", result.draws.to_csv(index=False))
    if result.factors is not None:
        write_text(folder / "population.csv", result.factors.to_csv(index=False))
    text = render_claims(result)
    write_text(folder / "claims.md", text)
    return text
