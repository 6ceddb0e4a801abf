"""The machine a timing ran on: CPU model, cores, load, and whether the timing can be trusted.

A timing verdict ("fits a 1 kHz loop") is only as good as the machine was quiet: when the load
average during a measurement exceeds the number of cores, other processes took turns on the
CPU and the tail of the timing distribution is theirs. :func:`timing_window` records the load
before and after and says so; reports print such verdicts as unreliable rather than as facts.
"""

from __future__ import annotations

import contextlib
import os
import platform
import time
from collections.abc import Iterator

__all__ = ["cpu_model", "machine", "timing_window"]


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux), else what platform knows."""
    with contextlib.suppress(OSError):
        for line in open("/proc/cpuinfo", encoding="utf-8", errors="replace"):
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def _load() -> float | None:
    try:
        return os.getloadavg()[0]
    except OSError:
        return None


def machine() -> dict:
    """CPU model, logical cores and the 1-minute load average now."""
    return {"cpu": cpu_model(), "cores": os.cpu_count() or 1, "load_1min": _load()}


@contextlib.contextmanager
def timing_window() -> Iterator[dict]:
    """Wrap a measurement; the yielded dict is filled in on exit.

    Keys: ``cpu``, ``cores``, ``load_before``, ``load_after``, ``seconds`` and ``reliable``
    (both loads at most the core count).
    """
    info = {"cpu": cpu_model(), "cores": os.cpu_count() or 1, "load_before": _load()}
    t0 = time.perf_counter()
    try:
        yield info
    finally:
        info["load_after"] = _load()
        info["seconds"] = time.perf_counter() - t0
        loads = [v for v in (info["load_before"], info["load_after"]) if v is not None]
        info["reliable"] = bool(loads) and max(loads) <= info["cores"]
