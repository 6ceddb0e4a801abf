"""``auv-study sensitivity``: which conclusions hinge on which choice the paper leaves open.

One at a time, each choice moves over a stated range while everything else stays at the
scenario's values; for each value the proposed, ESO-based and PI controllers run and the claims
C1-C12 are decided by the same rules as the report's (:mod:`study.experiments.claims`). A verdict
that differs from the one at the scenario's own value is a flip. The evaluations run on Dask
(a LocalCluster here).

The choices and their ranges (each range brackets the scenario's value and says why):

* ``lam1/lam2``: the governor's weight ratio, a hidden gain on the kinetic loops (0.3 to 10;
  10 was the project's earlier choice);
* ``vehicle.BG_W``: the restoring moment, from the least that keeps pitch stable (1.2 N m) to
  REMUS's own 5.86 N m;
* ``vehicle.M_qq``: the two values in public copies of Prestero's table;
* ``vehicle.Z_uq``: the corrected heave term (25.3) against the earlier 31.4;
* ``disturbance intensity``: the three sigmas times 0, 1, 2, 4;
* ``disturbance time constant``: the Gauss-Markov correlation time, 2 to 30 s;
* ``disturbance band``: first-order (0) against band-limited (2 s);
* ``sudden-change size``: the 20-30 s steps times 0, 0.5, 1, 2;
* ``disturbance.step_ramp``: the sudden changes' raised-cosine onset and offset, from the hard
  step (0) to 2 s;
* ``governor.e_max``: 0.7 J (binds at cruise) to 1.5 J (the earlier value: never binds);
* ``beta_dot filter``: 0.1 to 3 s, and the earlier dirty derivative of theta_c;
* ``dt``: 5 to 20 ms;
* ``disturbance seed``: five realisations.

:func:`run_sensitivity` returns a :class:`Sensitivity` (data only);
:mod:`study.report.sensitivity` writes and renders it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pandas as pd

from study.model.scenario import Scenario

__all__ = ["CHOICES", "Sensitivity", "evaluate", "flip_table", "run_sensitivity", "variants"]

# (choice, label, value -> overrides) with the values run; quick runs keep the first and last
# value of each range and the scenario's own.
CHOICES: list[tuple[str, list]] = [
    ("lam1/lam2", [0.3, 1.0, 3.0, 10.0]),
    ("vehicle.BG_W", [1.2, 1.5, 2.0, 2.5, 5.86]),
    ("vehicle.M_qq", [-9.4, -188.0]),
    ("vehicle.Z_uq", [25.3, 31.4]),
    ("disturbance intensity x", [0.0, 1.0, 2.0, 4.0]),
    ("disturbance time constant (s)", [2.0, 10.0, 30.0]),
    ("disturbance band (s)", [0.0, 2.0]),
    ("sudden-change size x", [0.0, 0.5, 1.0, 2.0]),
    ("disturbance.step_ramp", [0.0, 0.1, 0.5, 1.0, 2.0]),
    ("governor.e_max", [0.7, 0.85, 1.0, 1.5]),
    ("beta_dot filter (s)", [0.1, 0.3, 1.0, 3.0, "dirty 0.1"]),
    ("simulation.dt", [0.005, 0.01, 0.02]),
    ("disturbance.seed", [2019, 1, 2, 3, 4]),
]


def _overrides(sc: Scenario, choice: str, value: Any) -> dict[str, Any]:
    d = sc.disturbance
    if choice == "lam1/lam2":
        return {
            "governor.lam1_u": value,
            "governor.lam2_u": 1.0,
            "governor.lam1_q": value,
            "governor.lam2_q": 1.0,
        }
    if choice == "disturbance intensity x":
        return {
            f"disturbance.{k}": getattr(d, k) * value for k in ("sigma_u", "sigma_w", "sigma_q")
        }
    if choice == "disturbance time constant (s)":
        return {"disturbance.tau_u": value, "disturbance.tau_w": value, "disturbance.tau_q": value}
    if choice == "disturbance band (s)":
        return {"disturbance.band": value}
    if choice == "sudden-change size x":
        return {
            "disturbance.step_u": d.step_u * value,
            "disturbance.step_w": d.step_w * value,
            "disturbance.step_q": d.step_q * value,
        }
    if choice == "beta_dot filter (s)":
        if isinstance(value, str):
            return {"gains.theta_dot_mode": "dirty", "gains.theta_dot_filter": 0.1}
        return {"gains.theta_dot_mode": "analytic", "gains.beta_filter": value}
    return {choice: value}


def _default_value(sc: Scenario, choice: str, values: list) -> Any:
    """The value among ``values`` that is the scenario's own (None if none is)."""
    for v in values:
        ov = _overrides(sc, choice, v)
        try:
            if sc.with_overrides(ov) == sc:
                return v
        except ValueError:
            continue
    return None


def variants(sc: Scenario, quick: bool) -> list[tuple[str, Any, bool, dict]]:
    """``(choice, value, is_scenario_value, overrides)`` of every evaluation."""
    out = []
    for choice, values in CHOICES:
        default = _default_value(sc, choice, values)
        vals = (
            values
            if not quick
            else list(
                dict.fromkeys([values[0], *([default] if default is not None else []), values[-1]])
            )
        )
        for v in vals:
            out.append((choice, v, v == default, _overrides(sc, choice, v)))
    return out


def evaluate(sc: Scenario, duration: float | None = None) -> list[dict]:
    """The claims of one scenario variant: one row per claim (verdict and figure)."""
    from study.experiments import analysis as an
    from study.experiments.claims import evaluate_claims
    from study.sim.metrics import summarise_run
    from study.sim.simulate import simulate

    if duration is not None:
        sc = sc.with_overrides({"simulation.duration": duration})
    runs = {c: simulate(sc, c) for c in ("proposed", "eso", "pi")}
    summaries = {c: summarise_run(r) for c, r in runs.items()}
    g = sc.gains
    channels = {
        ch: {**an.guideline(k1, k2, k), "gain": k}
        for ch, (k1, k2, k) in {"u": (g.k1_u, g.k2_u, g.k_u), "q": (g.k1_q, g.k2_q, g.k_q)}.items()
    }
    analysis = {"channels": channels}
    try:
        analysis["theorem1"] = an.theorem1_check(sc, runs["proposed"].log)
    except (ValueError, FloatingPointError):
        pass
    return [
        {"claim": c.id, "verdict": c.verdict, "figure": c.figure}
        for c in evaluate_claims(summaries, analysis)
    ]


def _task(
    sc: Scenario, choice: str, value: Any, default: bool, overrides: dict, duration: float | None
) -> list[dict]:
    try:
        rows = evaluate(sc.with_overrides(overrides), duration)
    except Exception as exc:  # noqa: BLE001 - a failed variant is a row, not a dead study
        rows = [{"claim": "all", "verdict": "error", "figure": f"{type(exc).__name__}: {exc}"}]
    return [{"choice": choice, "value": str(value), "scenario_value": default, **r} for r in rows]


@dataclass(frozen=True)
class Sensitivity:
    """The claims' verdicts over every variant, and the flips.

    Attributes
    ----------
    scenario : str
        The scenario's name.
    quick : bool
        Shortened runs (40 s) and three values per choice.
    variants : int
        How many variants ran.
    table : pandas.DataFrame
        One row per (variant, claim): ``choice``, ``value`` (as text), ``scenario_value``
        (the scenario's own value), ``claim``, ``verdict``, ``figure`` (a failed variant is one
        row, claim ``all``, verdict ``error``); ``sensitivity.csv``.
    flips : pandas.DataFrame
        :func:`flip_table` of ``table``; ``flips.csv``.
    """

    scenario: str
    quick: bool
    variants: int
    table: pd.DataFrame
    flips: pd.DataFrame

    @property
    def claims(self) -> list[str]:
        """The claims evaluated, in order (C1, C2, ...)."""
        return sorted({c for c in self.table["claim"] if c != "all"}, key=lambda c: int(c[1:]))


def run_sensitivity(sc: Scenario, quick: bool = False, workers: int | None = None) -> Sensitivity:
    """Run every variant on a Dask LocalCluster (``workers`` processes, at most 4 by default)."""
    import os

    from dask.distributed import Client, LocalCluster

    duration = 40.0 if quick else None
    plan = variants(sc, quick)
    n = workers or min(os.cpu_count() or 1, 4)
    with (
        LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=40,
        ) as cluster,
        Client(cluster) as client,
    ):
        futures = [
            client.submit(_task, sc, c, v, d, o, duration, pure=False) for c, v, d, o in plan
        ]
        rows = [r for f in futures for r in f.result()]
    table = pd.DataFrame(rows)
    return Sensitivity(sc.name, quick, len(plan), table, flip_table(table))


def flip_table(table: pd.DataFrame) -> pd.DataFrame:
    """Per (choice, claim): the verdict at the scenario's value, and the values that flip it."""
    rows = []
    for (choice, claim), g in table.groupby(["choice", "claim"], sort=False):
        if claim == "all":
            continue
        base = g[g["scenario_value"]]
        ref = base["verdict"].iloc[0] if len(base) else g["verdict"].iloc[0]
        other = g[g["verdict"] != ref]
        flips = [f"{v}: {vd}" for v, vd in zip(other["value"], other["verdict"], strict=True)]
        short = [
            f"{v}→{vd[0].upper()}" for v, vd in zip(other["value"], other["verdict"], strict=True)
        ]
        cell = ref[0].upper() + (" ↯ " + ", ".join(short) if short else "")
        rows.append(
            {
                "choice": choice,
                "claim": claim,
                "scenario_verdict": ref,
                "flips": len(flips),
                "flip_values": "; ".join(flips),
                "cell": cell,
            }
        )
    return pd.DataFrame(rows)
