"""``auv-study compare``: the harness of :mod:`study.harness` run over scenarios into a folder.

``DIR/results.csv`` (offline, one row per solve, explicit dtypes), ``DIR/inloop.csv``,
``DIR/eps.csv`` and ``DIR/summary.md``. Work is done in units (offline per scenario, in-loop per
scenario, the epsilon sweep) and each finished unit is written at once, atomically; a rerun into
the same folder keeps finished units unless ``rerun``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import pandas as pd

from solvers.batch import write_atomic
from study import harness as h
from study.files import write_text_atomic
from study.scenario import load_scenario

__all__ = ["run_compare"]


def _read(path: Path, dtypes: dict | None = None) -> pd.DataFrame | None:
    if not path.exists():
        return None
    df = pd.read_csv(path)
    return df.astype(dtypes) if dtypes else df


def run_compare(out: Path, scenarios: list[str], solvers: list[str], quick: bool,
                rerun: bool, progress: Callable | None = None,
                say: Callable[[str], None] = print) -> str:  # fmt: skip
    """Run (or resume) the comparison; returns the summary Markdown."""
    out.mkdir(parents=True, exist_ok=True)
    stride = 500 if quick else 20
    files = {"offline": out / "results.csv", "inloop": out / "inloop.csv", "eps": out / "eps.csv"}
    old = {k: (None if rerun else _read(f, h.RESULT_DTYPES if k == "offline" else None))
           for k, f in files.items()}  # fmt: skip
    frames = {k: [v] if v is not None else [] for k, v in old.items()}
    done = {k: set(v["scenario"]) if v is not None and "scenario" in v else set()
            for k, v in old.items()}  # fmt: skip
    units = [("offline", s) for s in scenarios] + [("inloop", s) for s in scenarios]
    units.append(("eps", "paper"))
    dt = None
    for kind, name in (progress(units) if progress else units):
        sc = load_scenario(name)
        dt = sc.simulation.dt
        if kind != "eps" and name in done[kind] or kind == "eps" and old["eps"] is not None:
            say(f"kept: {kind} {name}")
            continue
        if quick:
            sc = dataclasses.replace(sc, simulation=dataclasses.replace(
                sc.simulation, duration=min(sc.simulation.duration, 10.0)))  # fmt: skip
        if kind == "offline":
            df = h.offline(name, h.capture(sc), solvers, stride)
        elif kind == "inloop":
            df = h.in_loop(sc, [s for s in solvers if s != "exact"])
        else:
            df = h.eps_sweep(sc)
            df.insert(0, "scenario", name)
        frames[kind].append(df)
        write_atomic(pd.concat(frames[kind], ignore_index=True), files[kind])
    tables = {k: pd.concat(v, ignore_index=True) for k, v in frames.items()}
    tables["offline"] = tables["offline"].astype(h.RESULT_DTYPES)
    text = h.summary_markdown(tables["offline"], tables["inloop"], tables["eps"], dt or 0.01)
    write_text_atomic(out / "summary.md", text)
    return text
