"""A 3-D run's folder: its log (Parquet), its summary (JSON) and the scenario file it ran.

:func:`is_3d` tells a 3-D scenario reference from a vertical-plane one (a shipped 3-D name, or
a ``.toml`` file whose ``[path]`` is a helix or waypoints); :func:`write_run3d` writes a
:class:`~study.sim.loop3d.Run3D` atomically, as ``simulate`` does for the vertical plane.
"""

from __future__ import annotations

import dataclasses
import io
import json
import tomllib
from pathlib import Path

from study.files import write_bytes, write_text

__all__ = ["CONTROLLER_NAMES_3D", "RUN3D_OUTPUTS", "is_3d", "scenario3d_file", "write_run3d"]

RUN3D_OUTPUTS = ("timeseries.parquet", "summary.json", "scenario.toml")
# study.sim.loop3d.CONTROLLER_NAMES3D, here without importing numba (tests/test_study3d.py
# checks)
CONTROLLER_NAMES_3D = ("proposed", "eso", "pi", "alos", "mpc")
_KINDS_3D = ("helix", "waypoints")
# study.model.scenario3d.SHIPPED, here without importing numba: the refusals come first
_SHIPPED_3D = Path(__file__).resolve().parents[1] / "scenarios3d"


def _names_3d() -> list[str]:
    return sorted(p.stem for p in _SHIPPED_3D.glob("*.toml"))


def is_3d(ref: str) -> bool:
    """True for a shipped 3-D scenario name or a ``.toml`` file with a 3-D ``[path]`` (or a
    ``base`` that names a 3-D scenario, which the 3-D loader then refuses in its words)."""
    if ref in _names_3d():
        return True
    p = Path(ref)
    if p.suffix != ".toml" or not p.is_file():
        return False
    try:
        data = tomllib.loads(p.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False  # the vertical-plane loader reports it in its own words
    path = data.get("path")
    if data.get("base") in _names_3d():
        return True
    return isinstance(path, dict) and path.get("kind") in _KINDS_3D


def scenario3d_file(ref: str) -> Path:
    """The TOML file of a 3-D scenario reference (a shipped name or a path)."""
    return _SHIPPED_3D / f"{ref}.toml" if ref in _names_3d() else Path(ref)


def write_run3d(
    run, out: Path, scenario_file: Path, overrides: dict | None = None, resolved: str = ""
) -> None:
    """``timeseries.parquet``, ``summary.json`` and ``scenario.toml`` of ``run`` into ``out``,
    each written aside and renamed.

    ``scenario.toml`` is the file that ran; with ``overrides`` (``--set``) it is ``resolved``
    (:func:`study.model.scenario3d.dump_toml3d` of the scenario run), and ``summary.json``
    records the overrides beside the file.
    """
    buf = io.BytesIO()
    run.log.to_parquet(buf, index=False)
    write_bytes(out / "timeseries.parquet", buf.getvalue())
    from solvers import __version__
    from study.sim.results import code_identity

    record = {
        "dimension": 3,  # study.load_run reads vertical-plane runs only and says so
        "scenario": run.scenario,
        "controller": run.controller,
        "seed": run.seed,
        "loop": run.loop,
        "wall_time_s": run.wall_time_s,
        **dataclasses.asdict(run.summary),
        "provenance": {
            "scenario_file": str(scenario_file),
            "overrides": dict(overrides or {}),
            "version": __version__,
            "code": dataclasses.asdict(code_identity()),
        },
    }
    write_text(out / "summary.json", json.dumps(record, indent=2, allow_nan=True) + "\n")
    write_text(out / "scenario.toml", resolved if overrides else scenario_file.read_text())
