"""The documentation's generated pages: the equation index's scanner and the column page.

The scanner (``docs/_ext/equation_index.py``) is checked on a file written here, whose
citations are known by construction, and on citations of the real code found by hand with
grep; the column page's generator on its fallback note. Neither needs Sphinx.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXT = ROOT / "docs" / "_ext"


def _module(name: str):
    if str(EXT) not in sys.path:
        sys.path.insert(0, str(EXT))  # auvdocs imports equation_index by name, as Sphinx does
    spec = importlib.util.spec_from_file_location(name, EXT / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


eq = _module("equation_index")


def test_citations_ranges_and_what_is_not_one():
    assert eq.equations_in("guidance (5)-(9), the law (17)") == [5, 6, 7, 8, 9, 17]
    assert eq.equations_in("(13)\u2013(15)") == [13, 14, 15]  # an en dash
    # a call, an index, "(0)" and a number beyond the paper's last equation are no citations
    assert eq.equations_in("np.clip(0) f(x)(2) step (0) to 2 s, (40)") == []


def test_each_citation_goes_to_the_innermost_named_place(tmp_path):
    src = tmp_path / "mod.py"
    src.write_text(
        '"""Module docstring citing (1)."""\n'
        "\n"
        "\n"
        "class Law:\n"
        '    """The law (17)."""\n'
        "\n"
        "    def step(self):\n"
        "        def inner():\n"
        "            return 0  # (4), in a closure: the method's\n"
        "\n"
        "        return inner\n"
        "\n"
        "\n"
        "def f():\n"
        '    label = "(22) in a plain string is a label, not a citation"\n'
        "    return label  # (20)\n"
    )
    found = {(c.equation, c.target) for c in eq.scan_file(src, "pkg.mod", is_test=False)}
    assert found == {
        (1, "pkg.mod"),
        (17, "pkg.mod.Law"),
        (4, "pkg.mod.Law.step"),
        (20, "pkg.mod.f"),
    }


def test_a_test_name_cites_and_helpers_go_to_the_file(tmp_path):
    src = tmp_path / "test_x.py"
    src.write_text(
        "def _helper():\n"
        "    return 1  # (23)\n"
        "\n"
        "\n"
        "def test_law_17_by_hand():\n"
        "    assert _helper() == 1\n"
        "\n"
        "\n"
        "def test_exit_2():\n"  # an exit status, not an equation
        "    pass\n"
    )
    found = {(c.equation, c.target) for c in eq.scan_file(src, "tests/test_x.py", is_test=True)}
    assert found == {(23, "tests/test_x.py"), (17, "tests/test_x.py::test_law_17_by_hand")}


def test_the_real_index_holds_citations_found_by_grep():
    # found with grep: equation 5 in the docstring of guidance.path_errors, 17 in the name and
    # the body of test_governor_keeps_law_17_inside_the_input_bounds (this file cites none)
    cites = eq.scan(ROOT)
    targets = {(c.equation, c.target) for c in cites}
    assert (5, "study.control.guidance.path_errors") in targets
    assert (17, "tests/test_loop_parts.py::test_governor_keeps_law_17_inside_the_input_bounds") in (
        targets
    )
    rst = eq.index_rst(cites)
    assert ":py:obj:`path_errors <study.control.guidance.path_errors>`" in rst
    assert set(eq.TITLES) >= {c.equation for c in cites}  # every cited one has a title


def test_the_column_page_falls_back_to_a_note_without_the_module(monkeypatch):
    auvdocs = _module("auvdocs")
    monkeypatch.setattr(auvdocs, "COLUMNS_MODULE", "study.sim.no_such_module")
    text = auvdocs.columns_rst()
    assert text.startswith(".. note::") and "study.sim.no_such_module" in text


def test_the_column_page_renders_the_table_once_the_module_exists(tmp_path, monkeypatch):
    (tmp_path / "fake_columns_for_docs.py").write_text(
        "import pandas as pd\n"
        "def column_table():\n"
        "    return pd.DataFrame({'column': ['tau_q', 'x_e'], 'unit': ['N m', '-'],\n"
        "                         'meaning': ['pitch moment | applied *after* clipping', None],\n"
        "                         'equation': ['(4)', '(5)']})\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    auvdocs = _module("auvdocs")
    monkeypatch.setattr(auvdocs, "COLUMNS_MODULE", "fake_columns_for_docs")
    text = auvdocs.columns_rst()
    assert "(2 columns)" in text
    assert "   * - tau_q\n     - N m\n     - pitch moment \\| applied \\*after\\* clipping" in text
    assert "   * - x_e\n     - \\-\n     - \n     - \\(5)\n" in text  # empty cell; no lists
    docutils_core = pytest.importorskip("docutils.core")  # with the docs extra: valid RST
    # any warning of the parser raises (halt_level 2), so a malformed table fails here
    doc = docutils_core.publish_doctree(
        text, settings_overrides={"halt_level": 2, "report_level": 5}
    )
    kinds = {type(node).__name__ for node in doc.findall()}
    assert "table" in kinds and not kinds & {"bullet_list", "enumerated_list"}


def _literal_role(name, rawtext, text, lineno, inliner, options=None, content=None):
    from docutils import nodes

    return [nodes.literal(rawtext, text)], []


def test_every_module_docstring_is_valid_rst():
    # Sphinx builds these pages with -W in `make docs`; parsing the module docstrings here
    # (Sphinx's cross-reference roles read as literals) makes a malformed one fail `make test`
    # too. Class and function docstrings are numpydoc, which only Sphinx's build can parse.
    import importlib
    import inspect
    import io
    import pkgutil

    core = pytest.importorskip("docutils.core")
    from docutils.parsers.rst import roles

    for role in ("mod", "func", "class", "data", "meth", "attr", "exc", "obj", "ref", "doc"):
        roles.register_local_role(role, _literal_role)
    bad = []
    for top in ("study", "solvers"):
        package = importlib.import_module(top)
        names = [top] + [m.name for m in pkgutil.walk_packages(package.__path__, f"{top}.")]
        for name in names:
            text = inspect.cleandoc(importlib.import_module(name).__doc__ or "")
            stream = io.StringIO()
            core.publish_doctree(
                text, settings_overrides={"warning_stream": stream, "report_level": 2}
            )
            if stream.getvalue():
                bad.append(f"{name}: {stream.getvalue().splitlines()[0]}")
    assert not bad, "\n".join(bad)
