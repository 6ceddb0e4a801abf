"""The paper's equations mapped to the code and the tests that cite them, read from the sources.

A citation is an equation number in parentheses, ``(17)``, or a range, ``(5)-(9)``, in a
comment or a docstring (never in other strings: the report's labels are not implementations).
Each citation belongs to the innermost function or class around it, else to its module. The
index is rebuilt by every ``make docs``, so it cannot go stale; ``tests/test_docs.py`` checks
the scanner on known citations.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

# An equation number: "(17)" not preceded by a name or a closing bracket (so "clip(0)" and
# "f(x)(2)" are no citations), optionally a range "(5)-(9)".
CITATION = re.compile(r"(?<![\w)\]])\((\d{1,2})\)(?:\s*[-\u2013]\s*\((\d{1,2})\))?")
# The paper's numbered equations run from (1) to (23); a "(0)" is never one of them.
FIRST, LAST = 1, 23

# What each equation is, in the terms of the code that cites it (short, for the table; not the
# paper's wording).
TITLES = {
    1: "kinematics: x', z', theta'",
    2: "dynamics: surge, heave, pitch with the hydrodynamic forces",
    4: "input constraints on tau_u, tau_q",
    5: "path-following errors x_e, z_e in the path frame",
    6: "error kinematics",
    7: "beta = atan2(w, u), theta_e, the path update, the estimated velocity errors",
    8: "(the code uses w_bar, defined after it)",
    9: "LOS guidance: theta_c, the commands u_c, q_c",
    10: "closed-loop error kinematics under (9)",
    11: "the kinematic subsystem (Lemma 1)",
    12: "total uncertainty sigma with the nominal masses",
    13: "extended state observer (ESO)",
    14: "ESO estimation error",
    15: "ESO error matrices A, B",
    17: "kinetic control law",
    18: "kinetic (estimated-error) dynamics",
    19: "error E_3 between the velocities and the governor's outputs",
    20: "velocity constraints",
    21: "box on the governor's variables from the input constraints (4)",
    22: "the reference governor's optimisation problem",
    23: "projection neural network",
}


@dataclass(frozen=True)
class Citation:
    """One equation cited at one place.

    Attributes
    ----------
    equation : int
        The equation's number in the paper.
    module : str
        The dotted module (``study.control.guidance``) or, for a test, its file
        (``tests/test_loop_parts.py``).
    qualname : str
        The innermost function or class around the citation (``""``: the module itself).
    line : int
        The line of the citation.
    is_test : bool
        Whether the place is in ``tests/``.
    """

    equation: int
    module: str
    qualname: str
    line: int
    is_test: bool

    @property
    def target(self) -> str:
        """The full dotted name (``module.qualname``), or the test's ``file::name``."""
        if not self.qualname:
            return self.module
        sep = "::" if self.is_test else "."
        return f"{self.module}{sep}{self.qualname}"


def equations_in(text: str) -> list[int]:
    """The equation numbers cited in ``text``, ranges expanded, in order of appearance.

    >>> equations_in("guidance (5)-(9), the law (17); clip(0) is not one, nor (40)")
    [5, 6, 7, 8, 9, 17]
    """
    out: list[int] = []
    for m in CITATION.finditer(text):
        a = int(m.group(1))
        b = int(m.group(2)) if m.group(2) else a
        if a > b:
            a, b = b, a
        out += [n for n in range(a, b + 1) if FIRST <= n <= LAST]
    return out


def _scopes(tree: ast.Module) -> list[tuple[int, int, str]]:
    """(first line, last line, qualified name) of every class, method and top-level function.

    A function nested in a function is part of it (a closure is not a place of its own), so the
    names are classes, their methods and module-level functions, outer first.
    """
    out: list[tuple[int, int, str]] = []

    def walk(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                name = f"{prefix}{child.name}"
                first = min([child.lineno] + [d.lineno for d in child.decorator_list])
                out.append((first, child.end_lineno or child.lineno, name))
                if isinstance(child, ast.ClassDef):
                    walk(child, name + ".")
            else:
                walk(child, prefix)

    walk(tree, "")
    return out


def _docstrings(tree: ast.Module) -> list[tuple[int, str]]:
    """(first line, text) of the module's, every class's and every function's docstring."""
    out = []
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef)
            and node.body
        ):
            first = node.body[0]
            if (
                isinstance(first, ast.Expr)
                and isinstance(first.value, ast.Constant)
                and isinstance(first.value.value, str)
            ):
                out.append((first.lineno, first.value.value))
    return out


# A test's name that cites an equation: test_law_17_..., test_error_dynamics_10_...
TEST_NAME = re.compile(r"(?:law|eq|equation|dynamics|problem)_(\d{1,2})(?=_|$)")


def scan_file(path: Path, module: str, is_test: bool) -> list[Citation]:
    """Every citation in the comments and docstrings of one Python file.

    A package's own docstring (``__init__.py``) is an overview, not an implementation: its
    citations are left out. In a test file, a test's name that says ``law_17`` or
    ``dynamics_10`` cites that equation too.
    """
    source = path.read_text(encoding="utf-8")
    tree = ast.parse(source, str(path))
    scopes = _scopes(tree)
    texts: list[tuple[int, str]] = _docstrings(tree)
    if path.name == "__init__.py":
        texts = [(line, text) for line, text in texts if any(s[0] <= line <= s[1] for s in scopes)]
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            texts.append((tok.start[0], tok.string))
    if is_test:
        texts += [
            (first, " ".join(f"({n})" for n in TEST_NAME.findall(name)))
            for first, _, name in scopes
            if name.startswith("test") and TEST_NAME.search(name)
        ]
    found = []
    for line, text in texts:
        eqs = equations_in(text)
        if not eqs:
            continue
        inner = [s for s in scopes if s[0] <= line <= s[1]]
        name = inner[-1][2] if inner else ""  # outer first: the last is the innermost
        if is_test and name and not name.split(".")[0].startswith(("test", "Test")):
            name = ""  # a helper of a test file: the file cites it
        found += [Citation(n, module, name, line, is_test) for n in eqs]
    return found


def scan(root: Path) -> list[Citation]:
    """Every citation under ``root``'s ``study/``, ``solvers/`` and ``tests/``."""
    out = []
    for pkg in ("study", "solvers"):
        for path in sorted((root / pkg).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            module = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out += scan_file(path, module, is_test=False)
    for path in sorted((root / "tests").rglob("*.py")):
        out += scan_file(path, path.relative_to(root).as_posix(), is_test=True)
    return out


def _cell(citations: list[Citation]) -> list[str]:
    """One cell: a bullet per module (or test file), its citing names after it."""
    by_module: dict[str, dict[str, None]] = defaultdict(dict)
    for c in sorted(citations, key=lambda c: (c.module, c.line)):
        by_module[c.module].setdefault(c.qualname, None)
    if not by_module:
        return ["none"]
    items = []
    for module, names in by_module.items():
        if citations[0].is_test:
            head = f"``{module}``"
            named = [f"``{n}``" for n in names if n]
        else:
            head = f":py:mod:`{module}`"
            named = [f":py:obj:`{n} <{module}.{n}>`" for n in names if n]
        items.append(head + (": " + ", ".join(named) if named else ""))
    return [f"* {item}" for item in items]


def index_rst(citations: list[Citation]) -> str:
    """The index as a reStructuredText list-table: equation, what it is, code, tests."""
    code: dict[int, list[Citation]] = defaultdict(list)
    tests: dict[int, list[Citation]] = defaultdict(list)
    for c in citations:
        (tests if c.is_test else code)[c.equation].append(c)
    lines = [
        ".. list-table::",
        "   :header-rows: 1",
        "   :widths: 6 20 40 34",
        "   :class: equation-index",
        "",
        "   * - Eq.",
        "     - What it is",
        "     - Where the code cites it",
        "     - Tests that cite it",
    ]
    for n in sorted(set(code) | set(tests)):
        # a backslash: a cell that starts "(1)" would otherwise be an enumerated list
        lines += [f"   * - \\({n})", f"     - {TITLES.get(n, '')}"]
        for cell in (_cell(code[n]), _cell(tests[n])):
            lines += ["     - " + cell[0]] + ["       " + line for line in cell[1:]]
    return "\n".join(lines) + "\n"
