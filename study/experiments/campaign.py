"""``auv-study campaign``: Monte Carlo studies of the closed loop on Dask distributed.

A spec (TOML; shipped ones in ``study/campaigns/``) names a base scenario, a number of runs, a
master seed, the controllers, fixed overrides (``[set]``) and distributions for dotted scenario
keys (``[sample]``). Run i draws from a generator seeded by ``(seed, i)``, so a run's scenario
does not depend on how many runs there are or which worker runs it. Every draw is validated like
a scenario file before any run; a bad spec is one line naming the key. At most
:data:`MAX_RUNS` runs. A nested table of ``[set]`` or ``[sample]`` is dotted keys
(``[set.governor] e_max = 0.8`` is ``"governor.e_max" = 0.8``); a key given twice (quoted and
nested), or both set and sampled, is refused.

**Whose rows.** A spec has a key (:func:`spec_key`): the hash of its family, resolved base
scenario, name, seed, controllers, solver, ``[set]``, ``[sample]`` and the code version, but not
``runs``: runs 0..N-1 of a spec are the first N of the same sequence, so a 5-run campaign into
the folder of a 200-run one reuses its first 5 runs. Each Parquet part of ``DIR/runs.parquet/``
carries its spec's key in its metadata; the statistics are over exactly the rows of this spec
with ``run < runs``. A part of another spec (or of another code version), or a file there that
is not a readable keyed part, is refused in one line before any run, never deleted; ``--rerun``
deletes only this spec's own parts. Each (run, controller) has a key: the hash of its resolved
scenario, controller, solver, run index and the code version, so each draw is one row even when
two draws give the same scenario.

**Every model family.** The base may be a scenario of any family (:mod:`study.family`: the
vertical plane, 6-DOF, a plugin's): its keys are that family's dotted keys (the 6-DOF
``current.speed`` and ``current.direction`` among them), its controllers that family's
registered ones (default: the family loop's ``default_controllers``; each checked to be able to
run before any run), ``solver`` the governor's solver. Each row holds what the family's
experiments part gives (:meth:`study.experiments.family.StudyPart.campaign_row`: ``m.NAME``
metrics, ``p.NAME`` properties); the family's claims are decided over the draws
(:meth:`~study.experiments.family.StudyPart.draw_claims`) and counted as rates with Wilson
intervals and verdicts (:func:`statistics`), beside the run outcomes (tracked, diverged,
error).

**The folder.** ``DIR`` is used only if it is missing, empty, or carries :data:`MARKER`
(written when a campaign first claims it); ``runs.parquet``, ``logs`` (with ``keep_logs``),
``summary.md``, ``summary.json`` and the figures must be of the right kind. All of it is
checked before any run (:func:`check_folder`).

**Failures.** A run that fails is a row with ``status = "error"`` and the message, never a
missing row. Its ``transient`` column says whether a rerun retries it:

* final (``transient = False``): a :class:`~study.errors.StudyError` or ``ValueError`` from the
  scenario or the model, an arithmetic error, any other exception of the code (the same code
  and draw fail the same way), and a diverged run (``status = "diverged"``, not an error);
* transient (``transient = True``): ``OSError`` (a full disk writing the run's log, a lost
  file), ``MemoryError``, a worker killed under the batch (``KilledWorker``): the machine, not
  the model. These rows are left out of the statistics (counted as ``retryable``) and the
  command exits 1 naming them; a rerun computes them again.

**Whose failure.** Besides its ``status`` each row records ``failed``: the run's failure by its
controller's contract (:class:`~study.registry.FailureContract`, from the controller's
registration or its family's :attr:`~study.experiments.family.StudyPart.contracts`: every run
fails when it errors, diverges or does not track; only a controller held to ``track within
(4)`` fails by breaking the input bounds, which is a rate for the others). The contracts and
the row layout (:data:`ROW_VERSION`) are in the spec key. :func:`statistics` counts failures
per controller and tests each sampled parameter between its failed and other runs
(:func:`failure_association`).

Work goes to Dask in batches; each finished batch is written at once as one Parquet file (written
aside and renamed: a kill at any moment leaves whole files only). A rerun reads the keys already
there and computes only the missing and the transient ones. A campaign with no live worker for
``no_worker_timeout`` seconds (:data:`NO_WORKER_TIMEOUT_S`) ends with what was written kept; an
external scheduler that does not answer like Dask within :data:`CONNECT_TIMEOUT_S` is refused.

:func:`run_campaign` returns a :class:`CampaignResult` (the table and its statistics);
:func:`study.report.campaign.write_campaign` writes ``summary.json``, ``summary.md`` and the
figures.

Distributions: ``integers`` (low, high: [low, high), both within int64), ``uniform`` (low,
high), ``loguniform`` (low, high > 0), ``normal`` (mean, std, optional low/high: truncated by
rejection), ``choice`` (values), ``index`` (start: run i takes start + i, not random; the
claims command's seeds), ``design`` (values: run i takes values[i]; the claims command's
designed population, :mod:`study.experiments.population`). Bounds are finite and their
widths representable.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import json
import math
import os
import stat
import sys
import time
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from study.errors import StudyError
from study.experiments.claims import wilson
from study.experiments.family import check_metric_names, controller_contract
from study.family import family_of, get_family
from study.model.scenario import ScenarioError, load_scenario

__all__ = [
    "CONNECT_TIMEOUT_S",
    "MARKER",
    "ASSOCIATION_P",
    "MAX_RUNS",
    "NO_WORKER_TIMEOUT_S",
    "ROW_VERSION",
    "CampaignData",
    "CampaignResult",
    "CampaignSpec",
    "NotACampaignError",
    "SpecError",
    "campaign_names",
    "check_folder",
    "draw",
    "failure_association",
    "load_campaign",
    "load_spec",
    "run_campaign",
    "runs_table",
    "validate_draws",
    "spec_key",
    "statistics",
]

CAMPAIGN_DIR = Path(__file__).resolve().parents[1] / "campaigns"
_BATCH = 25  # runs per Dask task: amortises task overhead, keeps a kill's loss small
_IN_FLIGHT_PER_THREAD = 4  # batches submitted ahead per worker thread (none waits for work)
_IN_FLIGHT_MIN = 8
MARKER = ".auv-study-campaign"  # a folder a campaign claimed (module docstring)
# Validating a draw and keying its rows costs 1-3 ms (one resolution of its scenario, kept as
# the plan): a million runs is about half an hour of it (with progress on stderr) and a plan
# of hundreds of MB; beyond it a typing slip would run for days.
MAX_RUNS = 1_000_000
NO_WORKER_TIMEOUT_S = 60.0  # no live Dask worker for this long ends the campaign
CONNECT_TIMEOUT_S = 10.0  # an external scheduler must answer like Dask within this
_SPEC_META = b"auv-study-campaign-spec"  # the Parquet metadata key of a part's spec key
# the layout of a row (its columns' meaning), in the spec key: 2 added ``failed`` (by the
# controller's contract); a part of another layout is another spec's, refused
ROW_VERSION = 2
_INT64 = (-(2**63), 2**63 - 1)
_TICK_S = 5.0  # seconds between progress lines of a long validation or plan
_FIGURES = ("ecdf", "final_norm_vs_samples")  # study.report.campaign.draw_figures
_KINDS = {
    "integers": {"low", "high"},
    "uniform": {"low", "high"},
    "loguniform": {"low", "high"},
    "normal": {"mean", "std", "low", "high"},
    "choice": {"values"},
    "index": {"start"},
    "design": {"values", "key"},
}
_REQUIRED = {
    "integers": {"low", "high"},
    "uniform": {"low", "high"},
    "loguniform": {"low", "high"},
    "normal": {"mean", "std"},
    "choice": {"values"},
    "index": {"start"},
    "design": {"values"},
}


class SpecError(StudyError):
    """A campaign spec that cannot be run; the message names the file and the key."""


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign spec (:func:`load_spec`).

    Attributes
    ----------
    name, source : str
        The campaign's name and the file it was read from.
    base : str
        The base scenario (a name or a file).
    runs, seed : int
        How many runs, and the master seed (run i draws from ``(seed, i)``).
    controllers : tuple of str
        The controllers each run simulates.
    solver : str or None
        The governor's solver of the base after ``[set]`` (``governor.solver``; a spec's
        ``solver`` key is that override); a draw that samples ``governor.solver`` runs its
        own, recorded in its rows. None for a family without a governor.
    fixed : dict
        Overrides applied to every run (``[set]``).
    sample : dict
        Dotted key -> distribution (``[sample]``).
    family : str
        The base's model family (:func:`study.family.family_of`).
    per_controller : dict
        Controller -> overrides applied to its runs only, after the draw's values (the claims'
        tuned controllers, :mod:`study.experiments.tuning`); in the spec and row keys.
    """

    name: str
    source: str
    base: str
    runs: int
    seed: int
    controllers: tuple[str, ...]
    solver: str | None
    fixed: dict = field(default_factory=dict)
    sample: dict = field(default_factory=dict)
    family: str = "vertical"
    per_controller: dict = field(default_factory=dict)


@dataclass(frozen=True)
class CampaignResult:
    """What a campaign holds after :func:`run_campaign`.

    Attributes
    ----------
    spec : CampaignSpec
        The spec run.
    table : pandas.DataFrame
        Every row of ``runs.parquet`` (:func:`runs_table`): ``run``, ``key``, ``controller``,
        ``solver``, ``sample.KEY`` per sampled key, ``status`` (``ok``, ``diverged``,
        ``error``), ``message``, ``transient``, ``failed`` (by the controller's contract;
        None for a transient error), what the family's
        :meth:`~study.experiments.family.StudyPart.campaign_row` gives (the vertical plane:
        ``m.PATH`` per scalar of the run's summary, ``p.NAME`` per property of
        :func:`study.experiments.claims.run_properties`; 6-DOF: ``band``, ``m.FIELD`` per
        figure of :func:`study.experiments.study3d.run_figures3d`, ``p.NAME`` per
        :func:`study.experiments.family.properties3d`), ``wall_s``.
    statistics : dict
        :func:`statistics` of the table, with ``wall_s_this_invocation`` and
        ``computed_this_invocation`` (runs computed by this call) at its end: the record of
        ``summary.json``.
    """

    spec: CampaignSpec
    table: pd.DataFrame
    statistics: dict


class _Ticker:
    """Calls ``say`` with ``what: i/n`` at most every 5 s (nothing for short loops)."""

    def __init__(self, say: Callable[[str], None] | None, what: str, n: int) -> None:
        self.say, self.what, self.n = say, what, n
        self.last = time.monotonic()

    def __call__(self, i: int) -> None:
        if self.say is not None and i % 256 == 0 and time.monotonic() - self.last >= _TICK_S:
            self.last = time.monotonic()
            self.say(f"{self.what}: {i:,}/{self.n:,}")


def campaign_names() -> list[str]:
    """Names of the shipped campaign specs."""
    return sorted(p.stem for p in CAMPAIGN_DIR.glob("*.toml"))


def _finite(v: float) -> bool:
    try:
        return math.isfinite(float(v))
    except OverflowError:  # an int beyond any float
        return False


def _distribution(source: str, key: str, spec: Any) -> dict:
    if not isinstance(spec, dict) or spec.get("kind") not in _KINDS:
        raise SpecError(
            f"{source}: sample.{key}: expected {{ kind = ... }} with kind one of "
            f"{', '.join(_KINDS)}"
        )
    kind = spec["kind"]
    extra = set(spec) - _KINDS[kind] - {"kind"}
    missing = _REQUIRED[kind] - set(spec)
    if extra or missing:
        raise SpecError(
            f"{source}: sample.{key}: {kind} takes {', '.join(sorted(_KINDS[kind]))}"
            + (f"; unknown {', '.join(sorted(extra))}" if extra else "")
            + (f"; missing {', '.join(sorted(missing))}" if missing else "")
        )
    if kind == "choice":
        if not isinstance(spec["values"], list) or not spec["values"]:
            raise SpecError(f"{source}: sample.{key}: choice needs a non-empty list of values")
        return dict(spec)
    if kind == "design":
        if not isinstance(spec["values"], list) or not spec["values"]:
            raise SpecError(f"{source}: sample.{key}: design needs a non-empty list of values")
        return dict(spec)
    if kind == "index":
        v = spec["start"]
        if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= _INT64[1] - MAX_RUNS:
            raise SpecError(f"{source}: sample.{key}.start must be an integer >= 0, got {v!r}")
        return dict(spec)
    for k in _KINDS[kind] & set(spec):
        v = spec[k]
        if isinstance(v, bool) or not isinstance(v, int | float) or not _finite(v):
            raise SpecError(f"{source}: sample.{key}.{k} must be a finite number, got {v!r}")
    if kind in ("integers", "uniform", "loguniform") and not spec["low"] < spec["high"]:
        raise SpecError(f"{source}: sample.{key}: low must be < high")
    if kind == "integers" and not all(isinstance(spec[k], int) for k in ("low", "high")):
        raise SpecError(f"{source}: sample.{key}: integers needs integer low and high")
    if kind == "integers" and not (_INT64[0] <= spec["low"] and spec["high"] <= _INT64[1]):
        raise SpecError(f"{source}: sample.{key}: integers bounds must lie within int64 (+-2^63)")
    if kind in ("uniform", "normal") and not all(
        math.isfinite(w)
        for w in (
            spec.get("high", 0.0) - spec.get("low", 0.0),
            spec.get("mean", 0.0) + 10.0 * spec.get("std", 0.0),
            spec.get("mean", 0.0) - 10.0 * spec.get("std", 0.0),
        )
    ):
        raise SpecError(
            f"{source}: sample.{key}: the range is too wide to draw from (its width or "
            "mean +- 10 std overflows a float)"
        )
    if kind == "loguniform" and spec["low"] <= 0:
        raise SpecError(f"{source}: sample.{key}: loguniform needs low > 0")
    if kind == "normal" and spec["std"] <= 0:
        raise SpecError(f"{source}: sample.{key}: std must be > 0")
    if kind == "normal" and "low" in spec and "high" in spec and not spec["low"] < spec["high"]:
        raise SpecError(f"{source}: sample.{key}: low must be < high")
    return dict(spec)


# A spec file larger than this is not one (the shipped ones are under 2 kB).
MAX_SPEC_BYTES = 1 << 20


def load_spec(
    name_or_file: str, runs: int | None = None, say: Callable[[str], None] | None = None
) -> CampaignSpec:
    """Read and validate a spec; every run's draw is built and validated here, before any run.

    ``say`` gets a line about every 5 s while the draws of a long spec are validated.

    Raises
    ------
    SpecError
        For a missing or malformed file, an unknown key, a bad distribution, or a draw that
        fails the scenario's validation (the message names the key and the run).
    """
    p = Path(name_or_file)
    if not (name_or_file.endswith(".toml") or "/" in name_or_file):
        p = CAMPAIGN_DIR / f"{name_or_file}.toml"
        if not p.is_file():
            raise SpecError(
                f"unknown campaign {name_or_file!r}; shipped: "
                f"{', '.join(campaign_names())} (a file must end in .toml)"
            )
    source = str(p)
    with contextlib.suppress(OSError):  # a missing file is reported below
        st = p.stat()
        if not stat.S_ISREG(st.st_mode) and not stat.S_ISDIR(st.st_mode):
            raise SpecError(f"{source}: is not a regular file (a device or a FIFO)")
        if st.st_size > MAX_SPEC_BYTES:
            raise SpecError(f"{source}: {st.st_size} bytes, more than a spec's {MAX_SPEC_BYTES}")
    try:
        data = tomllib.loads(p.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise SpecError(f"{source}: no such file") from None
    except IsADirectoryError:
        raise SpecError(f"{source}: is a folder, not a spec file") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise SpecError(f"{source}: not a valid TOML file ({exc})".splitlines()[0]) from None
    except OSError as exc:
        raise SpecError(f"{source}: cannot read ({exc.strerror})") from None
    allowed = {"name", "base", "runs", "seed", "controllers", "solver", "set", "sample"}
    unknown = set(data) - allowed
    if unknown:
        raise SpecError(f"{source}: unknown key(s) {', '.join(sorted(unknown))}")

    def get(key, typ, default=None):
        v = data.get(key, default)
        if v is None or isinstance(v, bool) or not isinstance(v, typ):
            raise SpecError(f"{source}: {key} must be a {typ.__name__}, got {v!r}")
        return v

    name = get("name", str, p.stem)
    base = get("base", str)
    # a base file is relative to the spec's folder, like a scenario's base
    base_ref = (
        str(p.parent / base) if base.endswith(".toml") and not Path(base).is_absolute() else base
    )
    try:
        fam = family_of(base_ref)
    except ScenarioError as exc:
        raise SpecError(f"{source}: base: {exc}") from None
    n = runs if runs is not None else get("runs", int)
    if n < 1:
        raise SpecError(f"{source}: runs must be >= 1")
    if n > MAX_RUNS:
        raise SpecError(f"{source}: runs = {n} is over the limit of {MAX_RUNS:,} runs")
    seed = get("seed", int, 0)
    if seed < 0:
        raise SpecError(f"{source}: seed must be >= 0")
    # the MPC only when named: a run costs about a hundred compiled ones
    ctrls = data.get("controllers", list(fam.loop_part().default_controllers))
    if not isinstance(ctrls, list) or not ctrls or any(not isinstance(c, str) for c in ctrls):
        raise SpecError(f"{source}: controllers must be a non-empty list of controller names")
    if len(set(ctrls)) != len(ctrls):
        raise SpecError(f"{source}: controllers: a controller is named twice")
    from study.sim.family import check_controllers

    try:  # a plugin's controller counts once its module is loaded
        check_controllers(fam.name, ctrls)
    except StudyError as exc:
        raise SpecError(f"{source}: {exc}") from None
    fixed = data.get("set", {})
    sample = data.get("sample", {})
    if not isinstance(fixed, dict) or not isinstance(sample, dict):
        raise SpecError(f"{source}: [set] and [sample] must be tables")
    fixed = _flat(source, "set", fixed, lambda v: isinstance(v, dict))
    sample = _flat(source, "sample", sample, lambda v: isinstance(v, dict) and "kind" not in v)
    for k in sample:
        both = [f for f in fixed if f == k or f.startswith(f"{k}.") or k.startswith(f"{f}.")]
        if both:
            raise SpecError(
                f"{source}: {k} is sampled ([sample]) and set ([set] {both[0]}); give it in one "
                "of them"
            )
    solver = None
    if "solver" in data:  # the spec's solver is the override governor.solver, said once
        solver = get("solver", str)
        if _SOLVER_KEY in fixed or _SOLVER_KEY in sample:
            raise SpecError(f"{source}: solver and {_SOLVER_KEY} both given; name the solver once")
        fixed = {**fixed, _SOLVER_KEY: solver}
    sample = {k: _distribution(source, k, v) for k, v in sample.items()}
    spec = CampaignSpec(
        name,
        source,
        base_ref,
        int(n),
        int(seed),
        tuple(ctrls),
        solver,
        dict(fixed),
        sample,
        fam.name,
    )
    return validate_draws(spec, say)


_SOLVER_KEY = "governor.solver"


def _flat(source: str, name: str, table: dict, nested: Callable[[Any], bool]) -> dict:
    """A ``[set]`` or ``[sample]`` table with its nested tables as dotted keys
    (``[set.governor] e_max`` is ``"governor.e_max"``); ``nested(value)`` says which values
    are tables of keys. A key given twice (quoted and nested) is refused."""
    out: dict[str, Any] = {}

    def walk(t: dict, prefix: str) -> None:
        for k, v in t.items():
            key = f"{prefix}{k}"
            if nested(v):
                walk(v, f"{key}.")
                continue
            if key in out:
                raise SpecError(
                    f"{source}: {name}.{key} given twice ({out[key]!r} and {v!r}); give each "
                    "key once"
                )
            out[key] = v

    walk(table, "")
    return out


def _solver_of(sc) -> str | None:
    """The governor's solver a scenario runs (None for a family without one)."""
    return getattr(getattr(sc, "governor", None), "solver", None)


def _solver(family: str, name: str, source: str) -> str:
    """A solver the spec runs, refused in one line where it is unknown, not installed or
    does not take the family's number of channels."""
    from solvers import SolverPackageError, make_solver

    channels = getattr(get_family(family).loop_part(), "governor_channels", 2)
    try:
        make_solver(name).check_channels(channels)
    except SolverPackageError as exc:
        raise SpecError(f"{source}: {_SOLVER_KEY}: {exc}") from None
    return name


def _base(spec: CampaignSpec):
    """The base scenario with ``[set]`` applied, validated."""
    return load_scenario(spec.base, spec.fixed)


def validate_draws(spec: CampaignSpec, say: Callable[[str], None] | None = None) -> CampaignSpec:
    """``spec`` after its base, ``[set]`` and every draw pass the scenario's validation.

    Raises
    ------
    SpecError
        Naming the key (and the run) that fails.
    """
    source = spec.source
    try:
        base_sc = _base(spec)
    except ScenarioError as exc:
        raise SpecError(f"{source}: base/set: {exc}") from None
    from study.sim.family import check_controllers

    for c, own in spec.per_controller.items():
        try:
            base_sc.with_overrides(own)
        except ScenarioError as exc:
            raise SpecError(f"{source}: the overrides of {c}: {exc}") from None
    try:  # a controller that needs an optional capability (an MPC's solver plugin)
        check_controllers(spec.family, spec.controllers, base_sc)
    except StudyError as exc:
        raise SpecError(f"{source}: controllers: {exc}") from None
    short = [
        k for k, d in spec.sample.items() if d["kind"] == "design" and len(d["values"]) < spec.runs
    ]
    if short:
        raise SpecError(
            f"{source}: sample.{short[0]}: a design of fewer values than {spec.runs} runs"
        )
    solvers = {_solver_of(base_sc)}
    tick = _Ticker(say, "validating draws", spec.runs)
    out = dataclasses.replace(spec, solver=_solver_of(base_sc))
    items: list[tuple[int, str, str]] = []
    for i in range(spec.runs):  # every draw validated before any run
        tick(i)
        values = draw(spec, i)
        try:
            sc = base_sc.with_overrides(values)
        except ScenarioError as exc:
            raise SpecError(
                f"{source}: run {i}: a sampled value fails validation: "
                f"{str(exc).split(': ', 1)[-1]}"
            ) from None
        solvers.add(_solver_of(sc))
        items += _draw_items(out, i, values, sc)
    if "proposed" in spec.controllers:  # the solvers that will run, each checked once
        for name in sorted(n for n in solvers if n is not None):
            _solver(spec.family, name, source)
    # the rows' keys of the scenarios just validated: run_campaign's plan without resolving
    # every draw again (one spec kept: a million runs' plan is tens of MB)
    _PLAN.clear()
    _PLAN[_plan_id(out)] = items
    return out


# the last validated spec's plan (validate_draws), by _plan_id
_PLAN: dict[str, list[tuple[int, str, str]]] = {}


def _plan_id(spec: CampaignSpec) -> str:
    """What a plan depends on: the whole spec (runs too) and the controllers' registrations."""
    return json.dumps(dataclasses.asdict(spec), sort_keys=True, default=repr)


def _draw_items(spec: CampaignSpec, i: int, values: dict, sc: Any) -> list[tuple[int, str, str]]:
    """``(run, controller, key)`` of one draw's rows: ``sc.key(controller, solver, "run", i)``
    (:func:`study.model.schema.scenario_key`) with the scenario dumped once for all its
    controllers."""
    from solvers import code_version

    h0 = hashlib.sha256(sc.dump().encode())
    out = []
    for c in spec.controllers:
        h = h0.copy()
        for x in (c, _solver_cell(spec, c, values), "run", i, code_version()):
            h.update(b"\0" + repr(x).encode())
        own = spec.per_controller.get(c)
        if own:  # a controller's own overrides make its row another one
            h.update(b"\0" + json.dumps(own, sort_keys=True).encode())
        out.append((i, c, h.hexdigest()[:20]))
    return out


def draw(spec: CampaignSpec, i: int) -> dict[str, Any]:
    """The sampled values of run i (deterministic in (seed, i))."""
    rng = np.random.default_rng([spec.seed, i])
    out: dict[str, Any] = {}
    for key, d in spec.sample.items():
        kind = d["kind"]
        if kind == "integers":
            out[key] = int(rng.integers(d["low"], d["high"]))
        elif kind == "uniform":
            out[key] = float(rng.uniform(d["low"], d["high"]))
        elif kind == "index":  # run i takes start + i: the scenario's own value at run 0
            out[key] = int(d["start"]) + i
        elif kind == "design":  # run i takes the i-th value of a designed population
            out[key] = d["values"][i]
        elif kind == "loguniform":
            out[key] = float(math.exp(rng.uniform(math.log(d["low"]), math.log(d["high"]))))
        elif kind == "normal":
            lo, hi = d.get("low", -math.inf), d.get("high", math.inf)
            for _ in range(10_000):
                v = float(rng.normal(d["mean"], d["std"]))
                if lo <= v <= hi:
                    break
            else:
                raise SpecError(
                    f"{spec.source}: sample.{key}: the truncation leaves almost no probability"
                )
            out[key] = v
        else:
            out[key] = d["values"][int(rng.integers(0, len(d["values"])))]
    return out


def _label(v: Any) -> Any:
    """A sampled value as a table cell: a whole table (a path) by its kind."""
    return v.get("kind", str(v)) if isinstance(v, dict) else v


def _transient(exc: BaseException) -> bool:
    """Whether a failure is of the machine (retried by a rerun), not of the model (final)."""
    return isinstance(exc, OSError | MemoryError) and not isinstance(exc, StudyError)


def _write_log(folder: str, key: str, log: pd.DataFrame) -> None:
    """A run's log, atomically: a failure (a full disk) leaves no truncated file."""
    from study.files import write_new

    target = Path(folder) / f"{key}.parquet"
    tmp = Path(folder) / f".{key}.{os.getpid()}.tmp"
    try:
        buf = io.BytesIO()
        log.to_parquet(buf, index=False)
        write_new(tmp, buf.getvalue())  # never through a link left at that name
        os.replace(tmp, target)  # a link at the target is replaced, not written through
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def _run_batch(
    spec: CampaignSpec,
    items: list[tuple[int, str, str]],
    keep_logs: str | None,
    plugins: list[str] | None = None,
    call_timeout: float | None = None,
) -> pd.DataFrame:
    """Simulate ``(run, controller, key)`` items; one summary row each (errors as rows).

    ``plugins`` (the client's loaded modules) are imported first: a worker process starts
    without the client's registered solvers. ``call_timeout`` is the per-call limit of a
    plug-in's code (:func:`study.sim.guard.set_call_timeout`; None: the default): a run whose
    plug-in call fails or hangs is an error row naming it. The base is resolved once per batch
    and each draw's scenario once for all its controllers. A failure's ``transient`` is
    :func:`_transient` (module docstring).
    """
    from study.plugins import load_plugins
    from study.sim.guard import set_call_timeout

    load_plugins(plugins or [])
    if call_timeout is not None:
        set_call_timeout(call_timeout)
    part = get_family(spec.family).study_part()
    base = _base(spec)
    last: list[Any] = [None, None]  # the draw's values and its scenario

    def one(values: dict, controller: str) -> tuple[bool, dict, pd.DataFrame]:
        if values is not last[0]:
            last[:] = [values, base.with_overrides(values)]
        own = spec.per_controller.get(controller)
        sc = last[1].with_overrides(own) if own else last[1]
        row = part.campaign_row(sc, controller, _solver_cell(spec, controller, values))
        return row.diverged, row.columns, row.log

    return _rows(spec, items, keep_logs, one)


def _batch_table(
    spec: CampaignSpec,
    items: list[tuple[int, str, str]],
    keep_logs: str | None,
    plugins: list[str] | None = None,
    call_timeout: float | None = None,
) -> Any:
    """:func:`_run_batch`'s rows as an Arrow table, converted in the worker: the conversion
    of a batch's 170-odd mixed columns is most of what writing its part costs, and the client
    has one core to share with the workers."""
    import pyarrow as pa

    rows = _run_batch(spec, items, keep_logs, plugins, call_timeout)
    return pa.Table.from_pandas(rows, preserve_index=False)


def _contracts(spec: CampaignSpec) -> dict[str, Any]:
    """Each controller's failure contract
    (:func:`~study.experiments.family.controller_contract`)."""
    from study.experiments.family import controller_contract

    return {c: controller_contract(spec.family, c) for c in spec.controllers}


def _rows(
    spec: CampaignSpec,
    items: list[tuple[int, str, str]],
    keep_logs: str | None,
    one: Callable[[dict, str], tuple[bool, dict, pd.DataFrame]],
) -> pd.DataFrame:
    """One row per item: ``one(values, controller)`` gives (diverged, the
    row's columns, the log); a failure is a row (``status = "error"``, the message, whether
    it is transient), never a dead campaign; with ``keep_logs`` the log is written too.
    ``failed`` is the row's failure by its controller's contract (:func:`_contracts`; None
    for a transient error, which says nothing of the controller). One draw's items share its
    values (drawn once)."""
    from study.experiments.family import run_failed

    contracts = _contracts(spec)
    rows = []
    drawn: tuple[int, dict] | None = None
    for i, controller, key in items:
        if drawn is None or drawn[0] != i:
            drawn = (i, draw(spec, i))
        values = drawn[1]
        row: dict[str, Any] = {
            "run": i,
            "key": key,
            "controller": controller,
            "solver": _solver_cell(spec, controller, values),
            **{f"sample.{k}": _label(v) for k, v in values.items()},
        }
        t0 = time.perf_counter()
        try:
            diverged, cols, log = one(values, controller)
            row["status"] = "diverged" if diverged else "ok"
            row["message"] = ""
            row["transient"] = False
            row.update(cols)
            if keep_logs:
                try:
                    _write_log(keep_logs, key, log)
                except Exception as exc:  # noqa: BLE001 - a run without its log is redone
                    row.update(
                        status="error",
                        transient=True,
                        message=f"cannot write the log: {type(exc).__name__}: {exc}"[:500],
                    )
        except Exception as exc:  # noqa: BLE001 - a failed run is a row, never a dead campaign
            row["status"] = "error"
            row["message"] = f"{type(exc).__name__}: {exc}"[:500]
            row["transient"] = _transient(exc)
        row["failed"] = (
            None
            if row["transient"]
            else run_failed(
                contracts[controller],
                row["status"],
                row.get("p.tracked"),
                row.get("p.input_bounds_kept"),
            )
        )
        row["wall_s"] = time.perf_counter() - t0
        rows.append(row)
    return pd.DataFrame(rows)


def _solver_cell(spec: CampaignSpec, controller: str, values: dict) -> str | None:
    """The governor's solver of a row: the draw's (``governor.solver`` sampled, else the
    spec's) for the proposed controller, the only one with a governor."""
    if controller != "proposed":
        return None
    return values.get(_SOLVER_KEY, spec.solver)


def _lost_batch(spec: CampaignSpec, items: list[tuple[int, str, str]], why: str) -> pd.DataFrame:
    """Transient error rows for a batch whose worker died under it (a rerun redoes them)."""
    rows = []
    for i, controller, key in items:
        rows.append(
            {
                "run": i,
                "key": key,
                "controller": controller,
                "solver": _solver_cell(spec, controller, draw(spec, i)),
                **{f"sample.{k}": _label(v) for k, v in draw(spec, i).items()},
                "status": "error",
                "message": why[:500],
                "transient": True,
                "failed": None,
                "wall_s": math.nan,
            }
        )
    return pd.DataFrame(rows)


def spec_key(spec: CampaignSpec) -> str:
    """The hash of what defines a campaign's rows, without ``runs`` (module docstring)."""
    from solvers import code_version

    base = _base(spec).dump()
    record = {
        "family": spec.family,
        "name": spec.name,
        "base": base,
        "seed": spec.seed,
        "controllers": list(spec.controllers),
        "solver": spec.solver,
        "set": spec.fixed,
        # a design's values by its key: a larger sample of the same design is the same spec
        "sample": {
            k: {"kind": "design", "key": d["key"]} if d["kind"] == "design" and "key" in d else d
            for k, d in spec.sample.items()
        },
        "code": code_version(),
        # rows of another layout (before 2: no ``failed``) or contract are another spec's
        "rows": ROW_VERSION,
        "contracts": {c: k.value for c, k in _contracts(spec).items()},
    }
    if spec.per_controller:  # absent when empty: the keys of earlier specs stay
        record["per_controller"] = spec.per_controller
    text = json.dumps(record, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _part_key(path: Path) -> str | None:
    """The spec key a part carries, or None for a file that is not a readable keyed part."""
    import pyarrow.parquet as pq

    try:
        meta = pq.read_schema(path).metadata or {}
    except Exception:  # noqa: BLE001 - anything unreadable is not ours
        return None
    key = meta.get(_SPEC_META)
    return key.decode() if key else None


def _parts(folder: Path) -> list[Path]:
    d = Path(folder) / "runs.parquet"
    return sorted(d.glob("part-*.parquet")) if d.is_dir() else []


def runs_table(folder: Path, spec: CampaignSpec | None = None) -> pd.DataFrame:
    """The rows written so far, one per key, or an empty table (the rows of
    :func:`load_campaign`, which also reads the statistics and the spec).

    With ``spec``: only its parts' rows (:func:`spec_key`) with ``run < spec.runs``. A key
    written twice (a transient failure retried) keeps its final row.
    """
    key = spec_key(spec) if spec is not None else None
    frames = []
    for f in _parts(folder):
        if key is not None and _part_key(f) != key:
            continue
        try:
            frames.append(pd.read_parquet(f))
        except Exception:  # noqa: BLE001 - a part that cannot be read is redone
            continue
    if not frames:
        return pd.DataFrame()
    df = pd.concat(frames, ignore_index=True)
    if spec is not None:
        df = df[df["run"] < spec.runs]
    return _final_rows(df)


def _write_part(folder: Path, df: Any, key: str, kept: int) -> None:
    """One batch's rows (a DataFrame, or the Arrow table of :func:`_batch_table`) as a part
    carrying the spec ``key``; a full disk is one line."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from study.files import OutputError, write_new

    table = df if isinstance(df, pa.Table) else pa.Table.from_pandas(df, preserve_index=False)
    d = folder / "runs.parquet"
    keys = table.column("key").to_pylist()
    name = hashlib.sha256((key + "".join(keys)).encode()).hexdigest()[:16]
    tmp = d / f".part-{name}.{os.getpid()}.tmp"
    try:
        d.mkdir(exist_ok=True)
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), _SPEC_META: key})
        buf = io.BytesIO()
        pq.write_table(table, buf)
        write_new(tmp, buf.getvalue())  # never through a link left at that name
        os.replace(tmp, d / f"part-{name}.parquet")
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise OutputError(
            f"{d}: cannot write a part ({exc.strerror or exc}); the {kept} parts written "
            "before are kept, a rerun resumes from them"
        ) from None


def _remove_stale(folder: Path) -> None:
    """Delete half-written parts and logs left by a campaign that was killed (pid gone)."""
    from study.files import pid_alive

    for tmp in [*(folder / "runs.parquet").glob(".part-*.tmp"), *(folder / "logs").glob(".*.tmp")]:
        with contextlib.suppress(OSError, ValueError):
            if not pid_alive(int(tmp.name.rsplit(".", 2)[-2])):
                tmp.unlink()


def check_folder(out: Path, spec: CampaignSpec, keep_logs: bool = False) -> None:
    """Every check on the output folder, before any run; nothing is written (module docstring).

    Raises
    ------
    OutputError
        If ``out`` is not a folder a campaign may write, one of its names is of the wrong
        kind, or ``runs.parquet`` holds a file that is not a part of this spec.
    """
    from study.files import OutputError, folder_target

    target = folder_target(out, MARKER)
    if not target.exists():
        return
    names = {"runs.parquet": "a folder"}
    if keep_logs:
        names["logs"] = "a folder"
    for n in (
        "summary.md",
        "summary.json",
        *(f"{f}.{e}" for f in _FIGURES for e in ("png", "svg")),
    ):
        names[n] = "a file"
    for n, kind in names.items():
        p = target / n
        if not (p.exists() or p.is_symlink()):
            continue
        if kind == "a folder" and p.is_symlink():  # its parts would go where it points
            raise OutputError(f"{out / n}: is a symbolic link, not the campaign's own folder")
        if (kind == "a folder") != p.is_dir() or (kind == "a file" and not p.is_file()):
            raise OutputError(f"{out / n}: exists and is not {kind}; refusing to replace it")
    key = spec_key(spec)
    d = target / "runs.parquet"
    if not d.is_dir():
        return
    for f in sorted(d.iterdir()):
        if f.name.startswith(".part-") and f.name.endswith(".tmp"):
            continue  # a half-written part: removed when its writer is gone
        if not (f.name.startswith("part-") and f.name.endswith(".parquet")) or not f.is_file():
            raise OutputError(f"{out / 'runs.parquet' / f.name}: not a campaign part; remove it")
        k = _part_key(f)
        if k is None:
            raise OutputError(
                f"{out / 'runs.parquet' / f.name}: not a readable part of a campaign (no spec "
                "key); remove it or choose another --out"
            )
        if k != key:
            raise OutputError(
                f"{out / 'runs.parquet' / f.name}: a part of another campaign spec or code "
                f"version (spec key {k}, this one's {key}); choose another --out or remove it"
            )


def _claim(out: Path) -> None:
    from study.files import claim_folder

    claim_folder(out, "campaign", marker=MARKER)


def _plan(
    spec: CampaignSpec, say: Callable[[str], None] | None = None
) -> list[tuple[int, str, str]]:
    """Every row's ``(run, controller, key)``: the plan :func:`validate_draws` built for this
    spec, else (a spec built by hand) one resolution per draw."""
    cached = _PLAN.get(_plan_id(spec))
    if cached is not None:
        return cached
    items = []
    base = _base(spec)
    tick = _Ticker(say, "planning runs", spec.runs)
    for i in range(spec.runs):
        tick(i)
        values = draw(spec, i)
        items += _draw_items(spec, i, values, base.with_overrides(values))
    return items


def _check_scheduler(address: str, timeout: float) -> None:
    """Refuse, in one line and within about ``timeout`` s, an address that is not a scheduler.

    The format first (``tcp://HOST:PORT`` or ``HOST:PORT``; ``tls://`` is passed to Dask as it
    is); then, for TCP, a Dask server sends its handshake unasked on connection: no bytes (an
    HTTP server waits for a request) or bytes that are not one (a length beyond 1 MiB, no
    ``compression`` field) is refused.
    """
    import re
    import socket

    m = re.fullmatch(r"(?:(tcp|tls)://)?(\[[0-9a-fA-F:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})", address)
    if m is None or not 0 < int(m.group(3)) < 65536:
        raise StudyError(
            f"--scheduler {address!r}: expected tcp://HOST:PORT (e.g. tcp://10.0.0.1:8786)"
        )
    if m.group(1) == "tls":
        return
    host, port = m.group(2).strip("[]"), int(m.group(3))
    try:
        so = socket.create_connection((host, port), timeout=timeout)
    except TimeoutError:
        raise StudyError(f"--scheduler {address}: no answer within {timeout:g} s") from None
    except OSError as exc:
        raise StudyError(f"--scheduler {address}: cannot connect ({exc.strerror or exc})") from None
    head = b""
    with so:
        so.settimeout(timeout)
        with contextlib.suppress(OSError):  # silence (an HTTP server) or a reset: checked below
            while len(head) < 64:
                chunk = so.recv(64 - len(head))
                if not chunk:
                    break
                head += chunk
    if len(head) < 16 or int.from_bytes(head[:8], "little") > 2**20 or b"compression" not in head:
        raise StudyError(
            f"--scheduler {address}: answers, but not as a Dask scheduler (no Dask handshake "
            f"within {timeout:g} s)"
        )


def _connect(scheduler: str | None, workers: int | None, timeout: float):
    """A Dask client (and the LocalCluster it runs on, or None); failures are one line."""
    import threading

    from dask.distributed import Client, LocalCluster

    if scheduler:
        _check_scheduler(scheduler, timeout)
        box: dict = {}

        def connect():
            try:
                box["client"] = Client(scheduler, timeout=timeout)
            except BaseException as exc:  # noqa: BLE001 - handed to the caller below
                box["exc"] = exc

        t = threading.Thread(target=connect, daemon=True, name="campaign-connect")
        t.start()
        t.join(timeout + 5.0)
        if "client" in box:
            return box["client"], None
        why = box.get("exc")
        raise StudyError(
            f"--scheduler {scheduler}: "
            + (f"cannot connect ({type(why).__name__}: {why})" if why else "no Dask handshake")
        )
    n = workers or os.cpu_count() or 1
    try:
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address="127.0.0.1:0",  # a free port (None still takes 8787, warning)
            silence_logs=40,
        )
        return Client(cluster), cluster
    except Exception as exc:  # noqa: BLE001 - a cluster that does not start is one line
        raise StudyError(
            f"the local Dask cluster of {n} workers did not start ({type(exc).__name__}: "
            f"{str(exc).splitlines()[0] if str(exc) else ''})"
        ) from None


def run_campaign(
    spec: CampaignSpec,
    out: Path,
    workers: int | None = None,
    scheduler: str | None = None,
    rerun: bool = False,
    keep_logs: bool = False,
    progress: bool = False,
    plugins: list[str] | None = None,
    no_worker_timeout: float = NO_WORKER_TIMEOUT_S,
    say: Callable[[str], None] | None = None,
    call_timeout: float | None = None,
) -> CampaignResult:
    """Run (or resume) the campaign into ``out/runs.parquet``; returns its table and figures.

    The folder is checked (:func:`check_folder`) and the plan built before any run; the folder
    is claimed (:data:`MARKER`) just before the first. :func:`study.report.campaign.write_campaign`
    writes the summary.

    ``call_timeout`` (seconds, None: :data:`study.sim.guard.DEFAULT_CALL_TIMEOUT`) is the
    workers' per-call limit of a plug-in's code: a run stopped by it is an error row.

    Raises
    ------
    StudyError
        For a folder that may not be written, a scheduler that is not one, a cluster that does
        not start, no live worker for ``no_worker_timeout`` s, or a part that cannot be written
        (the parts written before are kept).
    """
    from dask.distributed import wait

    out = Path(out)
    check_folder(out, spec, keep_logs)
    key = spec_key(spec)
    plan = _plan(spec, say)
    _claim(out)
    if rerun:
        for f in _parts(out):
            if _part_key(f) == key:
                f.unlink()
    logs = None
    if keep_logs:
        (out / "logs").mkdir(exist_ok=True)
        logs = str(out / "logs")
    _remove_stale(out)
    have = runs_table(out, spec)
    done = set(have.loc[~have["transient"], "key"]) if not have.empty else set()
    todo = [it for it in plan if it[2] not in done]
    t0 = time.perf_counter()
    failures = 0
    if todo:
        client, cluster = _connect(scheduler, workers, CONNECT_TIMEOUT_S)
        try:
            n_batches = -(-len(todo) // _BATCH)
            # batches are submitted as others finish, a few per worker thread in flight: the
            # scheduler (in this process for a LocalCluster) holds tens of tasks, not the
            # whole campaign's, so the client's memory does not grow with the runs
            batches = (todo[k : k + _BATCH] for k in range(0, len(todo), _BATCH))
            futures: dict[Any, list[tuple[int, str, str]]] = {}

            def top_up() -> None:
                room = max(_IN_FLIGHT_MIN, _IN_FLIGHT_PER_THREAD * sum(client.nthreads().values()))
                for b in batches:
                    fut = client.submit(
                        _batch_table, spec, b, logs, plugins or [], call_timeout, pure=False
                    )
                    futures[fut] = b
                    if len(futures) >= room:
                        return

            top_up()
            bar = _progress_bar(len(todo)) if progress else None
            pending = set(futures)
            written = 0
            seen = time.monotonic()
            while pending:
                try:
                    finished, pending = wait(pending, timeout=1.0, return_when="FIRST_COMPLETED")
                except TimeoutError:
                    finished = set()
                for fut in finished:
                    batch = futures.pop(fut)  # held no longer: the client's memory stays flat
                    try:
                        df = fut.result()
                    except Exception as exc:  # noqa: BLE001 - a killed worker: redone later
                        df = _lost_batch(spec, batch, f"{type(exc).__name__}: {exc}")
                    fut.release()  # the worker drops the batch's rows once written here
                    _write_part(out, df, key, written)
                    written += 1
                    status = (
                        df["status"].tolist()
                        if isinstance(df, pd.DataFrame)  # a lost batch's rows
                        else df.column("status").to_pylist()
                    )
                    failures += status.count("error")
                    if bar is not None:
                        bar(len(df), failures)
                    del df  # the rows are on disk; the client keeps none of them
                if finished:
                    top_up()
                    pending = set(futures)
                if bar is not None:
                    bar(0, failures)  # a line every 5 s even while nothing finishes
                now = time.monotonic()
                if client.nthreads():
                    seen = now
                elif now - seen > no_worker_timeout:
                    raise StudyError(
                        f"no live Dask worker for {no_worker_timeout:g} s; stopped with "
                        f"{written} of {n_batches} batches written to {out / 'runs.parquet'} "
                        "(kept: a rerun resumes from them)"
                    )
            if bar is not None:
                bar(0, failures, close=True)
        finally:
            with contextlib.suppress(Exception):
                client.close(timeout=10)
            if cluster is not None:
                with contextlib.suppress(Exception):
                    cluster.close(timeout=10)
    wall = time.perf_counter() - t0
    table = runs_table(out, spec)
    stats = statistics(table, spec)
    stats["wall_s_this_invocation"] = wall
    stats["computed_this_invocation"] = len(todo)
    return CampaignResult(spec, table, stats)


def _progress_bar(total: int):
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=total, desc="campaign", unit="run")

        def update(n: int, failures: int, close: bool = False) -> None:
            bar.update(n)
            bar.set_postfix(failures=failures)
            if close:
                bar.close()

        return update
    state = {"done": 0, "t0": time.perf_counter(), "last": 0.0}

    def update(n: int, failures: int, close: bool = False) -> None:
        state["done"] += n
        el = time.perf_counter() - state["t0"]
        if close or el - state["last"] >= 5.0:
            state["last"] = el
            left = el / max(state["done"], 1) * (total - state["done"])
            print(
                f"campaign: {state['done']}/{total} runs, {failures} failed, "
                f"{el:.0f} s elapsed, about {left:.0f} s left",
                file=sys.stderr,
                flush=True,
            )

    return update


# summary field -> (label, factor from the field's unit to the label's)
_OUTCOMES = ("ok", "diverged", "error")  # a row's status
check_metric_names()  # a renamed summary field fails at import, not in a report


def _holds(g: pd.DataFrame, column: str) -> np.ndarray:
    """A property column as booleans; missing values and a missing column count as False."""
    if column not in g:
        return np.zeros(len(g), dtype=bool)
    return g[column].astype("boolean").fillna(False).to_numpy(dtype=bool)


def _auc(x: np.ndarray, bad: np.ndarray) -> float:
    """P(x_bad > x_good) + P(=)/2: 0.5 when x says nothing about failure."""
    a, b = x[bad], x[~bad]
    if a.size == 0 or b.size == 0:
        return math.nan
    ranks = pd.Series(np.concatenate([a, b])).rank().to_numpy()
    return float((ranks[: a.size].sum() - a.size * (a.size + 1) / 2) / (a.size * b.size))


# a sampled parameter "separates" a controller's failed runs below this p-value
ASSOCIATION_P = 0.05


def _failed(g: pd.DataFrame, contract: Any) -> np.ndarray:
    """The rows' ``failed`` (by ``contract``), computed where a row lacks it."""
    from study.experiments.family import run_failed

    have = g["failed"] if "failed" in g else pd.Series(pd.NA, index=g.index, dtype="boolean")
    have = have.astype("boolean")
    out = have.fillna(False).to_numpy(dtype=bool)
    for k in np.flatnonzero(have.isna().to_numpy()):
        r = g.iloc[k]
        out[k] = run_failed(contract, r["status"], r.get("p.tracked"), r.get("p.input_bounds_kept"))
    return out


def failure_association(g: pd.DataFrame, failed: np.ndarray, samples: list[str]) -> list[dict]:
    """Which sampled columns separate one controller's failed rows from its others.

    Parameters
    ----------
    g : pandas.DataFrame
        One controller's rows.
    failed : numpy.ndarray of bool
        Each row's failure (by the controller's contract).
    samples : list of str
        The ``sample.KEY`` columns to test.

    Returns
    -------
    list of dict
        Per parameter, best first (smallest p-value): ``parameter`` (the key), ``test``,
        ``p_value`` (two-sided) and the effect: for a number the Mann-Whitney U test and
        ``auc`` (P(x_failed > x_other) + P(=)/2; 0.5: no association); for a choice of values
        that are not all numbers Fisher's exact test (two values) or the chi-square test of
        independence (more), and ``failure_share`` at each value. Empty when every row or no
        row failed (nothing to separate).
    """
    failed = np.asarray(failed, dtype=bool)
    if failed.all() or not failed.any():
        return []
    from scipy import stats as ss  # here: its import alone is 2-3 s of a campaign's client

    out = []
    for s in samples:
        x = pd.to_numeric(g[s], errors="coerce").to_numpy(dtype=float)
        if np.isfinite(x).all():
            auc = _auc(x, failed)
            p = float(ss.mannwhitneyu(x[failed], x[~failed], alternative="two-sided").pvalue)
            out.append(
                {
                    "parameter": s[7:],
                    "test": "Mann-Whitney U",
                    "p_value": p if math.isfinite(p) else 1.0,  # one value: nothing separates
                    "auc": auc,
                    "effect": f"AUC {auc:.2f}",
                }
            )
            continue
        labels = g[s].astype(str).to_numpy()
        values = sorted(set(labels))
        if len(values) < 2:
            continue
        counts = np.array(
            [[int((failed & (labels == v)).sum()), int((~failed & (labels == v)).sum())]
             for v in values]
        )  # fmt: skip
        if len(values) == 2:
            test, p = "Fisher exact", float(ss.fisher_exact(counts).pvalue)
        else:
            test, p = "chi-square", float(ss.chi2_contingency(counts).pvalue)
        shares = {v: float(n[0] / n.sum()) for v, n in zip(values, counts, strict=True)}
        out.append(
            {
                "parameter": s[7:],
                "test": test,
                "p_value": p,
                "failure_share": shares,
                "effect": "failed: " + ", ".join(f"{v} {sh:.0%}" for v, sh in shares.items()),
            }
        )
    return sorted(out, key=lambda r: r["p_value"])


def statistics(table: pd.DataFrame, spec: CampaignSpec) -> dict:
    """Hold rates with Wilson intervals, metric quantiles, and parameters tied to failures.

    Over the final rows of ``table`` (the rows of this spec with ``run < runs``:
    :func:`runs_table`); transient failures are counted (``retryable``) and left out, as are
    rows never written (``missing``). The record has the ``family``, per controller every
    outcome's count (``status``: ok, diverged, error), ``tracked``, its ``contract`` (and
    ``contract_rule`` in words), ``failures`` by it, ``input_bounds_broken`` (runs, share and
    Wilson interval), ``associated_with_failure`` (:func:`failure_association`, the five
    smallest p-values) and ``separating`` (the parameters at p < :data:`ASSOCIATION_P`), and,
    where the spec runs every controller that decides them, the family's claims (``claims``,
    ``claims_undecided``: draws with an errored deciding run).
    """
    expected = spec.runs * len(spec.controllers)
    if table.empty:
        final = table
        retry = 0
    else:
        tr = table["transient"] if "transient" in table else pd.Series(False, index=table.index)
        tr = tr.astype("boolean").fillna(False).to_numpy(dtype=bool)
        final, retry = table[~tr], int(tr.sum())
    out: dict[str, Any] = {
        "name": spec.name,
        "spec_key": spec_key(spec),
        "runs": spec.runs,
        "seed": spec.seed,
        "base": spec.base,
        "expected_rows": expected,
        "rows": len(final),
        "retryable": retry,
        "missing": expected - len(final) - retry,
        "controllers": {},
    }
    out["family"] = spec.family
    table = final
    if table.empty:
        return out
    part = get_family(spec.family).study_part()
    metrics = part.quantile_metrics
    if set(part.deciding) <= set(spec.controllers):
        # every claim per draw, by the family's rules
        out["claims"], out["claims_undecided"] = part.draw_claims(table)
    props = [c for c in table.columns if c.startswith("p.")]
    samples = [
        c
        for c in table.columns
        if c.startswith("sample.")
        # a seed drawn as start + run says nothing about a failure
        and spec.sample.get(c[7:], {}).get("kind") != "index"
    ]
    contracts = _contracts(spec)
    for c, g in table.groupby("controller", sort=False):
        entry: dict[str, Any] = {"rows": len(g), "status": g["status"].value_counts().to_dict()}
        # every outcome counted, 0 too; tracked: in the band, stayed
        entry["status"] = {k: int(entry["status"].get(k, 0)) for k in _OUTCOMES}
        entry["tracked"] = int(_holds(g, "p.tracked").sum())
        rates = {}
        for p in props:
            v = g[p].astype("boolean").fillna(False).to_numpy(dtype=bool)
            lo, hi = wilson(int(v.sum()), v.size)
            rates[p[2:]] = {"share": float(v.mean()), "ci95": [lo, hi], "n": int(v.size)}
        entry["hold_rates"] = rates
        q = {}
        for m, (label, factor) in metrics.items():
            if m in g:  # absent only when no run of this controller finished
                x = factor * pd.to_numeric(g[m], errors="coerce").to_numpy(dtype=float)
                x = x[np.isfinite(x)]
                if x.size:
                    if m == "m.control_time.p99_s" and "m.control_time.measured_in" in g:
                        # a time says which loop it was measured in (compiled or Python)
                        loops = sorted(set(g["m.control_time.measured_in"].dropna().astype(str)))
                        label = f"{label}, {' and '.join(loops)} loop"
                    q[label] = {
                        "p5": float(np.percentile(x, 5)),
                        "p50": float(np.percentile(x, 50)),
                        "p95": float(np.percentile(x, 95)),
                        "max": float(x.max()),
                    }
        entry["quantiles"] = q
        # failed by the controller's own contract (the row's ``failed``); breaking (4) is a
        # rate for every controller, a failure only under TRACK_WITHIN_BOUNDS
        contract = contracts.get(c) or controller_contract(spec.family, c)
        bad = _failed(g, contract)
        broke = ~_holds(g, "p.input_bounds_kept") & (g["status"] != "error").to_numpy(bool)
        ran = int((g["status"] != "error").sum())
        lo, hi = wilson(int(broke.sum()), ran)
        entry["contract"] = contract.value
        entry["contract_rule"] = contract.words
        entry["failures"] = int(bad.sum())
        entry["input_bounds_broken"] = {
            "runs": int(broke.sum()),
            "share": float(broke.sum() / ran) if ran else math.nan,
            "ci95": [lo, hi],
            "n": ran,
        }
        assoc = failure_association(g, bad, samples)
        entry["associated_with_failure"] = assoc[:5]
        entry["separating"] = [a["parameter"] for a in assoc if a["p_value"] < ASSOCIATION_P]
        out["controllers"][c] = entry
    return out


# -- a campaign's folder, read back --------------------------------------------------------
class NotACampaignError(StudyError):
    """A folder that is not a campaign's output (one line: which and why)."""


@dataclass(frozen=True)
class CampaignData:
    """A campaign folder read back (:func:`load_campaign`).

    Attributes
    ----------
    folder : Path
    table : pandas.DataFrame
        The rows of the campaign's spec (:func:`runs_table`; columns as in
        :class:`CampaignResult`), ``run < runs``; every row when the folder has no summary.
    statistics : dict or None
        ``summary.json`` (:func:`statistics` of the table, as the campaign wrote it); None
        before the campaign first finished.
    spec : CampaignSpec or None
        The shipped spec of that name when its key matches the rows' (same spec, same code);
        None for a spec file of the user's (only its key, name, base, runs and seed are in
        ``statistics``) or a changed code version.
    """

    folder: Path
    table: pd.DataFrame
    statistics: dict | None
    spec: CampaignSpec | None

    @property
    def spec_key(self) -> str | None:
        return self.statistics.get("spec_key") if self.statistics else None


def load_campaign(folder: str | Path) -> CampaignData:
    """Read a campaign folder (``auv-study campaign --out`` or ``claims --out``): its rows,
    statistics and, where it can be recovered, its spec.

    The rows are :func:`runs_table`'s (a key written twice keeps its final row), restricted to
    the parts whose spec key is the one ``summary.json`` names, and to ``run < runs``.

    Parameters
    ----------
    folder : str or Path
        The campaign's output folder.

    Returns
    -------
    CampaignData
        Its rows, statistics and spec (None where it cannot be recovered).

    Raises
    ------
    NotACampaignError
        In one line, for a path that is not a folder or a folder with no ``runs.parquet``.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise NotACampaignError(f"{folder}: no such folder")
    if not (folder / "runs.parquet").is_dir():
        raise NotACampaignError(
            f"{folder}: not a campaign folder (no runs.parquet; `auv-study campaign --out` "
            "writes one)"
        )
    stats = None
    sj = folder / "summary.json"
    if sj.is_file():
        try:
            stats = json.loads(sj.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise NotACampaignError(f"{sj}: not a campaign summary ({exc})") from None
        if not isinstance(stats, dict) or "spec_key" not in stats:
            raise NotACampaignError(f"{sj}: not a campaign summary (no spec_key)")
    spec = None
    if stats is not None and stats.get("name") in campaign_names():
        with contextlib.suppress(StudyError):
            s = load_spec(stats["name"], runs=int(stats["runs"]))
            if spec_key(s) == stats["spec_key"]:
                spec = s
    if spec is not None:
        table = runs_table(folder, spec)
    elif stats is not None:
        key = stats["spec_key"]
        frames = [pd.read_parquet(f) for f in _parts(folder) if _part_key(f) == key]
        table = _final_rows(pd.concat(frames, ignore_index=True)) if frames else pd.DataFrame()
        if not table.empty:
            table = table[table["run"] < int(stats["runs"])].reset_index(drop=True)
    else:
        table = runs_table(folder)
    return CampaignData(folder, table, stats, spec)


def _final_rows(df: pd.DataFrame) -> pd.DataFrame:
    if "transient" not in df:
        df["transient"] = False
    df["transient"] = df["transient"].astype("boolean").fillna(False).astype(bool)
    df = df.sort_values("transient", kind="stable")  # a final row before a retried failure
    return df.drop_duplicates("key", keep="first").sort_values(
        ["run", "controller"], ignore_index=True
    )
