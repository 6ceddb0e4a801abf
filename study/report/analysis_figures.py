"""``auv-study analyse``: :mod:`study.experiments.analysis` computed, rendered and plotted.

Three steps, each testable: :func:`analyse_scenario` computes an :class:`Analysis` (numbers
only), :func:`format_analysis` renders it as Markdown at a given heading level,
:func:`write_figures` draws the figures (SVG and PNG). I/O lives in the last one only.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from study.experiments import analysis as an
from study.model.scenario import Scenario
from study.report.tables import TERMINAL_WIDTH, fmt, markdown_table, prose
from study.sim.metrics import jsonable
from study.sim.simulate import simulate

__all__ = ["Analysis", "analyse_scenario", "format_analysis", "write_figures"]

STAGES = (
    "ESO and guideline",
    "vehicle at cruise",
    "Theorem 1",
    "gain sweep",
    "simulator cross-check",
)


@dataclass(frozen=True)
class Analysis:
    """Every analysis of one scenario; ``record`` is the JSON of ``analyse --json``."""

    scenario: Scenario
    channels: dict
    eso: dict  # per channel: eso_channel() results (systems, poles)
    bandwidths: pd.DataFrame
    lyapunov: dict
    theorem1: dict | None  # None when the run ends before its interval (record: why)
    vehicle: dict
    sweep: pd.DataFrame
    cross_check: pd.DataFrame
    cross_check_order: float
    record: dict


def analyse_scenario(
    sc: Scenario, quick: bool = False, stage: Callable[[str], None] | None = None
) -> Analysis:
    """Every analysis of the scenario; ``stage(name)`` is called as each one starts."""
    tell = stage or (lambda _s: None)
    g = sc.gains
    tell(STAGES[0])
    eff = an.effective_gains(sc)
    channels, eso = {}, {}
    for ch, (k1, k2, k) in {"u": (g.k1_u, g.k2_u, g.k_u), "q": (g.k1_q, g.k2_q, g.k_q)}.items():
        e = an.eso_channel(k1, k2)
        eso[ch] = e
        nominal = an.guideline(k1, k2, k)
        effective = an.guideline(k1, k2, eff[ch]) if math.isfinite(eff[ch]) else None
        channels[ch] = {
            **nominal,
            "effective_gain": eff[ch],
            "effective_within_guideline": None
            if effective is None
            else effective["within_guideline"],
            "effective_rho": None if effective is None else effective["rho"],
            "eso_bandwidth": e["eso_bandwidth"],
            "eso_bandwidth_3db": e["eso_bandwidth_3db"],
            "speed_bandwidth": e["speed_bandwidth"],
            "eso_poles": [complex(p).real for p in e["poles"]],
            "rise_time_s": e["rise_time"],
            "settling_time_s": e["settling_time"],
        }
    bw = an.bandwidth_table(sc)
    tell(STAGES[1])
    veh = an.vehicle_at_cruise(sc)
    tell(STAGES[2])
    ly = an.lyapunov(g.k1_u, g.k2_u, g.k1_q, g.k2_q)
    try:  # a run that ends before the interval (a short --quick run, a late window)
        th1: dict | None = an.theorem1_check(sc, simulate(sc, "proposed").log)
        skipped = ""
    except (ValueError, FloatingPointError) as exc:
        th1, skipped = None, f"not checked: {exc}"
    tell(STAGES[3])
    sweep = an.gain_sweep(
        sc,
        (0.5, 1.0, 2.0, 4.0) if quick else (0.5, 1.0, 2.0, 4.0, 8.0),
        duration=20.0 if quick else 60.0,
    )
    tell(STAGES[4])
    cc, order = an.cross_check(
        sc,
        periods=(0.02, 0.01) if quick else (0.04, 0.02, 0.01, 0.005),
        duration=10.0 if quick else 20.0,
    )
    record = jsonable(
        {
            "scenario": sc.name,
            "channels": channels,
            "bandwidths": bw.to_dict(orient="records"),
            "vehicle": {k: v for k, v in veh.items() if k != "pitch_eigenvalues"}
            | {"pitch_eigenvalues": [[e.real, e.imag] for e in veh["pitch_eigenvalues"]]},
            "P_eigenvalues": [float(v) for v in ly["P_eigenvalues"]],
            "P_residual": ly["residual"],
            "PB_norm": ly["PB_norm"],
            **(
                {f"theorem1_bound_{k}": v for k, v in th1["bounds"].items()} | {"theorem1": th1}
                if th1 is not None
                else {"theorem1_skipped": skipped}
            ),
            "gain_sweep": sweep.to_dict(orient="records"),
            "cross_check": cc.to_dict(orient="records"),
            "cross_check_order": order,
        }
    )
    return Analysis(sc, channels, eso, bw, ly, th1, veh, sweep, cc, order, record)


def _h(level: int, text: str) -> str:
    return "#" * level + " " + text


def _theorem1_lines(a: Analysis, ly: dict, th: dict | None, width: int | None) -> list[str]:
    """The Lyapunov matrix and Theorem 1's bounds against the run (or why they were not
    checked)."""
    p_text = (
        f"P of A'P + PA = -I: eigenvalues "
        f"{', '.join(fmt(v) for v in ly['P_eigenvalues'])}; ||PB|| = "
        f"{fmt(ly['PB_norm'])}; residual {fmt(ly['residual'])}."
    )
    if th is None:
        why = a.record.get("theorem1_skipped", "not checked")
        return [prose(f"{p_text} Theorem 1's bounds: {why}.", width)]
    return [
        prose(
            f"{p_text} From the simulation, "
            f"from {fmt(th['after_s'])} s (the onset of the sudden changes) to "
            f"{fmt(th['until_s'])} s, the inputs' sizes and the errors alike: sigma* = "
            f"{fmt(th['sigma_star'])}, l_o* = {fmt(th['lo_star'])}, l_b* = "
            f"{fmt(th['lb_star'])}; lambda_min(K) = {fmt(th['lambda_min_K'])}. Every bound "
            "decreases in theta_bar, and the lemmas hold for any 0 < theta_bar < 1, so the "
            "bounds below are the infimum, the limit theta_bar -> 1.",
            width,
        ),
        "",
        markdown_table(
            pd.DataFrame(
                {
                    "error": list(th["bounds"]),
                    "bound": list(th["bounds"].values()),
                    "observed max": list(th["observed"].values()),
                    "at (s)": list(th["observed_at_s"].values()),
                    "margin (bound / observed)": list(th["margin"].values()),
                }
            ),
            max_width=width,
        ),
        "",
        prose(
            f"The bounds {'hold' if min(th['margin'].values()) >= 1 else 'do NOT hold'}, "
            f"with margins from {fmt(min(th['margin'].values()))} to "
            f"{fmt(max(th['margin'].values()))}."
            + "".join(
                f" {k} peaks at the interval's first sample: the tail of the initial "
                "transient (a KL term of Lemmas 1-3), which the ultimate bound does not cover."
                for k, at in th["observed_at_s"].items()
                if at == th["first_sample_s"]
            ),
            width,
        ),
        "",
        prose(
            "The margins against theta_bar (the paper leaves it open; the lemmas need "
            "0 < theta_bar < 1, and 1 is the limit):",
            width,
        ),
        "",
        markdown_table(
            pd.DataFrame(th["by_theta_bar"])[
                ["theta_bar"] + [f"margin_{k}" for k in th["bounds"]]
            ].rename(columns={f"margin_{k}": f"margin {k}" for k in th["bounds"]}),
            max_width=width,
        ),
    ]


def format_analysis(a: Analysis, level: int = 2, wide: bool = False) -> str:
    """The tables a reader wants, in Markdown, headings at ``level``.

    ``wide=False`` keeps every table within the terminal's 100 columns.
    """
    width = None if wide else TERMINAL_WIDTH
    c = a.channels
    rows = [
        {
            "channel": ch,
            "omega_o (rad/s)": v["omega_o"],
            "k2 = omega_o^2": v["k2_matches"],
            "ESO bw, -3.01 dB (rad/s)": v["eso_bandwidth"],
            "gain k (1/s)": v["gain"],
            "k lam1/lam2 (1/s)": v["effective_gain"],
            "allowed (1/s)": f"[{fmt(v['guideline_low'])}, {fmt(v['guideline_high'])}]",
            "nominal within": v["within_guideline"],
            "effective within": v["effective_within_guideline"],
        }
        for ch, v in c.items()
    ]
    veh = a.vehicle
    th = a.theorem1
    ly = a.lyapunov
    out = [
        _h(level, "ESO and gain guideline"),
        markdown_table(pd.DataFrame(rows), max_width=width, full="--wide"),
        "",
        prose(
            "ESO bandwidth: the half-power point of sigma -> sigma_hat (-3.01 dB; "
            f"python-control's default -3 dB gives {fmt(c['q']['eso_bandwidth_3db'])} rad/s). "
            "The proposed law acts with k lam1/lam2 when no constraint binds (effective "
            "gain); the ESO-based law with k.",
            width,
        ),
        "",
        _h(level, "Bandwidths, outer to inner loop"),
        markdown_table(a.bandwidths, max_width=width, full="--wide"),
        "",
        _h(level, "The vehicle at the path speed"),
        prose(
            f"{veh['label']}: at {fmt(veh['path_speed_mps'])} m/s the linearised pitch "
            f"dynamics are {'stable' if veh['pitch_stable'] else 'UNSTABLE'} (damping ratio "
            f"{fmt(veh['pitch_damping_ratio'])}, period {fmt(veh['pitch_period_s'])} s) with "
            f"a restoring moment of {fmt(veh['restoring_moment_Nm'])} N m. Holding the path's "
            f"pitch needs up to {fmt(veh['path_moment_max_Nm'])} N m (at chi = "
            f"{fmt(veh['path_moment_at_chi_Nm'])}) against tau_q_max = "
            f"{fmt(veh['tau_q_max_at_cruise_Nm'])} N m: the scenario is "
            + (
                "physically possible." if veh["physically_possible"] else "NOT physically possible."
            ),
            width,
        ),
        "",
        _h(level, "Lyapunov matrix and Theorem 1"),
        *_theorem1_lines(a, ly, th, width),
        "",
        _h(level, "Pitch-gain sweep (proposed controller)"),
        markdown_table(a.sweep, max_width=width, full="--wide"),
        "",
        _h(level, "Simulator cross-check (ESO-based law, no disturbance)"),
        markdown_table(a.cross_check, max_width=width),
        "",
        f"Fitted order of the position deviation in dt: {fmt(a.cross_check_order)}.",
    ]
    return "\n".join(out)


def write_figures(a: Analysis, folder: Path) -> list[tuple[str, str]]:
    """Bode, pole map, step response and gain sweep, as SVG and PNG.

    Returns ``(name, caption)`` pairs; the files are ``name.svg`` and ``name.png``.
    """
    import control as ct

    from study.report.figures import new_figure, save, style

    sc = a.scenario
    out = []
    e = a.eso["q"]
    w = np.logspace(-1, 3, 400)
    with style():
        fig, axs = new_figure(6.4, 4.4, rows=2, sharex=True)
        for sys, label in (
            (e["sigma_tf"], r"$\sigma \to \hat\sigma$"),
            (e["speed_tf"], r"$v \to \hat v$"),
        ):
            resp = ct.frequency_response(sys, w)
            mag = np.squeeze(np.abs(resp.complex))
            axs[0].semilogx(w, 20 * np.log10(mag), label=label)
            axs[1].semilogx(
                w, np.degrees(np.unwrap(np.angle(np.squeeze(resp.complex)))), label=label
            )
        axs[0].axvline(e["eso_bandwidth"], color="k", ls=":", lw=0.8)
        axs[0].set(ylabel="magnitude (dB)", ylim=(-60, 10))
        axs[1].set(xlabel=r"$\omega$ (rad/s)", ylabel="phase (deg)")
        axs[0].legend()
        axs[0].set_title(rf"ESO, $\omega_o$ = {e['omega_o']:g} rad/s")
        save(fig, folder, "eso_bode")
    out.append(
        (
            "eso_bode",
            f"Bode plot of the ESO (13) per channel (the two channels have the "
            f"same gains). The estimate of the total uncertainty follows it up to the "
            f"half-power point {fmt(e['eso_bandwidth'])} rad/s (dotted), "
            f"{fmt(e['eso_bandwidth'] / e['omega_o'])} omega_o: the ESO is "
            f"{fmt(e['eso_bandwidth'] / sc.gains.k_q)} times faster than the pitch loop's "
            f"nominal gain.",
        )
    )
    with style():
        fig, ax = new_figure(5.0, 3.4)
        poles = {}
        for ch in ("u", "q"):
            for p in np.asarray(a.eso[ch]["poles"]):
                key = (round(p.real, 6), round(p.imag, 6))
                poles.setdefault(key, []).append(f"ESO {ch}")
        eff = an.effective_gains(sc)
        for ch, k in (("u", eff["u"]), ("q", eff["q"])):
            if math.isfinite(k):
                poles.setdefault((-k, 0.0), []).append(f"kinetic {ch}")
        for i, ((re, im), who) in enumerate(sorted(poles.items())):
            ax.plot(
                re,
                im,
                "x" if who[0].startswith("ESO") else "o",
                ms=9,
                color=f"C{i}",
                label=f"{', '.join(sorted(set(who)))} (×{len(who)})",
            )
        ax.axvline(0, color="k", lw=0.5)
        ax.set(xlabel=r"Re $s$ (1/s)", ylabel=r"Im $s$ (1/s)", title="Poles of the inner loops")
        ax.legend(loc="upper left")
        save(fig, folder, "poles")
    eso_slowest = min(-k[0] for k, who in poles.items() if any(w[:3] == "ESO" for w in who))
    kin_fastest = max(-k[0] for k, who in poles.items() if any(w[:3] == "kin" for w in who))
    sep = eso_slowest / kin_fastest
    out.append(
        (
            "poles",
            "Poles of the ESO (13) and of the kinetic error dynamics (18) at the "
            "effective gains; coincident poles are listed with their multiplicity. The "
            f"slowest ESO pole is {fmt(sep)}x as fast as the fastest kinetic pole (the "
            "guideline asks for 5 to 10).",
        )
    )
    with style():
        resp = ct.step_response(e["sigma_ss"], T=np.linspace(0, 1.5, 400))
        fig, ax = new_figure(5.0, 3.2)
        ax.plot(resp.time, np.squeeze(resp.outputs))
        ax.axhline(1.0, color="k", lw=0.5)
        ax.set(
            xlabel="t (s)",
            ylabel=r"$\hat\sigma / \sigma$",
            title="ESO response to a step in the uncertainty",
        )
        save(fig, folder, "eso_step")
    out.append(
        (
            "eso_step",
            f"Step response of the ESO's estimate to a step in sigma: rise "
            f"(10-90 %) {fmt(e['rise_time'])} s, settling {fmt(e['settling_time'])} s, "
            f"overshoot {fmt(e['overshoot'])} %.",
        )
    )
    sw = a.sweep
    with style():
        fig, ax = new_figure(5.6, 3.4)
        ax.plot(sw.k_q, sw.iae_theta_e, "o-", label=r"IAE of $\theta_e$ (rad s)")
        ax2 = ax.twinx()
        ax2.grid(False)
        ax2.plot(
            sw.k_q, sw.rms_q_tracking, "s--", color="C1", label=r"RMS $q - q_o$ (rad/s), right axis"
        )
        inside = sw.k_q[sw.within_guideline]
        if len(inside):
            ax.axvspan(
                inside.min(),
                inside.max(),
                alpha=0.15,
                color="C2",
                label="guideline (effective gain)",
            )
        ax.set_xscale("log")
        ax.set_xticks(sw.k_q.tolist(), [fmt(v) for v in sw.k_q])
        ax.minorticks_off()
        ax.set(
            xlabel=r"$k_q$ (1/s)",
            ylabel=r"IAE of $\theta_e$ (rad s)",
            title="Pitch-gain sweep (proposed controller)",
        )
        ax2.set_ylabel(r"RMS $q - q_o$ (rad/s)")
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, loc="upper right")
        save(fig, folder, "gain_sweep")
    best = sw.loc[sw.iae_theta_e.idxmin()]
    out.append(
        (
            "gain_sweep",
            f"The proposed loop for pitch gains inside and outside the "
            f"guideline: the IAE of theta_e is smallest at k_q = {fmt(best.k_q)} "
            f"({fmt(best.iae_theta_e)} rad s); the shaded band is the guideline for the "
            f"effective gain.",
        )
    )
    return out
