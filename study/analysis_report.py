"""``auv-study analyse``: the analyses of :mod:`study.analysis` gathered, formatted, plotted.

I/O lives here (figures); the numbers come from :mod:`study.analysis`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from study import analysis as an
from study.scenario import Scenario
from study.simulate import simulate

__all__ = ["analyse_scenario", "format_analysis", "write_figures"]


def analyse_scenario(sc: Scenario, quick: bool = False) -> dict:
    """Every analysis of the scenario, plus the JSON record of ``auv-study analyse --json``."""
    g = sc.gains
    channels = {}
    for ch, (k1, k2, k) in {"u": (g.k1_u, g.k2_u, g.k_u), "q": (g.k1_q, g.k2_q, g.k_q)}.items():
        e = an.eso_channel(k1, k2)
        gl = an.guideline(k1, k2, k)
        channels[ch] = {**gl, "eso_bandwidth": e["eso_bandwidth"],
                        "eso_bandwidth_3db": e["eso_bandwidth_3db"],
                        "speed_bandwidth": e["speed_bandwidth"],
                        "eso_poles": [complex(p).real for p in e["poles"]],
                        "rise_time_s": e["rise_time"], "settling_time_s": e["settling_time"],
                        "_eso": e}  # fmt: skip
    bw = an.bandwidth_table(sc)
    ly = an.lyapunov(g.k1_u, g.k2_u, g.k1_q, g.k2_q)
    log = simulate(sc, "proposed")
    th1 = an.theorem1_check(sc, log)
    sweep = an.gain_sweep(sc, (0.5, 1.0, 2.0, 4.0) if quick else (0.5, 1.0, 2.0, 4.0, 8.0),
                          duration=20.0 if quick else 60.0)  # fmt: skip
    cc = an.cross_check(sc, periods=(0.02, 0.01) if quick else (0.04, 0.02, 0.01, 0.005),
                        duration=10.0 if quick else 20.0)  # fmt: skip
    record = {
        "scenario": sc.name,
        "channels": {ch: {k: v for k, v in c.items() if not k.startswith("_")}
                     for ch, c in channels.items()},
        "bandwidths": bw.replace({np.nan: None}).to_dict(orient="records"),
        "P_eigenvalues": [float(v) for v in ly["P_eigenvalues"]],
        "P_residual": ly["residual"],
        "PB_norm": ly["PB_norm"],
        "theorem1_bound_E1": th1["bounds"]["E1"],
        "theorem1_bound_E2": th1["bounds"]["E2"],
        "theorem1_bound_E3": th1["bounds"]["E3"],
        "theorem1": th1,
        "gain_sweep": sweep.to_dict(orient="records"),
        "cross_check": cc.to_dict(orient="records"),
        "cross_check_order": cc.attrs["order"],
    }  # fmt: skip
    return {"channels": channels, "bandwidths": bw, "lyapunov": ly, "theorem1": th1,
            "sweep": sweep, "cross_check": cc, "json": record}  # fmt: skip


def format_analysis(r: dict) -> str:
    """The tables a reader wants, in Markdown."""
    rec = r["json"]
    out = [f"# Analyses of scenario {rec['scenario']}", "", "## ESO and gain guideline"]
    rows = []
    for ch, c in rec["channels"].items():
        rows.append({"channel": ch, "omega_o": c["omega_o"], "k2 = omega_o^2": c["k2_matches"],
                     "ESO bw -3.01 dB": c["eso_bandwidth"], "ESO bw -3 dB": c["eso_bandwidth_3db"],
                     "rise s": c["rise_time_s"], "gain k": c["gain"],
                     "allowed": f"[{c['guideline_low']:g}, {c['guideline_high']:g}]",
                     "within": c["within_guideline"], "rho = k1 - k": c["rho"]})  # fmt: skip
    out += [pd.DataFrame(rows).to_markdown(index=False, floatfmt=".4g"), "",
            "ESO bandwidth: the half-power point of sigma -> sigma_hat (-3.01 dB); "
            "python-control's default -3 dB is shown beside it.", "",
            "## Bandwidths, outer to inner loop",
            r["bandwidths"].to_markdown(index=False, floatfmt=".4g"), ""]  # fmt: skip
    th = r["theorem1"]
    ly = r["lyapunov"]
    out += ["## Lyapunov matrix and Theorem 1",
            f"P of A'P + PA = -I: eigenvalues {np.round(ly['P_eigenvalues'], 5).tolist()}, "
            f"||PB|| = {ly['PB_norm']:.4g}, residual {ly['residual']:.2g}.",
            f"From the simulation after {th['after_s']:g} s: sigma* = {th['sigma_star']:.3g}, "
            f"l_o* = {th['lo_star']:.3g}, l_b* = {th['lb_star']:.3g}; theta_bar = "
            f"{th['theta_bar']}, lambda_min(K) = {th['lambda_min_K']:.3g}.", "",
            pd.DataFrame({"bound": th["bounds"], "observed max": th["observed"],
                          "margin (bound/observed)": th["margin"]}).to_markdown(floatfmt=".3g"),
            "", "The bounds hold, by three to five orders of magnitude: they say little about "
            "the actual errors.", "", "## Pitch-gain sweep (proposed controller)",
            r["sweep"].to_markdown(index=False, floatfmt=".4g"), "",
            "## Simulator cross-check (ESO-based law, no disturbance)",
            r["cross_check"].to_markdown(index=False, floatfmt=".3g"),
            f"Fitted order of the position deviation in dt: {r['cross_check'].attrs['order']:.2f}"]
    return "\n".join(out)


def write_figures(sc: Scenario, r: dict, folder: Path) -> list[Path]:
    """Bode and step response of the ESO, the pole map, and the gain sweep, as PNG files."""
    import control as ct
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    e = r["channels"]["q"]["_eso"]
    plt.figure(figsize=(7, 5))
    ct.bode_plot([e["sigma_tf"], e["speed_tf"]], omega_limits=(0.1, 1e3), dB=True,
                 label=["sigma -> sigma_hat", "v -> v_hat"])  # fmt: skip
    plt.suptitle(f"ESO (omega_o = {e['omega_o']:g} rad/s)")
    files.append(folder / "eso_bode.png")
    plt.savefig(files[-1], dpi=110)
    plt.close("all")
    fig, ax = plt.subplots(figsize=(6, 4))
    for ch, c in r["channels"].items():
        p = np.asarray(c["_eso"]["poles"])
        ax.plot(p.real, p.imag, "x", ms=10, label=f"ESO {ch}")
    ax.plot([-sc.gains.k_u, -sc.gains.k_q], [0, 0], "o", label="kinetic (18)")
    ax.axvline(0, color="k", lw=0.5)
    ax.set(xlabel="Re (1/s)", ylabel="Im (1/s)", title="Poles")
    ax.legend()
    files.append(folder / "poles.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    resp = ct.step_response(e["sigma_ss"], T=np.linspace(0, 1.5, 400))
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(resp.time, np.squeeze(resp.outputs))
    ax.set(xlabel="t (s)", ylabel="sigma_hat / sigma", title="ESO step response")
    files.append(folder / "eso_step.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    sw = r["sweep"]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(sw.k_q, sw.iae_theta_e, "o-", label="IAE theta_e (rad s)")
    ax.plot(sw.k_q, sw.rms_q_tracking * 100, "s-", label="RMS q - q_o (x100, rad/s)")
    ax.axvspan(sw.k_q[sw.within_guideline].min(), sw.k_q[sw.within_guideline].max(),
               alpha=0.2, label="guideline")  # fmt: skip
    ax.set(xscale="log", xlabel="k_q (1/s)", title="Pitch-gain sweep")
    ax.legend()
    files.append(folder / "gain_sweep.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    return files
