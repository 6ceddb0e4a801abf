"""Pages of the documentation generated from the code at every build (a Sphinx extension).

* ``_generated/equations.rst``: the equation -> code -> test index (:mod:`equation_index`);
* ``_generated/columns.rst``: the run log's column dictionary, from
  ``study.sim.columns.column_table()`` when that module exists, else a note saying so (no
  warning: the page builds either way).

Both are written at ``builder-inited``, before Sphinx reads the sources that include them, and
only when their text changed (so an unchanged build stays incremental).
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path
from typing import TYPE_CHECKING

from equation_index import index_rst, scan

if TYPE_CHECKING:
    from sphinx.application import Sphinx

ROOT = Path(__file__).resolve().parents[2]
GENERATED = Path(__file__).resolve().parents[1] / "_generated"

COLUMNS_MODULE = "study.sim.columns"
# What starts a bullet or an enumerated list in reStructuredText: a cell must not start so.
LIST_START = re.compile(r"[-+*\u2022](\s|$)|\(?(\d+|[a-zA-Z]|#)[.)](\s|$)")


def _write(name: str, text: str) -> None:
    GENERATED.mkdir(exist_ok=True)
    path = GENERATED / name
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


def _cell(value: object) -> str:
    """A table cell: one line, no stray markup (``|`` and backquotes are literal)."""
    text = " ".join(str(value).split()) if value is not None else ""
    if text in ("", "nan", "None"):
        return ""
    text = text.replace("\\", "\\\\").replace("|", "\\|").replace("*", "\\*").replace("`", "\\`")
    if LIST_START.match(text):  # "(1)", "- ", "a." alone would open a list in the cell
        text = "\\" + text
    return text


def columns_rst() -> str:
    """The column dictionary as a list-table, or a note when the module is not there yet."""
    try:
        module = importlib.import_module(COLUMNS_MODULE)
    except ModuleNotFoundError as exc:
        if exc.name not in (COLUMNS_MODULE, "study.sim"):
            raise  # the module is there but imports something missing: a real error
        return (
            ".. note::\n\n"
            f"   The column dictionary is generated from ``{COLUMNS_MODULE}.column_table()``,\n"
            "   which this version of the code does not have yet. Until then, the columns of\n"
            "   ``timeseries.csv`` are described by ``study.sim.loop.L`` (the log's fields)\n"
            "   and the docstring of :func:`study.sim.simulate.simulate`.\n"
        )
    table = module.column_table()
    header = [str(c) for c in table.columns]
    lines = [
        ".. list-table::",
        "   :header-rows: 1",
        "   :class: column-table",
        "",
        "   * - " + "\n     - ".join(_cell(h) for h in header),
    ]
    for row in table.itertuples(index=False):
        lines.append("   * - " + "\n     - ".join(_cell(v) for v in row))
    return (
        f"Generated from ``{COLUMNS_MODULE}.column_table()`` ({len(table)} columns).\n\n"
        + "\n".join(lines)
        + "\n"
    )


def reset_registries(gallery_conf: dict, fname: str, when: str | None = None) -> None:
    """Forget what a gallery example registered (sphinx-gallery's ``reset_modules``).

    The examples run in the Sphinx process: without this, a solver an example registers would
    show in the command line page's list of solvers.
    """
    import sys

    from solvers import SOLVER_NAMES, available_solvers, unregister_solver
    from study.registry import CONTROLLERS, GUIDANCE, PATHS, VEHICLES

    for name in set(available_solvers()) - set(SOLVER_NAMES):
        unregister_solver(name)
    for registry in (CONTROLLERS, GUIDANCE, PATHS, VEHICLES):
        for name in registry.names():
            if not registry.builtin(name):
                registry.unregister(name)
    sys.path[:] = [p for p in sys.path if "auv-docs-" not in p]  # the examples' plugin folders


def generate(app: Sphinx) -> None:
    """Write the generated includes (``builder-inited``)."""
    _write("equations.rst", index_rst(scan(ROOT)))
    _write("columns.rst", columns_rst())


def setup(app: Sphinx) -> dict:
    app.connect("builder-inited", generate)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
