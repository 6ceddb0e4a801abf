"""The compiled loop's first use: is it in numba's cache, and compiling it ahead.

numba compiles the loop's kernels (:mod:`study.sim.loop`) on their first call and keeps them in
its on-disk cache (``cache=True``; the folder is keyed by the kernels' own files,
:func:`solvers._version.kernel_version`), so every later process loads them in about a
second. The first call costs about a minute on two cores. :func:`compile_loop` pays it up
front, so that a command can say so before its progress bar starts, and so that a Dask
cluster's workers load the cache instead of each compiling the same kernels at the same time.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

__all__ = ["COMPILE_ESTIMATE_S", "compile_loop", "expected_compile_s", "loop_cached"]

# s: the first compilation of the closed loop measured on this project's 2-core machine (39 s
# quiet, 66 to 96 s with other work beside it); used until this machine has measured its own
COMPILE_ESTIMATE_S = 60.0
_TIMES = "compile_time.json"


def loop_cached() -> bool:
    """Whether numba's cache holds the compiled loop (:func:`study.sim.loop.run_compiled`).

    Compiled in this process already, or numba's index file holds fresh entries for it (its
    numba version and the source file's stamp match: numba's own test, ``_load_index``);
    False where that cannot be told (another numba's internals).
    """
    from study.sim import loop as lp

    if lp.run_compiled.signatures:
        return True
    try:
        return bool(lp.run_compiled._cache._cache_file._load_index())
    except Exception:  # noqa: BLE001 - a private API: unknown means "say we compile"
        return False


def _times_file() -> Path | None:
    from solvers._version import cache_folder

    try:
        return cache_folder() / _TIMES
    except OSError:
        return None


def expected_compile_s() -> float:
    """The last compilation's time measured here, else :data:`COMPILE_ESTIMATE_S`."""
    f = _times_file()
    if f is None:
        return COMPILE_ESTIMATE_S
    try:
        v = float(json.loads(f.read_text())["seconds"])
    except (OSError, ValueError, KeyError, TypeError):
        return COMPILE_ESTIMATE_S
    return v if math.isfinite(v) and v > 0 else COMPILE_ESTIMATE_S


def compile_loop() -> float:
    """Compile (or load) every kernel of the compiled loop; returns the wall seconds it took.

    Runs two control periods of the paper's scenario with the proposed controller: the
    compiled loop's one function holds the three built-in controllers and the three compiled
    governor solvers, so this compiles every kernel a built-in run calls, and numba caches each.
    The time of a real compilation (not a load from the cache) is remembered for
    :func:`expected_compile_s`.
    """
    from study.model.scenario import load_scenario
    from study.sim.simulate import simulate

    sc = load_scenario("paper")
    dt = sc.simulation.dt
    short = sc.replace("simulation", duration=2 * dt)
    cached = loop_cached()
    t = time.perf_counter()
    simulate(short, "proposed", loop="compiled")
    took = time.perf_counter() - t
    f = _times_file()
    if f is not None and not cached:
        from study.files import write_text

        try:
            write_text(f, json.dumps({"seconds": round(took, 1)}) + "\n")
        except OSError:  # a cache is an optimisation, never a failure
            pass
    return took
