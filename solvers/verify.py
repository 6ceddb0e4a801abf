"""``auv-study verify``: random and adversarial problems (22), every solver, an independent judge.

The generator draws problems in five categories, interleaved so that any prefix is balanced:

* ``random``: governor-like data (speeds and rates of order 1, masses of order 10);
* ``badly_scaled``: the same with weights, masses and energy spread over six decades;
* ``wide``: every field scaled independently by ``10^U(-12, 12)``, signs and infinite bounds
  at random;
* ``degenerate``: ``e_max = 0``; ``lo == hi``; the unconstrained minimiser exactly on the
  ellipse; a box corner exactly on the ellipse (no Slater point); the box nearest point inside
  or outside the ellipse by 1e-15 relative;
* ``infeasible``: an empty box, a negative energy bound, a box that misses the ellipse.

The judge shares no code with the solvers or with :mod:`solvers.check`: feasibility is decided
in rational arithmetic, the energy multiplier comes from its own bisection in long double on the
monotone curve ``phi(y) = g(r(y))``, and the loss is measured in long double against the
optimum at that multiplier: ``(Jt(rho) - Jt*) / max(Jt*, Jt(c0) - Jt*, floor)`` with ``Jt`` the
objective less its unconstrained minimum, ``c0`` the box point nearest the origin (the trivial
feasible answer) and ``floor`` the check's rounding allowance (the definition of
:mod:`solvers.check`, computed here independently). An ``optimal`` answer is wrong when the
point is not finite, the problem is infeasible, or a violation or the loss exceeds twice the
check's tolerance (between one and two times it is reported apart as ``near_tol``: a different
rounding of the same measure). A problem within 1e-14 relative of the feasibility boundary is
``borderline``: its verdicts are reported apart.

**Targets** (:data:`TARGETS`; :func:`targets_met` and :meth:`VerifyResult.report`): for every
solver, no wrong ``optimal``, no false ``infeasible`` (counted from the back-end's own word,
``raw_status``, against the exact certificate: the check turns such a claim into ``error``), no
crash, no timeout, and at most :data:`UNSOLVED_MAX_SHARE` of the feasible, well-posed problems
(categories :data:`WELL_POSED`: a Slater point and data of governor-like magnitudes) left
without an ``optimal`` answer. ``error``, ``inaccurate`` and ``max_iterations`` on feasible
problems are counted in every category (``unsolved_feasible``); only the well-posed share has a
target, because the ``wide`` and ``degenerate`` categories hold problems that interior-point
methods cannot be asked to solve (no Slater point, coefficients over 24 decades), where
``inaccurate`` is the honest answer. For :data:`REPRODUCTIONS` (``pnn-paper``, the paper's
network as printed) the well-posed share is reported in the target column, not held to the
target: what the paper's method leaves unsolved is a finding about it, not a defect of the
toolkit; its other targets (no wrong ``optimal``, ...) hold as for every solver.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np
import pandas as pd

from solvers.check import FEAS_RTOL, GAP_RTOL, ROUNDOFF
from solvers.problem import FIELDS, Problem, Status

__all__ = [
    "CATEGORIES",
    "DEFAULT_COLUMNS",
    "REPRODUCTIONS",
    "TARGETS",
    "UNSOLVED_MAX_SHARE",
    "WELL_POSED",
    "targets_met",
    "Judged",
    "VerifyResult",
    "by_category",
    "generate",
    "judge",
    "run_verify",
    "summary_table",
    "targets_line",
]

CATEGORIES = ("random", "badly_scaled", "wide", "degenerate", "infeasible")
_DEGENERATE = (
    "e_max_zero",
    "point_box",
    "on_ellipse",
    "corner_no_slater",
    "inside_1e-15",
    "outside_1e-15",
)
BORDERLINE_RTOL = 1e-14
# Solvers run on every instance; the others on the first N / SLOW_FRACTION (see run_verify).
FAST_SOLVERS = ("exact", "explicit", "pnn", "pnn-paper")
SLOW_FRACTION = 5
_LD = np.longdouble
# The well-posed categories and the share of their feasible problems a solver may leave
# without an optimal answer: one in a hundred (an interior-point method stalls on a few).
WELL_POSED = ("random", "badly_scaled")
UNSOLVED_MAX_SHARE = 0.01
# Counts whose target is zero for every solver.
TARGETS = ("wrong_optimal", "false_infeasible", "crashes", "timeouts")
# Reproductions of a published method as printed, not answers the project offers: their share
# of unsolved well-posed problems is reported, not held to UNSOLVED_MAX_SHARE (the paper's
# network running out of its period's fast time on stiff problems is the finding); every
# target of TARGETS holds for them as for any solver.
REPRODUCTIONS = ("pnn-paper",)


def _random(rng: np.random.Generator, spread: float) -> list[float]:
    def scale(n):
        return 10.0 ** rng.uniform(-spread / 2, spread / 2, n) if spread > 0 else np.ones(n)

    lam = rng.uniform(0.0, 2.0, 4) * scale(4)
    lam[rng.random(4) < 0.15] = 0.0
    for ch in (0, 2):
        if lam[ch] + lam[ch + 1] == 0.0:
            lam[ch] = 1.0
    c = rng.normal(0.0, 1.0, 4)
    lo = rng.uniform(-1.5, 0.5, 2)
    hi = lo + rng.uniform(0.0, 2.0, 2)
    lo[rng.random(2) < 0.12] = -np.inf
    hi[rng.random(2) < 0.12] = np.inf
    m = rng.uniform(1.0, 40.0, 2) * scale(2)
    e = rng.uniform(0.0, 3.0) * scale(1)[0]
    return [*lam, *c, lo[0], hi[0], lo[1], hi[1], *m, e]


def _wide(rng: np.random.Generator) -> list[float]:
    def mag():
        return 10.0 ** rng.uniform(-12.0, 12.0)

    lam = [float(rng.integers(0, 2)) * mag() for _ in range(4)]
    for ch in (0, 2):
        if lam[ch] + lam[ch + 1] == 0.0:
            lam[ch] = mag()
    c = [float(rng.integers(-1, 2)) * mag() for _ in range(4)]
    lo, hi = [], []
    for _ in range(2):
        kind = int(rng.integers(0, 4))
        a = (1.0 if rng.random() < 0.5 else -1.0) * mag()
        lo.append((a, a, a, -math.inf)[kind])
        hi.append((a + mag(), a, math.inf, a)[kind])
    e = (0.0 if rng.random() < 0.2 else 1.0) * mag()
    return [*lam, *c, lo[0], hi[0], lo[1], hi[1], mag(), mag(), e]


def _degenerate(rng: np.random.Generator, kind: str) -> list[float]:
    v = _random(rng, 1.0)
    f = dict(zip(FIELDS, v, strict=True))
    if kind == "e_max_zero":
        f["e_max"] = 0.0
    elif kind == "point_box":
        f["lo_u"] = f["hi_u"] = float(rng.uniform(-0.5, 0.5))
    elif kind == "on_ellipse":
        # commands equal the current values, so the unconstrained minimiser is (u_c, q_c); put
        # it on the ellipse exactly by choosing e_max from it
        f["u"], f["q"] = f["u_c"], f["q_c"]
        f["lo_u"] = f["lo_q"] = -math.inf
        f["hi_u"] = f["hi_q"] = math.inf
        f["e_max"] = 0.5 * (f["m_u"] * f["u_c"] ** 2 + f["m_q"] * f["q_c"] ** 2)
    elif kind == "corner_no_slater":
        # powers of two make the corner's energy exact in binary: g(corner) = 0 exactly
        k0, k1 = int(rng.integers(-3, 3)), int(rng.integers(-3, 3))
        f["lo_u"], f["hi_u"] = 2.0**k0, 2.0**k0 + 1.0
        f["lo_q"], f["hi_q"] = 2.0**k1, 2.0**k1 + 1.0
        f["m_u"], f["m_q"] = 2.0 ** int(rng.integers(-2, 6)), 2.0 ** int(rng.integers(-2, 6))
        f["e_max"] = 0.5 * (f["m_u"] * f["lo_u"] ** 2 + f["m_q"] * f["lo_q"] ** 2)
    else:  # 1e-15 inside or outside: the box's nearest point almost on the ellipse
        f["lo_u"], f["hi_u"] = abs(f["lo_u"]) + 0.1, abs(f["lo_u"]) + 1.1
        corner = (
            0.5 * f["m_u"] * f["lo_u"] ** 2
            + 0.5 * f["m_q"] * min(max(0.0, f["lo_q"]), f["hi_q"]) ** 2
        )
        f["e_max"] = corner * (1.0 + (1e-15 if kind == "inside_1e-15" else -1e-15))
    return [f[k] for k in FIELDS]


def _infeasible(rng: np.random.Generator) -> list[float]:
    f = dict(zip(FIELDS, _random(rng, 2.0), strict=True))
    kind = int(rng.integers(0, 3))
    if kind == 0:
        f["hi_u"] = f["lo_u"] - float(rng.uniform(1e-9, 1.0)) if math.isfinite(f["lo_u"]) else -1.0
        if not math.isfinite(f["lo_u"]):
            f["lo_u"] = 0.0
    elif kind == 1:
        f["e_max"] = -float(rng.uniform(1e-12, 1.0))
    else:
        f["lo_q"], f["hi_q"] = 1.0, 2.0
        f["e_max"] = 0.5 * f["m_q"] * float(rng.uniform(0.0, 0.99))
    return [f[k] for k in FIELDS]


def generate(n: int, seed: int = 0) -> list[tuple[str, Problem]]:
    """``n`` problems, categories interleaved, deterministic for a given seed."""
    rng = np.random.default_rng(seed)
    out: list[tuple[str, Problem]] = []
    k = 0
    while len(out) < n:
        cat = CATEGORIES[k % len(CATEGORIES)]
        if cat == "random":
            v = _random(rng, 0.0)
        elif cat == "badly_scaled":
            v = _random(rng, 6.0)
        elif cat == "wide":
            v = _wide(rng)
        elif cat == "degenerate":
            v = _degenerate(rng, _DEGENERATE[(k // len(CATEGORIES)) % len(_DEGENERATE)])
        else:
            v = _infeasible(rng)
        k += 1
        try:
            out.append((cat, Problem(*v)))
        except ValueError:  # a draw outside Problem's range: draw again (rare, in "wide")
            continue
    return out


# -- the independent reference ------------------------------------------------------------
@dataclass(frozen=True)
class Reference:
    """What the judge knows of a problem, computed without the solvers' code."""

    feasible: bool
    borderline: bool
    y: np.ndarray  # long double multiplier per instance (NaN where infeasible, inf: no Slater)


def _feasibility(p: Problem) -> tuple[bool, bool]:
    """(feasible, borderline) in rational arithmetic."""
    if p.lo_u > p.hi_u or p.lo_q > p.hi_q or p.e_max < 0:
        return False, False
    cu = min(max(0.0, p.lo_u), p.hi_u)
    cq = min(max(0.0, p.lo_q), p.hi_q)
    g = (Fraction(p.m_u) * Fraction(cu) ** 2 + Fraction(p.m_q) * Fraction(cq) ** 2) / 2 - (
        Fraction(p.e_max)
    )
    terms = (Fraction(p.m_u) * Fraction(cu) ** 2 + Fraction(p.m_q) * Fraction(cq) ** 2) / 2 + (
        Fraction(p.e_max)
    )
    border = terms > 0 and abs(g) <= BORDERLINE_RTOL * terms and g != 0
    return g <= 0, bool(border)


def _arrays(problems: list[Problem]) -> dict[str, np.ndarray]:
    return {f: np.array([getattr(p, f) for p in problems], dtype=_LD) for f in FIELDS}


def _free(a, L, m, y, lo, hi):
    return np.clip(a / (L + y * m), lo, hi)


def _multipliers(A: dict[str, np.ndarray], feasible: np.ndarray) -> np.ndarray:
    """The energy multiplier by bisection on phi(y) = g(r(y)) in long double, in log space."""
    au = A["lam1_u"] * A["u_c"] + A["lam2_u"] * A["u"]
    aq = A["lam1_q"] * A["q_c"] + A["lam2_q"] * A["q"]
    Lu, Lq = A["lam1_u"] + A["lam2_u"], A["lam1_q"] + A["lam2_q"]

    def phi(y):
        ru = _free(au, Lu, A["m_u"], y, A["lo_u"], A["hi_u"])
        rq = _free(aq, Lq, A["m_q"], y, A["lo_q"], A["hi_q"])
        return (A["m_u"] * ru * ru + A["m_q"] * rq * rq) / 2 - A["e_max"]

    n = len(Lu)
    y = np.full(n, np.nan, dtype=_LD)
    with np.errstate(all="ignore"):
        zero = phi(np.zeros(n, dtype=_LD))
        cu = np.clip(np.zeros(n, dtype=_LD), A["lo_u"], A["hi_u"])
        cq = np.clip(np.zeros(n, dtype=_LD), A["lo_q"], A["hi_q"])
        g_min = (A["m_u"] * cu * cu + A["m_q"] * cq * cq) / 2 - A["e_max"]
        y[feasible & (zero <= 0)] = 0
        y[feasible & (zero > 0) & (g_min >= 0)] = np.inf
        todo = feasible & (zero > 0) & (g_min < 0)
        lo = np.full(n, -700.0, dtype=_LD)  # log of y: e^-700 .. e^+700 covers every root here
        hi = np.full(n, 700.0, dtype=_LD)
        for _ in range(160):  # width 1400 / 2^160: far below long double resolution
            mid = (lo + hi) / 2
            pos = phi(np.exp(mid)) > 0
            lo = np.where(pos, mid, lo)
            hi = np.where(pos, hi, mid)
        y[todo] = np.exp((lo + hi) / 2)[todo]
    return y


def _measures(
    A: dict[str, np.ndarray], y: np.ndarray, ru: np.ndarray, rq: np.ndarray, yc: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Relative violation and loss (module docstring) of the points (ru, rq), in long double."""
    au = A["lam1_u"] * A["u_c"] + A["lam2_u"] * A["u"]
    aq = A["lam1_q"] * A["q_c"] + A["lam2_q"] * A["q"]
    Lu, Lq = A["lam1_u"] + A["lam2_u"], A["lam1_q"] + A["lam2_q"]
    e = A["e_max"]
    with np.errstate(all="ignore"):
        ep = np.maximum(e, 0)
        scales = []
        for m, lo, hi in ((A["m_u"], A["lo_u"], A["hi_u"]), (A["m_q"], A["lo_q"], A["hi_q"])):
            reach = np.sqrt(2 * ep / m)
            s = np.maximum(np.abs(np.clip(-reach, lo, hi)), np.abs(np.clip(reach, lo, hi)))
            bound = np.maximum(
                np.where(np.isfinite(lo), np.abs(lo), 0), np.where(np.isfinite(hi), np.abs(hi), 0)
            )
            s = np.where((reach > 0) & (s > 0) & np.isfinite(s), s, bound)
            scales.append(s)
        tiny = _LD(1e-300)
        vu = np.maximum(np.maximum(A["lo_u"] - ru, ru - A["hi_u"]), 0) / np.maximum(scales[0], tiny)
        vq = np.maximum(np.maximum(A["lo_q"] - rq, rq - A["hi_q"]), 0) / np.maximum(scales[1], tiny)
        energy = (A["m_u"] * ru * ru + A["m_q"] * rq * rq) / 2
        ve = np.maximum(energy - e, 0) / np.maximum(np.maximum(e, energy), tiny)
        viol = np.maximum(np.maximum(vu, vq), ve)
        # the loss against the judge's optimum r(y), relative to what is at stake
        cu = np.clip(np.zeros_like(ru), A["lo_u"], A["hi_u"])
        cq = np.clip(np.zeros_like(rq), A["lo_q"], A["hi_q"])
        no_slater = np.isinf(y)
        yy = np.where(no_slater | ~np.isfinite(y), 0, y)
        jt = np.zeros_like(ru)
        jt_star = np.zeros_like(ru)
        jt_c0 = np.zeros_like(ru)
        terms = yy * e
        for r, c, a, L, m, lo, hi in (
            (ru, cu, au, Lu, A["m_u"], A["lo_u"], A["hi_u"]),
            (rq, cq, aq, Lq, A["m_q"], A["lo_q"], A["hi_q"]),
        ):
            best = np.where(no_slater, c, np.clip(a / (L + yy * m), lo, hi))
            jt = jt + L * (r - a / L) ** 2 / 2
            jt_star = jt_star + L * (best - a / L) ** 2 / 2
            jt_c0 = jt_c0 + L * (c - a / L) ** 2 / 2
            terms = (
                terms
                + (L + yy * m) * (r * r + best * best)
                + np.abs(a) * (np.abs(r) + np.abs(best))
            )
        floor = _LD(ROUNDOFF) * terms / _LD(GAP_RTOL)
        scale = np.maximum(np.maximum(jt_star, jt_c0 - jt_star), np.maximum(floor, tiny))
        gap = (jt - jt_star) / scale
        del yc  # the judge needs no certificate from the solver: it has the optimum
        gap = np.maximum(gap, 0)
        finite = np.isfinite(ru) & np.isfinite(rq)
        viol = np.where(finite, viol, np.inf)
        gap = np.where(finite, gap, np.inf)
    return viol.astype(float), gap.astype(float)


def reference(problems: list[Problem]) -> tuple[Reference, dict[str, np.ndarray]]:
    """The judge's own view of every problem (feasibility exact, multiplier by bisection)."""
    fb = [_feasibility(p) for p in problems]
    feasible = np.array([f for f, _ in fb])
    border = np.array([b for _, b in fb])
    A = _arrays(problems)
    return Reference(feasible, border, _multipliers(A, feasible)), A


@dataclass(frozen=True)
class Judged:
    """One solver's verdicts, one entry per instance."""

    solver: str
    status: list[str]
    # ok | near_tol | wrong_optimal | false_infeasible | unsolved | borderline | other
    verdict: list[str]
    rel_violation: np.ndarray
    rel_gap: np.ndarray
    crashes: int
    seconds: float
    raw_status: list[str] = field(default_factory=list)  # the back-end's own word
    # the status the solver claimed before the check (Solution.extras["claimed_status"])
    claimed: list[str] = field(default_factory=list)


def judge(
    name: str,
    problems: list[Problem],
    ref: Reference,
    A: dict[str, np.ndarray],
    solve: Callable,
    progress: Callable | None = None,
) -> Judged:
    """Solve every problem with ``solve`` and judge each answer against the reference.

    A false ``infeasible`` is the back-end's own claim (``raw_status``) on a feasible problem,
    whatever status the check made of it; ``unsolved`` is any other status than ``optimal`` or
    an infeasible claim on a feasible problem (``error``, ``inaccurate``, ``max_iterations``,
    timeouts).
    """
    n = len(problems)
    ru, rq, yc = (np.full(n, np.nan) for _ in range(3))
    status, raw, claimed, crashes = [], [], [], 0
    t0 = time.perf_counter()
    items = progress(range(n)) if progress is not None else range(n)
    for i in items:
        try:
            s = solve(problems[i])
        except Exception:  # noqa: BLE001 - counted, not raised
            crashes += 1
            status.append("crash")
            raw.append("crash")
            claimed.append("crash")
            continue
        if "exception" in s.extras:
            crashes += 1
        status.append(s.status.value)
        raw.append(s.raw_status or s.status.value)
        claimed.append(str(s.extras.get("claimed_status", s.status.value)))
        ru[i], rq[i] = s.rho[0], s.rho[1]
        yc[i] = s.y if s.y is not None else np.nan
    seconds = time.perf_counter() - t0
    sub = {k: v[:n] for k, v in A.items()}
    viol, gap = _measures(sub, ref.y[:n], ru.astype(_LD), rq.astype(_LD), yc.astype(_LD))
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
            v = "other"  # an infeasible problem answered error/inaccurate: not detected, not wrong
        verdicts.append(v)
    return Judged(name, status, verdicts, viol, gap, crashes, seconds, raw, claimed)


# Columns of the default verify table: every status count, every verdict count, the targets.
DEFAULT_COLUMNS = (
    "solver",
    "instances",
    "optimal",
    "infeasible",
    "inaccurate",
    "max_iterations",
    "error",
    "downgraded",
    "wrong_optimal",
    "false_infeasible",
    "unsolved_feasible",
    "unsolved_well_posed",
    "timeouts",
    "crashes",
    "borderline",
    "near_tol",
    "other_status",
    "max_rel_gap",
    "us_per_solve",
    "target",
)


def summary_table(
    results: Iterable[Judged], categories: list[str] | np.ndarray | None = None
) -> pd.DataFrame:
    """One row per solver: every status count and the counts the targets are stated in.

    ``categories`` (one per instance, as :func:`generate` gives them) lets the well-posed share
    be counted; without it every instance counts as well-posed.
    """
    rows = []
    for r in results:
        v = pd.Series(r.verdict, dtype=object)
        st = pd.Series(r.status, dtype=object)
        raw = pd.Series(r.raw_status or r.status, dtype=object)
        claimed = pd.Series(r.claimed or r.status, dtype=object)
        opt = (st == "optimal").to_numpy()
        good = opt & (v.isin(["ok", "near_tol"])).to_numpy()
        cats = (
            np.array(categories[: len(st)])
            if categories is not None
            else np.full(len(st), WELL_POSED[0])
        )
        well = np.isin(cats, WELL_POSED)
        unsolved = (v == "unsolved").to_numpy()
        feasible_well = well & v.isin(["ok", "near_tol", "wrong_optimal", "false_infeasible",
                                       "unsolved"]).to_numpy()  # fmt: skip
        share = float(unsolved[well].sum() / max(int(feasible_well.sum()), 1))
        row = {
            "solver": r.solver,
            "instances": len(st),
            **{s.value: int((st == s.value).sum()) for s in Status},
            # the solver said optimal and the check refused it (inaccurate, infeasible, error)
            "downgraded": int(((claimed == "optimal") & (st != "optimal")).sum()),
            "wrong_optimal": int((v == "wrong_optimal").sum()),
            "false_infeasible": int((v == "false_infeasible").sum()),
            "unsolved_feasible": int(unsolved.sum()),
            "unsolved_well_posed": share,
            "timeouts": int((raw == "timeout").sum()),
            "crashes": r.crashes,
            "borderline": int((v == "borderline").sum()),
            "near_tol": int((v == "near_tol").sum()),
            "other_status": int((v == "other").sum()),
            "max_rel_violation": float(r.rel_violation[good].max()) if good.any() else 0.0,
            "max_rel_gap": float(r.rel_gap[good].max()) if good.any() else 0.0,
            "us_per_solve": 1e6 * r.seconds / max(len(st), 1),
        }
        missed = [k for k in TARGETS if row[k] > 0]
        reproduction = r.solver in REPRODUCTIONS and share > UNSOLVED_MAX_SHARE
        if share > UNSOLVED_MAX_SHARE and not reproduction:
            missed.append("unsolved_well_posed")
        row["target"] = "met" if not missed else "NOT met: " + ", ".join(missed)
        if reproduction and not missed:
            row["target"] = f"met (a reproduction: unsolved {share:.1%} not a target)"

        rows.append(row)
    return pd.DataFrame(rows)


def targets_met(table: pd.DataFrame) -> bool:
    """Whether every solver of a :func:`summary_table` meets every target (module docstring)."""
    return bool(table["target"].str.startswith("met").all()) if len(table) else False


@dataclass(frozen=True)
class VerifyResult:
    """The per-solver table and the same counts per problem category.

    ``channels`` is the number of channels of the problems (:mod:`solvers.verify_n`).
    """

    table: pd.DataFrame
    by_category: pd.DataFrame
    instances: int
    seed: int
    channels: int = 2

    @property
    def met(self) -> bool:
        """Whether every solver meets every target (module docstring)."""
        return targets_met(self.table)

    def report(self, columns: Iterable[str] = DEFAULT_COLUMNS) -> str:
        """The default verify table (every status count) and the targets line, as text."""
        t = self.table[list(columns)].copy()
        for c in ("max_rel_gap", "unsolved_well_posed"):
            if c in t:
                t[c] = t[c].map(lambda v: f"{v:.3g}")
        if "us_per_solve" in t:
            t["us_per_solve"] = t["us_per_solve"].map(lambda v: f"{v:.1f}")
        lines = [t.to_string(index=False), "", targets_line(self.table)]
        return "\n".join(lines)


def targets_line(table: pd.DataFrame) -> str:
    """One line: the targets and whether every solver of ``table`` meets them."""
    verdict = "met" if targets_met(table) else "NOT met"
    return (
        f"target: 0 {', 0 '.join(TARGETS)} and at most {UNSOLVED_MAX_SHARE:.0%} of the feasible "
        f"well-posed problems ({', '.join(WELL_POSED)}) without an optimal answer, for every "
        f"solver (the unsolved share reported only for {', '.join(REPRODUCTIONS)}): {verdict}"
    )


def run_verify(
    n: int,
    seed: int,
    solvers: list[str],
    slow_n: int | None = None,
    progress: Callable | None = None,
    say: Callable[[str], None] = lambda _s: None,
    solve_timeout: float | None | str = "default",
) -> VerifyResult:
    """Generate ``n`` problems and judge every solver; slow solvers get the first ``slow_n``.

    ``solve_timeout`` is each solve's wall-clock limit (:func:`solvers.registry.make_solver`;
    ``"default"``: 10 s for user solvers and ``pnn-reference``, none for the other built-ins).
    """
    from solvers.registry import make_solver

    slow_n = max(1, n // SLOW_FRACTION) if slow_n is None else min(slow_n, n)
    t0 = time.perf_counter()
    problems = generate(n, seed)
    ref, A = reference([p for _, p in problems])
    say(f"{n} problems generated and referenced in {time.perf_counter() - t0:.1f} s")
    results = []
    for name in solvers:
        k = n if name in FAST_SOLVERS else slow_n
        solver = make_solver(name, solve_timeout=solve_timeout)
        for _, p in problems[:10]:  # load kernels / canonicalise outside the timing
            solver.solve(p)
        results.append(judge(name, [p for _, p in problems[:k]], ref, A, solver.solve, progress))
        say(f"{name}: {k} instances in {results[-1].seconds:.1f} s")
    cats = np.array([c for c, _ in problems])
    return VerifyResult(summary_table(results, cats), by_category(results, cats), n, seed)


def by_category(results: Iterable[Judged], cats: np.ndarray) -> pd.DataFrame:
    """Per solver and category: instances, optimal answers and the counts of the targets."""
    by_cat = []
    for r in results:
        k = len(r.status)
        for cat in CATEGORIES:
            mask = cats[:k] == cat
            v = np.array(r.verdict, dtype=object)[mask]
            by_cat.append(
                {
                    "solver": r.solver,
                    "category": cat,
                    "instances": int(mask.sum()),
                    "optimal": int((np.array(r.status)[mask] == Status.OPTIMAL.value).sum()),
                    "wrong_optimal": int((v == "wrong_optimal").sum()),
                    "false_infeasible": int((v == "false_infeasible").sum()),
                    "unsolved_feasible": int((v == "unsolved").sum()),
                }
            )
    return pd.DataFrame(by_cat)
