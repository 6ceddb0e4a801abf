"""A designed population of set-ups for the claims, and what a population says beyond a rate:
where a claim flips, and the paired effects behind each verdict.

A population (TOML; the default for every vertical-plane scenario is
``study/populations/vertical.toml``) names factors, each moving one or more dotted scenario
keys: ``shift = [lo, hi]`` adds a uniformly drawn amount to the scenario's own value, ``scale =
[lo, hi]`` multiplies it, ``range = [lo, hi]`` replaces it, ``choice = [...]`` picks one. The
points are quasi-random (``design = "sobol"``: scrambled Sobol; ``"halton"``: scrambled
Halton; :mod:`scipy.stats.qmc`; both keep their balance in every prefix, which a Latin
hypercube does not) in the unit cube, seeded by ``seed``; each draw also takes a fresh
disturbance seed. Draw i is the i-th point of one sequence of :data:`MAX_DRAWS` points, so the
first n draws do not depend on how many are asked for (a sequential run grows its sample).

:func:`flip_conditions` finds where a claim's verdict flips: for each factor, the single
threshold that best separates the draws where it holds from the others (a depth-one
classification tree, at least :data:`MIN_SIDE` draws a side), kept when a permutation test of
the search itself passes at 0.05 family-wise: the outcome is shuffled :data:`PERMUTATIONS`
times and the whole search (every factor, every threshold) redone, and a factor's p-value is
the share of shuffles whose best split over all factors classifies at least as well as its own
(Westfall-Young's max statistic: a threshold chosen by the search is not tested as if fixed in
advance); the threshold's 95 % interval is a seeded bootstrap. :func:`paired_effects` gives
the medians of the per-draw differences (the proposed controller minus each baseline) with
bootstrap intervals.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from study.errors import StudyError

__all__ = [
    "DEFAULT_POPULATION",
    "Design",
    "MAX_DRAWS",
    "MIN_SIDE",
    "EFFECT_METRICS",
    "Flip",
    "PopulationError",
    "PopulationFactor",
    "PopulationSpec",
    "design",
    "flip_conditions",
    "load_population",
    "paired_effects",
    "scenario_keys",
    "scenario_value",
]

POPULATION_DIR = Path(__file__).resolve().parent.parent / "populations"
DEFAULT_POPULATION = POPULATION_DIR / "vertical.toml"
# the length of the one sequence every population draws from (a claims run's cap)
MAX_DRAWS = 4096
MAX_POPULATION_BYTES = 1 << 20  # the shipped one is 3 kB; as a campaign spec's cap
MIN_SIDE = 5  # draws on each side of a flip point, at the least
PERMUTATIONS = 400  # shuffles of the outcome for a flip point's p-value (resolution 0.0025)
_MODES = ("shift", "scale", "range", "choice")
_BOOT = 400  # bootstrap resamples of a flip point and an effect (seeded)


class PopulationError(StudyError):
    """A population file that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class PopulationFactor:
    """One factor: the dotted ``keys`` it moves, how (``mode``), its interval (``low``,
    ``high``) or ``values``, and why it is in the population."""

    name: str
    keys: tuple[str, ...]
    mode: str
    low: float = 0.0
    high: float = 0.0
    values: tuple[Any, ...] = ()
    why: str = ""

    def at(self, u: float) -> Any:
        """The factor's value at the unit-cube coordinate ``u``."""
        if self.mode == "choice":
            return self.values[min(int(u * len(self.values)), len(self.values) - 1)]
        return self.low + u * (self.high - self.low)

    def apply(self, value: Any, base: dict[str, Any]) -> dict[str, Any]:
        """The overrides this factor's ``value`` gives, from the scenario's own ``base``."""
        if self.mode == "shift":
            return {k: float(base[k]) + value for k in self.keys}
        if self.mode == "scale":
            return {k: float(base[k]) * value for k in self.keys}
        return dict.fromkeys(self.keys, value)

    def describe(self) -> str:
        """The factor in words: ``start_depth: initial.z shifted by -1 to 1``."""
        what = {
            "shift": f"shifted by {self.low:g} to {self.high:g}",
            "scale": f"times {self.low:g} to {self.high:g}",
            "range": f"from {self.low:g} to {self.high:g}",
            "choice": "one of " + ", ".join(map(str, self.values)),
        }[self.mode]
        return f"{self.name}: {', '.join(self.keys)} {what}"


@dataclass(frozen=True)
class PopulationSpec:
    """A validated population: its source, design, seed and factors."""

    source: str
    design: str
    seed: int
    factors: tuple[PopulationFactor, ...]

    def record(self) -> dict[str, Any]:
        return {
            "source": self.source,
            "design": self.design,
            "seed": self.seed,
            "factors": [f.describe() for f in self.factors],
        }


def load_population(path: str | Path | None = None, keys: Sequence[str] = ()) -> PopulationSpec:
    """Read and check a population file (None: :data:`DEFAULT_POPULATION`); ``keys`` are the
    scenario's dotted keys a factor may move (empty: not checked here).

    Raises
    ------
    PopulationError
        One line naming the file and the key.
    """
    p = Path(path) if path is not None else DEFAULT_POPULATION
    src = str(p)
    try:
        if p.stat().st_size > MAX_POPULATION_BYTES:  # before reading it: a file, not a dump
            raise PopulationError(
                f"--population {src}: larger than {MAX_POPULATION_BYTES:,} bytes; not a "
                "population file"
            )
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise PopulationError(f"--population {src}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise PopulationError(f"--population {src}: cannot read it ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise PopulationError(f"{src}: not valid TOML ({exc})") from None
    extra = set(data) - {"population", "factors"}
    if extra:
        raise PopulationError(f"{src}: unknown table {sorted(extra)[0]!r} (population, factors)")
    head = data.get("population", {})
    bad = set(head) - {"design", "seed"}
    if bad:
        raise PopulationError(f"{src}: population.{sorted(bad)[0]}: unknown key (design, seed)")
    design_ = head.get("design", "sobol")
    if design_ not in ("sobol", "halton"):
        raise PopulationError(f"{src}: population.design: {design_!r} is not sobol or halton")
    seed = head.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**32:
        raise PopulationError(f"{src}: population.seed: expected an integer in [0, 2^32)")
    table = data.get("factors", {})
    if not isinstance(table, dict) or not table:
        raise PopulationError(f"{src}: factors: expected at least one [factors.NAME] table")
    factors, seen = [], set()
    for name, f in table.items():
        where = f"{src}: factors.{name}"
        if not isinstance(f, dict):
            raise PopulationError(f"{where}: expected a table")
        unknown = set(f) - {"keys", "why", *_MODES}
        if unknown:
            raise PopulationError(f"{where}.{sorted(unknown)[0]}: unknown key")
        if name in ("draw", "seed"):
            raise PopulationError(f"{where}: 'draw' and 'seed' name the table's own columns")
        ks = f.get("keys")
        if not isinstance(ks, list) or not ks or not all(isinstance(k, str) for k in ks):
            raise PopulationError(f"{where}.keys: expected a list of dotted scenario keys")
        if "disturbance.seed" in ks:
            raise PopulationError(
                f"{where}.keys: disturbance.seed is the design's own (a fresh one per draw)"
            )
        for k in ks:
            if keys and k not in keys:
                raise PopulationError(f"{where}.keys: {k!r} is not a key of the scenario")
            if k in seen:
                raise PopulationError(f"{where}.keys: {k!r} is moved by another factor too")
            seen.add(k)
        modes = [m for m in _MODES if m in f]
        if len(modes) != 1:
            raise PopulationError(f"{where}: give exactly one of {', '.join(_MODES)}")
        mode, v = modes[0], f[modes[0]]
        why = f.get("why", "")
        if mode == "choice":
            if not isinstance(v, list) or not v:
                raise PopulationError(f"{where}.choice: expected a non-empty list")
            factors.append(PopulationFactor(name, tuple(ks), mode, values=tuple(v), why=why))
            continue
        ok = (
            isinstance(v, list)
            and len(v) == 2
            and all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
            and all(math.isfinite(x) for x in v)
            and v[0] < v[1]
        )
        if not ok:
            raise PopulationError(f"{where}.{mode}: expected [low, high], finite, low < high")
        factors.append(PopulationFactor(name, tuple(ks), mode, float(v[0]), float(v[1]), why=why))
    return PopulationSpec(src, design_, seed, tuple(factors))


def _unit_points(spec: PopulationSpec, n: int) -> np.ndarray:
    """The first ``n`` points of the population's one sequence of :data:`MAX_DRAWS`."""
    from scipy.stats import qmc

    d = len(spec.factors)
    if spec.design == "sobol":
        pts = qmc.Sobol(d, scramble=True, seed=spec.seed).random_base2(int(math.log2(MAX_DRAWS)))
    else:
        pts = qmc.Halton(d, scramble=True, seed=spec.seed).random(MAX_DRAWS)
    return pts[:n]


@dataclass(frozen=True)
class Design:
    """The first draws of a population on a scenario: ``factors`` (one row per draw: ``draw``,
    ``seed`` and each factor's value), ``overrides`` (each draw's dotted key -> value) and
    ``key`` (what the draws depend on: the population, the scenario's moved values; not how
    many there are)."""

    factors: pd.DataFrame
    overrides: list[dict[str, Any]]
    key: str


def design(spec: PopulationSpec, base: Any, n: int, seed_key: str = "disturbance.seed") -> Design:
    """The first ``n`` draws on the scenario ``base`` (:class:`Design`).

    The disturbance seed of draw i is drawn from the population's seed, in [10^6, 2^31): no
    shipped file uses such a seed.
    """
    if not 0 < n <= MAX_DRAWS:
        raise PopulationError(f"a population has 1 to {MAX_DRAWS} draws, not {n}")
    pts = _unit_points(spec, n)
    own = {k: scenario_value(base, k) for f in spec.factors for k in f.keys}
    for f in spec.factors:
        bad = [k for k in f.keys if f.mode in ("shift", "scale") and not _number(own[k])]
        if bad:
            raise PopulationError(
                f"{spec.source}: factors.{f.name}: {f.mode} needs a number, and {bad[0]} is "
                f"{own[bad[0]]!r}"
            )
    seeds = np.random.default_rng([spec.seed, 7]).integers(10**6, 2**31, MAX_DRAWS)[:n]
    rows, overrides = [], []
    for i in range(n):
        row: dict[str, Any] = {"draw": i, "seed": int(seeds[i])}
        ov: dict[str, Any] = {seed_key: int(seeds[i])}
        for j, f in enumerate(spec.factors):
            v = f.at(float(pts[i, j]))
            row[f.name] = v
            ov |= f.apply(v, own)
        rows.append(row)
        overrides.append(ov)
    import hashlib
    import json
    from dataclasses import asdict as dataclasses_asdict

    key = hashlib.sha256(
        json.dumps(
            [
                spec.design,
                spec.seed,
                MAX_DRAWS,
                [dataclasses_asdict(f) for f in spec.factors],
                sorted(own.items()),
            ],  # fmt: skip
            default=repr,
        ).encode()
    ).hexdigest()[:20]
    return Design(pd.DataFrame(rows), overrides, key)


def scenario_keys(sc: Any) -> list[str]:
    """Every dotted key of the scenario ``sc`` (``table.key``) a factor may move."""
    import dataclasses

    out = []
    for section in dataclasses.fields(sc):
        v = getattr(sc, section.name)
        if dataclasses.is_dataclass(v):
            out += [f"{section.name}.{f.name}" for f in dataclasses.fields(v)]
    return out


def _number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def scenario_value(sc: Any, key: str) -> Any:
    """The value of the dotted ``key`` in the scenario ``sc``."""
    obj = sc
    for part in key.split("."):
        obj = getattr(obj, part)
    return obj


# -- where a claim flips ----------------------------------------------------------------------
@dataclass(frozen=True)
class Flip:
    """A factor's flip point: the claim holds on ``rate_above`` of the ``n_above`` draws with
    the factor above ``threshold`` (95 % bootstrap interval ``ci_low``-``ci_high``) and on
    ``rate_below`` of the ``n_below`` below it; ``p`` is the permutation test's family-wise
    p-value (:func:`flip_conditions`),
    ``gain`` the share of draws the split classifies better than no split."""

    factor: str
    threshold: float
    ci_low: float
    ci_high: float
    rate_below: float
    rate_above: float
    n_below: int
    n_above: int
    p: float
    gain: float

    def words(self) -> str:
        """``holds on 92 % of draws with path_start above -1.3 [-1.6, -1.0], on 10 % below``."""
        side, other = (
            ("above", "below") if self.rate_above > self.rate_below else ("below", "above")
        )
        hi, lo = max(self.rate_above, self.rate_below), min(self.rate_above, self.rate_below)
        n_hi = self.n_above if side == "above" else self.n_below
        n_lo = self.n_below if side == "above" else self.n_above
        return (
            f"holds on {hi:.0%} of the {n_hi} draws with {self.factor} {side} "
            f"{self.threshold:.3g} [95 %: {self.ci_low:.3g}, {self.ci_high:.3g}], on "
            f"{lo:.0%} of the {n_lo} {other}"
        )


def _split_errors(xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Misclassified draws of every admissible threshold of sorted ``xs`` (``ys`` in the same
    order; several outcome rows at once: ``ys`` is (k, n)): each side predicts its majority;
    +inf where the threshold would fall between equal values or leave a side short."""
    ys = np.atleast_2d(ys).astype(float)
    n = xs.size
    c = np.concatenate((np.zeros((ys.shape[0], 1)), np.cumsum(ys, axis=1)), axis=1)
    k = np.arange(n + 1)
    left_h, right_h = c, c[:, -1:] - c
    err = np.minimum(left_h, k - left_h) + np.minimum(right_h, (n - k) - right_h)
    ok = np.zeros(n + 1, bool)
    ok[MIN_SIDE : n - MIN_SIDE + 1] = True
    ok[1:n] &= xs[:-1] != xs[1:]  # a threshold between two draws of different value
    ok[[0, n]] = False
    return np.where(ok, err, np.inf)


def _best_split(x: np.ndarray, y: np.ndarray) -> tuple[float, float] | None:
    """The threshold (a midpoint between neighbouring values) with the fewest misclassified
    draws, at least :data:`MIN_SIDE` on each side; (threshold, errors) or None."""
    if x.size < 2 * MIN_SIDE:
        return None
    order = np.argsort(x, kind="stable")
    xs = x[order]
    err = _split_errors(xs, y[order])[0]
    k = int(np.argmin(err))
    if not np.isfinite(err[k]):
        return None
    return 0.5 * (xs[k - 1] + xs[k]), float(err[k])


def flip_conditions(
    factors: pd.DataFrame, holds: np.ndarray, names: Sequence[str], seed: int = 0, top: int = 2
) -> list[Flip]:
    """The flip points of the (at most) ``top`` factors whose one-threshold split best
    separates ``holds`` (a boolean per draw) from the rest, each significant by the
    permutation test of the module docstring at 0.05 family-wise over ``names``; sorted by
    importance."""
    y = np.asarray(holds, bool)
    n = y.size
    if n < 2 * MIN_SIDE or y.all() or not y.any():
        return []
    base_err = min(y.sum(), n - y.sum())
    rng = np.random.default_rng(seed)
    shuffles = np.array([rng.permutation(y) for _ in range(PERMUTATIONS)])
    cols, best_perm = {}, np.full(PERMUTATIONS, np.inf)
    for name in names:
        x = pd.to_numeric(factors[name], errors="coerce").to_numpy(float)
        if not np.isfinite(x).all() or x.size < 2 * MIN_SIDE:
            continue
        order = np.argsort(x, kind="stable")
        err = _split_errors(x[order], y[order])[0]
        k = int(np.argmin(err))
        if not np.isfinite(err[k]):
            continue
        cols[name] = (x, 0.5 * (x[order][k - 1] + x[order][k]), float(err[k]))
        # the same search on every shuffle: its best error over all factors (max statistic)
        best_perm = np.minimum(best_perm, _split_errors(x[order], shuffles[:, order]).min(axis=1))
    found = []
    for name, (x, t, err) in cols.items():
        p = float((1 + np.sum(best_perm <= err)) / (1 + PERMUTATIONS))
        if p <= 0.05 and err < base_err:
            found.append((err, name, t, x, p))
    found.sort(key=lambda f: f[0])
    out = []
    for err, name, t, x, p in found[:top]:
        boots = []
        for _ in range(_BOOT):
            idx = rng.integers(0, n, n)
            b = _best_split(x[idx], y[idx])
            if b is not None:
                boots.append(b[0])
        lo, hi = np.percentile(boots, [2.5, 97.5]) if boots else (t, t)
        below, above = x < t, x >= t
        out.append(
            Flip(
                factor=name,
                threshold=float(t),
                ci_low=float(lo),
                ci_high=float(hi),
                rate_below=float(y[below].mean()),
                rate_above=float(y[above].mean()),
                n_below=int(below.sum()),
                n_above=int(above.sum()),
                p=p,
                gain=float((base_err - err) / n),
            )
        )
    return out


# -- paired effects --------------------------------------------------------------------------
# metric name -> (what it reads from a run's summary, its unit); a run that never enters the
# band counts as entering at the end of the run (censored: the medians say so)
EFFECT_METRICS = {
    "time to the band (s)": "first_band",
    "transient IAE (m s)": "transient_iae",
    "steady RMS of ||e||": "steady_rms",
    "largest bound excess": "bound_excess",
}


def run_figures(s: Any, duration: float) -> dict[str, float]:
    """The four effect metrics of one run's summary (:class:`~study.sim.summary.RunSummary`)
    of a ``duration`` s run: a run that never enters the band counts as entering at the end;
    a diverged run's figures are NaN (its summary covers only the part before: it would look
    fast), left out of the effects and counted (``Effect.n``)."""
    tr, iv = s.tracking, s.input_violations
    if s.diverged_at_s is not None:
        return dict.fromkeys(EFFECT_METRICS.values(), math.nan)
    end = duration
    return {
        "first_band": float(tr.first_band_s if tr.first_band_s is not None else end),
        "transient_iae": float(tr.transient_iae),
        "steady_rms": float(tr.norm_rms_last20),
        "bound_excess": float(max(iv.u.all.largest, iv.q.all.largest)),
    }


def paired_effects(
    figures: dict[str, list[dict[str, float]]], versus: Sequence[str], seed: int = 0
) -> list[Any]:
    """Per metric and baseline, the median over the draws of proposed minus baseline with a
    seeded bootstrap 95 % interval (:class:`~study.experiments.claims.Effect`); ``figures``
    maps a controller to one :func:`run_figures` per draw, the draws in the same order."""
    from study.experiments.claims import Effect

    rng = np.random.default_rng(seed)
    out = []
    p = figures.get("proposed", [])
    for metric, field in EFFECT_METRICS.items():
        for b in versus:
            other = figures.get(b, [])
            if not p or len(other) != len(p):
                continue
            d = np.array([a[field] - c[field] for a, c in zip(p, other, strict=True)])
            d = d[np.isfinite(d)]
            if d.size == 0:
                continue
            meds = np.median(d[rng.integers(0, d.size, (_BOOT, d.size))], axis=1)
            lo, hi = np.percentile(meds, [2.5, 97.5])
            out.append(
                Effect(
                    metric=metric,
                    versus=b,
                    median=float(np.median(d)),
                    ci_low=float(lo),
                    ci_high=float(hi),
                    n=int(d.size),
                )
            )
    return out
