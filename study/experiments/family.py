"""The experiments layer's part of each model family (:mod:`study.family`).

A :class:`StudyPart` gives the campaign engine (:mod:`study.experiments.campaign`), which is
the same for every family, what differs: one run's row of figures
(:meth:`~StudyPart.campaign_row`: ``m.NAME`` metrics and ``p.NAME`` properties, with the
run's log), the metrics whose quantiles a campaign's summary reports, the failure contract of
each of its built-in controllers (:class:`~study.registry.FailureContract`:
:func:`controller_contract` and :func:`run_failed` decide a row's ``failed``), and the
family's claims decided over a campaign's draws.
The vertical plane's is :data:`VERTICAL_STUDY` (:mod:`study.experiments.claims`), 6-DOF's
:data:`SIXDOF_STUDY` (:mod:`study.experiments.study3d`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from study.registry import FAMILY_REGISTRIES, FailureContract

if TYPE_CHECKING:  # the command line asks a family before any heavy import
    import pandas as pd


__all__ = [
    "SIXDOF_STUDY",
    "VERTICAL_STUDY",
    "CampaignRow",
    "ClaimsOutcome",
    "ClaimsRequest",
    "StudyPart",
    "controller_contract",
    "run_failed",
]


@dataclass(frozen=True)
class CampaignRow:
    """One run's part of a campaign row.

    Attributes
    ----------
    diverged : bool
        Whether the run diverged.
    columns : dict
        ``m.NAME`` (metrics), ``p.NAME`` (properties, booleans) and any other column the
        family's claims read.
    log : pandas.DataFrame
        The run's log (kept with ``--keep-logs``).
    """

    diverged: bool
    columns: dict[str, Any]
    log: pd.DataFrame


@dataclass(frozen=True)
class ClaimsRequest:
    """What ``auv-study claims`` asks of a family (its options, checked).

    Attributes
    ----------
    scenario : str
        The scenario (a shipped name or a file).
    sets : tuple of str
        ``--set`` overrides as ``KEY=VALUE``.
    seeds : int or None
        How many draws (seeds or set-ups; the vertical plane: the noise sample's cap); None:
        the family's default.
    draws : int or None
        The vertical plane: the population sample's cap (None: its default).
    population : str or None
        The vertical plane: a population file (None: the default population).
    tune : int or None
        The vertical plane: each controller's tuning trials (None: the default; 0: none).
    out : Path
        The output folder.
    workers : int or None
        Dask LocalCluster workers.
    scheduler : str or None
        An existing Dask scheduler's address.
    plugins : tuple of str
        Plugin modules the workers import.
    mpc_draws : int or None
        How many draws run the MPC too (where the family's claims compare one).
    call_timeout : float or None
        The workers' per-call limit of a plugin's code (:mod:`study.sim.guard`; None: its
        default).
    """

    scenario: str
    sets: tuple[str, ...] = ()
    seeds: int | None = None
    out: Path = Path("claims")
    draws: int | None = None
    population: str | None = None
    tune: int | None = None

    def seeds_or(self, default: int) -> int:
        """``seeds`` as given, else the family's ``default``."""
        return default if self.seeds is None else int(self.seeds)

    workers: int | None = None
    scheduler: str | None = None
    plugins: tuple[str, ...] = ()
    mpc_draws: int | None = None
    call_timeout: float | None = None


@dataclass(frozen=True)
class ClaimsOutcome:
    """What a family's claims computed: the result (for its report part to write), one
    record per claim (``--json``), and the runs a rerun would still compute."""

    result: Any
    records: list[dict]
    retry: int = 0
    sets: dict[str, Any] = field(default_factory=dict)  # the --set overrides that ran
    scenario: Any = None  # the resolved scenario the draws start from (scenario.toml)


class StudyPart(Protocol):
    """What a family's experiments offer the campaign engine."""

    family: str
    # row column -> (label, factor): the metrics whose quantiles a summary reports
    quantile_metrics: dict[str, tuple[str, float]]
    # the controllers whose rows decide the family's claims over draws
    deciding: tuple[str, ...]

    def claims(self) -> tuple[Any, ...]:
        """The family's claims and checks (:class:`~study.experiments.claims.ClaimInfo`),
        defined once: id, kind, the words, the short words, why a check holds."""

    def campaign_row(self, sc: Any, controller: str, solver: str | None) -> CampaignRow:
        """Simulate one draw's scenario with one controller and give its row's figures."""

    # the failure contract of each built-in controller (a registered one declares its own:
    # study.registry.register_controller's contract); a name missing here is held to TRACK
    contracts: dict[str, FailureContract]

    def draw_claims(self, table: pd.DataFrame) -> tuple[list[dict], int]:
        """The family's claims over a campaign's draws (records of
        :meth:`study.experiments.claims.ClaimRate.record`), and the draws left undecided."""

    # the options of ``claims`` besides --scenario, --set, --seeds, --workers, --out
    claims_options: frozenset[str]

    def check_claims(self, req: ClaimsRequest) -> None:
        """Every check of a claims run before any work (the scenario, the folder)."""

    def run_claims(
        self,
        req: ClaimsRequest,
        say: Callable[[str], None],
        progress: Callable[[int, int], None] | None = None,
    ) -> ClaimsOutcome:
        """Decide the family's claims over ``req.seeds`` draws (``say`` a line of news,
        ``progress(done, total)`` as runs finish)."""


# the vertical plane's quantiles (study.sim.summary.RunSummary's flat fields; checked below)
_VERTICAL_METRICS = {
    "m.tracking.final_norm": ("final ||e||", 1.0),
    "m.tracking.x_e.rms_last20": ("x_e RMS, last 20 % (m)", 1.0),
    "m.tracking.z_e.rms_last20": ("z_e RMS, last 20 % (m)", 1.0),
    "m.tracking.time_to_band_s": ("time to band (s)", 1.0),
    "m.input_violations.u.all.largest": ("largest tau_u excess (N)", 1.0),
    "m.input_violations.q.all.largest": ("largest tau_q excess (N m)", 1.0),
    "m.eso.q.relative": ("ESO relative error, pitch", 1.0),
    "m.actuator.q.rms_above_1hz": ("tau_q RMS above 1 Hz (N m)", 1.0),
    "m.control_time.p99_s": ("control time p99 (µs)", 1e6),
}


def check_metric_names() -> None:
    """Every quantile column is a RunSummary field: a renamed field fails here (the campaign
    engine calls it at its import)."""
    from study.sim.summary import flat_columns

    known = {f"m.{c}" for c in flat_columns(governor=True, mpc=True)}
    missing = sorted(set(_VERTICAL_METRICS) - known)
    if missing:
        raise RuntimeError(f"campaign metrics name no RunSummary field: {', '.join(missing)}")


def controller_contract(family: str, controller: str) -> FailureContract:
    """The failure contract a campaign holds ``controller`` of ``family`` to.

    The one its registration declared (:func:`study.registry.register_controller`'s
    ``contract`` or its factory's ``failure_contract``), else the family's for its built-ins
    (:attr:`StudyPart.contracts`; a family part of an older plugin that has only
    ``keeps_bounds(controller)`` is read through it), else ``TRACK``.
    """
    from study.family import get_family

    reg = FAMILY_REGISTRIES[family].controllers
    declared = reg.contract(controller)
    if declared is not None:
        return declared
    part = get_family(family).study_part()
    own = getattr(part, "contracts", None)
    if own is not None:
        return own.get(controller, FailureContract.TRACK)
    keeps = getattr(part, "keeps_bounds", None)
    if keeps is not None:
        return FailureContract.TRACK_WITHIN_BOUNDS if keeps(controller) else FailureContract.TRACK
    return FailureContract.TRACK


def _holds(v: Any) -> bool:
    """A property cell as a truth value; a missing one (None, NaN, NA) does not hold."""
    try:
        return v is not None and not (isinstance(v, float) and math.isnan(v)) and bool(v)
    except (TypeError, ValueError):  # pandas.NA
        return False


def run_failed(contract: FailureContract, status: str, tracked: Any, bounds_kept: Any) -> bool:
    """Whether a row failed by ``contract``: an error or a diverged run, a run that did not
    track (``p.tracked`` false or missing), and under ``TRACK_WITHIN_BOUNDS`` one that broke
    (4) (``p.input_bounds_kept`` false or missing)."""
    if status != "ok" or not _holds(tracked):
        return True
    return contract.bounds and not _holds(bounds_kept)


# the governed controller and the MPCs (inputs bounded in their problem) are to keep (4);
# the ESO-based, PI and ALOS baselines are not built to (C9 expects them not to)
_BOUNDED, _TRACK = FailureContract.TRACK_WITHIN_BOUNDS, FailureContract.TRACK
_VERTICAL_CONTRACTS = {
    "proposed": _BOUNDED,
    "mpc": _BOUNDED,
    "mpc-oracle": _BOUNDED,
    "eso": _TRACK,
    "pi": _TRACK,
}
_SIXDOF_CONTRACTS = {
    "proposed": _BOUNDED,
    "mpc": _BOUNDED,
    "eso": _TRACK,
    "pi": _TRACK,
    "alos": _TRACK,
}


@dataclass(frozen=True)
class _VerticalStudy:
    family: str = "vertical"
    quantile_metrics: Any = None
    deciding: tuple[str, ...] = ("proposed", "eso", "pi")
    contracts: Any = field(default_factory=lambda: dict(_VERTICAL_CONTRACTS))

    def campaign_row(self, sc: Any, controller: str, solver: str | None) -> CampaignRow:
        from study.experiments.claims import (
            ANALYSIS_COLUMN,
            SUMMARY_COLUMN,
            claim_analysis,
            run_properties,
        )
        from study.sim.metrics import jsonable
        from study.sim.simulate import simulate
        from study.sim.summary import _flatten

        run = simulate(sc, controller, solver=solver)
        s = run.summary
        whole = jsonable(s.to_dict())  # once: the columns and the stored summary
        flat: dict[str, Any] = {}
        _flatten("", whole, flat)  # columns from RunSummary's fields (as s.flat())
        for k in ("scenario", "controller", "solver", "seed", "loop", "summary_version"):
            flat.pop(k)  # the row's own columns say these
        cols = {f"m.{k}": v for k, v in flat.items()}
        cols |= {f"p.{k}": v for k, v in run_properties(s).items()}
        # the whole summary (and the proposed run's analysis): every claim per draw
        cols[SUMMARY_COLUMN] = json.dumps(whole)
        if controller == "proposed":
            cols[ANALYSIS_COLUMN] = json.dumps(claim_analysis(sc, run.log))
        return CampaignRow(run.diverged, cols, run.log)

    def claims(self) -> tuple[Any, ...]:
        from study.experiments.claims import VERTICAL_CLAIMS

        return VERTICAL_CLAIMS

    def draw_claims(self, table: pd.DataFrame) -> tuple[list[dict], int]:
        from study.experiments.claims import claim_rates, draw_claims

        decided = draw_claims(table)
        undecided = int(table["run"].nunique()) - len(decided) if not table.empty else 0
        return [r.record() for r in claim_rates(decided)], undecided

    claims_options: frozenset[str] = frozenset({"scheduler", "json", "draws", "population", "tune"})

    def _caps(self, req: ClaimsRequest) -> tuple[int, int]:
        from study.experiments.claimrun import DEFAULT_DRAWS, DEFAULT_SEEDS

        return (
            req.draws if req.draws is not None else DEFAULT_DRAWS,
            req.seeds_or(DEFAULT_SEEDS),
        )

    def check_claims(self, req: ClaimsRequest) -> None:
        from study.model.scenario import load_scenario, parse_overrides

        # one line naming a bad key, before the heavy imports below
        load_scenario(req.scenario, parse_overrides(req.sets))
        from study.errors import StudyError
        from study.experiments.campaign import MAX_RUNS
        from study.experiments.claimrun import (
            check_claims_folder,
            claims_spec,
            population_spec,
        )
        from study.experiments.population import MAX_DRAWS, load_population

        draws, seeds = self._caps(req)
        if seeds > MAX_RUNS:
            raise StudyError(f"--seeds {seeds} is over the limit of {MAX_RUNS:,}")
        if draws > MAX_DRAWS:
            raise StudyError(f"--draws {draws} is over the limit of {MAX_DRAWS:,}")
        load_population(req.population)  # the file's own errors first, in one line
        plan = population_spec(req.scenario, list(req.sets), draws, req.population)
        spec, _ = claims_spec(req.scenario, list(req.sets), seeds)
        check_claims_folder(req.out, plan.spec, spec)

    def run_claims(
        self,
        req: ClaimsRequest,
        say: Callable[[str], None],
        progress: Callable[[int, int], None] | None = None,
    ) -> ClaimsOutcome:
        from study.experiments.claimrun import run_claims
        from study.experiments.tuning import DEFAULT_TRIALS

        draws, seeds = self._caps(req)
        result = run_claims(
            req.scenario,
            req.out,
            list(req.sets),
            seeds,
            draws=draws,
            population=req.population,
            tune=DEFAULT_TRIALS if req.tune is None else req.tune,
            workers=req.workers,
            scheduler=req.scheduler,
            plugins=list(req.plugins),
            progress=True,
            say=say,
            call_timeout=req.call_timeout,
        )
        retry = sum(
            smp.campaign.statistics.get("retryable", 0) + smp.campaign.statistics.get("missing", 0)
            for smp in (result.population, result.tuned, result.noise)
            if smp is not None
        )
        return ClaimsOutcome(result, [r.record() for r in result.rates], retry)


# the 6-DOF runs' columns (study.experiments.study3d.run_figures3d; tests/test_campaign3d.py
# checks that every one is a column of the rows)
_SIXDOF_METRICS = {
    "m.final_error": ("final error (m)", 1.0),
    "m.max_last20": ("largest error, last 20 % (m)", 1.0),
    "m.rms_last20": ("RMS error, last 20 % (m)", 1.0),
    "m.time_to_band": ("time to band (s)", 1.0),
    "m.iae": ("IAE of the error (m s)", 1.0),
    "m.inputs_kept": ("share of periods with inputs inside (4)", 1.0),
    "m.commands_excess": ("guidance commands beyond (20) (m/s, rad/s)", 1.0),
    "m.energy_active": ("share of periods on the energy ellipse", 1.0),
}


def properties3d(fig: dict[str, Any], band: float) -> dict[str, bool]:
    """Claim-type properties of one 6-DOF run from its figures
    (:func:`study.experiments.study3d.run_figures3d`), for the hold rates: the counterparts
    of :func:`study.experiments.claims.run_properties` (the band is the scenario's)."""
    from study.experiments.study3d import EXCESS_TOL

    return {
        "tracked": math.isfinite(fig["time_to_band"]) and not fig["diverged"],
        "settled_small": fig["max_last20"] <= band / 5,
        "input_bounds_kept": fig["inputs_kept"] == 1.0,
        "energy_kept": fig["energy_kept"] == 1.0,
        "speed_bounds_kept": fig["reference_excess"] <= EXCESS_TOL,
    }


@dataclass(frozen=True)
class _SixDofStudy:
    family: str = "6dof"
    quantile_metrics: Any = None
    deciding: tuple[str, ...] = ("proposed", "eso", "pi", "alos")
    contracts: Any = field(default_factory=lambda: dict(_SIXDOF_CONTRACTS))

    def campaign_row(self, sc: Any, controller: str, solver: str | None) -> CampaignRow:
        from study.experiments.study3d import run_figures3d
        from study.sim.loop3d import simulate3d

        run = simulate3d(sc, controller, solver=solver)
        fig = run_figures3d(sc, run)
        cols: dict[str, Any] = {"band": sc.simulation.band}
        cols |= {f"m.{k}": v for k, v in fig.items() if k != "wall_s"}
        cols |= {f"p.{k}": v for k, v in properties3d(fig, sc.simulation.band).items()}
        return CampaignRow(run.diverged, cols, run.log)

    def claims(self) -> tuple[Any, ...]:
        from study.experiments.study3d import SIXDOF_CLAIMS

        return SIXDOF_CLAIMS

    def draw_claims(self, table: pd.DataFrame) -> tuple[list[dict], int]:
        """The 6-DOF claims' rates over the draws whose deciding runs all finished: each draw
        decided by :func:`study.experiments.study3d.decide_draw`."""
        from study.experiments.claims import HOLDS, PARTLY, family_z, rate_verdict, wilson
        from study.experiments.study3d import CLAIMS3D, MPC, decide_draw

        # the MPC's run, where the spec names it, decides M1-M3 of its draw
        rows = table[table["controller"].isin((*self.deciding, MPC)) & table["status"].ne("error")]
        verdicts = []
        for _, g in rows.groupby("run", sort=True):
            by = {
                r["controller"]: {k[2:]: v for k, v in r.items() if k.startswith("m.")}
                for r in g.to_dict("records")
            }
            if set(by) >= set(self.deciding):
                verdicts.append(decide_draw(by, float(g["band"].iloc[0])))
        out = []
        for cid, text in CLAIMS3D.items():
            vs = [v[cid] for v in verdicts if cid in v]
            if verdicts and not vs:
                continue  # M1-M3 without the MPC among the spec's controllers
            h, pa, n = vs.count(HOLDS), vs.count(PARTLY), len(vs)
            z = family_z(len(CLAIMS3D))  # the 3-D claims and checks: one family
            lo, hi = wilson(h, n, z)  # the verdict's own interval
            out.append(
                {
                    "id": cid,
                    "kind": "check" if cid[0] in "KE" else "claim",
                    "text": text,
                    "rule": text,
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
        return out, int(table["run"].nunique()) - len(verdicts)

    claims_options: frozenset[str] = frozenset({"mpc_draws"})

    def _mpc_draws(self, req: ClaimsRequest) -> int:
        from study.experiments.study3d import MPC_DRAWS

        return min(self._draws(req), MPC_DRAWS if req.mpc_draws is None else req.mpc_draws)

    def _draws(self, req: ClaimsRequest) -> int:
        return req.seeds_or(SIXDOF_CLAIM_DRAWS)

    def check_claims(self, req: ClaimsRequest) -> None:
        from study.files import claim_folder
        from study.model.scenario import load_scenario, parse_overrides, scenario_files
        from study.sim.family import check_controllers

        sc = load_scenario(req.scenario, parse_overrides(req.sets))  # one line naming a key
        if self._mpc_draws(req):
            check_controllers(self.family, ["mpc"], sc)  # one line where CasADi is missing
        names = ["claims.md", "claims.csv", "runs.csv", "scenario.toml"]
        claim_folder(req.out, "claims", names, scenario_files(req.scenario))

    def run_claims(
        self,
        req: ClaimsRequest,
        say: Callable[[str], None],
        progress: Callable[[int, int], None] | None = None,
    ) -> ClaimsOutcome:
        from study.experiments.study3d import CONTROLLERS, run_study3d
        from study.model.scenario import load_scenario, parse_overrides

        mpc_draws = self._mpc_draws(req)
        sets = parse_overrides(req.sets)
        n = self._draws(req)
        say(
            f"{n} draws x {len(CONTROLLERS)} controllers of {req.scenario}, and the "
            f"MPC on {mpc_draws} of them"
        )
        st = run_study3d(
            [req.scenario],
            draws=n,
            workers=req.workers,
            overrides=sets,
            mpc_draws=mpc_draws,
            progress=progress,
        )
        sc = load_scenario(req.scenario, sets)
        return ClaimsOutcome(st, st.claims.to_dict("records"), sets=sets, scenario=sc)


SIXDOF_CLAIM_DRAWS = 100  # the 6-DOF claims' draws when --seeds is not given (as before)
VERTICAL_STUDY = _VerticalStudy(quantile_metrics=_VERTICAL_METRICS)
SIXDOF_STUDY = _SixDofStudy(quantile_metrics=_SIXDOF_METRICS)
