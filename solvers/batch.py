"""The CSV contract of ``auv-study solve``: one problem (22) per row, answers appended.

Input columns: ``id`` and the fields of :data:`solvers.problem.FIELDS`; any extra column passes
through. Output: every input column, then :data:`OUTPUT_COLUMNS`, one row per input row in input
order. Nothing is written unless every row is valid, and the output file is replaced atomically
(written beside it, then renamed), so an existing file is never left half-written.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from solvers.base import Solver
from solvers.errors import BatchError, InvalidProblem
from solvers.problem import FIELDS, Problem

__all__ = ["INPUT_COLUMNS", "OUTPUT_COLUMNS", "read_batch", "solve_batch", "write_atomic"]

INPUT_COLUMNS: tuple[str, ...] = ("id", *FIELDS)
OUTPUT_COLUMNS: tuple[str, ...] = (
    "u_o", "q_o", "y", "status", "objective", "max_violation", "iterations", "solve_time_s",
)  # fmt: skip


def read_batch(path: str | os.PathLike) -> tuple[pd.DataFrame, list[Problem]]:
    """Read and validate a batch file.

    Returns
    -------
    (frame, problems)
        The file as read (all columns, as text where not numeric) and one Problem per row.

    Raises
    ------
    BatchError
        If the file is missing or unreadable, a required column is missing, or any row is
        invalid; ``lines`` then holds one line per offending row, naming its id and field.
    """
    path = Path(path)
    if not path.is_file():
        raise BatchError([f"{path}: no such file"])
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise BatchError([f"{path}: not a readable CSV file ({exc})".splitlines()[0]]) from None
    missing = [c for c in INPUT_COLUMNS if c not in frame.columns]
    if missing:
        raise BatchError([f"{path}: missing column(s): {', '.join(missing)}"])
    problems: list[Problem] = []
    errors: list[str] = []
    for i, row in enumerate(frame.itertuples(index=False)):
        rec = row._asdict()
        rid = rec["id"] if rec["id"] != "" else f"<row {i + 1}>"
        values, bad = {}, None
        for name in FIELDS:
            text = rec[name].strip()
            try:
                values[name] = float(text)
            except ValueError:
                bad = f"{name} is not a number ({text!r})" if text else f"{name} is empty"
                break
        if bad is None:
            try:
                problems.append(Problem(**values))
                continue
            except InvalidProblem as exc:
                bad = str(exc)
        errors.append(f"{path}: row id={rid}: {bad}")
    if errors:
        raise BatchError(errors)
    return frame, problems


def solve_batch(frame: pd.DataFrame, problems: list[Problem], solver: Solver) -> pd.DataFrame:
    """Solve every problem with ``solver`` and append :data:`OUTPUT_COLUMNS` to ``frame``.

    Rows are solved cold and independently (no warm start across rows).
    """
    n = len(problems)
    out = {
        "u_o": np.empty(n), "q_o": np.empty(n), "y": np.empty(n),
        "status": np.empty(n, dtype=object), "objective": np.empty(n),
        "max_violation": np.empty(n), "iterations": np.empty(n, dtype=np.int64),
        "solve_time_s": np.empty(n),
    }  # fmt: skip
    if problems:
        solver.solve(problems[0])  # load compiled kernels / canonicalise before timing
    for i, p in enumerate(problems):
        s = solver.solve(p)
        out["u_o"][i], out["q_o"][i], out["y"][i] = s.rho[0], s.rho[1], s.y
        out["status"][i] = s.status.value
        out["objective"][i], out["max_violation"][i] = s.objective, s.max_violation
        out["iterations"][i], out["solve_time_s"][i] = s.iterations, s.solve_time_s
    result = frame.drop(columns=[c for c in OUTPUT_COLUMNS if c in frame.columns]).copy()
    for c in OUTPUT_COLUMNS:
        result[c] = out[c]
    return result


def write_atomic(frame: pd.DataFrame, path: str | os.PathLike) -> None:
    """Write ``frame`` as CSV to ``path`` through a temporary file and an atomic rename.

    Raises
    ------
    BatchError
        If the folder does not exist or cannot be written; ``path`` is then untouched.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise BatchError([f"{path}: folder {folder} does not exist"])
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise BatchError([f"{path}: cannot write ({exc.strerror})"]) from None
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            frame.to_csv(fh, index=False, float_format="%.17g")
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
