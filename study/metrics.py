"""Figures of a closed-loop log: tracking, input-bound violations, ESO accuracy, governor.

One place for them, used by ``auv-study simulate``'s summary (and later the harness and the
report). Everything is a pure function of the log DataFrame.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["BAND", "summarise_run"]

# Error norm band for "time to enter" (m and rad mixed, as in the paper's Fig. 7 norm).
BAND = 0.05
# Steps before this time are the transient for the ESO-accuracy figure (the ESO settles in
# about 0.5 s at omega_o = 10 rad/s; the loop takes longer).
ESO_SETTLE = 5.0
# The paper's sudden-change window and the transient before it.
WINDOW = (20.0, 30.0)
TRANSIENT_END = 10.0
EXCESS_TOL = 1e-6


def _excess(df: pd.DataFrame, ch: str) -> np.ndarray:
    tau = df[f"tau_{ch}"].to_numpy()
    return np.maximum(0.0, np.maximum(tau - df[f"tau_{ch}_max"].to_numpy(),
                                      df[f"tau_{ch}_min"].to_numpy() - tau))  # fmt: skip


def _violations(exc: np.ndarray, mask: np.ndarray, dt: float) -> dict:
    e = exc[mask]
    n = int((e > EXCESS_TOL).sum())
    return {"count": n, "largest": float(e.max()) if e.size else 0.0, "duration_s": n * dt}


def _tracking(df: pd.DataFrame, dt: float) -> dict:
    out = {}
    n = len(df)
    tail = slice(int(0.8 * n), n)
    for c in ("x_e", "z_e", "theta_e"):
        e = df[c].to_numpy()
        out[c] = {"iae": float(np.abs(e).sum() * dt), "rms": float(np.sqrt(np.mean(e * e))),
                  "rms_last20": float(np.sqrt(np.mean(e[tail] ** 2)))}  # fmt: skip
    norm = np.sqrt(df["x_e"] ** 2 + df["z_e"] ** 2 + df["theta_e"] ** 2).to_numpy()
    out["final_norm"] = float(norm[-1])
    outside = np.nonzero(norm > BAND)[0]
    t = df["t"].to_numpy()
    if outside.size == 0:
        enter = 0.0
    elif outside[-1] == n - 1:
        enter = None
    else:
        enter = float(t[outside[-1] + 1])
    out["band"] = BAND
    out["time_to_band_s"] = enter
    return out


def summarise_run(df: pd.DataFrame, scenario: str, controller: str, seed: int) -> dict:
    """The summary.json of one run (plain JSON types).

    A diverged run (``df.attrs["diverged_at_s"]``) is summarised over its finite part, with
    ``diverged_at_s`` set.
    """
    diverged = df.attrs.get("diverged_at_s")
    df = df[np.isfinite(df["x"].to_numpy())]
    t = df["t"].to_numpy()
    dt = float(t[1] - t[0])
    masks = {"all": np.ones(len(t), bool), "transient": t < TRANSIENT_END,
             "window_20_30": (t >= WINDOW[0]) & (t < WINDOW[1])}  # fmt: skip
    viol = {ch: {k: _violations(_excess(df, ch), m, dt) for k, m in masks.items()}
            for ch in ("u", "q")}  # fmt: skip
    settled = t >= ESO_SETTLE
    eso = {}
    for ch in ("u", "q"):
        s, sh = df[f"sigma_{ch}"].to_numpy()[settled], df[f"sigma_{ch}_hat"].to_numpy()[settled]
        rms_err, rms = float(np.sqrt(np.mean((sh - s) ** 2))), float(np.sqrt(np.mean(s * s)))
        eso[ch] = {"rms_error": rms_err, "rms_sigma": rms, "relative": rms_err / rms}
    out = {"scenario": scenario, "controller": controller, "seed": seed, "steps": len(t),
           "dt": dt, "tracking": _tracking(df, dt), "input_violations": viol,
           "eso": eso, "diverged_at_s": diverged}  # fmt: skip
    if controller == "proposed":
        st = df["governor_status"]
        ok = (st == "optimal").to_numpy()
        ex_u, ex_q = _excess(df, "u"), _excess(df, "q")
        u_o, q_o = df["u_o"].to_numpy(), df["q_o"].to_numpy()
        # (20): u_lower <= u_o <= u_upper and q_lower <= q_o <= q_upper, on feasible steps
        box20 = np.maximum(0.0, np.maximum(df["q_lower"].to_numpy() - q_o,
                                           q_o - df["q_upper"].to_numpy()))  # fmt: skip
        gap = df["governor_gap"].to_numpy()
        out["governor"] = {
            "status_counts": {k: int(v) for k, v in st.value_counts().items()},
            "max_input_excess_when_feasible": float(max(ex_u[ok].max(initial=0.0),
                                                        ex_q[ok].max(initial=0.0))),
            "max_q_o_excess_of_20_when_feasible": float(box20[ok].max(initial=0.0)),
            "u_o_range": [float(u_o.min()), float(u_o.max())],
            "gap_to_exact_max": float(np.nanmax(gap)) if np.isfinite(gap).any() else None,
            "gap_to_exact_median": float(np.nanmedian(gap)) if np.isfinite(gap).any() else None,
            "iterations_median": float(df["governor_iterations"].median()),
        }  # fmt: skip
    return out
