"""The built-in solvers' registry names, and the message for an unknown one.

Importing this costs nothing (no numpy, no back-end), so a command line can refuse a misspelt
solver name at once; :mod:`solvers.registry` holds the factories and checks that its built-ins
are exactly these.
"""

from __future__ import annotations

import difflib

__all__ = ["BUILTIN_SOLVER_NAMES", "BUILTIN_SOLVER_NAMES_N", "unknown_solver_message"]

BUILTIN_SOLVER_NAMES: tuple[str, ...] = (
    "exact",
    "explicit",
    "pnn",
    "pnn-paper",
    "pnn-reference",
    "clarabel",
    "qoco",
    "clarabel-reuse",
    "qoco-reuse",
    "ecosgen",
    "cvxpy-clarabel",
    "cvxpy-ecos",
    "cvxpy-scs",
)

# The n-channel registry's built-ins (solvers.registry_n), in its order.
BUILTIN_SOLVER_NAMES_N: tuple[str, ...] = (
    "exact",
    "pnn",
    "pnn-paper",
    "clarabel",
    "qoco",
    "cvxpy-clarabel",
    "cvxpy-ecos",
    "cvxpy-scs",
)


def unknown_solver_message(name: str, known: list[str]) -> str:
    """``unknown solver 'pnm' (did you mean 'pnn'?); available: ...``."""
    close = difflib.get_close_matches(str(name), known, n=1, cutoff=0.6)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"unknown solver {name!r}{hint}; available: {', '.join(known)}"
