"""The code version (a hash of the distribution's sources) and a numba cache keyed by it.

numba's on-disk cache checks only the source file of the function it caches: a kernel that
calls a changed kernel in another file is loaded stale. Keying the cache folder by the hash of
every source file of the distribution makes a changed kernel anywhere start a fresh cache, and
the same hash identifies the code in the keys of resumable runs (``compare``, ``campaign``).
Where no cache folder can be written (a read-only HOME), caching goes to a temporary folder.

This module must run before any numba kernel is defined: ``solvers/__init__`` imports it first.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from functools import cache
from pathlib import Path

__all__ = ["cache_folder", "code_version", "configure_numba_cache"]

# The distribution's packages, siblings in one source tree (see pyproject.toml).
_PACKAGES = ("solvers", "study")


@cache
def code_version() -> str:
    """The first 16 hex digits of the SHA-256 of every source and scenario file shipped."""
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for pkg in _PACKAGES:
        base = root / pkg
        if not base.is_dir():
            continue
        for f in sorted(base.rglob("*")):
            if f.suffix in (".py", ".toml") and "__pycache__" not in f.parts:
                h.update(str(f.relative_to(root)).encode())
                h.update(f.read_bytes())
    return h.hexdigest()[:16]


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder):
            pass
        return True
    except OSError:
        return False


def cache_folder(*parts: str) -> Path:
    """A writable folder of the project's cache (``$XDG_CACHE_HOME`` or ``~/.cache``, else the
    temporary folder), for generated code that must never land in the working directory."""
    home = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    candidates = [
        Path(home).joinpath("auv-governor-study", *parts),
        Path(tempfile.gettempdir()).joinpath(f"auv-governor-study-{os.getuid()}", *parts),
    ]
    for folder in candidates:
        if _writable(folder):
            return folder
    raise OSError(f"no writable cache folder among {', '.join(map(str, candidates))}")


def configure_numba_cache() -> None:
    """Point numba's cache at a folder keyed by :func:`code_version` (unless the user set one)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    home = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    candidates = [
        Path(home) / "auv-governor-study" / "numba" / code_version(),
        Path(tempfile.gettempdir())
        / f"auv-governor-study-{os.getuid()}"
        / "numba"
        / code_version(),
    ]
    for folder in candidates:
        if _writable(folder):
            os.environ["NUMBA_CACHE_DIR"] = str(folder)
            break
    try:  # numba already imported by the caller: make it re-read the variable
        import sys

        if "numba" in sys.modules:
            sys.modules["numba"].config.reload_config()
    except Exception:  # noqa: BLE001 - caching is an optimisation, never a failure
        pass
