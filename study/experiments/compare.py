"""``auv-study compare``: :mod:`study.experiments.harness` run over scenarios into a folder.

Work is done in units, one per (kind, scenario, solver): offline solves, an in-loop run, the
epsilon sweep. A unit's key hashes what defines it: the resolved scenario (after ``--quick``
and ``--set``), the kind, the solver, the profiles, the stride and the code version
(:func:`study.model.scenario.scenario_key`). Each finished unit is written at once to
``DIR/units/KEY.csv`` with a ``KEY.json`` beside it holding its row count and the CSV's SHA-256;
a rerun reuses a unit only when its key matches and its file checks out (a truncated or edited
file is redone). :func:`run_compare` returns a :class:`Comparison` of exactly the units asked
for (never a duplicate row, never a stale one); :func:`study.report.harness.write_comparison`
writes it as ``DIR/results.csv``, ``DIR/inloop.csv``, ``DIR/eps.csv`` and ``DIR/summary.md``.
"""

from __future__ import annotations

import hashlib
import io
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from study.experiments import harness as h
from study.files import prepare_folder, write_text
from study.model.scenario import Scenario, scenario_key

__all__ = ["QUICK_DURATION", "Comparison", "run_compare", "units_plan"]

QUICK_DURATION = 10.0  # s, the --quick runs
STRIDE, QUICK_STRIDE = 20, 500  # one captured instance in ...


@dataclass(frozen=True)
class Comparison:
    """The tables of one comparison (what ``auv-study compare`` writes).

    Attributes
    ----------
    offline : pandas.DataFrame
        Every offline solve, columns :data:`study.experiments.harness.RESULT_DTYPES`
        (:func:`study.experiments.harness.offline`); ``results.csv``.
    inloop : pandas.DataFrame
        One row per (scenario, solver other than the oracle), the columns of
        :func:`study.experiments.harness.in_loop`; ``inloop.csv``.
    eps : pandas.DataFrame
        The PNN's epsilon sweep on one scenario: ``scenario`` and the columns of
        :func:`study.experiments.harness.eps_sweep`; ``eps.csv``.
    dt : float
        The control period of the first scenario (s).
    """

    offline: pd.DataFrame
    inloop: pd.DataFrame
    eps: pd.DataFrame
    dt: float


def units_plan(scenarios: list[Scenario], solvers: list[str], quick: bool) -> list[tuple]:
    """``(kind, scenario, solver, key)`` of every unit the comparison needs, in order."""
    stride = QUICK_STRIDE if quick else STRIDE
    profiles = tuple((k, v["tol"], repr(v["settings"])) for k, v in h.PROFILES.items())
    plan = []
    for sc in scenarios:
        for s in solvers:
            plan.append(("offline", sc, s, scenario_key(sc, "offline", s, stride, profiles)))
    for sc in scenarios:
        for s in solvers:
            if s != "exact":
                plan.append(("inloop", sc, s, scenario_key(sc, "inloop", s)))
    eps_sc = next((sc for sc in scenarios if sc.name == "paper"), scenarios[0])
    plan.append(("eps", eps_sc, "pnn", scenario_key(eps_sc, "eps")))
    return plan


def _load_unit(folder: Path, key: str) -> pd.DataFrame | None:
    data, meta = folder / f"{key}.csv", folder / f"{key}.json"
    try:
        raw = data.read_bytes()
        info = json.loads(meta.read_text())
        if hashlib.sha256(raw).hexdigest() != info["sha256"]:
            return None
        df = pd.read_csv(io.BytesIO(raw))
        return df if len(df) == info["rows"] else None
    except (OSError, ValueError, KeyError, pd.errors.ParserError, pd.errors.EmptyDataError):
        return None


def _save_unit(folder: Path, key: str, df: pd.DataFrame, what: dict) -> None:
    text = df.to_csv(index=False, float_format="%.17g")
    write_text(folder / f"{key}.csv", text)
    write_text(
        folder / f"{key}.json",
        json.dumps({"rows": len(df), "sha256": hashlib.sha256(text.encode()).hexdigest(), **what}),
    )


def run_compare(
    out: Path,
    scenarios: list[Scenario],
    solvers: list[str],
    quick: bool,
    rerun: bool,
    progress: Callable[[str], None] | None = None,
) -> Comparison:
    """Run (or resume) the comparison, its units cached in ``out/units``; returns its tables.

    ``scenarios`` are resolved already; with ``quick`` each runs 10 s and one instance in 500
    is solved offline. :func:`study.report.harness.write_comparison` writes the result.
    """
    out = prepare_folder(out)
    units = prepare_folder(out / "units")
    if quick:
        scenarios = [
            sc.with_overrides({"simulation.duration": min(sc.simulation.duration, QUICK_DURATION)})
            for sc in scenarios
        ]
    stride = QUICK_STRIDE if quick else STRIDE
    frames: dict[str, list[pd.DataFrame]] = {"offline": [], "inloop": [], "eps": []}
    captured: dict[str, object] = {}
    for kind, sc, solver, key in units_plan(scenarios, solvers, quick):
        df = None if rerun else _load_unit(units, key)
        if progress is not None:
            progress(f"{kind} {sc.name} {solver}" + (" (kept)" if df is not None else ""))
        if df is None:
            if kind == "offline":
                if sc.name not in captured:
                    captured[sc.name] = h.capture(sc)[0]
                df = h.offline(sc.name, captured[sc.name], solver, stride)
            elif kind == "inloop":
                df = pd.DataFrame([h.in_loop(sc, solver)])
            else:
                df = h.eps_sweep(sc)
                df.insert(0, "scenario", sc.name)
            _save_unit(units, key, df, {"kind": kind, "scenario": sc.name, "solver": solver})
        frames[kind].append(df)
    tables = {k: pd.concat(v, ignore_index=True) for k, v in frames.items()}
    return Comparison(
        offline=tables["offline"].astype(h.RESULT_DTYPES),
        inloop=tables["inloop"],
        eps=tables["eps"],
        dt=scenarios[0].simulation.dt,
    )
