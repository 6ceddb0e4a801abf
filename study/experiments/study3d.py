"""The 3-D study: the paper's claims, carried to 6 DOF, as rates over seeds and set-ups.

A *draw* is one set-up of a shipped 3-D scenario (:mod:`study.model.scenario3d`): a fresh
disturbance seed, the start moved from the scenario's by a normal offset in each axis (standard
deviation :data:`START_SPREAD_M`, clipped to three of them) and a heading offset uniform in
+-:data:`HEADING_SPREAD_RAD`, and the current drawn anew, uniform in direction, its speed
uniform up to :data:`CURRENT_MAX`. None of these starts or currents is in a shipped file. Every
draw runs the four 3-D controllers (``proposed``, ``eso``, ``pi``, ``alos``) on Dask, the first
:data:`MPC_DRAWS` of each scenario the 3-D MPC (:mod:`study.control.mpc3d`) too, and each
claim is decided per draw by the rule beside it in :data:`CLAIMS3D`; a claim's verdict is the
verdict on its rate over the draws (:data:`study.experiments.claims.RATE_RULE`, Wilson 95 %
intervals), as in the vertical plane.

The claims are those of the vertical-plane study that have a 3-D meaning (C1-C9, the checks
K1, K2 and the energy bound; not C10, which the loop-speed figure answers once rather than per
draw, the compiled 3-D loop having no per-period clock, nor C11, whose Theorem 1 bound is the
vertical plane's), plus A1, the LOS guidance against ALOS (Fossen and
Aguiar 2024), the 3-D baseline guidance, and M1-M3, the proposed controller against the MPC
(on the draws that ran it). The band is the scenario's ``simulation.band``; the
tolerances are the vertical plane's (``EXCESS_TOL``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from study.experiments.claims import (
    FAILS,
    HOLDS,
    PARTLY,
    ClaimInfo,
    Kind,
    family_z,
    rate_verdict,
    wilson,
)
from study.model.scenario import load_scenario
from study.model.scenario3d import Scenario3D

__all__ = [
    "CLAIMS3D",
    "SIXDOF_CLAIMS",
    "CONTROLLERS",
    "CURRENT_MAX",
    "DECIDING",
    "Draw3D",
    "MPC",
    "MPC_DRAWS",
    "Study3D",
    "decide_draw",
    "draw_setups",
    "run_figures3d",
    "run_study3d",
]

CONTROLLERS = ("proposed", "eso", "pi", "alos")
START_SPREAD_M = 3.0  # m: about two body lengths in each axis
HEADING_SPREAD_RAD = 0.6  # rad, 34 deg either side of the scenario's start heading
CURRENT_MAX = 0.3  # m/s: a fifth of the cruise speed, a strong coastal current
EXCESS_TOL = 1e-6  # a bound is broken by more than rounding (the vertical study's)
LAST = 0.2  # the share of the run the steady figures are taken over


def _claim(cid: str, kind: Kind, text: str) -> ClaimInfo:
    return ClaimInfo(cid, kind, text, text)


# the 6-DOF claims: each text is its rule (decide_draw); a check holds by construction
SIXDOF_CLAIMS: tuple[ClaimInfo, ...] = (
    _claim(
        "C1",
        Kind.CLAIM,
        "the proposed controller enters the band and stays (partly: ends within 2 bands)",
    ),
    _claim(
        "C2",
        Kind.CLAIM,
        "its largest error over the last 20 % is <= a fifth of the band (partly: <= the band)",
    ),
    _claim(
        "C3",
        Kind.CLAIM,
        "the ESO estimates sigma accurately: RMS(sigma_hat - sigma) from 5 s is <= 0.2 of "
        "sigma's standard deviation in every channel (partly: 0.5)",
    ),
    _claim(
        "C4", Kind.CLAIM, "without the governor the guidance commands break the speed bounds (20)"
    ),
    _claim(
        "C5",
        Kind.CLAIM,
        "in the sudden-change window the ESO law breaks (4) and a constraint moves the "
        "governor's answer (partly: one of the two)",
    ),
    _claim(
        "C6",
        Kind.CLAIM,
        "ESO-based and PI enter the band before the proposed (partly: one of them)",
    ),
    _claim("C7", Kind.CLAIM, "ESO-based has a smaller IAE of the error than PI"),
    _claim(
        "C8",
        Kind.CLAIM,
        "the three LOS controllers' RMS errors over the last 20 % differ by <= 1 % of the "
        "largest error (partly: 5 %)",
    ),
    _claim("C9", Kind.CLAIM, "ESO-based and PI demand inputs outside (4) (partly: one of them)"),
    _claim("K1", Kind.CHECK, "the governor's output keeps the speed bounds (20) in every period"),
    _claim("K2", Kind.CHECK, "the proposed controller's inputs stay inside (4) in every period"),
    _claim(
        "E",
        Kind.CHECK,
        "the proposed controller's reference stays inside the energy ellipse in every period",
    ),
    _claim("A1", Kind.CLAIM, "the proposed LOS controller ends closer to the path than ALOS"),
    # M1-M3: on the draws that run the MPC too (the first mpc_draws of each scenario)
    _claim("M1", Kind.CLAIM, "the MPC enters the band and stays (partly: ends within 2 bands)"),
    _claim("M2", Kind.CLAIM, "the proposed controller enters the band no later than the MPC"),
    _claim(
        "M3",
        Kind.CLAIM,
        "the proposed controller's RMS error over the last 20 % is <= the MPC's (partly: "
        "<= twice it)",
    ),
)
# a claim's words by id (a view of SIXDOF_CLAIMS)
CLAIMS3D: dict[str, str] = {c.id: c.text for c in SIXDOF_CLAIMS}
MPC = "mpc"  # the 3-D MPC (study.control.mpc3d), on the first mpc_draws draws
# draws per scenario that run the MPC: its 200 s run takes about 20 s of wall time (the Python
# loop, CasADi and HPIPM), a compiled run 0.1-0.3 s
MPC_DRAWS = 20


@dataclass(frozen=True)
class Draw3D:
    """One set-up: the scenario moved and reseeded (see the module docstring)."""

    scenario: str
    index: int
    seed: int
    dx: float
    dy: float
    dz: float
    dpsi: float
    current_north: float
    current_east: float


@dataclass(frozen=True)
class Study3D:
    """The 3-D claims over draws.

    Attributes
    ----------
    draws : tuple of Draw3D
    runs : pandas.DataFrame
        One row per (draw, controller): the draw's fields, ``controller``, the run's
        :class:`~study.sim.loop3d.Summary3D` fields, ``iae``, ``rms_last20``, ``max_last20``,
        ``max_error``, ``commands_excess`` and ``reference_excess`` (beyond (20)) and
        ``wall_s``.
    claims : pandas.DataFrame
        One row per (scenario, claim): ``holds``, ``partly``, ``fails``, ``n``, ``rate``,
        ``ci_low``, ``ci_high``, ``verdict``.
    """

    draws: tuple[Draw3D, ...]
    runs: pd.DataFrame
    claims: pd.DataFrame


def draw_setups(scenario: str, n: int, seed: int = 0) -> tuple[Draw3D, ...]:
    """``n`` seeded draws of ``scenario``'s set-up (the first one's seed is ``seed``)."""
    rng = np.random.default_rng((seed, sum(scenario.encode())))
    out = []
    for i in range(n):
        off = np.clip(rng.normal(0.0, START_SPREAD_M, 3), -3 * START_SPREAD_M, 3 * START_SPREAD_M)
        direction = rng.uniform(0.0, 2 * math.pi)
        speed = rng.uniform(0.0, CURRENT_MAX)
        out.append(
            Draw3D(
                scenario=scenario,
                index=i,
                seed=seed + 1000 + i,  # not the shipped runs' seed 0
                dx=float(off[0]),
                dy=float(off[1]),
                dz=float(off[2]),
                dpsi=float(rng.uniform(-HEADING_SPREAD_RAD, HEADING_SPREAD_RAD)),
                current_north=float(speed * math.cos(direction)),
                current_east=float(speed * math.sin(direction)),
            )
        )
    return tuple(out)


def apply_draw(sc: Scenario3D, d: Draw3D, duration: float | None = None) -> Scenario3D:
    """The scenario of draw ``d`` (``duration`` shortens the run)."""
    i0 = sc.initial
    initial = dataclasses.replace(
        i0, x=i0.x + d.dx, y=i0.y + d.dy, z=i0.z + d.dz, psi=i0.psi + d.dpsi, s0=math.nan
    )
    current = dataclasses.replace(sc.current, north=d.current_north, east=d.current_east)
    out = dataclasses.replace(sc, initial=initial, current=current)
    if duration is not None:
        out = dataclasses.replace(
            out, simulation=dataclasses.replace(sc.simulation, duration=duration)
        )
    return out


def _run_row(sc: Scenario3D, d: Draw3D, controller: str) -> dict:
    """One run of one draw, as a row of :attr:`Study3D.runs`."""
    from study.sim.loop3d import simulate3d

    run = simulate3d(sc, controller, seed=d.seed)
    return {**dataclasses.asdict(d), "controller": controller} | run_figures3d(sc, run)


def run_figures3d(sc: Scenario3D, run) -> dict:
    """The figures of one run (a :class:`~study.sim.run.Run` of ``sc``) that
    :func:`decide_draw` reads: its :class:`~study.sim.loop3d.Summary3D` fields, ``iae``,
    ``rms_last20``, ``max_last20``, ``max_error``, ``commands_excess``, ``reference_excess``
    (beyond (20)), ``moment_excess`` (beyond (4)), ``duration_s`` and ``wall_s`` (the
    campaign's rows hold them too)."""
    log = run.log
    t = log["t"].to_numpy()
    err = np.sqrt(log["x_e"] ** 2 + log["y_e"] ** 2 + log["z_e"] ** 2).to_numpy()
    last = t >= t[-1] * (1 - LAST) if t.size else np.zeros(0, bool)
    dt = sc.simulation.dt
    b = sc.bounds

    def beyond(u, q, r) -> float:  # the largest excess over (20), in the units of each
        u, q, r = (np.asarray(v, float) for v in (u, q, r))
        return float(
            max(
                np.max(np.maximum(b.u_lower - u, u - b.u_upper), initial=0.0),
                np.max(np.abs(q) - b.q_max, initial=0.0),
                np.max(np.abs(r) - b.r_max, initial=0.0),
            )
        )

    # C3: the ESO's estimates against what they estimate, sigma = v' - tau / m per channel
    # (12) with the nominal masses, v' by forward differences of the plant's speeds over
    # ground (the period's mean; the inputs applied, which are the ones sent under a perfect
    # link), from 5 s (the vertical study's onset) to the end
    masses = (sc.nominal.m_u, sc.nominal.m_q, sc.nominal.m_r)
    after = t[:-1] >= 5.0
    rel = []
    for ch, m in zip("uqr", masses, strict=True):
        v = log[ch].to_numpy()
        sigma = np.diff(v) / dt - log[f"tau_{ch}_applied"].to_numpy()[:-1] / m
        miss = log[f"sigma_{ch}_hat"].to_numpy()[:-1] - sigma
        spread = float(np.std(sigma[after])) if after.any() else 0.0
        rel.append(float(np.sqrt(np.mean(miss[after] ** 2))) / spread if spread > 0 else math.inf)
    # C5: in the sudden-change window, the demand beyond (4) and how far a constraint moved
    # the governor's answer from (22n)'s unconstrained minimiser (lam1 c + lam2 v) / (lam1 +
    # lam2) per channel (v the measurement the governor used); NaN outside the run
    d = sc.disturbance
    win = ((t >= d.step_start) & (t < d.step_end)) if t.size else np.zeros(0, bool)
    gv = sc.governor
    moved = math.nan
    if win.any() and run.controller == "proposed":
        moved = 0.0
        for ch, l1, l2 in (("u", gv.lam1_u, gv.lam2_u), ("q", gv.lam1_q, gv.lam2_q),
                           ("r", gv.lam1_r, gv.lam2_r)):  # fmt: skip
            free = (l1 * log[f"{ch}_c"] + l2 * log[f"{ch}_m"]) / (l1 + l2)
            moved = max(moved, float((log[f"{ch}_o"] - free).abs()[win].max()))
    w = log[win]
    win_excess = (
        float(
            max(
                np.max((w["tau_q"].abs() - w["tau_q_max"]).to_numpy(), initial=0.0),
                np.max((w["tau_r"].abs() - w["tau_r_max"]).to_numpy(), initial=0.0),
                np.max((w["tau_u"] - w["tau_u_max"]).to_numpy(), initial=0.0),
                np.max((w["tau_u_min"] - w["tau_u"]).to_numpy(), initial=0.0),
            )
        )
        if win.any()
        else math.nan
    )
    row = dataclasses.asdict(run.summary)
    row |= {
        "eso_error_rel": max(rel) if rel else math.nan,
        "window_excess": win_excess,
        "window_moved": moved,
        "iae": float(np.sum(err) * dt),
        "rms_last20": float(np.sqrt(np.mean(err[last] ** 2))) if last.any() else math.nan,
        "max_last20": float(err[last].max()) if last.any() else math.nan,
        "max_error": float(err.max()) if err.size else math.nan,
        "commands_excess": beyond(log["u_c"], log["q_c"], log["r_c"]),
        "reference_excess": beyond(log["u_o"], log["q_o"], log["r_o"]),
        # N m: the largest pitch or yaw demand beyond (4) at the plant's speed (0: none)
        "moment_excess": float(
            max(
                np.max((log["tau_q"].abs() - log["tau_q_max"]).to_numpy(), initial=0.0),
                np.max((log["tau_r"].abs() - log["tau_r_max"]).to_numpy(), initial=0.0),
            )
        ),
        "duration_s": sc.simulation.duration,
        "wall_s": run.wall_s,
    }
    if "mpc_feedback_time_s" in log:  # the MPC's per-period figures (study.control.mpc3d)
        row |= {
            "mpc_feedback_p50_s": float(log["mpc_feedback_time_s"].median()),
            "mpc_prep_p50_s": float(log["mpc_prep_time_s"].median()),
            "mpc_solved": float((log["mpc_status"] == 200).mean()),
        }
    return row


# the controllers whose runs decide_draw reads (a draw without one of them is not decided)
DECIDING = ("proposed", "eso", "pi", "alos")


def decide_draw(rows: dict[str, dict], band: float) -> dict[str, str]:
    """The claims of :data:`CLAIMS3D` on one draw, from its runs' rows (by controller)."""
    p, e, pi, a = rows["proposed"], rows["eso"], rows["pi"], rows["alos"]

    def t_band(r: dict) -> float:
        return r["time_to_band"] if not math.isnan(r["time_to_band"]) else math.inf

    out = {}
    out["C1"] = (
        HOLDS if math.isfinite(t_band(p)) else PARTLY if p["final_error"] <= 2 * band else FAILS
    )
    out["C2"] = (
        HOLDS if p["max_last20"] <= band / 5 else PARTLY if p["max_last20"] <= band else FAILS
    )
    rel = p["eso_error_rel"]
    out["C3"] = HOLDS if rel <= 0.2 else PARTLY if rel <= 0.5 else FAILS
    out["C4"] = HOLDS if p["commands_excess"] > EXCESS_TOL else FAILS
    if not math.isnan(e["window_excess"]):  # undecided on a run that ends before the window
        need = e["window_excess"] > EXCESS_TOL
        moved = p["window_moved"] > 1e-6
        out["C5"] = HOLDS if need and moved else PARTLY if need or moved else FAILS
    faster = [t_band(e) < t_band(p), t_band(pi) < t_band(p)]
    out["C6"] = HOLDS if all(faster) else PARTLY if any(faster) else FAILS
    out["C7"] = HOLDS if e["iae"] < pi["iae"] else FAILS
    rms = [p["rms_last20"], e["rms_last20"], pi["rms_last20"]]
    height = max(p["max_error"], e["max_error"], pi["max_error"])
    spread = (max(rms) - min(rms)) / height if height > 0 else 0.0
    out["C8"] = HOLDS if spread <= 0.01 else PARTLY if spread <= 0.05 else FAILS
    broke = [e["inputs_kept"] < 1.0, pi["inputs_kept"] < 1.0]
    out["C9"] = HOLDS if all(broke) else PARTLY if any(broke) else FAILS
    out["K1"] = HOLDS if p["reference_excess"] <= EXCESS_TOL else FAILS
    out["K2"] = HOLDS if p["inputs_kept"] == 1.0 else FAILS
    out["E"] = HOLDS if p["energy_kept"] == 1.0 else FAILS
    out["A1"] = HOLDS if p["final_error"] < a["final_error"] else FAILS
    mp = rows.get(MPC)
    if mp is not None:  # only on the draws that ran the MPC
        out["M1"] = (
            HOLDS
            if math.isfinite(t_band(mp))
            else PARTLY
            if mp["final_error"] <= 2 * band
            else FAILS
        )
        out["M2"] = HOLDS if t_band(p) <= t_band(mp) else FAILS
        ratio = p["rms_last20"] / mp["rms_last20"] if mp["rms_last20"] > 0 else math.inf
        out["M3"] = HOLDS if ratio <= 1.0 else PARTLY if ratio <= 2.0 else FAILS
    return out


def _claims_table(runs: pd.DataFrame, bands: dict[str, float]) -> pd.DataFrame:
    rows = []
    for scen, g in runs.groupby("scenario", sort=True):
        verdicts = [
            decide_draw({r["controller"]: r for r in dg.to_dict("records")}, bands[scen])
            for _, dg in g.groupby("index", sort=True)
            if set(dg["controller"]) >= set(CONTROLLERS)
        ]
        for cid in CLAIMS3D:
            vs = [v[cid] for v in verdicts if cid in v]  # the M claims: MPC draws only
            h, pa, n = vs.count(HOLDS), vs.count(PARTLY), len(vs)
            z = family_z(len(CLAIMS3D))  # the 3-D claims and checks: one family
            lo, hi = wilson(h, n, z)  # the verdict's own interval
            rows.append(
                {
                    "scenario": scen,
                    "claim": cid,
                    "text": CLAIMS3D[cid],
                    "holds": h,
                    "partly": pa,
                    "fails": vs.count(FAILS),
                    "n": n,
                    "rate": h / n if n else math.nan,
                    "ci_low": lo,
                    "ci_high": hi,
                    "verdict": rate_verdict(h, pa, n, z),
                    "z": z,
                }
            )
    return pd.DataFrame(rows)


def run_study3d(
    scenarios: Sequence[str] = ("helix-3d", "survey-3d"),
    draws: int = 20,
    seed: int = 0,
    duration: float | None = None,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    overrides: Mapping[str, Any] | None = None,
    mpc_draws: int = MPC_DRAWS,
) -> Study3D:
    """Every draw of every scenario with the four controllers, on a Dask LocalCluster, and
    the MPC on the first ``mpc_draws`` draws of each scenario (0: none).

    ``duration`` shortens every run (the quick report's 60 s); ``progress(done, total)`` is
    called as runs finish; ``overrides`` (dotted keys, ``claims --set``) change every
    scenario before its draws move the start and replace the current.
    """
    from dask.distributed import as_completed

    from study.experiments.sensitivity import _local_client

    base = {name: load_scenario(name, overrides) for name in scenarios}
    all_draws = tuple(d for name in scenarios for d in draw_setups(name, draws, seed))
    jobs = [
        (apply_draw(base[d.scenario], d, duration), d, c)
        for d in all_draws
        for c in (*CONTROLLERS, MPC)
        if c != MPC or d.index < mpc_draws
    ]
    rows = []
    with _local_client(workers) as client:
        futs = [client.submit(_run_row, sc, d, c, pure=False) for sc, d, c in jobs]
        for i, fut in enumerate(as_completed(futs), 1):
            rows.append(fut.result())
            if progress is not None:
                progress(i, len(futs))
    runs = (
        pd.DataFrame(rows).sort_values(["scenario", "index", "controller"]).reset_index(drop=True)
    )
    bands = {name: sc.simulation.band for name, sc in base.items()}
    return Study3D(all_draws, runs, _claims_table(runs, bands))
