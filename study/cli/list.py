"""``auv-study list``: what there is to name: scenarios (a line each), campaigns, populations,
controllers, solvers, path kinds, guidance laws, vehicles and the plug-ins loaded."""

from __future__ import annotations

import argparse
from pathlib import Path

WHAT = (
    "scenarios",
    "campaigns",
    "populations",
    "controllers",
    "solvers",
    "paths",
    "guidance",
    "vehicles",
    "plugins",
)


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """The ``list`` command's arguments and help, added to ``sub``; returns its parser."""
    p = sub.add_parser(
        "list",
        help="the scenarios, campaigns, controllers, solvers, path kinds, ... there are",
        description=(
            "List what a command can name: the shipped scenarios of every model family (a "
            "line each, from the file's first comment), the campaign specs, the claims' "
            "populations, the controllers, solvers (installed or not), path kinds, guidance "
            "laws and vehicles of each family, and the plug-ins loaded (--plugin). WHAT "
            "limits it to one of them."
        ),
    )
    p.add_argument("what", nargs="?", choices=WHAT, metavar="WHAT", help=", ".join(WHAT))
    return p


def _first_comment(path: Path) -> str:
    """A TOML file's first comment line, without its ``#`` (empty if none)."""
    try:
        for line in path.read_text(encoding="utf-8").splitlines():
            if line.startswith("#"):
                return line.lstrip("#").strip()
            if line.strip():
                break
    except OSError:
        pass
    return ""


def _solver_line(name: str) -> str:
    from solvers.registry import SOLVER_SUMMARIES

    return SOLVER_SUMMARIES.get(name, "")


def _rows(names: list[tuple[str, str]]) -> list[str]:
    width = max((len(n) for n, _ in names), default=0)
    return [f"  {n:<{width}}  {d}".rstrip() for n, d in names]


def listing(what: str | None = None, plugins: tuple[str, ...] = ()) -> str:
    """The text of ``auv-study list`` (``what``: one of :data:`WHAT`, or everything)."""
    from solvers.registry import SOLVER_NAMES, available_solvers, solver_plugin
    from study.experiments.campaign import CAMPAIGN_DIR
    from study.experiments.population import POPULATION_DIR
    from study.family import family_names, get_family
    from study.registry import FAMILY_REGISTRIES

    out: list[str] = []

    def section(key: str, title: str, lines: list[str]) -> None:
        if what in (None, key):
            out.extend([title, *(lines or ["  (none)"]), ""])

    families = [get_family(n) for n in family_names()]
    for fam in families:
        files = sorted(Path(fam.scenario_dir).glob("*.toml"))
        section(
            "scenarios",
            f"scenarios, {fam.name} ({fam.title}):",
            _rows([(f.stem, _first_comment(f)) for f in files]),
        )
    section(
        "campaigns",
        "campaigns (auv-study campaign NAME):",
        _rows([(f.stem, _first_comment(f)) for f in sorted(CAMPAIGN_DIR.glob("*.toml"))]),
    )
    section(
        "populations",
        "populations (auv-study claims --population FILE; the default of each family):",
        _rows([(str(f), _first_comment(f)) for f in sorted(POPULATION_DIR.glob("*.toml"))]),
    )
    installed = set(available_solvers())
    section(
        "solvers",
        "solvers (--solver, governor.solver):",
        _rows(
            [
                (n, _solver_line(n) + ("" if n in installed else " [not installed]"))
                for n in SOLVER_NAMES
            ]
            + [
                (n, f"a plug-in's ({solver_plugin(n) or 'registered'})")
                for n in available_solvers()
                if n not in SOLVER_NAMES
            ]
        ),
    )
    for key, attr, title in (
        ("controllers", "controllers", "controllers (--controller)"),
        ("paths", "paths", "path kinds ([path] kind)"),
        ("guidance", "guidance", "guidance laws ([gains] guidance)"),
        ("vehicles", "vehicles", "vehicles"),
    ):
        for fam in families:
            reg = getattr(FAMILY_REGISTRIES[fam.name], attr)
            names = [n + ("" if reg.builtin(n) else f" ({reg.plugin(n) or 'registered'})")
                     for n in reg.names()]  # fmt: skip
            section(key, f"{title}, {fam.name}:", [f"  {', '.join(names)}"] if names else [])
    section("plugins", "plug-ins loaded:", [f"  {m}" for m in plugins])
    return "\n".join(out).rstrip() + "\n"


def run(args: argparse.Namespace) -> int:
    """Print the listing; returns 0."""
    print(listing(args.what, tuple(args.plugins or ())), end="")
    return 0
