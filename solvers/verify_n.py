"""``auv-study verify --channels N``: :mod:`solvers.verify`'s categories and judge for (22n).

At n = 2 the problems are exactly :func:`solvers.verify.generate`'s (as
:meth:`ProblemN.from_problem <solvers.nchannel.ProblemN.from_problem>`); for n >= 3 each
category is drawn the same way with n channels:

* ``random``: every channel as a governor-like channel of :mod:`solvers.verify`;
* ``badly_scaled``: weights, masses and energy spread over six decades;
* ``wide``: every field scaled independently by ``10^U(-12, 12)``, signs and infinite bounds at
  random;
* ``degenerate``: ``e_max = 0``; ``lo_0 == hi_0``; the unconstrained minimiser exactly on the
  ellipse; a box corner exactly on the ellipse, powers of two in every channel (no Slater
  point); the box's nearest point inside or outside the ellipse by 1e-15 relative;
* ``infeasible``: an empty box in channel 0, a negative energy bound, channel 1's box beyond
  the ellipse.

The judge is :mod:`solvers.verify`'s with the channel pair replaced by a sum over n channels,
and shares no code with the solvers or with :mod:`solvers.check_n`: feasibility in rational
arithmetic, the multiplier by its own long-double bisection on ``phi(y) = g(r(y))``, the loss
in long double against the optimum at that multiplier; the verdicts, targets and tables are
:mod:`solvers.verify`'s (:class:`~solvers.verify.Judged`, :func:`~solvers.verify.summary_table`,
:class:`~solvers.verify.VerifyResult`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from fractions import Fraction

import numpy as np

from solvers.check import FEAS_RTOL, GAP_RTOL, ROUNDOFF
from solvers.errors import InvalidProblem
from solvers.nchannel import ProblemN
from solvers.verify import (
    _DEGENERATE,
    BORDERLINE_RTOL,
    CATEGORIES,
    SLOW_FRACTION,
    Judged,
    Reference,
    VerifyResult,
    by_category,
    generate,
    summary_table,
)

__all__ = ["FAST_SOLVERS_N", "generate_n", "judge_n", "reference_n", "run_verify_n"]

# Solvers run on every instance; the others on the first count / SLOW_FRACTION.
FAST_SOLVERS_N = ("exact", "pnn", "pnn-paper")
_LD = np.longdouble


def _problem(lam: np.ndarray, cv: np.ndarray, lo, hi, m, e) -> ProblemN:
    return ProblemN(lam[0], lam[1], cv[0], cv[1], lo, hi, m, float(e))


def _random(rng: np.random.Generator, n: int, spread: float) -> tuple:
    def scale(k):
        return 10.0 ** rng.uniform(-spread / 2, spread / 2, k) if spread > 0 else np.ones(k)

    lam = (rng.uniform(0.0, 2.0, 2 * n) * scale(2 * n)).reshape(n, 2).T.copy()
    lam[rng.random((2, n)) < 0.15] = 0.0
    lam[0, lam.sum(axis=0) == 0.0] = 1.0
    cv = rng.normal(0.0, 1.0, (n, 2)).T.copy()
    lo = rng.uniform(-1.5, 0.5, n)
    hi = lo + rng.uniform(0.0, 2.0, n)
    lo[rng.random(n) < 0.12] = -np.inf
    hi[rng.random(n) < 0.12] = np.inf
    m = rng.uniform(1.0, 40.0, n) * scale(n)
    e = rng.uniform(0.0, 3.0) * scale(1)[0]
    return lam, cv, lo, hi, m, e


def _wide(rng: np.random.Generator, n: int) -> tuple:
    def mag():
        return 10.0 ** rng.uniform(-12.0, 12.0)

    lam = np.array([[float(rng.integers(0, 2)) * mag() for _ in range(n)] for _ in range(2)])
    for i in range(n):
        if lam[0, i] + lam[1, i] == 0.0:
            lam[0, i] = mag()
    cv = np.array([[float(rng.integers(-1, 2)) * mag() for _ in range(n)] for _ in range(2)])
    lo, hi = np.empty(n), np.empty(n)
    for i in range(n):
        kind = int(rng.integers(0, 4))
        a = (1.0 if rng.random() < 0.5 else -1.0) * mag()
        lo[i] = (a, a, a, -math.inf)[kind]
        hi[i] = (a + mag(), a, math.inf, a)[kind]
    m = np.array([mag() for _ in range(n)])
    e = (0.0 if rng.random() < 0.2 else 1.0) * mag()
    return lam, cv, lo, hi, m, e


def _degenerate(rng: np.random.Generator, n: int, kind: str) -> tuple:
    lam, cv, lo, hi, m, e = _random(rng, n, 1.0)
    if kind == "e_max_zero":
        e = 0.0
    elif kind == "point_box":
        lo[0] = hi[0] = float(rng.uniform(-0.5, 0.5))
    elif kind == "on_ellipse":
        cv[1] = cv[0]  # the unconstrained minimiser is c; e_max puts it on the ellipse
        lo[:], hi[:] = -math.inf, math.inf
        e = 0.5 * float(np.sum(m * cv[0] ** 2))
    elif kind == "corner_no_slater":
        # powers of two make the corner's energy exact in binary: g(corner) = 0 exactly
        k = rng.integers(-3, 3, n)
        lo[:] = 2.0**k
        hi[:] = lo + 1.0
        m[:] = 2.0 ** rng.integers(-2, 6, n)
        e = 0.5 * float(np.sum(m * lo**2))
    else:  # 1e-15 inside or outside: the box's nearest point almost on the ellipse
        lo[0], hi[0] = abs(lo[0]) + 0.1, abs(lo[0]) + 1.1
        corner = 0.5 * m[0] * lo[0] ** 2 + 0.5 * float(
            np.sum(m[1:] * np.clip(0.0, lo, hi)[1:] ** 2)
        )
        e = corner * (1.0 + (1e-15 if kind == "inside_1e-15" else -1e-15))
    return lam, cv, lo, hi, m, e


def _infeasible(rng: np.random.Generator, n: int) -> tuple:
    lam, cv, lo, hi, m, e = _random(rng, n, 2.0)
    kind = int(rng.integers(0, 3))
    if kind == 0:
        if math.isfinite(lo[0]):
            hi[0] = lo[0] - float(rng.uniform(1e-9, 1.0))
        else:
            lo[0], hi[0] = 0.0, -1.0
    elif kind == 1:
        e = -float(rng.uniform(1e-12, 1.0))
    else:
        lo[1], hi[1] = 1.0, 2.0
        e = 0.5 * m[1] * float(rng.uniform(0.0, 0.99))
    return lam, cv, lo, hi, m, e


def generate_n(count: int, n: int, seed: int = 0) -> list[tuple[str, ProblemN]]:
    """``count`` n-channel problems, categories interleaved, deterministic for a seed.

    At n = 2 these are :func:`solvers.verify.generate`'s problems.

    Raises
    ------
    InvalidProblem
        If ``n < 2``.
    """
    if n < 2:
        raise InvalidProblem(f"verify needs at least 2 channels, got {n}")
    if n == 2:
        return [(cat, ProblemN.from_problem(p)) for cat, p in generate(count, seed)]
    rng = np.random.default_rng(seed)
    out: list[tuple[str, ProblemN]] = []
    k = 0
    while len(out) < count:
        cat = CATEGORIES[k % len(CATEGORIES)]
        if cat == "random":
            v = _random(rng, n, 0.0)
        elif cat == "badly_scaled":
            v = _random(rng, n, 6.0)
        elif cat == "wide":
            v = _wide(rng, n)
        elif cat == "degenerate":
            v = _degenerate(rng, n, _DEGENERATE[(k // len(CATEGORIES)) % len(_DEGENERATE)])
        else:
            v = _infeasible(rng, n)
        k += 1
        try:
            out.append((cat, _problem(*v)))
        except InvalidProblem:  # a draw outside the supported range: draw again ("wide")
            continue
    return out


# -- the independent reference ------------------------------------------------------------
def _feasibility(p: ProblemN) -> tuple[bool, bool]:
    """(feasible, borderline) in rational arithmetic."""
    if bool((p.lo > p.hi).any()) or p.e_max < 0:
        return False, False
    c = [min(max(0.0, float(lo)), float(hi)) for lo, hi in zip(p.lo, p.hi, strict=True)]
    quad = sum(
        (Fraction(float(m)) * Fraction(ci) ** 2 for m, ci in zip(p.m, c, strict=True)), Fraction(0)
    )
    g = quad / 2 - Fraction(p.e_max)
    terms = quad / 2 + Fraction(p.e_max)
    border = terms > 0 and abs(g) <= BORDERLINE_RTOL * terms and g != 0
    return g <= 0, bool(border)


def _arrays(problems: list[ProblemN]) -> dict[str, np.ndarray]:
    """The data in long double, shape (count, n), ``e`` shape (count, 1)."""
    A = {k: np.array([getattr(p, k) for p in problems], dtype=_LD) for k in
         ("lam1", "lam2", "c", "v", "lo", "hi", "m")}  # fmt: skip
    A["e"] = np.array([[p.e_max] for p in problems], dtype=_LD)
    A["L"] = A["lam1"] + A["lam2"]
    A["a"] = A["lam1"] * A["c"] + A["lam2"] * A["v"]
    return A


def _multipliers(A: dict[str, np.ndarray], feasible: np.ndarray) -> np.ndarray:
    """The energy multiplier by bisection on phi(y) = g(r(y)) in long double, in log space."""
    L, a, m, lo, hi, e = A["L"], A["a"], A["m"], A["lo"], A["hi"], A["e"][:, 0]

    def phi(y):
        r = np.clip(a / (L + y[:, None] * m), lo, hi)
        return np.sum(m * r * r, axis=1) / 2 - e

    count = L.shape[0]
    y = np.full(count, np.nan, dtype=_LD)
    with np.errstate(all="ignore"):
        zero = phi(np.zeros(count, dtype=_LD))
        c = np.clip(np.zeros_like(L), lo, hi)
        g_min = np.sum(m * c * c, axis=1) / 2 - e
        y[feasible & (zero <= 0)] = 0
        y[feasible & (zero > 0) & (g_min >= 0)] = np.inf
        todo = feasible & (zero > 0) & (g_min < 0)
        left = np.full(count, -700.0, dtype=_LD)
        right = np.full(count, 700.0, dtype=_LD)
        for _ in range(160):  # width 1400 / 2^160: far below long double resolution
            mid = (left + right) / 2
            pos = phi(np.exp(mid)) > 0
            left = np.where(pos, mid, left)
            right = np.where(pos, right, mid)
        y[todo] = np.exp((left + right) / 2)[todo]
    return y


def _measures(A: dict[str, np.ndarray], y: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, ...]:
    """Relative violation and loss (:mod:`solvers.verify`) of the points r, shape (count, n)."""
    L, a, m, lo, hi, e = A["L"], A["a"], A["m"], A["lo"], A["hi"], A["e"]
    with np.errstate(all="ignore"):
        reach = np.sqrt(2 * np.maximum(e, 0) / m)
        s = np.maximum(np.abs(np.clip(-reach, lo, hi)), np.abs(np.clip(reach, lo, hi)))
        bound = np.maximum(
            np.where(np.isfinite(lo), np.abs(lo), 0), np.where(np.isfinite(hi), np.abs(hi), 0)
        )
        s = np.where((reach > 0) & (s > 0) & np.isfinite(s), s, bound)
        tiny = _LD(1e-300)
        vbox = np.max(np.maximum(np.maximum(lo - r, r - hi), 0) / np.maximum(s, tiny), axis=1)
        energy = np.sum(m * r * r, axis=1) / 2
        ee = e[:, 0]
        ve = np.maximum(energy - ee, 0) / np.maximum(np.maximum(ee, energy), tiny)
        viol = np.maximum(vbox, ve)
        c = np.clip(np.zeros_like(r), lo, hi)
        no_slater = np.isinf(y)
        yy = np.where(no_slater | ~np.isfinite(y), 0, y)[:, None]
        best = np.where(no_slater[:, None], c, np.clip(a / (L + yy * m), lo, hi))
        jt = np.sum(L * (r - a / L) ** 2 / 2, axis=1)
        jt_star = np.sum(L * (best - a / L) ** 2 / 2, axis=1)
        jt_c0 = np.sum(L * (c - a / L) ** 2 / 2, axis=1)
        terms = yy[:, 0] * ee + np.sum(
            (L + yy * m) * (r * r + best * best) + np.abs(a) * (np.abs(r) + np.abs(best)), axis=1
        )
        floor = _LD(ROUNDOFF) * terms / _LD(GAP_RTOL)
        scale = np.maximum(np.maximum(jt_star, jt_c0 - jt_star), np.maximum(floor, tiny))
        gap = np.maximum((jt - jt_star) / scale, 0)
        finite = np.all(np.isfinite(r), axis=1)
        viol = np.where(finite, viol, np.inf)
        gap = np.where(finite, gap, np.inf)
    return viol.astype(float), gap.astype(float)


def reference_n(problems: list[ProblemN]) -> tuple[Reference, dict[str, np.ndarray]]:
    """The judge's own view of every problem (feasibility exact, multiplier by bisection)."""
    fb = [_feasibility(p) for p in problems]
    feasible = np.array([f for f, _ in fb], dtype=bool)
    border = np.array([b for _, b in fb], dtype=bool)
    A = _arrays(problems)
    return Reference(feasible, border, _multipliers(A, feasible)), A


def judge_n(
    name: str,
    problems: list[ProblemN],
    ref: Reference,
    A: dict[str, np.ndarray],
    solve: Callable,
    progress: Callable | None = None,
) -> Judged:
    """Solve every problem with ``solve`` and judge each answer (:func:`solvers.verify.judge`)."""
    count = len(problems)
    n = problems[0].n if problems else 2
    r = np.full((count, n), np.nan)
    status, raw, claimed, crashes = [], [], [], 0
    t0 = time.perf_counter()
    items = progress(range(count)) if progress is not None else range(count)
    for i in items:
        try:
            s = solve(problems[i])
        except Exception:  # noqa: BLE001 - counted, not raised
            crashes += 1
            status.append("crash")
            raw.append("crash")
            claimed.append("crash")
            continue
        if s.raw_status == "exception":
            crashes += 1
        status.append(s.status.value)
        raw.append(s.raw_status or s.status.value)
        claimed.append(s.claimed_status or s.status.value)
        r[i] = np.asarray(s.rho, dtype=float).reshape(n)
    seconds = time.perf_counter() - t0
    sub = {k: v[:count] for k, v in A.items()}
    viol, gap = _measures(sub, ref.y[:count], r.astype(_LD))
    verdicts = []
    for i, st in enumerate(status):
        feas, border = bool(ref.feasible[i]), bool(ref.borderline[i])
        if border:
            v = "borderline"
        elif raw[i] == "infeasible" or st == "infeasible":
            v = "false_infeasible" if feas else "ok"
        elif st == "optimal":
            worst = max(viol[i] / FEAS_RTOL, gap[i] / GAP_RTOL)
            if not feas or not np.isfinite(worst) or worst > 2.0:
                v = "wrong_optimal"
            else:
                v = "near_tol" if worst > 1.0 else "ok"
        elif feas:
            v = "unsolved"
        else:
            v = "other"
        verdicts.append(v)
    return Judged(name, status, verdicts, viol, gap, crashes, seconds, raw, claimed)


def run_verify_n(
    count: int,
    n: int,
    seed: int,
    solvers: list[str],
    slow_count: int | None = None,
    progress: Callable | None = None,
    say: Callable[[str], None] = lambda _s: None,
    solve_timeout: float | None | str = "default",
) -> VerifyResult:
    """Generate ``count`` n-channel problems and judge every n-channel solver named.

    Solvers of :data:`FAST_SOLVERS_N` get every problem, the others the first ``slow_count``
    (default ``count / 5``); names are those of :func:`solvers.registry_n.available_solvers_n`.
    """
    from solvers.registry_n import make_solver_n

    slow_count = max(1, count // SLOW_FRACTION) if slow_count is None else min(slow_count, count)
    t0 = time.perf_counter()
    problems = generate_n(count, n, seed)
    ref, A = reference_n([p for _, p in problems])
    say(f"{count} problems with {n} channels generated and referenced in "
        f"{time.perf_counter() - t0:.1f} s")  # fmt: skip
    results = []
    for name in solvers:
        k = count if name in FAST_SOLVERS_N else slow_count
        solver = make_solver_n(name, solve_timeout=solve_timeout)
        for _, p in problems[:10]:  # load kernels / build models outside the timing
            solver.solve(p)
        results.append(judge_n(name, [p for _, p in problems[:k]], ref, A, solver.solve, progress))
        say(f"{name}: {k} instances in {results[-1].seconds:.1f} s")
    cats = np.array([c for c, _ in problems])
    return VerifyResult(
        summary_table(results, cats), by_category(results, cats), count, seed, channels=n
    )
