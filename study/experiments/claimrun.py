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
    "population_spec",
    "run_claims",
]

DEFAULT_DRAWS = 200  # the population's cap: "holds" needs 100 draws at 14 x 4 intervals
DEFAULT_SEEDS = 200  # the noise sample's cap
FIRST_LOOK = 25
# A run's seed is s0 + i with i < seeds; seeds are drawn by the numpy SeedSequence of the
# disturbance module, so neighbouring integers give independent realisations.
# the files a claims folder holds besides the two campaign folders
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


def population_spec(
    scenario: str,
    sets: list[str] | tuple[str, ...] = (),
    draws: int = DEFAULT_DRAWS,
    population: str | Path | None = None,
    validate: bool = True,
) -> tuple[CampaignSpec, PopulationSpec, pd.DataFrame]:
    """The campaign spec of the population sample (its design values for ``draws`` draws: the
    spec does not change with the look), the population and its factor table."""
    from study.experiments.population import design, load_population

    fixed = _overrides(sets)
    sc = load_scenario(scenario, fixed)
    pop = load_population(population, _keys(sc))
    factors, overrides = design(pop, sc, draws)
    keys = list(overrides[0])
    sample = {k: {"kind": "design", "values": [ov[k] for ov in overrides]} for k in keys}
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
    return (validate_draws(spec) if validate else spec), pop, factors


def _keys(sc: Any) -> list[str]:
    out = []
    for section in dataclasses.fields(sc):
        v = getattr(sc, section.name)
        if dataclasses.is_dataclass(v):
            out += [f"{section.name}.{f.name}" for f in dataclasses.fields(v)]
    return out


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


def _figures(table: pd.DataFrame) -> dict[int, dict[str, dict[str, float]]]:
    """Per draw and controller, the effect metrics of its stored summary."""
    import json as _json

    from study.experiments.population import run_figures
    from study.sim.summary import RunSummary

    out: dict[int, dict[str, dict[str, float]]] = {}
    if table.empty:
        return out
    rows = table[table["status"].ne("error")][["run", "controller", SUMMARY_COLUMN]]
    for run, c, raw in rows.itertuples(index=False, name=None):
        s = RunSummary.from_dict(_json.loads(raw))
        out.setdefault(int(run), {})[c] = run_figures(s)
    return out


def _enrich(
    pop: Sample,
    noise: Sample,
    factors: pd.DataFrame,
    spec: PopulationSpec,
    tuned: Sample | None = None,
) -> tuple[ClaimRate, ...]:
    """The population's rates with each claim's noise rate, tuned rate, effects and flip
    conditions."""
    from study.experiments.population import flip_conditions, paired_effects

    by_noise = {r.id: r for r in noise.rates}
    # the claims' words with the scenario's own values (a draw's window moves with it)
    text = {r.id: r.text for r in noise.rates}
    by_tuned = {r.id: r for r in tuned.rates} if tuned is not None else {}
    figs = _figures(pop.campaign.table)
    runs = sorted(r for r in pop.decided if set(figs.get(r, {})) >= set(DRAW_CONTROLLERS))
    per = {c: [figs[r][c] for r in runs] for c in DRAW_CONTROLLERS}
    effects = tuple(paired_effects(per, ("eso", "pi"), seed=spec.seed))
    # a one-key factor in the scenario's own terms (path.chi0 = -11.3, not a shift of -1.3)
    tab = factors.set_index("draw").copy()
    names = []
    for f in spec.factors:
        if len(f.keys) == 1 and f.mode in ("shift", "scale"):
            own = {f.keys[0]: _own_value(pop.campaign.spec, f.keys[0])}
            tab[f.keys[0]] = [f.apply(v, own)[f.keys[0]] for v in tab[f.name]]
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
                text=text.get(r.id, r.text),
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
    pop_spec, pop, factors = population_spec(scenario, sets, draws, population)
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
    rates = _enrich(psample, nsample, factors.iloc[: psample.n], pop, tsample)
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
    undecided = (psample.n - len(psample.decided)) + (nsample.n - len(nsample.decided))
    return ClaimsResult(
        sc.name,
        tuple(sets),
        nsample.n,
        int(sc.disturbance.seed),
        rates,
        pd.DataFrame(rows, columns=cols),
        undecided,
        psample.campaign,
        sc,
        psample,
        nsample,
        factors.iloc[: psample.n].reset_index(drop=True),
        pop,
        tsample,
        tuning,
    )
