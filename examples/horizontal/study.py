"""The horizontal-plane family's experiments: its claims, decided per draw, and campaign rows.

Three statements, decided on each draw (one scenario, one seed) from its ``proposed`` and
``pi`` runs (:func:`decide_draw`):

* H1 (claim): the proposed controller brings the cross-track error into the band
  (``simulation.band``) within ``simulation.settle_time`` and keeps it there to the end;
* H2 (check): the governor's references (u_o, r_o) lie inside the box and the energy ellipse
  in every period, every solve optimal (true by construction of a correct solver; a failure
  would reveal a solver's wrong answer or a loop that bypasses it);
* H3 (claim): the governor costs no settled accuracy: the proposed controller's RMS
  cross-track error over the last 20 % is at most the PI baseline's (partly: above it, but
  both within a fifth of the band, a difference of no practical weight).

``auv-study claims`` and campaigns both run on the toolkit's campaign engine
(:mod:`study.experiments.campaign`): a claims run is a campaign whose run i takes the seed
``disturbance.seed + i``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from examples.horizontal.scenario import FAMILY
from study.experiments.claims import FAILS, HOLDS, PARTLY, ClaimInfo, Kind
from study.experiments.family import CampaignRow, ClaimsOutcome, ClaimsRequest
from study.registry import FailureContract

__all__ = ["CLAIMS", "STUDY", "decide_draw", "run_figures"]

CLAIMS: tuple[ClaimInfo, ...] = (
    ClaimInfo(
        "H1",
        Kind.CLAIM,
        "the proposed controller's cross-track error enters the band within the settle time "
        "and stays there",
        "proposed settles in the band in time",
    ),
    ClaimInfo(
        "H2",
        Kind.CHECK,
        "the governor's references lie in the box and the energy ellipse in every period",
        "references inside box and ellipse",
        "the governor's problem has them as constraints: a failure is a solver's wrong answer",
    ),
    ClaimInfo(
        "H3",
        Kind.CLAIM,
        "the governor costs no settled accuracy: the proposed RMS cross-track error over the "
        "last 20 % is at most the PI baseline's",
        "proposed RMS <= PI RMS, settled",
    ),
)
DECIDING = ("proposed", "pi")
CLAIM_SEEDS = 100  # the claims' seeds when --seeds is not given


def run_figures(sc: Any, run: Any) -> dict[str, Any]:
    """One run's figures for a campaign row (the :class:`~examples.horizontal.loop.HSummary`
    fields, solver apart)."""
    s = run.summary
    return {k: v for k, v in s.to_dict().items() if k != "solver"}


def decide_draw(by: dict[str, dict[str, Any]], band: float, settle: float) -> dict[str, str]:
    """H1-H3 of one draw from its runs' figures (``by[controller][metric]``)."""
    p, pi = by["proposed"], by["pi"]
    ttb = p["time_to_band"]
    ok = not p["diverged"] and ttb is not None and math.isfinite(ttb)
    h1 = HOLDS if ok and ttb <= settle else FAILS
    h2 = HOLDS if p["inside_share"] == 1.0 and p["optimal_share"] == 1.0 else FAILS
    a, b = p["rms_last20"], pi["rms_last20"]
    if not (math.isfinite(a) and math.isfinite(b)):
        h3 = FAILS
    elif a <= b:
        h3 = HOLDS
    elif max(a, b) <= band / 5:
        h3 = PARTLY
    else:
        h3 = FAILS
    return {"H1": h1, "H2": h2, "H3": h3}


def _rates(verdicts: list[dict[str, str]]) -> list[dict]:
    """Each claim's rate over the decided draws, with its Wilson interval and verdict (the
    record form of the 6-DOF family's)."""
    from study.experiments.claims import family_z, rate_verdict, wilson

    z = family_z(len(CLAIMS))  # this family's own claims: the interval and the verdict alike
    out = []
    for info in CLAIMS:
        vs = [v[info.id] for v in verdicts]
        h, pa, n = vs.count(HOLDS), vs.count(PARTLY), len(vs)
        lo, hi = wilson(h, n, z)
        out.append(
            {
                "id": info.id,
                "kind": info.kind.value,
                "text": info.text,
                "rule": info.text,
                "n": n,
                "holds": h,
                "partly": pa,
                "fails": n - h - pa,
                "rate": h / n if n else math.nan,
                "ci_low": lo,
                "ci_high": hi,
                "verdict": rate_verdict(h, pa, n, z),
                "z": z,
                "seed_verdict": None,
                "seed_figure": None,
            }
        )
    return out


def _claims_spec(req: ClaimsRequest):
    """The campaign of a claims run: run i takes the seed ``disturbance.seed + i``."""
    from study.experiments.campaign import CampaignSpec, validate_draws
    from study.model.scenario import load_scenario, parse_overrides

    fixed = parse_overrides(list(req.sets))
    sc = load_scenario(req.scenario, fixed)
    spec = CampaignSpec(
        name=f"claims-{sc.name}",
        source=f"claims of {req.scenario}",
        base=req.scenario,
        runs=req.seeds_or(CLAIM_SEEDS),
        seed=0,
        controllers=DECIDING,
        solver=sc.governor.solver,
        fixed=fixed,
        sample={"disturbance.seed": {"kind": "index", "start": int(sc.disturbance.seed)}},
        family=FAMILY,
    )
    return validate_draws(spec)


@dataclass(frozen=True)
class ClaimsResultH:
    """A claims run: the scenario, the per-draw verdicts, the rates, the campaign."""

    scenario: str
    draws: pd.DataFrame  # one row per (run, seed, claim): verdict
    rates: list[dict]
    campaign: Any


def _verdicts(table: pd.DataFrame) -> tuple[list[int], list[dict[str, str]]]:
    rows = table[table["controller"].isin(DECIDING) & table["status"].ne("error")]
    runs, verdicts = [], []
    for run, g in rows.groupby("run", sort=True):
        by = {
            r["controller"]: {k[2:]: v for k, v in r.items() if k.startswith("m.")}
            for r in g.to_dict("records")
        }
        if set(by) >= set(DECIDING):
            band, settle = float(g["band"].iloc[0]), float(g["settle_time"].iloc[0])
            runs.append(int(run))
            verdicts.append(decide_draw(by, band, settle))
    return runs, verdicts


@dataclass(frozen=True)
class _HorizontalStudy:
    """The family's :class:`~study.experiments.family.StudyPart`."""

    family: str = FAMILY
    quantile_metrics: Any = None
    deciding: tuple[str, ...] = DECIDING
    claims_options: frozenset[str] = frozenset()
    # the governor bounds the references (u_o, r_o), not the inputs: no controller here is
    # built to keep the actuators unclipped, so a clip is a rate, no failure of its run
    contracts: Any = field(
        default_factory=lambda: {c: FailureContract.TRACK for c in ("proposed", "pi")}
    )

    def claims(self) -> tuple[Any, ...]:
        return CLAIMS

    def campaign_row(self, sc: Any, controller: str, solver: str | None) -> CampaignRow:
        from examples.horizontal.loop import simulate_h

        run = simulate_h(sc, controller, solver=solver)
        fig = run_figures(sc, run)
        band = sc.simulation.band
        cols: dict[str, Any] = {"band": band, "settle_time": sc.simulation.settle_time}
        cols |= {f"m.{k}": v for k, v in fig.items()}
        cols |= {
            "p.tracked": math.isfinite(fig["time_to_band"]) and not fig["diverged"],
            "p.settled_small": fig["max_last20"] <= band / 5,
            "p.references_inside": fig["inside_share"] == 1.0,
            # the inputs the law demanded were never clipped (the campaign's (4) rate)
            "p.input_bounds_kept": fig["saturated_share"] == 0.0,
        }
        return CampaignRow(run.diverged, cols, run.log)

    def draw_claims(self, table: pd.DataFrame) -> tuple[list[dict], int]:
        _, verdicts = _verdicts(table)
        return _rates(verdicts), int(table["run"].nunique()) - len(verdicts)

    def check_claims(self, req: ClaimsRequest) -> None:
        from study.errors import StudyError
        from study.experiments.campaign import MAX_RUNS, check_folder

        if req.seeds_or(CLAIM_SEEDS) > MAX_RUNS:
            raise StudyError(f"--seeds {req.seeds} is over the limit of {MAX_RUNS:,}")
        check_folder(req.out, _claims_spec(req))  # the scenario and --set: one line

    def run_claims(
        self,
        req: ClaimsRequest,
        say: Callable[[str], None],
        progress: Callable[[int, int], None] | None = None,
    ) -> ClaimsOutcome:
        from study.experiments.campaign import run_campaign

        spec = _claims_spec(req)
        say(f"{req.seeds_or(CLAIM_SEEDS)} seeds x {len(DECIDING)} controllers of {req.scenario}")
        result = run_campaign(
            spec,
            req.out,
            workers=req.workers,
            scheduler=req.scheduler,
            plugins=list(req.plugins),
            progress=progress is not None,
            say=say,
        )
        runs, verdicts = _verdicts(result.table)
        seed0 = spec.sample["disturbance.seed"]["start"]
        draws = pd.DataFrame(
            [
                {"run": r, "seed": seed0 + r, "id": cid, "verdict": v}
                for r, vd in zip(runs, verdicts, strict=True)
                for cid, v in vd.items()
            ]
        )
        rates = _rates(verdicts)
        stats = result.statistics
        retry = stats.get("retryable", 0) + stats.get("missing", 0)
        res = ClaimsResultH(req.scenario, draws, rates, result)
        return ClaimsOutcome(res, rates, retry)


STUDY = _HorizontalStudy(
    quantile_metrics={
        "m.final_error": ("final |e_y| (m)", 1.0),
        "m.rms_last20": ("e_y RMS, last 20 % (m)", 1.0),
        "m.time_to_band": ("time to band (s)", 1.0),
        "m.inside_share": ("share of periods with references inside", 1.0),
        "m.saturated_share": ("share of periods with a clipped input", 1.0),
    }
)
