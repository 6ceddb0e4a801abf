"""The sensitivity study's files and Markdown (``auv-study sensitivity``, report section 10).

:func:`claim_grid` is the table of verdicts and flips (one row per choice, one column per
claim); :func:`render_body` the paragraph and that table, :func:`render` with its title;
:func:`write_sensitivity` writes a :class:`~study.experiments.sensitivity.Sensitivity` into its
folder.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from study.experiments.sensitivity import Sensitivity
from study.files import write_csv, write_text
from study.report.tables import markdown_table

__all__ = ["claim_grid", "render", "render_body", "write_sensitivity"]


def claim_grid(s: Sensitivity) -> pd.DataFrame:
    """Per choice: its values, and per claim the cell of :func:`flip_table` ('–' if none)."""
    flips = s.flips
    grid = []
    for choice, g in s.table.groupby("choice", sort=False):
        row = {"choice": choice, "values": ", ".join(dict.fromkeys(g["value"]))}
        for c in s.claims:
            f = flips[(flips.choice == choice) & (flips.claim == c)]
            row[c] = f["cell"].iloc[0] if len(f) else "–"
        grid.append(row)
    return pd.DataFrame(grid)


def render_body(s: Sensitivity) -> str:
    """What the study found, without a title: the paragraph and the grid."""
    return "\n".join(
        [
            f"{s.variants} variants, each run with the three controllers"
            + (" for 40 s (--quick)" if s.quick else "")
            + ". A cell shows the verdict at the "
            "scenario's own value (H holds, P partly, F fails) and, after ↯, each value that "
            "flips it with its verdict; flips.csv has the figures.",
            "",
            markdown_table(claim_grid(s)),
            "",
        ]
    )


def render(s: Sensitivity, level: int = 1) -> str:
    """``summary.md``: the title (heading ``level``) and :func:`render_body`."""
    title = f"{'#' * level} Sensitivity of the claims to each open choice ({s.scenario})"
    return "\n".join([title, "", render_body(s)])


def write_sensitivity(out: Path, s: Sensitivity) -> str:
    """``sensitivity.csv``, ``flips.csv``, ``summary.md`` and ``sensitivity.json`` into ``out``.

    Returns the summary's Markdown.
    """
    out = Path(out)
    write_csv(out / "sensitivity.csv", s.table)
    write_csv(out / "flips.csv", s.flips)
    text = render(s)
    write_text(out / "summary.md", text)
    write_text(
        out / "sensitivity.json",
        json.dumps({"scenario": s.scenario, "quick": s.quick, "variants": s.variants}, indent=2),
    )
    return text
