"""The project's verdict on an n-channel answer: :mod:`solvers.check` for problem (22n).

The same rules and the same measures as :mod:`solvers.check` (its module docstring states
them; the tolerances :data:`~solvers.check.FEAS_RTOL`, :data:`~solvers.check.GAP_RTOL` and
:data:`~solvers.check.ROUNDOFF` are imported from it): ``infeasible`` stands only with the exact
certificate (:meth:`ProblemN.infeasibility <solvers.nchannel.ProblemN.infeasibility>`), a
feasible problem called infeasible becomes ``error``, and ``optimal`` stands only for a finite
point whose scale-relative violation is at most ``FEAS_RTOL`` and whose relative gap against
the certified Lagrangian-dual bound is at most ``GAP_RTOL``; otherwise ``inaccurate``.

:mod:`solvers.check`'s kernels take the two channels as scalars, so the arithmetic is written
here once more over the channel loop of :mod:`solvers.packed_n`, in the same order: at n = 2
:func:`check_kernel_n` returns :func:`solvers.check.check_kernel`'s figures bit for bit
(tests/test_nchannel_solvers.py).
"""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np

from solvers.check import FEAS_RTOL, GAP_RTOL, ROUNDOFF, _join
from solvers.nchannel import (
    NO_SLATER,
    ProblemN,
    SolutionN,
    _energy_sign,
    exact_packed_n,
    exact_work_size,
)
from solvers.packed import TINY, clip
from solvers.packed_n import energy_n, energy_scale_n, rho_scales_n
from solvers.problem import Status

__all__ = ["check_kernel_n", "verdict_n"]


@numba.njit(cache=True, error_model="numpy")
def _rel_gap_at_n(
    d: np.ndarray, r: np.ndarray, y: float, no_slater: bool, c: np.ndarray, floor: float
) -> tuple[float, float]:
    """:func:`solvers.check._rel_gap_at` for n channels: ``(rel_gap, D)`` at multiplier y."""
    n = r.size
    if no_slater:
        y = 0.0
    jt = 0.0
    jc = 0.0
    dt = -y * d[5 * n]
    parts = 0.0
    for i in range(n):
        L, a, m = d[i], d[n + i], d[4 * n + i]
        f0 = a / L
        jt += 0.5 * L * (r[i] - f0) * (r[i] - f0)
        jc += 0.5 * L * (c[i] - f0) * (c[i] - f0)
        k = L + y * m
        f = a / k
        b = c[i] if no_slater else clip(f, d[2 * n + i], d[3 * n + i])
        dt += 0.5 * k * (b - f) * (b - f) + 0.5 * y * m * f0 * f
        parts += 0.5 * k * (r[i] - b) * (r[i] + b - 2.0 * f)
    g = energy_n(d, r)
    lower = max(dt, 0.0)
    gap = parts - y * g if dt > 0.0 else jt
    scale = max(lower, jc - lower, floor / GAP_RTOL, TINY)
    rel = gap / scale
    if not math.isfinite(rel):
        return math.inf, lower
    return rel, lower


@numba.njit(cache=True, error_model="numpy")
def _roundoff_n(d: np.ndarray, r: np.ndarray, y: float) -> float:
    """:func:`solvers.check._roundoff` for n channels (y the oracle's multiplier)."""
    n = r.size
    terms = y * d[5 * n]
    for i in range(n):
        terms += (d[i] + y * d[4 * n + i]) * r[i] * r[i] + abs(d[n + i] * r[i])
    return ROUNDOFF * terms


@numba.njit(cache=True, error_model="numpy")
def check_kernel_n(
    d: np.ndarray, r: np.ndarray, y_claim: float, y_ref: float
) -> tuple[float, float, float]:
    """``(rel_violation, rel_gap, lower_bound)`` of r, as :func:`solvers.check.check_kernel`.

    ``d`` is packed (:mod:`solvers.packed_n`); ``y_ref`` the oracle's multiplier (``inf``
    without a Slater point). A non-finite point gives ``(inf, inf, -inf)``.
    """
    n = r.size
    for i in range(n):
        if not math.isfinite(r[i]):
            return math.inf, math.inf, -math.inf
    s = np.empty(n)
    rho_scales_n(d, s)
    viol = 0.0
    for i in range(n):
        v = max(d[2 * n + i] - r[i], r[i] - d[3 * n + i], 0.0)
        viol = max(viol, v / max(s[i], TINY))
    g = energy_n(d, r)
    viol = max(viol, max(g, 0.0) / max(energy_scale_n(d, r), TINY))
    c = np.empty(n)
    for i in range(n):
        c[i] = clip(0.0, d[2 * n + i], d[3 * n + i])
    if _energy_sign(d[4 * n : 5 * n], d[5 * n], c) >= 0:
        gap, lb = _rel_gap_at_n(d, r, 0.0, True, c, _roundoff_n(d, r, 0.0))
        return viol, max(gap, 0.0), lb
    floor = _roundoff_n(d, r, y_ref if (y_ref >= 0.0 and math.isfinite(y_ref)) else 0.0)
    gap, lb = _rel_gap_at_n(d, r, 0.0, False, c, floor)
    for y in (y_claim, y_ref):
        if y >= 0.0 and math.isfinite(y):
            gy, ly = _rel_gap_at_n(d, r, y, False, c, floor)
            if gy < gap:
                gap, lb = gy, ly
    return viol, max(gap, 0.0), lb


def _record(n: int) -> str:
    return f"SolutionN(status, rho of {n} real numbers, multiplier a real number, iterations)"


def _malformed(problem: ProblemN, sol, name: str) -> str | None:
    """Why ``sol`` is not a well-formed n-channel answer, or ``None`` (:mod:`solvers.check`)."""
    n = problem.n
    if not isinstance(sol, SolutionN):
        return f"{name} returned {type(sol).__name__}, not a SolutionN; expected {_record(n)}"
    if not isinstance(sol.status, Status):
        try:
            Status(sol.status)
        except (ValueError, TypeError):
            known = ", ".join(s.value for s in Status)
            return f"{name}: unknown status {sol.status!r}; expected one of {known}"
    try:
        rho = np.asarray(sol.rho)
        bad = rho.size != n or rho.ndim > 2 or rho.dtype.kind not in "biuf"
    except Exception:  # noqa: BLE001 - any object that is not an array of numbers
        bad = True
    if bad:
        return f"{name} returned a SolutionN whose rho is {sol.rho!r}; expected {_record(n)}"
    y = sol.multiplier
    if y is not None and (
        isinstance(y, bool | complex | np.complexfloating)
        or not isinstance(y, int | float | np.number)
    ):
        return f"{name} returned a SolutionN whose multiplier is {y!r}; expected {_record(n)}"
    return None


def verdict_n(problem: ProblemN, sol: SolutionN, name: str | None = None) -> SolutionN:
    """The project's status for ``sol`` (:func:`solvers.check.verdict` for n channels).

    ``sol.status`` is the back-end's claim, kept in ``raw_status`` (and in ``claimed_status``
    where the check changes it); ``objective``, ``rel_violation`` and ``rel_gap`` are computed
    here. A malformed record becomes an ``error`` naming the solver and the record expected.
    """
    label = name or str(getattr(sol, "solver", "") or "solver")
    n = problem.n
    nan_n = np.full(n, math.nan)
    why = _malformed(problem, sol, label)
    if why is not None:
        return SolutionN(
            Status.ERROR, nan_n, math.nan, 0, solver=label, message=why, raw_status="malformed"
        )
    status_in = sol.status if isinstance(sol.status, Status) else Status(sol.status)
    claim = sol.raw_status or status_in.value
    keep = dict(solver=label, raw_status=claim)
    changed = dict(keep, claimed_status=status_in.value)
    reason = problem.infeasibility()
    rho = np.asarray(sol.rho, dtype=float).reshape(n)
    y_claim = float(sol.multiplier) if sol.multiplier is not None else math.nan
    if reason is not None:  # only "infeasible" is right
        if status_in in (Status.INFEASIBLE, Status.OPTIMAL):
            msg = reason if status_in is Status.INFEASIBLE else f"solver said optimal; {reason}"
            fields = keep if status_in is Status.INFEASIBLE else changed
            return dataclasses.replace(
                sol, status=Status.INFEASIBLE, rho=nan_n, multiplier=math.nan, message=msg,
                objective=math.nan, **fields,
            )  # fmt: skip
        return dataclasses.replace(sol, status=status_in, rho=rho, multiplier=y_claim, **keep)
    if status_in is Status.INFEASIBLE:
        msg = "solver said infeasible, but the problem is feasible"
        return dataclasses.replace(
            sol,
            status=Status.ERROR,
            rho=nan_n,
            multiplier=math.nan,
            message=f"{msg} ({sol.message})" if sol.message else msg,
            **changed,
        )
    if not np.all(np.isfinite(rho)):
        status = Status.INACCURATE if status_in is Status.OPTIMAL else status_in
        return dataclasses.replace(
            sol,
            status=status,
            rho=rho,
            multiplier=y_claim,
            objective=math.nan,
            rel_violation=math.inf,
            rel_gap=math.inf,
            message=_join(sol.message, "no finite point"),
            **(changed if status is not status_in else keep),
        )
    ref = np.empty(n)
    y_ref, code, _ = exact_packed_n(problem.packed, ref, np.empty(exact_work_size(n)))
    y_ref = math.inf if code == NO_SLATER else y_ref
    viol, gap, _ = check_kernel_n(problem.packed, rho, y_claim, y_ref)
    status, message = status_in, sol.message
    if status_in is Status.OPTIMAL and not (viol <= FEAS_RTOL and gap <= GAP_RTOL):
        status = Status.INACCURATE
        message = _join(
            message,
            f"check: relative violation {viol:.3g} (tol {FEAS_RTOL:g}), "
            f"relative gap {gap:.3g} (tol {GAP_RTOL:g})",
        )
    return dataclasses.replace(
        sol,
        status=status,
        rho=rho,
        multiplier=y_claim,
        objective=problem.objective(rho),
        rel_violation=viol,
        rel_gap=gap,
        message=message,
        **(changed if status is not status_in else keep),
    )
