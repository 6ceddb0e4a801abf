"""``auv-study claims``: the claims C1-C11 and the checks K1-K3 decided over a designed
population of set-ups, beside their rates over disturbance seeds alone.

Two samples, each a campaign (:mod:`study.experiments.campaign`) of the proposed, ESO-based and
PI controllers, on Dask over the compiled loop, resumable (a rerun into the same folder computes
only what is missing):

* **the population** (``DIR/population/``): draw i is the scenario moved by the i-th point of
  the population's quasi-random design (:mod:`study.experiments.population`; the default
  ``study/populations/vertical.toml`` moves the start, path.chi0, the sudden changes, the trim,
  E_max, the disturbance intensity and the nominal masses), with a fresh disturbance seed;
* **the noise** (``DIR/noise/``): run i is the scenario as given with the disturbance seed
  ``s0 + i`` (``s0`` its own seed: run 0 is the scenario itself).

**Sequential.** Each sample is drawn in looks of 25, 50, 100, ... draws up to its cap
(:func:`looks`) and stops at the first look where every claim's interval decides (holds, partly,
fails; :func:`study.experiments.claims.rate_verdict`); a claim still open at the cap is
``undecided`` at that n. The intervals are family-wise: Bonferroni over the 14 claims and checks
and the looks planned (:func:`study.experiments.claims.family_z`), so the labels do not depend
on where the sampling stopped.

**Beyond the rate.** Per claim, where it flips over the population
(:func:`study.experiments.population.flip_conditions`) and, per draw, the paired effects of the
proposed controller against each baseline (:func:`study.experiments.population.paired_effects`).

:func:`run_claims` returns a :class:`ClaimsResult` (data only); :mod:`study.report.claims`
writes ``claims.json``, ``claims.csv``, ``population.csv`` and ``claims.md``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from study.experiments.campaign import (
    CONNECT_TIMEOUT_S,
    NO_WORKER_TIMEOUT_S,
    CampaignResult,
    CampaignSpec,
    _connect,
    check_folder,
    run_campaign,
    validate_draws,
)
from study.experiments.claims import (
    DRAW_CONTROLLERS,
    FAMILY_INTERVALS,
    HOLDS,
    NOT_APPLICABLE,
    SUMMARY_COLUMN,
    UNDECIDED,
    ClaimRate,
    claim_rates,
    draw_claims,
    family_z,
)
from study.experiments.population import PopulationSpec
from study.model.scenario import load_scenario

__all__ = [
    "CLAIMS_OUTPUTS",
    "DEFAULT_DRAWS",
    "DEFAULT_SEEDS",
    "FIRST_LOOK",
    "ClaimsResult",
    "Sample",
    "check_claims_folder",
    "claims_spec",
    "looks",
    "PopulationPlan",
    "population_spec",
    "run_claims",
]

DEFAULT_DRAWS = 200  # the population's cap: "holds" needs 100 draws at 14 x 4 intervals
DEFAULT_SEEDS = 200  # the noise sample's cap
FIRST_LOOK = 25
# A run's seed is s0 + i with i < seeds; seeds are drawn by the numpy SeedSequence of the
# disturbance module, so neighbouring integers give independent realisations.
# the files a claims folder holds besides its campaign folders (the report part names them too)
CLAIMS_OUTPUTS = (
    "claims.json",
    "claims.csv",
    "claims.md",
    "population.csv",
    "scenario.toml",
    "tuning.json",
)


def looks(cap: int) -> list[int]:
    """The sample sizes at which a sequential run looks: 25, 50, 100, ... below ``cap``, then
    ``cap`` (one look when ``cap`` <= 25)."""
    out, n = [], FIRST_LOOK
    while n < cap:
        out.append(n)
        n *= 2
    return [*out, cap]


@dataclass(frozen=True)
class Sample:
    """One sample's outcome: its ``rates`` (per claim), the draws it took (``n``) of its
    ``cap``, the looks it went through, and its campaign."""

    name: str
    rates: tuple[ClaimRate, ...]
    n: int
    cap: int
    looks: tuple[int, ...]
    z: float
    campaign: CampaignResult
    decided: dict = field(default_factory=dict, repr=False)


@dataclass(frozen=True)
class ClaimsResult:
    """The claims of one scenario over its population of set-ups and over seeds alone.

    Attributes
    ----------
    scenario : str
        The scenario's name (after ``--set``).
    overrides : tuple of str
        The ``--set`` overrides, as given.
    seeds, own_seed : int
        How many noise seeds were drawn, and the scenario's own (noise run 0).
    rates : tuple of ClaimRate
        Per claim and check, in order (C1..C11, then K1..K3), over the population: each with
        its ``noise`` rate, ``effects`` and ``conditions``.
    draws : pandas.DataFrame
        One row per (sample, draw, claim): ``sample`` (population or noise), ``run``,
        ``seed``, ``id``, ``kind``, ``verdict``, ``figure`` (``claims.csv``).
    undecided : int
        Draws whose claims could not be decided (a run failed; the campaign's rows say why).
    campaign : CampaignResult
        The population's campaign (its table and statistics).
    resolved : Scenario or None
        The scenario as given (``--set`` applied): ``scenario.toml``.
    population, noise : Sample
        The two samples.
    tuned : Sample or None
        The population again with every controller's tuned values (``--tune``), or None.
    tuning : tuple of Tuned
        :func:`study.experiments.tuning.tune`'s result per controller (empty without it).
    factors : pandas.DataFrame
        The population's draws: ``draw``, ``seed`` and one column per factor
        (``population.csv``).
    spec : PopulationSpec
        The population.
    """

    scenario: str
    overrides: tuple[str, ...]
    seeds: int
    own_seed: int
    rates: tuple[ClaimRate, ...]
    draws: pd.DataFrame
    undecided: int
    campaign: CampaignResult
    resolved: Any = field(default=None, repr=False, compare=False)
    population: Sample | None = field(default=None, repr=False, compare=False)
    noise: Sample | None = field(default=None, repr=False, compare=False)
    factors: pd.DataFrame | None = field(default=None, repr=False, compare=False)
    spec: PopulationSpec | None = field(default=None, repr=False, compare=False)
    tuned: Sample | None = field(default=None, repr=False, compare=False)
    tuning: tuple = field(default=(), repr=False, compare=False)

    def record(self) -> dict:
        """The JSON record: the set-up, the two samples and one record per claim."""
        pop, noise = self.population, self.noise
        return {
            "scenario": self.scenario,
            "overrides": list(self.overrides),
            "seeds": self.seeds,
            "own_seed": self.own_seed,
            "draws": pop.n if pop else 0,
            "draws_cap": pop.cap if pop else 0,
            "seeds_cap": noise.cap if noise else 0,
            "looks": {
                "population": list(pop.looks) if pop else [],
                "noise": list(noise.looks) if noise else [],
            },  # fmt: skip
            "z": pop.z if pop else None,
            "population": self.spec.record() if self.spec else None,
            "undecided_draws": self.undecided,
            "tuning": [t.record() for t in self.tuning],
            "claims": [r.record() for r in self.rates],
        }


def _overrides(sets: list[str] | tuple[str, ...]) -> dict:
    from study.model.scenario import parse_overrides

    return parse_overrides(list(sets))


def claims_spec(scenario: str, sets: list[str] | tuple[str, ...] = (), seeds: int = DEFAULT_SEEDS):
    """The campaign spec of the noise sample of ``scenario`` over ``seeds`` seeds
    (validated), and the scenario."""
    fixed = _overrides(sets)
    sc = load_scenario(scenario, fixed)
    spec = CampaignSpec(
        name=f"claims-{sc.name}",
        source=f"claims of {scenario}",
        base=scenario,
        runs=int(seeds),
        seed=0,
        controllers=DRAW_CONTROLLERS,
        solver=sc.governor.solver,
        fixed=fixed,
        sample={"disturbance.seed": {"kind": "index", "start": int(sc.disturbance.seed)}},
    )
    return validate_draws(spec), sc


@dataclass(frozen=True)
class PopulationPlan:
    """A population sample's campaign spec (its design values for ``draws`` draws), the
    population and its factor table (:func:`population_spec`)."""

    spec: CampaignSpec
    population: PopulationSpec
    factors: pd.DataFrame


def population_spec(
    scenario: str,
    sets: list[str] | tuple[str, ...] = (),
    draws: int = DEFAULT_DRAWS,
    population: str | Path | None = None,
    validate: bool = True,
) -> PopulationPlan:
    """The campaign spec of the population sample, the population and its factor table; the
    spec's key is the design's (:class:`~study.experiments.population.Design`), so a larger
    cap into the same folder reuses the draws already run."""
    from study.experiments.population import design, load_population, scenario_keys

    fixed = _overrides(sets)
    sc = load_scenario(scenario, fixed)
    pop = load_population(population, scenario_keys(sc))
    d = design(pop, sc, draws)
    keys = list(d.overrides[0])
    sample = {
        k: {"kind": "design", "values": [ov[k] for ov in d.overrides], "key": d.key} for k in keys
    }
    spec = CampaignSpec(
        name=f"claims-population-{sc.name}",
        source=f"the population {pop.source} of {scenario}",
        base=scenario,
        runs=int(draws),
        seed=pop.seed,
        controllers=DRAW_CONTROLLERS,
        solver=sc.governor.solver,
        fixed=fixed,
        sample=sample,
    )
    return PopulationPlan(validate_draws(spec) if validate else spec, pop, d.factors)


def check_claims_folder(out: Path, pop_spec: CampaignSpec, noise_spec: CampaignSpec) -> None:
    """Every check of the claims folder and its two campaign folders, before any run."""
    from study.files import OUTPUT_MARKER, OutputError, check_output_file

    out = Path(out)
    if not out.exists():
        return
    if not out.is_dir():
        raise OutputError(f"{out}: exists and is not a folder")
    marker = out / OUTPUT_MARKER
    mine = marker.is_file() and marker.read_text(errors="replace").strip() == "claims"
    if not mine and any(out.iterdir()):
        raise OutputError(
            f"{out}: holds files `auv-study claims` did not write (no {OUTPUT_MARKER} marker); "
            "choose another folder or empty it"
        )
    for name in CLAIMS_OUTPUTS:
        check_output_file(out / name)
    check_folder(out / "population", pop_spec)
    check_folder(out / "noise", noise_spec)
    tuned = out / "tuned"
    if tuned.is_symlink() or (tuned.exists() and not tuned.is_dir()):
        raise OutputError(f"{tuned}: exists and is not the claims' own folder")


def _sequential(
    name: str,
    spec: CampaignSpec,
    folder: Path,
    cap: int,
    z: float,
    run: Callable[[CampaignSpec, Path], CampaignResult],
    say: Callable[[str], None] | None,
) -> Sample:
    steps = looks(cap)
    result, decided, rates, n = None, {}, [], 0
    for n in steps:
        result = run(dataclasses.replace(spec, runs=n), folder)
        decided = draw_claims(result.table)
        rates = claim_rates(decided, own=0 if name == "noise" else None, z=z)
        open_ = [r.id for r in rates if r.verdict == UNDECIDED]
        if say is not None:
            say(
                f"{name}: {n} draws, "
                + (
                    "no draw decided (every one has a failed run)"
                    if not decided
                    else f"undecided: {', '.join(open_)}"
                    if open_
                    else "every claim decided"
                )
            )
        if decided and not open_:
            break
    assert result is not None
    return Sample(name, tuple(rates), n, cap, tuple(steps[: steps.index(n) + 1]), z, result,
                  decided)  # fmt: skip


def _figures(table: pd.DataFrame, duration: float) -> dict[int, dict[str, dict[str, float]]]:
    """Per draw and controller, the effect metrics of its stored summary."""
    import json as _json

    from study.experiments.population import run_figures
    from study.sim.summary import RunSummary

    out: dict[int, dict[str, dict[str, float]]] = {}
    if table.empty or SUMMARY_COLUMN not in table:  # no row finished
        return out
    rows = table[table["status"].ne("error")][["run", "controller", SUMMARY_COLUMN]]
    for run, c, raw in rows.itertuples(index=False, name=None):
        s = RunSummary.from_dict(_json.loads(raw))
        out.setdefault(int(run), {})[c] = run_figures(s, duration)
    return out


def _enrich(
    pop: Sample,
    noise: Sample,
    factors: pd.DataFrame,
    spec: PopulationSpec,
    tuned: Sample | None = None,
    duration: float = math.nan,
) -> tuple[ClaimRate, ...]:
    """The population's rates with each claim's noise rate, tuned rate, effects and flip
    conditions."""
    from study.experiments.population import flip_conditions, paired_effects

    # the claims' words and rules with the scenario's own values (a draw's window moves with
    # it), and the scenario's own seed's verdict: from the noise sample, whose run 0 it is
    by_noise = {r.id: r for r in noise.rates}
    by_tuned = {r.id: r for r in tuned.rates} if tuned is not None else {}
    figs = _figures(pop.campaign.table, duration)
    runs = sorted(r for r in pop.decided if set(figs.get(r, {})) >= set(DRAW_CONTROLLERS))
    per = {c: [figs[r][c] for r in runs] for c in DRAW_CONTROLLERS}
    effects = tuple(paired_effects(per, ("eso", "pi"), seed=spec.seed))
    # a one-key factor in the scenario's own terms (path.chi0 = -11.3, not a shift of -1.3)
    tab = factors.set_index("draw").copy()
    names = []
    for f in spec.factors:
        if len(f.keys) == 1 and f.mode in ("shift", "scale"):
            base = {f.keys[0]: _own_value(pop.campaign.spec, f.keys[0])}
            tab[f.keys[0]] = [f.apply(v, base)[f.keys[0]] for v in tab[f.name]]
            names.append(f.keys[0])
        else:
            names.append(f.name)
    out = []
    for r in pop.rates:
        nr = by_noise.get(r.id)
        verdicts = {run: c.verdict for run, cs in pop.decided.items() for c in cs if c.id == r.id}
        ok = [run for run in sorted(verdicts) if verdicts[run] != NOT_APPLICABLE]
        conds: list[str] = []
        if ok and r.kind.value == "claim":
            held = pd.Series([verdicts[run] == HOLDS for run in ok]).to_numpy()
            flips = flip_conditions(tab.loc[ok].reset_index(), held, names, seed=spec.seed)
            conds = [f.words() for f in flips]
        out.append(
            dataclasses.replace(
                r,
                text=nr.text if nr else r.text,
                rule=nr.rule if nr else r.rule,
                seed_verdict=nr.seed_verdict if nr else None,
                seed_figure=nr.seed_figure if nr else None,
                population=pop.n,
                noise=_noise_record(nr) if nr else None,
                tuned=_noise_record(by_tuned[r.id]) if r.id in by_tuned else None,
                effects=effects if r.kind.value == "claim" else (),
                conditions=tuple(conds),
            )
        )
    return tuple(out)


def _tuning(
    out: Path,
    scenario: str,
    sets: list[str] | tuple[str, ...],
    population: str | Path | None,
    trials: int,
    say: Callable[[str], None] | None,
) -> tuple:
    """Each controller's tuning, read back from ``out/tuning.json`` when its key (the
    scenario, the population file, the trials, the code version) matches, else computed and
    written there."""
    import hashlib
    import json

    from solvers import code_version
    from study.experiments.population import DEFAULT_POPULATION
    from study.experiments.tuning import Tuned, tune
    from study.files import write_text

    fixed = _overrides(sets)
    sc = load_scenario(scenario, fixed)
    pop_text = Path(population if population is not None else DEFAULT_POPULATION).read_bytes()
    h = hashlib.sha256(sc.dump().encode())
    for x in (pop_text, trials, code_version()):
        h.update(b"\0" + (x if isinstance(x, bytes) else repr(x).encode()))
    key = h.hexdigest()[:20]
    path = out / "tuning.json"
    try:
        stored = json.loads(path.read_text())
        if stored.get("key") == key:
            return tuple(Tuned(**{**t, "widened": tuple(t["widened"])}) for t in stored["tuned"])
    except (OSError, ValueError, KeyError, TypeError):
        pass  # missing or not ours: computed again, never trusted
    from study.files import OutputError

    parts = out / "tuned" / "runs.parquet"
    if parts.is_dir() and any(parts.iterdir()):  # before the tuning's minutes, not after
        raise OutputError(
            f"{out / 'tuned'}: holds the runs of another tuning (other trials, population or "
            "code); choose another --out or remove that folder"
        )
    result = tune(scenario, fixed, trials=trials, population=population, say=say)
    write_text(path, json.dumps({"key": key, "tuned": [t.record() for t in result]}, indent=2))
    return result


def _own_value(spec: CampaignSpec, key: str) -> Any:
    from study.experiments.population import scenario_value

    return scenario_value(load_scenario(spec.base, spec.fixed), key)


def _noise_record(r: ClaimRate) -> dict:
    return {
        k: getattr(r, k)
        for k in (
            "n",
            "holds",
            "partly",
            "fails",
            "not_applicable",
            "rate",
            "ci_low",
            "ci_high",
            "verdict",
        )  # fmt: skip
    }


def run_claims(
    scenario: str,
    out: Path,
    sets: list[str] | tuple[str, ...] = (),
    seeds: int = DEFAULT_SEEDS,
    workers: int | None = None,
    scheduler: str | None = None,
    plugins: list[str] | None = None,
    progress: bool = False,
    no_worker_timeout: float = NO_WORKER_TIMEOUT_S,
    say: Callable[[str], None] | None = None,
    call_timeout: float | None = None,
    draws: int = DEFAULT_DRAWS,
    population: str | Path | None = None,
    tune: int = 0,
) -> ClaimsResult:
    """Run (or resume) both samples into ``out`` (``out/population``, ``out/noise``) and decide
    every claim on each draw; ``draws`` and ``seeds`` are the two samples' caps (module
    docstring), ``population`` a population file (None: the default), ``tune`` the trials of
    each controller's tuning (0: none; :mod:`study.experiments.tuning`; the tuned controllers
    then decide the claims over the same set-ups, ``out/tuned``), ``call_timeout`` the
    workers' per-call limit of a plugin's code (:func:`study.sim.guard.set_call_timeout`)."""
    plan = population_spec(scenario, sets, draws, population)
    pop_spec, pop, factors = plan.spec, plan.population, plan.factors
    noise_spec, sc = claims_spec(scenario, sets, seeds)
    out = Path(out)
    check_claims_folder(out, pop_spec, noise_spec)
    from study.files import claim_folder

    claim_folder(out, "claims", CLAIMS_OUTPUTS)
    tuning = _tuning(out, scenario, sets, population, tune, say) if tune else ()
    tuned_spec = None
    if tuning:
        tuned_spec = dataclasses.replace(
            pop_spec,
            name=f"{pop_spec.name}-tuned",
            per_controller={t.controller: t.tuned for t in tuning},
        )
        check_folder(out / "tuned", tuned_spec)
    n_looks = max(len(looks(draws)), len(looks(seeds)))
    z = family_z(FAMILY_INTERVALS, n_looks)
    client = cluster = None
    if scheduler is None:  # one local cluster for every look of every sample
        client, cluster = _connect(None, workers, CONNECT_TIMEOUT_S)
        scheduler = cluster.scheduler_address
    try:

        def run(spec: CampaignSpec, folder: Path) -> CampaignResult:
            return run_campaign(
                spec,
                folder,
                scheduler=scheduler,
                plugins=plugins,
                progress=progress,
                no_worker_timeout=no_worker_timeout,
                say=say,
                call_timeout=call_timeout,
            )

        psample = _sequential("population", pop_spec, out / "population", draws, z, run, say)
        tsample = (
            _sequential("tuned", tuned_spec, out / "tuned", draws, z, run, say)
            if tuned_spec is not None
            else None
        )
        nsample = _sequential("noise", noise_spec, out / "noise", seeds, z, run, say)
    finally:
        for c in (client, cluster):
            if c is not None:
                with contextlib.suppress(Exception):
                    c.close(timeout=10)
    rates = _enrich(
        psample, nsample, factors.iloc[: psample.n], pop, tsample, sc.simulation.duration
    )
    rows = []
    for name, smp, seed_of in (
        ("population", psample, lambda run: int(factors["seed"].iloc[run])),
        ("noise", nsample, lambda run: sc.disturbance.seed + run),
    ):
        for run, claims in smp.decided.items():
            for c in claims:
                rows.append(
                    {
                        "sample": name,
                        "run": run,
                        "seed": seed_of(run),
                        "id": c.id,
                        "kind": c.kind.value,
                        "verdict": c.verdict,
                        "figure": c.figure,
                    }
                )
    cols = ["sample", "run", "seed", "id", "kind", "verdict", "figure"]
    undecided = sum(smp.n - len(smp.decided) for smp in (psample, tsample, nsample) if smp)
    return ClaimsResult(
        scenario=sc.name,
        overrides=tuple(sets),
        seeds=nsample.n,
        own_seed=int(sc.disturbance.seed),
        rates=rates,
        draws=pd.DataFrame(rows, columns=cols),
        undecided=undecided,
        campaign=psample.campaign,
        resolved=sc,
        population=psample,
        noise=nsample,
        factors=factors.iloc[: psample.n].reset_index(drop=True),
        spec=pop,
        tuned=tsample,
        tuning=tuning,
    )
