"""Figures of one closed-loop run: tracking, bound violations, ESO accuracy, actuator realism,
control time, governor figures. Pure functions of a :class:`~study.sim.simulate.Run`.

Windows come from the scenario: the transient is ``t < TRANSIENT_END``; the sudden-change window
is ``[disturbance.step_start, disturbance.step_end)``; the steady part, where actuator realism is
measured, starts after both.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from study.control.governor import GovernorStatus, kinetic_energy
from study.sim.summary import RunSummary
from study.sim.timing import control_time_stats

__all__ = [
    "BAND",
    "EXCESS_TOL",
    "HF_CUTOFF_HZ",
    "actuator_realism",
    "error_norm",
    "excess",
    "jsonable",
    "summarise_run",
]

# Error-norm band for "time to enter" (m and rad mixed, as in the paper's Fig. 7 norm).
BAND = 0.05
# Steps before this time are the ESO's own transient (it settles in about 0.6 s at
# omega_o = 10 rad/s; the loop takes longer).
ESO_SETTLE = 5.0
TRANSIENT_END = 10.0  # s
# "Settled" in the transient (claim C6): the first time ||e|| enters the band and stays in it
# for this long, before the sudden-change window. 2 s is about a tenth of the pitch period
# (17 s): a pass through the band on the way to an overshoot does not count.
SETTLE_HOLD_S = 2.0
# The ESO's lag at a sudden change is the shift that best aligns sigma_hat with sigma, searched
# up to this far (the ESO's time constant is 1/omega_o = 0.1 s at the paper's gains).
LAG_SEARCH_S = 2.0
# Error energy "at a step": within this long after an onset or offset of a sudden change.
NEAR_STEP_S = 1.0
# An input or speed beyond its bound by more than this counts as a violation (rounding of the
# governor's answer is at 1e-15).
EXCESS_TOL = 1e-6
# A fin or thruster does not follow command content above about 1 Hz: power there is chatter.
HF_CUTOFF_HZ = 1.0
# An input within this fraction of its admissible range from a bound sits on the bound.
AT_BOUND = 1e-3


def error_norm(x_e: np.ndarray, z_e: np.ndarray, theta_e: np.ndarray) -> np.ndarray:
    """``||e|| = sqrt(x_e^2 + z_e^2 + theta_e^2)`` of the paper's Fig. 7 (m and rad mixed)."""
    return np.sqrt(x_e * x_e + z_e * z_e + theta_e * theta_e)


def excess(v: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """How far v lies outside [lo, hi] (0 inside)."""
    return np.maximum(0.0, np.maximum(v - hi, lo - v))


def _violations(exc: np.ndarray, mask: np.ndarray, dt: float) -> dict:
    e = exc[mask]
    n = int((e > EXCESS_TOL).sum())
    return {"count": n, "largest": float(e.max()) if e.size else 0.0, "duration_s": n * dt}


def actuator_realism(tau: np.ndarray, lo: np.ndarray, hi: np.ndarray, dt: float) -> dict:
    """Chatter and saturation of one input over a stretch of a run.

    ``rms_above_1hz`` (Parseval over the FFT of the mean-removed signal), its share of the
    signal's power, the RMS slew rate, and the share of steps on (or beyond) a bound.
    """
    if tau.size < 8:
        return {"rms_above_1hz": 0.0, "hf_power_share": 0.0, "rms_slew": 0.0, "at_bound_share": 0.0}
    x = tau - tau.mean()
    X = np.fft.rfft(x)
    f = np.fft.rfftfreq(x.size, dt)
    power = np.abs(X) ** 2
    power[1:] *= 2.0  # one-sided spectrum
    if x.size % 2 == 0:
        power[-1] /= 2.0
    power /= x.size**2
    total = float(power.sum())
    hf = float(power[f > HF_CUTOFF_HZ].sum())
    near = AT_BOUND * (hi - lo)
    at_bound = (tau >= hi - near) | (tau <= lo + near)
    return {
        "rms_above_1hz": math.sqrt(hf),
        "hf_power_share": hf / total if total > 0 else 0.0,
        "rms_slew": float(np.sqrt(np.mean((np.diff(tau) / dt) ** 2))),
        "at_bound_share": float(at_bound.mean()),
    }


def settle_time(t: np.ndarray, norm: np.ndarray, before: float, hold: float = SETTLE_HOLD_S):
    """The first time ``t0 < before`` from which ``norm <= BAND`` holds for ``hold`` seconds
    (None if there is none): the transient's settling time, blind to what follows ``before``."""
    inside = (norm <= BAND).astype(np.int64)
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    k = max(1, int(round(hold / dt)))
    if t.size < k:
        return None
    # a window of k samples starting at i lies inside when its count of inside samples is k
    c = np.concatenate(([0], np.cumsum(inside)))
    full = (c[k:] - c[:-k]) == k
    ok = np.nonzero(full & (t[: full.size] < before))[0]
    return float(t[ok[0]]) if ok.size else None


def _tracking(t: np.ndarray, cols: dict, dt: float, before: float) -> dict:
    out: dict[str, Any] = {}
    n = t.size
    tail = slice(int(0.8 * n), n)
    for c in ("x_e", "z_e", "theta_e"):
        e = cols[c]
        out[c] = {
            "iae": float(np.abs(e).sum() * dt),
            "rms": float(np.sqrt(np.mean(e * e))),
            "rms_last20": float(np.sqrt(np.mean(e[tail] ** 2))),
        }
    norm = error_norm(cols["x_e"], cols["z_e"], cols["theta_e"])
    out["norm_iae"] = float(norm.sum() * dt)
    out["norm_max"] = float(norm.max())
    out["final_norm"] = float(norm[-1])
    out["norm_max_last20"] = float(norm[tail].max())
    out["norm_rms_last20"] = float(np.sqrt(np.mean(norm[tail] ** 2)))
    outside = np.nonzero(norm > BAND)[0]
    if outside.size == 0:
        enter = 0.0
    elif outside[-1] == n - 1:
        enter = None
    else:
        enter = float(t[outside[-1] + 1])
    out["band"] = BAND
    out["time_to_band_s"] = enter
    # C6 reads the transient itself: the first entry into the band (no hold, no cutoff) and
    # the IAE of ||e|| before the sudden-change window
    first = np.nonzero(norm <= BAND)[0]
    out["first_band_s"] = float(t[first[0]]) if first.size else None
    out["transient_iae"] = float(norm[t < before].sum() * dt)
    out["settle_transient_s"] = settle_time(t, norm, before)
    return out


def _lag(t: np.ndarray, s: np.ndarray, sh: np.ndarray, at: float, dt: float) -> float | None:
    """The shift tau in [0, LAG_SEARCH_S] minimising RMS(sigma_hat(t) - sigma(t - tau)) over
    [at - 1 s, at + LAG_SEARCH_S + 1 s]: the ESO's delay through a sudden change."""
    m = (t >= at - 1.0) & (t < at + LAG_SEARCH_S + 1.0)
    idx = np.nonzero(m)[0]
    kmax = int(round(LAG_SEARCH_S / dt))
    if idx.size < 2 or idx[0] - kmax < 0:
        return None
    shifted = s[idx[None, :] - np.arange(kmax + 1)[:, None]]  # row k: sigma(t - k dt)
    errs = np.mean((sh[idx][None, :] - shifted) ** 2, axis=1)
    return float(np.argmin(errs) * dt)


def summarise_run(run) -> RunSummary:
    """The summary of one run: a :class:`~study.sim.summary.RunSummary` (``summary.json`` is
    its :meth:`~study.sim.summary.RunSummary.to_dict`, through :func:`jsonable`).

    A diverged run is summarised over its finite part, with ``diverged_at_s`` set.
    """
    sc = run.scenario
    allcols = run.columns
    finite = np.isfinite(allcols["x"])
    cols = allcols if finite.all() else {c: v[finite] for c, v in allcols.items()}
    t = cols["t"]
    dt = sc.simulation.dt
    d = sc.disturbance
    w0, w1 = d.step_start, d.step_end
    steady_from = max(TRANSIENT_END, w1)
    masks = {
        "all": np.ones(t.size, bool),
        "transient": t < TRANSIENT_END,
        "window": (t >= w0) & (t < w1),
    }
    b = sc.bounds
    # (4) against what each controller commands: on saturating actuators the plant receives it
    # clipped (tau_u, tau_q stay inside), so the applied inputs would hide a law that asks for
    # more than the actuators have (C9); unsaturated, the two are the same
    exc = {
        "u": excess(cols["tau_u_cmd"], cols["tau_u_min"], cols["tau_u_max"]),
        "q": excess(cols["tau_q_cmd"], cols["tau_q_min"], cols["tau_q_max"]),
    }
    viol = {ch: {k: _violations(exc[ch], m, dt) for k, m in masks.items()} for ch in exc}
    u_lo, u_hi = np.full(t.size, b.u_lower), np.full(t.size, b.u_upper)
    speed = {
        "u": excess(cols["u"], u_lo, u_hi),
        "q": excess(cols["q"], cols["q_lower"], cols["q_upper"]),
        "u_c": excess(cols["u_c"], u_lo, u_hi),
        "q_c": excess(cols["q_c"], cols["q_lower"], cols["q_upper"]),
        "u_o": excess(cols["u_o"], u_lo, u_hi),
        "q_o": excess(cols["q_o"], cols["q_lower"], cols["q_upper"]),
    }
    velocity = {k: {w: _violations(v, m, dt) for w, m in masks.items()} for k, v in speed.items()}
    settled = t >= ESO_SETTLE
    eso = {}
    for ch in ("u", "q"):
        s, sh = cols[f"sigma_{ch}"], cols[f"sigma_{ch}_hat"]
        entry = {}
        for name, m in (("settled", settled), ("window", masks["window"])):
            if m.sum() < 2:
                entry[name] = {"rms_error": None, "rms_sigma": None, "relative": None}
                continue
            rms_err = float(np.sqrt(np.mean((sh[m] - s[m]) ** 2)))
            rms = float(np.sqrt(np.mean(s[m] ** 2)))
            entry[name] = {
                "rms_error": rms_err,
                "rms_sigma": rms,
                "relative": rms_err / rms if rms > 0 else None,
            }
        extra: dict[str, Any] = {"std_sigma": None, "relative_to_variation": None}
        if settled.sum() >= 2:
            std = float(np.std(s[settled]))
            extra["std_sigma"] = std
            if std > 0:
                extra["relative_to_variation"] = entry["settled"]["rms_error"] / std
        size = abs(getattr(d, f"step_{ch}"))
        edges = [e for e in (w0, w1) if size > 0 and t[0] + 1.0 <= e < t[-1] - 1.0]
        lags = [lag for e in edges if (lag := _lag(t, s, sh, e, dt)) is not None]
        extra["step_lag_s"] = max(lags) if lags else None
        err2 = (sh - s) ** 2
        near = np.zeros(t.size, bool)
        for e in edges:
            near |= (t >= e) & (t < e + NEAR_STEP_S)
        total = float(err2[settled].sum())
        extra["near_step_error_share"] = (
            float(err2[settled & near].sum()) / total if edges and total > 0 else None
        )
        eso[ch] = {**entry["settled"], **extra, "window": entry["window"]}
    steady = t >= steady_from
    actuator = {
        "from_s": steady_from,
        "u": actuator_realism(
            cols["tau_u"][steady], cols["tau_u_min"][steady], cols["tau_u_max"][steady], dt
        ),
        "q": actuator_realism(
            cols["tau_q"][steady], cols["tau_q_min"][steady], cols["tau_q_max"][steady], dt
        ),
    }
    ct = control_time_stats(cols["control_time_s"], dt)  # the one statistic of every table
    timed = ct.periods > 0
    control_time = {
        "p50_s": ct.p50_s if timed else None,
        "p99_s": ct.p99_s if timed else None,
        "max_s": ct.max_s if timed else None,
        "overrun_share": ct.overrun_share if timed else None,
        "measured_in": run.loop,
    }
    tau2 = {
        "tau_u": float(np.sum(cols["tau_u"] ** 2) * dt),
        "tau_q": float(np.sum(cols["tau_q"] ** 2) * dt),
    }
    out = {
        "scenario": sc.name,
        "controller": run.controller,
        "solver": run.solver,
        "seed": d.seed,
        "steps": int(t.size),
        "dt": dt,
        "loop": run.loop,
        "diverged_at_s": run.diverged_at_s,
        "wall_s": run.wall_s,
        "tracking": _tracking(t, cols, dt, w0),
        "input_violations": viol,
        "velocity": velocity,
        "eso": eso,
        "actuator": actuator,
        "control_time": control_time,
        "control_effort": tau2,
        "windows": {
            "transient_end_s": TRANSIENT_END,
            "window_s": [w0, w1],
            "steady_from_s": steady_from,
        },
    }
    if run.uses_governor:
        out["governor"] = _governor(sc, cols, exc, speed, masks)
    if "mpc_status" in cols:
        st = cols["mpc_status"]
        slack = cols["slack"]
        it = cols["governor_iterations"]  # the loop's iterations column, whoever fills it

        def pct(name: str, q: float) -> float | None:
            v = cols.get(name)
            v = v[np.isfinite(v)] if v is not None else np.empty(0)
            return float(np.percentile(v, q)) if v.size else None

        m_u, m_q = sc.vehicle.nominal_m_u, sc.vehicle.nominal_m_q
        energy = kinetic_energy(m_u, m_q, cols["u"], cols["q"])  # (22)
        out["mpc"] = {
            "status_counts": _counts(st),
            "slack_active_steps": int((slack > 1e-9).sum()),
            "slack_max": float(slack.max()) if slack.size else 0.0,
            "iterations_p50": float(np.median(it)) if it.size else 0.0,
            "iterations_max": int(it.max()) if it.size else 0,
            **{
                f"{phase}_time_{tag}_s": pct(f"mpc_{phase}_time_s", q)
                for phase in ("prep", "feedback", "qp")
                for tag, q in (("p50", 50), ("p99", 99))
            },
            "energy_excess_steps": int((energy > sc.governor.e_max + 1e-9).sum()),
            "energy_max": float(energy.max()) if energy.size else 0.0,
        }
    if not sc.link.perfect:
        out["link"] = {
            "sensor_lost_share": float(np.mean(cols["sensor_lost"])),
            "actuator_lost_share": float(np.mean(cols["actuator_lost"])),
            "longest_sensor_burst_s": _longest_run(cols["sensor_lost"]) * dt,
            "longest_actuator_burst_s": _longest_run(cols["actuator_lost"]) * dt,
        }
    return RunSummary.from_dict(out)


def _longest_run(flags: np.ndarray) -> int:
    """The longest run of nonzero entries."""
    edges = np.diff(np.concatenate(([0], (flags != 0).astype(int), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return int((ends - starts).max()) if starts.size else 0


def _counts(values: np.ndarray) -> dict[str, int]:
    labels, counts = np.unique(values.astype(str), return_counts=True)
    return {str(k): int(v) for k, v in zip(labels, counts, strict=True)}


def _governor(sc, cols, exc, speed, masks) -> dict:
    st = cols["governor_status"].astype(str)
    ok = st == GovernorStatus.OPTIMAL.label
    feasible = ok | (st == GovernorStatus.BUDGET.label) | (st == GovernorStatus.INACCURATE.label)
    gap = cols["governor_gap"]
    win = masks["window"]
    # what the constraints changed: the answer against (22)'s unconstrained minimiser
    gv = sc.governor
    free_u = (gv.lam1_u * cols["u_c"] + gv.lam2_u * cols["u"]) / (gv.lam1_u + gv.lam2_u)
    free_q = (gv.lam1_q * cols["q_c"] + gv.lam2_q * cols["q"]) / (gv.lam1_q + gv.lam2_q)
    du = np.abs(cols["u_o"] - free_u)
    dq = np.abs(cols["q_o"] - free_q)
    # C5's premise, on this run's own counterfactual: the inputs law (17) would command from
    # the unconstrained minimiser instead of the answer (tau is affine in rho with slope m k,
    # nominal m: the controller's), against (4). A period needs a move when that excess is
    # beyond what a move of 1e-6 (the "moved" threshold) could take out, and EXCESS_TOL.
    v, gn = sc.vehicle, sc.gains
    mk_u, mk_q = v.nominal_m_u * gn.k_u, v.nominal_m_q * gn.k_q
    fx_u = excess(
        cols["tau_u_cmd"] + mk_u * (free_u - cols["u_o"]), cols["tau_u_min"], cols["tau_u_max"]
    )
    fx_q = excess(
        cols["tau_q_cmd"] + mk_q * (free_q - cols["q_o"]), cols["tau_q_min"], cols["tau_q_max"]
    )
    need_u = win & (fx_u > max(EXCESS_TOL, 1e-6 * mk_u))
    need_q = win & (fx_q > max(EXCESS_TOL, 1e-6 * mk_q))
    need = need_u | need_q
    moved = (need_u & (du > 1e-6)) | (need_q & (dq > 1e-6))
    free_exc = np.maximum(fx_u, fx_q)
    shares = {k: v / st.size for k, v in _counts(st).items()}
    active = np.nonzero(cols["governor_energy_active"].astype(bool))[0]
    relaxed = st == GovernorStatus.RELAXED_VELOCITY.label
    return {
        "status_counts": _counts(st),
        "status_shares": shares,
        "energy_active_share": float(cols["governor_energy_active"].mean()),
        "energy_active_steps": int(cols["governor_energy_active"].sum()),
        "energy_active_from_s": float(cols["t"][active[0]]) if active.size else None,
        "energy_active_to_s": float(cols["t"][active[-1]]) if active.size else None,
        "max_input_excess_when_feasible": float(
            max(exc["u"][feasible].max(initial=0.0), exc["q"][feasible].max(initial=0.0))
        ),
        "max_u_o_excess_of_20_when_feasible": float(speed["u_o"][ok].max(initial=0.0)),
        "max_q_o_excess_of_20_when_feasible": float(speed["q_o"][ok].max(initial=0.0)),
        "q_o_outside_20_steps": int((speed["q_o"] > EXCESS_TOL).sum()),
        "q_o_outside_20_relaxed_steps": int(((speed["q_o"] > EXCESS_TOL) & relaxed).sum()),
        "max_q_o_excess_of_20_relaxed": float(speed["q_o"][relaxed].max(initial=0.0)),
        "u_o_range": [float(cols["u_o"].min()), float(cols["u_o"].max())],
        "gap_max": float(np.nanmax(gap)) if np.isfinite(gap).any() else None,
        "gap_median": float(np.nanmedian(gap)) if np.isfinite(gap).any() else None,
        "iterations_median": float(np.median(cols["governor_iterations"])),
        "iterations_p99": float(np.percentile(cols["governor_iterations"], 99)),
        # |rho - unconstrained minimiser of (22)|: what the constraints changed
        "window_max_modification_u": float(du[win].max(initial=0.0)),
        "window_max_modification_q": float(dq[win].max(initial=0.0)),
        "window_modified_share": float(((du[win] > 1e-6) | (dq[win] > 1e-6)).mean())
        if win.any()
        else 0.0,
        "constraint_active_share": float(((du > 1e-6) | (dq > 1e-6)).mean()),
        "window_free_input_excess": float(free_exc[win].max(initial=0.0)),
        "window_free_excess_steps": int(need.sum()),
        "window_free_excess_moved_share": float(moved[need].mean()) if need.any() else None,
    }


def jsonable(obj: Any) -> Any:
    """Plain JSON types: NaN and infinities become ``None`` (JSON has neither)."""
    if isinstance(obj, RunSummary):
        return jsonable(obj.to_dict())
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
