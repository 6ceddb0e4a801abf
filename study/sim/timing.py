"""Per-period control-time statistics: one definition for every table that shows them.

A run's log has the controller's computation time of every control period
(``control_time_s``). The first period is left out (it loads compiled kernels), and so is any
period without a time (NaN); of the rest :func:`control_time_stats` gives the p50, the p99, the
largest, and the share of periods whose computation took longer than the period ``dt``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = ["ControlTimeStats", "control_time_stats", "periods_timed"]


@dataclass(frozen=True)
class ControlTimeStats:
    """Statistics of a run's per-period control times (all in seconds).

    Attributes
    ----------
    p50_s, p99_s, max_s : float
        Median, 99th percentile (``numpy.percentile``, linear interpolation) and largest
        per-period time; NaN when no period was timed.
    overrun_share : float
        Share of the timed periods longer than the control period (NaN without ``dt`` or
        without timed periods).
    periods : int
        How many periods were timed (the first, and any without a time, left out).
    """

    p50_s: float
    p99_s: float
    max_s: float
    overrun_share: float
    periods: int

    @property
    def p50_us(self) -> float:
        """The p50 in microseconds."""
        return self.p50_s * 1e6

    @property
    def p99_us(self) -> float:
        """The p99 in microseconds."""
        return self.p99_s * 1e6

    @property
    def max_us(self) -> float:
        """The largest time in microseconds."""
        return self.max_s * 1e6


def periods_timed(control_time_s: np.ndarray | pd.Series) -> np.ndarray:
    """The per-period times that count: the first left out (kernel loading), NaN dropped."""
    t = np.asarray(control_time_s, dtype=float)[1:]
    return t[np.isfinite(t)]


def control_time_stats(
    control_time_s: np.ndarray | pd.Series | pd.DataFrame, dt: float | None = None
) -> ControlTimeStats:
    """p50, p99, max and overrun share of a run's per-period control times.

    Parameters
    ----------
    control_time_s : array, Series or DataFrame
        Every period's time in seconds, in order (a run's log: its ``control_time_s`` column).
    dt : float, optional
        The control period (s), for the overrun share.
    """
    if isinstance(control_time_s, pd.DataFrame):
        control_time_s = control_time_s["control_time_s"]
    t = periods_timed(control_time_s)
    if not t.size:
        nan = float("nan")
        return ControlTimeStats(nan, nan, nan, nan, 0)
    return ControlTimeStats(
        p50_s=float(np.percentile(t, 50)),
        p99_s=float(np.percentile(t, 99)),
        max_s=float(t.max()),
        overrun_share=float((t > dt).mean()) if dt is not None else float("nan"),
        periods=int(t.size),
    )
