"""``auv-study campaign``: Monte Carlo studies of the closed loop on Dask distributed.

A spec (TOML; shipped ones in ``study/campaigns/``) names a base scenario, a number of runs, a
master seed, the controllers, fixed overrides (``[set]``) and distributions for dotted scenario
keys (``[sample]``). Run i draws from a generator seeded by ``(seed, i)``, so a run's scenario
does not depend on how many runs there are or which worker runs it. Every draw is validated like
a scenario file before any run; a bad spec is one line naming the key.

Each (run, controller) has a key: the hash of its resolved scenario, controller, solver and the
code version (:func:`study.model.scenario.scenario_key`). Work goes to Dask in batches; each
finished batch is written at once as one Parquet file of ``DIR/runs.parquet/`` (written aside
and renamed: a kill at any moment leaves whole files only). A rerun reads the keys already
there and computes only the missing ones; rows are deduplicated by key on reading. A run that
fails is a row with ``status = "error"`` and the message, never a missing row.

:func:`run_campaign` returns a :class:`CampaignResult` (the table and its statistics);
:func:`study.report.campaign.write_campaign` writes ``summary.json``, ``summary.md`` and the
figures.

Distributions: ``integers`` (low, high: [low, high)), ``uniform`` (low, high), ``loguniform``
(low, high > 0), ``normal`` (mean, std, optional low/high: truncated by rejection), ``choice``
(values).
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from study.errors import StudyError
from study.model.scenario import ScenarioError, load_scenario, scenario_key

__all__ = [
    "CampaignResult",
    "CampaignSpec",
    "SpecError",
    "campaign_names",
    "draw",
    "load_spec",
    "run_campaign",
    "runs_table",
    "statistics",
]

CAMPAIGN_DIR = Path(__file__).resolve().parents[1] / "campaigns"
_BATCH = 25  # runs per Dask task: amortises task overhead, keeps a kill's loss small
_KINDS = {
    "integers": {"low", "high"},
    "uniform": {"low", "high"},
    "loguniform": {"low", "high"},
    "normal": {"mean", "std", "low", "high"},
    "choice": {"values"},
}
_REQUIRED = {
    "integers": {"low", "high"},
    "uniform": {"low", "high"},
    "loguniform": {"low", "high"},
    "normal": {"mean", "std"},
    "choice": {"values"},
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
    solver : str
        The proposed controller's governor solver.
    fixed : dict
        Overrides applied to every run (``[set]``).
    sample : dict
        Dotted key -> distribution (``[sample]``).
    """

    name: str
    source: str
    base: str
    runs: int
    seed: int
    controllers: tuple[str, ...]
    solver: str
    fixed: dict = field(default_factory=dict)
    sample: dict = field(default_factory=dict)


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
        ``error``), ``message``, ``m.PATH`` per scalar of the run's summary
        (:func:`study.sim.metrics.summarise_run`), ``p.NAME`` per property
        (:func:`study.experiments.claims.run_properties`), ``wall_s``.
    statistics : dict
        :func:`statistics` of the table, with ``wall_s_this_invocation`` and
        ``computed_this_invocation`` (runs computed by this call) at its end: the record of
        ``summary.json``.
    """

    spec: CampaignSpec
    table: pd.DataFrame
    statistics: dict


def campaign_names() -> list[str]:
    """Names of the shipped campaign specs."""
    return sorted(p.stem for p in CAMPAIGN_DIR.glob("*.toml"))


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
    for k in _KINDS[kind] & set(spec):
        v = spec[k]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise SpecError(f"{source}: sample.{key}.{k} must be a finite number, got {v!r}")
    if kind in ("integers", "uniform", "loguniform") and not spec["low"] < spec["high"]:
        raise SpecError(f"{source}: sample.{key}: low must be < high")
    if kind == "integers" and not all(isinstance(spec[k], int) for k in ("low", "high")):
        raise SpecError(f"{source}: sample.{key}: integers needs integer low and high")
    if kind == "loguniform" and spec["low"] <= 0:
        raise SpecError(f"{source}: sample.{key}: loguniform needs low > 0")
    if kind == "normal" and spec["std"] <= 0:
        raise SpecError(f"{source}: sample.{key}: std must be > 0")
    if kind == "normal" and "low" in spec and "high" in spec and not spec["low"] < spec["high"]:
        raise SpecError(f"{source}: sample.{key}: low must be < high")
    return dict(spec)


def load_spec(name_or_file: str, runs: int | None = None) -> CampaignSpec:
    """Read and validate a spec; every run's draw is built and validated here, before any run.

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
    n = runs if runs is not None else get("runs", int)
    if n < 1:
        raise SpecError(f"{source}: runs must be >= 1")
    seed = get("seed", int, 0)
    if seed < 0:
        raise SpecError(f"{source}: seed must be >= 0")
    ctrls = data.get("controllers", ["proposed", "eso", "pi"])
    from study.registry import CONTROLLERS

    if not isinstance(ctrls, list) or not ctrls or any(not isinstance(c, str) for c in ctrls):
        raise SpecError(f"{source}: controllers must be a non-empty list of controller names")
    for c in ctrls:
        try:
            CONTROLLERS.check(c)  # a plugin's controller counts once its module is loaded
        except StudyError as exc:
            raise SpecError(f"{source}: {exc}") from None
    solver = get("solver", str, "pnn")
    from solvers import SolverPackageError, make_solver

    try:
        make_solver(solver)
    except SolverPackageError as exc:
        raise SpecError(f"{source}: solver: {exc}") from None
    fixed = data.get("set", {})
    sample = data.get("sample", {})
    if not isinstance(fixed, dict) or not isinstance(sample, dict):
        raise SpecError(f"{source}: [set] and [sample] must be tables")
    sample = {k: _distribution(source, k, v) for k, v in sample.items()}
    # a base file is relative to the spec's folder, like a scenario's base
    base_ref = (
        str(p.parent / base) if base.endswith(".toml") and not Path(base).is_absolute() else base
    )
    spec = CampaignSpec(
        name, source, base_ref, int(n), int(seed), tuple(ctrls), solver, dict(fixed), sample
    )
    try:
        base_sc = load_scenario(base_ref, fixed)
    except ScenarioError as exc:
        raise SpecError(f"{source}: base/set: {exc}") from None
    for i in range(spec.runs):  # every draw validated before any run
        values = draw(spec, i)
        try:
            base_sc.with_overrides(values)
        except ScenarioError as exc:
            raise SpecError(
                f"{source}: run {i}: a sampled value fails validation: "
                f"{str(exc).split(': ', 1)[-1]}"
            ) from None
    return spec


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


def _run_batch(
    spec: CampaignSpec,
    items: list[tuple[int, str, str]],
    keep_logs: str | None,
    plugins: list[str] | None = None,
) -> pd.DataFrame:
    """Simulate ``(run, controller, key)`` items; one summary row each (errors as rows).

    ``plugins`` (the client's loaded modules) are imported first: a worker process starts
    without the client's registered solvers.
    """
    from study.plugins import load_plugins

    load_plugins(plugins or [])
    from study.experiments.claims import run_properties
    from study.sim.metrics import jsonable, summarise_run
    from study.sim.simulate import simulate

    rows = []
    base = load_scenario(spec.base, spec.fixed)
    for i, controller, key in items:
        values = draw(spec, i)
        row: dict[str, Any] = {
            "run": i,
            "key": key,
            "controller": controller,
            "solver": spec.solver if controller == "proposed" else None,
            **{f"sample.{k}": _label(v) for k, v in values.items()},
        }
        t0 = time.perf_counter()
        try:
            sc = base.with_overrides(values)
            run = simulate(sc, controller, solver=spec.solver)
            s = summarise_run(run)
            row["status"] = "diverged" if run.diverged_at_s is not None else "ok"
            row["message"] = ""
            flat = jsonable(s.flat())  # columns from RunSummary's fields
            for k in ("scenario", "controller", "solver", "seed", "loop", "summary_version"):
                flat.pop(k)  # the row's own columns say these
            row.update({f"m.{k}": v for k, v in flat.items()})
            row.update({f"p.{k}": v for k, v in run_properties(s).items()})
            if keep_logs:
                run.log.to_parquet(Path(keep_logs) / f"{key}.parquet", index=False)
        except Exception as exc:  # noqa: BLE001 - a failed run is a row, never a dead campaign
            row["status"] = "error"
            row["message"] = f"{type(exc).__name__}: {exc}"[:500]
        row["wall_s"] = time.perf_counter() - t0
        rows.append(row)
    return pd.DataFrame(rows)


def runs_table(folder: Path) -> pd.DataFrame:
    """Every row written so far (deduplicated by key), or an empty table."""
    d = Path(folder) / "runs.parquet"
    parts = sorted(d.glob("part-*.parquet")) if d.is_dir() else []
    frames = []
    for f in parts:
        try:
            frames.append(pd.read_parquet(f))
        except Exception:  # noqa: BLE001 - a part that cannot be read is redone
            continue
    if not frames:
        return pd.DataFrame()
    df = pd.concat(frames, ignore_index=True)
    return df.drop_duplicates("key", keep="first").sort_values(
        ["run", "controller"], ignore_index=True
    )


def _write_part(folder: Path, df: pd.DataFrame) -> None:
    d = folder / "runs.parquet"
    d.mkdir(exist_ok=True)
    name = hashlib.sha256("".join(df["key"]).encode()).hexdigest()[:16]
    tmp = d / f".part-{name}.{os.getpid()}.tmp"
    df.to_parquet(tmp, index=False)
    os.replace(tmp, d / f"part-{name}.parquet")


def _remove_stale_parts(folder: Path) -> None:
    """Delete half-written parts left by a campaign that was killed (its pid is gone)."""
    from study.files import pid_alive

    for tmp in (folder / "runs.parquet").glob(".part-*.tmp"):
        with contextlib.suppress(OSError, ValueError):
            if not pid_alive(int(tmp.name.rsplit(".", 2)[-2])):
                tmp.unlink()


def _plan(spec: CampaignSpec) -> list[tuple[int, str, str]]:
    items = []
    base = load_scenario(spec.base, spec.fixed)
    for i in range(spec.runs):
        sc = base.with_overrides(draw(spec, i))
        for c in spec.controllers:
            items.append((i, c, scenario_key(sc, c, spec.solver if c == "proposed" else None)))
    return items


def run_campaign(
    spec: CampaignSpec,
    out: Path,
    workers: int | None = None,
    scheduler: str | None = None,
    rerun: bool = False,
    keep_logs: bool = False,
    progress: bool = False,
    plugins: list[str] | None = None,
) -> CampaignResult:
    """Run (or resume) the campaign into ``out/runs.parquet``; returns its table and figures.

    :func:`study.report.campaign.write_campaign` writes the summary.
    """
    from dask.distributed import Client, LocalCluster, as_completed

    out = Path(out)
    if rerun and (out / "runs.parquet").is_dir():
        for f in (out / "runs.parquet").glob("part-*.parquet"):
            f.unlink()
    logs = None
    if keep_logs:
        (out / "logs").mkdir(exist_ok=True)
        logs = str(out / "logs")
    _remove_stale_parts(out)
    plan = _plan(spec)
    done = set(runs_table(out).get("key", pd.Series(dtype=str)))
    todo = [it for it in plan if it[2] not in done]
    t0 = time.perf_counter()
    failures = 0
    if todo:
        cluster = None
        if scheduler:
            client = Client(scheduler)
        else:
            n = workers or os.cpu_count() or 1
            cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=40,
            )
            client = Client(cluster)
        try:
            batches = [todo[k : k + _BATCH] for k in range(0, len(todo), _BATCH)]
            futures = [
                client.submit(_run_batch, spec, b, logs, plugins or [], pure=False) for b in batches
            ]
            bar = _progress_bar(len(todo)) if progress else None
            for fut in as_completed(futures):
                df = fut.result()
                _write_part(out, df)
                failures += int((df["status"] == "error").sum())
                if bar is not None:
                    bar(len(df), failures)
            if bar is not None:
                bar(0, failures, close=True)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    wall = time.perf_counter() - t0
    table = runs_table(out)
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


def _wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The Wilson score 95 % interval of a proportion k/n."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


_QUANTILE_METRICS = {
    "m.tracking.final_norm": "final ||e||",
    "m.tracking.time_to_band_s": "time to band (s)",
    "m.input_violations.u.all.largest": "largest tau_u excess (N)",
    "m.input_violations.q.all.largest": "largest tau_q excess (N m)",
    "m.eso.q.relative": "ESO relative error, pitch",
    "m.actuator.q.rms_above_1hz": "tau_q RMS above 1 Hz (N m)",
    "m.control_time.p99_s": "control time p99 (s)",
}


def _check_metric_names() -> None:
    """Every quantile column is a RunSummary field: a renamed field fails here, at import."""
    from study.sim.summary import flat_columns

    known = {f"m.{c}" for c in flat_columns(governor=True, mpc=True)}
    missing = sorted(set(_QUANTILE_METRICS) - known)
    if missing:
        raise RuntimeError(f"campaign metrics name no RunSummary field: {', '.join(missing)}")


_check_metric_names()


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


def statistics(table: pd.DataFrame, spec: CampaignSpec) -> dict:
    """Hold rates with Wilson intervals, metric quantiles, and parameters tied to failures."""
    out: dict[str, Any] = {
        "name": spec.name,
        "runs": spec.runs,
        "seed": spec.seed,
        "base": spec.base,
        "controllers": {},
    }
    if table.empty:
        return out
    props = [c for c in table.columns if c.startswith("p.")]
    samples = [c for c in table.columns if c.startswith("sample.")]
    for c, g in table.groupby("controller", sort=False):
        entry: dict[str, Any] = {"rows": len(g), "status": g["status"].value_counts().to_dict()}
        rates = {}
        for p in props:
            v = g[p].astype("boolean").fillna(False).to_numpy(dtype=bool)
            lo, hi = _wilson(int(v.sum()), v.size)
            rates[p[2:]] = {"share": float(v.mean()), "ci95": [lo, hi], "n": int(v.size)}
        entry["hold_rates"] = rates
        q = {}
        for m, label in _QUANTILE_METRICS.items():
            if m in g:  # absent only when no run of this controller finished
                x = pd.to_numeric(g[m], errors="coerce").to_numpy(dtype=float)
                x = x[np.isfinite(x)]
                if x.size:
                    q[label] = {
                        "p5": float(np.percentile(x, 5)),
                        "p50": float(np.percentile(x, 50)),
                        "p95": float(np.percentile(x, 95)),
                        "max": float(x.max()),
                    }
        entry["quantiles"] = q
        # a run without the property (an error row) counts as failing it, never as holding
        bad = (
            (g["status"] != "ok").to_numpy(dtype=bool)
            | ~_holds(g, "p.tracked")
            | ~_holds(g, "p.input_bounds_kept")
        )
        entry["failures"] = int(bad.sum())
        assoc = []
        for s in samples:
            x = pd.to_numeric(g[s], errors="coerce").to_numpy(dtype=float)
            if np.isfinite(x).all():
                auc = _auc(x, bad)
                if math.isfinite(auc):
                    assoc.append({"parameter": s[7:], "auc": auc, "strength": abs(auc - 0.5)})
            else:
                for val, sub in g.groupby(s):
                    sb = bad[g.index.get_indexer(sub.index)]
                    assoc.append(
                        {
                            "parameter": f"{s[7:]} = {val}",
                            "failure_share": float(sb.mean()),
                            "strength": abs(float(sb.mean()) - float(bad.mean())),
                        }
                    )
        entry["associated_with_failure"] = sorted(assoc, key=lambda r: -r["strength"])[:5]
        out["controllers"][c] = entry
    return out
