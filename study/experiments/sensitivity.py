"""``auv-study sensitivity``: where each conclusion flips, as rates over seeds.

Each *factor* (a choice the paper leaves open, or a value it gives that a practitioner would
change) moves over a stated range while everything else stays at the scenario's values. Every
evaluated value is a *cell*: the proposed, ESO-based and PI controllers run on the same
``seeds`` disturbance seeds (the scenario's own and the next ones: common random numbers, so
that two cells differ by the factor, not by the noise), every claim is decided per seed by
:func:`study.experiments.claims.evaluate_claims`, and the cell's verdict is the verdict on the
rates (:data:`study.experiments.claims.CELL_RULE`: with 10-20 seeds a cell is judged on its
rates themselves, the interval is reported beside them).

**Flip points.** A scalar factor is first evaluated on a grid (its ends, the scenario's value,
and points between); where two neighbouring cells give a claim different verdicts, the
interval is bisected (each midpoint a new cell over the same seeds) until it is at most
:data:`FLIP_PRECISION` of the factor's range wide (in the factor's own scale: logarithmic for
the weight ratio and the time constants). The flip point is the interval's middle. A factor
with a few named values (the beta_dot filter's dirty derivative) has cells and no bisection.

The factors, with their ranges (each brackets the scenario's value and says why):

* ``lam1/lam2`` (log scale): the governor's weight ratio, a hidden gain on the kinetic loops
  (0.3 to 10; 10 was the project's earlier choice);
* ``vehicle.BG_W``: the restoring moment, from the least that keeps pitch stable (1.2 N m) to
  REMUS's own 5.86 N m;
* ``vehicle.M_qq``, ``vehicle.Z_uq``: between the values in public copies of Prestero's table;
* ``vehicle.M_uw``, ``vehicle.M_uq``, ``vehicle.Z_uw``, ``vehicle.X_uu``: the quoted REMUS
  coefficients not checked against the thesis, from half to twice their values;
* ``disturbance intensity x``: the three sigmas times 0 to 4;
* ``disturbance time constant (s)`` (log scale): the Gauss-Markov correlation time, 2 to 30 s;
* ``disturbance band (s)``: first-order (0) to band-limited (2 s);
* ``sudden-change size x``: the steps times -2 to 2 (negative: the opposite direction, nose-down
  and braking);
* ``sudden-change start (s)``: the 10-s window moved from 15 s to 60 s;
* ``disturbance.step_ramp``: the sudden changes' raised-cosine onset and offset, from the hard
  step (0) to 2 s;
* ``governor.e_max``: 0.7 J (binds at cruise) to 1.5 J (never binds);
* ``beta_dot filter (s)`` (log scale): 0.1 to 3 s, and the dirty derivative of theta_c;
* ``simulation.dt``: 5 to 20 ms;
* ``path.chi0``: where the path starts relative to the vehicle, -20 to 0;
* ``bounds.speed_floor``: the speed at which the pitch bounds are evaluated near rest, 0.05 to
  0.2 m/s;
* gains ``k_x``, ``k_theta``, ``k_u``, ``k_q`` from half to twice the paper's, and the ESO
  bandwidth omega_o (k1 = 2 omega_o, k2 = omega_o^2 in both channels) 5 to 20 rad/s;
* the links (:mod:`study.model.link`, the paper's future work; the paper's loop is perfect, 0):
  ``link.sensor_loss`` and ``link.actuator_loss``, the share of independent (Bernoulli) packet
  losses, 0 to 0.6; ``link quantisation (x base)``, every measured signal's step as a multiple
  of :data:`QUANT_BASE`, 0 to 50; ``link.delay``, 0 to 30 periods (0.3 s at 100 Hz).

:func:`run_sensitivity` returns a :class:`Sensitivity` (data only);
:mod:`study.report.sensitivity` writes and renders it.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from study.experiments.claims import cell_verdict, wilson
from study.model.scenario import Scenario

__all__ = [
    "DEFAULT_SEEDS",
    "FACTORS",
    "FLIP_PRECISION",
    "Factor",
    "Sensitivity",
    "C5Map",
    "run_c5_map",
    "c5_plan",
    "evaluate_cell",
    "locate_flips",
    "run_sensitivity",
]

DEFAULT_SEEDS = 20
DEFAULT_GRID_POINTS = 5  # the ends and three points between; bisection does the rest
FLIP_PRECISION = 0.05  # a flip point is located to this share of the factor's range


@dataclass(frozen=True)
class Factor:
    """One factor: its range, scale, grid, and how a value becomes scenario overrides.

    ``overrides(sc, value)`` maps a value to dotted scenario keys. ``values`` (named values
    only, no bisection) replaces the range for a factor such as the filter's dirty derivative.
    """

    name: str
    low: float
    high: float
    overrides: Callable[[Scenario, Any], dict]
    log: bool = False
    values: tuple = ()

    def to_unit(self, v: float) -> float:
        if self.log:
            return (math.log(v) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        return (v - self.low) / (self.high - self.low)

    def from_unit(self, x: float) -> float:
        if self.log:
            return math.exp(math.log(self.low) + x * (math.log(self.high) - math.log(self.low)))
        return self.low + x * (self.high - self.low)


def _key(key: str) -> Callable[[Scenario, Any], dict]:
    return lambda sc, v: {key: v}


def _times(section: str, keys: tuple[str, ...]) -> Callable[[Scenario, Any], dict]:
    def f(sc: Scenario, v: float) -> dict:
        part = getattr(sc, section)
        return {f"{section}.{k}": getattr(part, k) * v for k in keys}

    return f


def _ratio(sc: Scenario, v: float) -> dict:
    return {"governor.lam1_u": v, "governor.lam2_u": 1.0, "governor.lam1_q": v,
            "governor.lam2_q": 1.0}  # fmt: skip


def _tau(sc: Scenario, v: float) -> dict:
    return {"disturbance.tau_u": v, "disturbance.tau_w": v, "disturbance.tau_q": v}


def _start(sc: Scenario, v: float) -> dict:
    d = sc.disturbance
    return {"disturbance.step_start": v, "disturbance.step_end": v + (d.step_end - d.step_start)}


def _beta(sc: Scenario, v: Any) -> dict:
    if isinstance(v, str):
        return {"gains.theta_dot_mode": "dirty", "gains.theta_dot_filter": 0.1}
    return {"gains.theta_dot_mode": "analytic", "gains.beta_filter": v}


def _omega(sc: Scenario, w: float) -> dict:
    return {"gains.k1_u": 2 * w, "gains.k2_u": w * w, "gains.k1_q": 2 * w, "gains.k2_q": w * w}


def _scaled(key: str) -> Callable[[Scenario, Any], dict]:
    section, name = key.split(".")
    return lambda sc, v: {key: getattr(getattr(sc, section), name) * v}


# One step of each measured signal at ``link quantisation (x base) = 1``: representative sensor
# resolutions (no value from the paper, which has none): 1 cm of position and depth (a pressure
# sensor's 0.01 % of a 100 m range), 0.1 deg of pitch (an AHRS's display resolution), 1 mm/s of
# velocity (a DVL's) and 0.01 deg/s of pitch rate (a MEMS gyro's least significant bit).
QUANT_BASE = {
    "x": 0.01,
    "z": 0.01,
    "theta": math.radians(0.1),
    "u": 0.001,
    "w": 0.001,
    "q": math.radians(0.01),
}


def _quant(sc: Scenario, v: float) -> dict:
    return {f"link.quant_{k}": step * v for k, step in QUANT_BASE.items()}


def _delay(sc: Scenario, v: float) -> dict:
    return {"link.delay": int(round(v))}


FACTORS: tuple[Factor, ...] = (
    Factor("lam1/lam2", 0.3, 10.0, _ratio, log=True),
    Factor("vehicle.BG_W", 1.2, 5.86, _key("vehicle.BG_W")),
    Factor("vehicle.M_qq", -188.0, -9.4, _key("vehicle.M_qq")),
    Factor("vehicle.Z_uq", 25.3, 31.4, _key("vehicle.Z_uq")),
    Factor("vehicle.M_uw x", 0.5, 2.0, _scaled("vehicle.M_uw")),
    Factor("vehicle.M_uq x", 0.5, 2.0, _scaled("vehicle.M_uq")),
    Factor("vehicle.Z_uw x", 0.5, 2.0, _scaled("vehicle.Z_uw")),
    Factor("vehicle.X_uu x", 0.5, 2.0, _scaled("vehicle.X_uu")),
    Factor(
        "disturbance intensity x",
        0.0,
        4.0,
        _times("disturbance", ("sigma_u", "sigma_w", "sigma_q")),
    ),  # fmt: skip
    Factor("disturbance time constant (s)", 2.0, 30.0, _tau, log=True),
    Factor("disturbance band (s)", 0.0, 2.0, _key("disturbance.band")),
    Factor(
        "sudden-change size x", -2.0, 2.0, _times("disturbance", ("step_u", "step_w", "step_q"))
    ),  # fmt: skip
    Factor("sudden-change start (s)", 15.0, 60.0, _start),
    Factor("disturbance.step_ramp", 0.0, 2.0, _key("disturbance.step_ramp")),
    Factor("governor.e_max", 0.7, 1.5, _key("governor.e_max")),
    Factor("beta_dot filter (s)", 0.1, 3.0, _beta, log=True),
    Factor("theta_dot mode", 0.0, 1.0, _beta, values=(1.0, "dirty 0.1")),
    Factor("simulation.dt", 0.005, 0.02, _key("simulation.dt")),
    Factor("path.chi0", -20.0, 0.0, _key("path.chi0")),
    Factor("bounds.speed_floor", 0.05, 0.2, _key("bounds.speed_floor")),
    Factor("gains.k_x x", 0.5, 2.0, _scaled("gains.k_x")),
    Factor("gains.k_theta x", 0.5, 2.0, _scaled("gains.k_theta")),
    Factor("gains.k_u x", 0.5, 2.0, _scaled("gains.k_u")),
    Factor("gains.k_q x", 0.5, 2.0, _scaled("gains.k_q")),
    Factor("ESO omega_o (rad/s)", 5.0, 20.0, _omega),
    Factor("link.sensor_loss", 0.0, 0.6, _key("link.sensor_loss")),
    Factor("link.actuator_loss", 0.0, 0.6, _key("link.actuator_loss")),
    Factor("link quantisation (x base)", 0.0, 50.0, _quant),
    Factor("link.delay", 0.0, 30.0, _delay),
)


def _own_value(sc: Scenario, f: Factor) -> float | None:
    """The factor's value that leaves the scenario as it is (None if none in the range)."""
    probes = {
        "lam1/lam2": lambda: sc.governor.lam1_q / sc.governor.lam2_q,
        "disturbance time constant (s)": lambda: sc.disturbance.tau_q,
        "disturbance band (s)": lambda: sc.disturbance.band,
        "sudden-change start (s)": lambda: sc.disturbance.step_start,
        "beta_dot filter (s)": lambda: sc.gains.beta_filter,
        "ESO omega_o (rad/s)": lambda: sc.gains.k1_q / 2,
        # the steps' common multiple of the base (NaN, so no own value, when they have none)
        "link quantisation (x base)": lambda: _quant_scale(sc),
    }
    if f.values:
        return f.values[0]
    if f.name.endswith(" x"):
        v = 1.0
    elif f.name in probes:
        v = probes[f.name]()
    else:
        section, name = f.name.split(".")
        v = getattr(getattr(sc, section), name)
    return v if min(f.low, f.high) <= v <= max(f.low, f.high) else None


def _quant_scale(sc: Scenario) -> float:
    steps = {k: sc.link.step(k) for k in QUANT_BASE}
    scales = {steps[k] / b for k, b in QUANT_BASE.items()}
    return scales.pop() if len(scales) == 1 else math.nan


def _is_own(sc: Scenario, f: Factor, v: Any) -> bool:
    own = _own_value(sc, f)
    if own is None or isinstance(v, str) or isinstance(own, str):
        return v == own
    return abs(f.to_unit(v) - f.to_unit(own)) <= 1e-9  # the grid's rounding of the own value


def _grid(sc: Scenario, f: Factor, quick: bool, points: int = 5) -> list:
    if f.values:
        return list(f.values)
    xs = [0.0, 1.0] if quick else [i / (points - 1) for i in range(points)]
    vals = [f.from_unit(x) for x in xs]
    own = _own_value(sc, f)
    if own is not None:
        vals.append(own)
    out: list = []
    for v in sorted(vals, key=f.to_unit):  # the own value once, even when rounded differently
        if not out or f.to_unit(v) - f.to_unit(out[-1]) > 1e-9:
            out.append(v)
    return out


def evaluate_cell(sc: Scenario, overrides: dict, seeds: list[int]) -> dict[str, list[int]]:
    """Per claim id, ``[holds, partly, n]`` over ``seeds`` (each a draw of
    :func:`study.experiments.claims.evaluate_draw`); a draw that fails counts in ``n`` only."""
    from study.experiments.claims import HOLDS, PARTLY, evaluate_draw

    counts: dict[str, list[int]] = {}
    errors = 0
    base = sc.with_overrides(overrides)
    for s in seeds:
        try:
            claims = evaluate_draw(base.with_overrides({"disturbance.seed": s}))
        except Exception:  # noqa: BLE001 - a failed draw decides nothing, and is counted
            errors += 1
            continue
        for c in claims:
            k = counts.setdefault(c.id, [0, 0, 0])
            k[0] += c.verdict == HOLDS
            k[1] += c.verdict == PARTLY
            k[2] += 1
    counts["errors"] = [errors, 0, len(seeds)]
    return counts


@dataclass(frozen=True)
class Sensitivity:
    """The claims' rates over every cell, and where each verdict flips.

    Attributes
    ----------
    scenario : str
        The scenario's name.
    quick : bool
        Shortened runs (40 s), factor ends only, no bisection.
    seeds : int
        Draws per cell.
    cells : int
        How many cells ran (grid and bisection).
    table : pandas.DataFrame
        One row per (cell, claim): ``factor``, ``value``, ``own`` (the scenario's value),
        ``stage`` (``grid`` or ``bisection``), ``claim``, ``n``, ``holds``, ``partly``,
        ``rate``, ``ci_low``, ``ci_high``, ``verdict`` (on the rate); ``sensitivity.csv``.
    flips : pandas.DataFrame
        One row per located flip: ``factor``, ``claim``, ``from_verdict`` (on the side of
        the scenario's value) and ``to_verdict``, the bracketing values ``low``, ``high``, the
        flip point ``at`` (their middle) and ``width`` (share of the range); ``flips.csv``.
    c5 : C5Map or None
        C5 over the sudden change (None with ``quick``).
    resolved : Scenario or None
        The scenario every cell varies one value of (``--set`` applied, 40 s with ``quick``):
        ``scenario.toml``.
    """

    scenario: str
    quick: bool
    seeds: int
    cells: int
    table: pd.DataFrame
    flips: pd.DataFrame
    c5: C5Map | None = None
    resolved: Any = field(default=None, repr=False, compare=False)

    @property
    def claims(self) -> list[str]:
        """The claims evaluated, in order (C1..C11, then K1..K3)."""
        ids = {c for c in self.table["claim"] if c != "errors"}
        return sorted(ids, key=lambda c: (c[0] == "K", int(c[1:])))


def _rows(f: Factor, value, own, stage: str, counts: dict) -> list[dict]:
    rows = []
    for cid, (h, pa, n) in counts.items():
        if cid == "errors":
            continue
        lo, hi = wilson(h, n)
        rows.append(
            {
                "factor": f.name,
                "value": value,
                "own": own,
                "stage": stage,
                "claim": cid,
                "n": n,
                "holds": h,
                "partly": pa,
                "rate": h / n if n else math.nan,
                "ci_low": lo,
                "ci_high": hi,
                "verdict": cell_verdict(h, pa, n),
            }
        )
    return rows


@contextlib.contextmanager
def _local_client(workers: int | None):
    """A Dask client on a LocalCluster of ``workers`` processes (at most 4 by default)."""
    from dask.distributed import Client, LocalCluster

    n = workers or min(os.cpu_count() or 1, 4)
    with (
        LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address="127.0.0.1:0",  # a free port (None still takes 8787, warning)
            silence_logs=40,
        ) as cluster,  # fmt: skip
        Client(cluster) as client,
    ):
        yield client


def _gather(futs: list, stage: str, progress: Callable[[str, int, int], None] | None) -> list:
    """The futures' results in their order; ``progress(stage, done, total)`` as each ends."""
    if progress is not None:
        from dask.distributed import as_completed

        progress(stage, 0, len(futs))
        for k, _ in enumerate(as_completed(futs), 1):
            progress(stage, k, len(futs))
    return [f.result() for f in futs]


def _verdicts(counts: dict) -> dict[str, str]:
    return {cid: cell_verdict(*c) for cid, c in counts.items() if cid != "errors"}


def locate_flips(
    factors: list[Factor],
    verdicts: dict[str, dict[Any, dict[str, str]]],
    run: Callable[[list[tuple[Factor, Any]]], tuple[list[dict], list[dict]]],
    say: Callable[[str], None] | None = None,
    precision: float = FLIP_PRECISION,
) -> tuple[list[list], int, list[dict]]:
    """Bisect every flip of ``verdicts`` (factor -> value -> claim -> verdict on the grid).

    For each factor and claim, every pair of neighbouring grid values with different verdicts
    is halved (in the factor's own scale, :meth:`Factor.to_unit`) until it is at most
    ``precision`` of the range wide; all open intervals of a round are evaluated together by
    ``run(points) -> (counts per point, table rows)``. A midpoint with a third verdict splits
    the bracket in two, each bisected on. Returns the brackets ``[factor, claim, x_lo, x_hi,
    verdict_lo, verdict_hi]`` (unit scale), the number of cells run, and their rows.
    """
    brackets = []
    for f in factors:
        vals = sorted(verdicts[f.name], key=f.to_unit)
        for a, b in zip(vals, vals[1:], strict=False):
            va, vb = verdicts[f.name][a], verdicts[f.name][b]
            for cid in va:
                if cid in vb and va[cid] != vb[cid]:
                    brackets.append([f, cid, f.to_unit(a), f.to_unit(b), va[cid], vb[cid]])
    cells, rows, rounds = 0, [], 0
    while True:
        open_ = [br for br in brackets if br[3] - br[2] > precision + 1e-12]
        if not open_:
            break
        rounds += 1
        mids: dict[tuple[str, float], tuple[Factor, float]] = {}
        for br in open_:
            x = 0.5 * (br[2] + br[3])
            mids[(br[0].name, round(x, 12))] = (br[0], br[0].from_unit(x))
        if say:
            say(f"bisection round {rounds}: {len(mids)} cells")
        pts = list(mids.values())
        res, new_rows = run(pts)
        cells += len(pts)
        rows += new_rows
        got = {
            (f.name, round(f.to_unit(v), 12)): _verdicts(c)
            for (f, v), c in zip(pts, res, strict=True)
        }
        for br in open_:
            x = 0.5 * (br[2] + br[3])
            vm = got[(br[0].name, round(x, 12))].get(br[1])
            if vm == br[4]:
                br[2] = x
            elif vm == br[5]:
                br[3] = x
            else:  # a third verdict between: two flips, each bisected on
                brackets.append([br[0], br[1], x, br[3], vm, br[5]])
                br[3], br[5] = x, vm
    return brackets, cells, rows


def run_sensitivity(
    sc: Scenario,
    quick: bool = False,
    workers: int | None = None,
    seeds: int = DEFAULT_SEEDS,
    say: Callable[[str], None] | None = None,
    grid_points: int = DEFAULT_GRID_POINTS,
    progress: Callable[[str, int, int], None] | None = None,
) -> Sensitivity:
    """Evaluate every factor's grid (``grid_points`` evenly over its range, and the
    scenario's value), then bisect every flip, on a Dask LocalCluster.

    ``say`` gets one line as each stage starts; ``progress(stage, cells_done, cells)`` is
    called as each cell of a stage (``grid``, ``bisection 1``, ..., ``C5 map``) finishes.
    """
    if grid_points < 2:
        raise ValueError("grid_points must be >= 2")
    if quick:
        sc = sc.with_overrides({"simulation.duration": 40.0})
    seed_list = [sc.disturbance.seed + i for i in range(seeds)]
    rows: list[dict] = []
    cells = 0
    if say:
        say(f"starting a Dask cluster of {workers or min(os.cpu_count() or 1, 4)} workers")
    with _local_client(workers) as client:
        scattered = client.scatter(sc, broadcast=True)
        stage = {"name": "grid", "round": 0}

        def run(points: list[tuple[Factor, Any]]) -> list[dict]:
            futs = [
                client.submit(evaluate_cell, scattered, f.overrides(sc, v), seed_list, pure=False)
                for f, v in points
            ]
            return _gather(futs, stage["name"], progress)

        def run_rows(points: list[tuple[Factor, Any]]) -> tuple[list[dict], list[dict]]:
            stage["round"] += 1
            stage["name"] = f"bisection {stage['round']}"
            res = run(points)
            out_rows = [r for (f, v), c in zip(points, res, strict=True)
                        for r in _rows(f, v, False, "bisection", c)]  # fmt: skip
            return res, out_rows

        # the grid of every factor, at once
        plan = [(f, v) for f in FACTORS for v in _grid(sc, f, quick, grid_points)]
        if say:
            say(f"{len(plan)} grid cells x {seeds} seeds")
        results = run(plan)
        cells += len(plan)
        verdicts: dict[str, dict[Any, dict[str, str]]] = {}
        for (f, v), counts in zip(plan, results, strict=True):
            own = _is_own(sc, f, v)
            rows += _rows(f, v, own, "grid", counts)
            verdicts.setdefault(f.name, {})[v] = _verdicts(counts)
        brackets, more, extra = locate_flips(
            [f for f in FACTORS if not f.values and not quick], verdicts, run_rows, say
        )
        rows += extra
        cells += more
        c5 = None
        if not quick:
            if say:
                say(f"C5 map: {len(c5_plan(sc))} cells x {seeds} seeds")
            c5 = run_c5_map(sc, seeds, client=client, progress=progress)
    flips = []
    for f, cid, xa, xb, va, vb in brackets:
        own = _own_value(sc, f)
        own_x = f.to_unit(own) if own is not None else -1.0
        frm, to = (va, vb) if own_x <= xa else (vb, va)
        lo, hi = f.from_unit(xa), f.from_unit(xb)
        flips.append(
            {
                "factor": f.name,
                "claim": cid,
                "from_verdict": frm,
                "to_verdict": to,
                "low": lo,
                "high": hi,
                "at": f.from_unit(0.5 * (xa + xb)),
                "width": xb - xa,
            }
        )
    table = pd.DataFrame(rows)
    flip_cols = ["factor", "claim", "from_verdict", "to_verdict", "low", "high", "at", "width"]
    return Sensitivity(
        sc.name, quick, seeds, cells, table, pd.DataFrame(flips, columns=flip_cols), c5, sc
    )


# -- C5 over the sudden change's size, direction, the restoring moment and the window -------
# The step's size as a fraction of each actuator's authority at the path speed (the rule of
# paper.toml: half of the smaller side of the surge bounds, half of tau_q_max), both
# directions, three restoring moments (the least that keeps pitch stable, the scenario's,
# and a stiffer trim) and the window early or late.
C5_FRACTIONS = (0.25, 0.5, 0.75, 1.0)
C5_DIRECTIONS = (1.0, -1.0)  # +1: forward and nose-up as in paper.toml; -1: the opposite
C5_BGW = (1.2, 1.5, 2.5)
C5_STARTS = (20.0, 40.0)


def c5_plan(sc: Scenario) -> list[tuple[dict, dict]]:
    """``(labels, overrides)`` of every C5 cell: fraction x direction x B_G W x window."""
    from study.control.governor import bounds_params, speed_bounds
    from study.experiments.analysis import path_speed

    out = []
    span = sc.disturbance.step_end - sc.disturbance.step_start
    for bgw in C5_BGW:
        for start in C5_STARTS:
            for frac in C5_FRACTIONS:
                for sign in C5_DIRECTIONS:
                    trial = sc.with_overrides({"vehicle.BG_W": bgw})
                    sb = speed_bounds.py_func(bounds_params(trial.bounds), path_speed(trial))
                    b = trial.bounds
                    surge = min(abs(b.tau_u_min), abs(b.tau_u_max))
                    labels = {"fraction": frac, "direction": "+" if sign > 0 else "-",
                              "BG_W": bgw, "start_s": start}  # fmt: skip
                    out.append(
                        (
                            labels,
                            {
                                "vehicle.BG_W": bgw,
                                "disturbance.step_start": start,
                                "disturbance.step_end": start + span,
                                "disturbance.step_u": sign * frac * surge,
                                "disturbance.step_w": 0.0,
                                "disturbance.step_q": float(sign * frac * sb.tau_q_max),
                            },
                        )
                    )
    return out


@dataclass(frozen=True)
class C5Map:
    """C5's hold rate over every cell of :func:`c5_plan` (``table``: ``fraction``,
    ``direction``, ``BG_W``, ``start_s``, ``n``, ``holds``, ``partly``, ``rate``, ``ci_low``,
    ``ci_high``, ``verdict``)."""

    scenario: str
    seeds: int
    table: pd.DataFrame


def run_c5_map(
    sc: Scenario,
    seeds: int = 10,
    workers: int | None = None,
    client=None,
    progress: Callable[[str, int, int], None] | None = None,
) -> C5Map:
    """Evaluate :func:`c5_plan` over ``seeds`` seeds each (on ``client`` or a new cluster);
    ``progress("C5 map", cells_done, cells)`` as each cell finishes."""
    plan = c5_plan(sc)
    seed_list = [sc.disturbance.seed + i for i in range(seeds)]

    def go(cl) -> list[dict]:
        scattered = cl.scatter(sc, broadcast=True)
        futs = [cl.submit(evaluate_cell, scattered, o, seed_list, pure=False) for _, o in plan]
        return _gather(futs, "C5 map", progress)

    if client is not None:
        results = go(client)
    else:
        with _local_client(workers) as cl:
            results = go(cl)
    rows = []
    for (labels, _), counts in zip(plan, results, strict=True):
        h, pa, n_ = counts.get("C5", [0, 0, 0])
        lo, hi = wilson(h, n_)
        rows.append({**labels, "n": n_, "holds": h, "partly": pa,
                     "rate": h / n_ if n_ else math.nan, "ci_low": lo, "ci_high": hi,
                     "verdict": cell_verdict(h, pa, n_)})  # fmt: skip
    return C5Map(sc.name, seeds, pd.DataFrame(rows))
