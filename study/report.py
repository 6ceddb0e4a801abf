"""``auv-study report``: the whole study regenerated into a folder (``reports/`` by default).

``index.md`` with PNG figures and CSV tables beside it. Every number in the text comes from
this run. The report is built in a temporary folder beside the target and moved into place at
the end, so a failure leaves the previous report as it was.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import os
import platform
import shutil
import sys
import tempfile
from collections.abc import Callable
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd

from study.analysis_report import analyse_scenario, format_analysis, write_figures
from study.metrics import WINDOW, summarise_run
from study.scenario import load_scenario, scenario_names
from study.simulate import simulate

__all__ = ["build_report"]

NOTES_FILE = Path(__file__).with_name("reproduction_notes.md")


def _env() -> pd.DataFrame:
    rows = [("python", sys.version.split()[0]), ("platform", platform.platform()),
            ("cpu", platform.processor() or platform.machine()),
            ("cores", str(os.cpu_count())), ("date (UTC)", _dt.datetime.now(_dt.UTC)
                                             .strftime("%Y-%m-%d %H:%M")),
            ("command", " ".join(["auv-study", *sys.argv[1:]]))]  # fmt: skip
    for pkg in ("numpy", "scipy", "pandas", "control", "cvxpy", "clarabel", "ecos", "scs",
                "numba", "matplotlib"):
        try:
            rows.append((pkg, metadata.version(pkg)))
        except metadata.PackageNotFoundError:
            rows.append((pkg, "not installed"))
    return pd.DataFrame(rows, columns=["item", "value"])


def _plots(sc, logs: dict, folder: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    colours = {"proposed": "C0", "eso": "C1", "pi": "C2"}

    def window(ax):
        ax.axvspan(*WINDOW, color="0.85", zorder=0, label="sudden changes")

    def save(fig, name):
        fig.tight_layout()
        fig.savefig(folder / name, dpi=100)
        plt.close(fig)
        names.append(name)

    p = logs["proposed"]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(p.x_d, p.z_d, "k--", label="desired path")
    for c, log in logs.items():
        ax.plot(log.x, log.z, color=colours[c], label=c)
    ax.invert_yaxis()
    ax.set(xlabel="x (m)", ylabel="z (m, down)", title="Fig. 3: path following")
    ax.legend()
    save(fig, "fig3_path.png")
    fig, axs = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    for ax, col, unit in zip(axs, ("x_e", "z_e", "theta_e"), ("m", "m", "rad"), strict=True):
        window(ax)
        ax.plot(p.t, p[col])
        ax.set(ylabel=f"{col} ({unit})")
    axs[-1].set(xlabel="t (s)")
    axs[0].set_title("Fig. 4: path-following errors (proposed)")
    save(fig, "fig4_errors.png")
    fig, axs = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for ax, ch, unit in zip(axs, ("u", "q"), ("m/s^2", "rad/s^2"), strict=True):
        window(ax)
        ax.plot(p.t, p[f"sigma_{ch}"], label="sigma (true)")
        ax.plot(p.t, p[f"sigma_{ch}_hat"], "--", label="sigma_hat (ESO)")
        ax.set(ylabel=f"sigma_{ch} ({unit})")
        ax.legend()
    axs[-1].set(xlabel="t (s)")
    axs[0].set_title("Fig. 5: total uncertainty and its estimate (proposed)")
    save(fig, "fig5_sigma.png")
    fig, axs = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for ax, ch, unit in zip(axs, ("u", "q"), ("m/s", "rad/s"), strict=True):
        window(ax)
        ax.plot(p.t, p[f"{ch}_c"], label=f"{ch}_c commanded", lw=0.8)
        ax.plot(p.t, p[f"{ch}_o"], label=f"{ch}_o governor")
        ax.plot(p.t, p[ch], label=f"{ch} actual")
        if ch == "u":
            ax.axhline(sc.bounds.u_upper, color="r", ls=":", label="bounds (20)")
            ax.axhline(sc.bounds.u_lower, color="r", ls=":")
        else:
            ax.plot(p.t, p.q_upper, "r:", label="bounds (20)")
            ax.plot(p.t, p.q_lower, "r:")
        ax.set(ylabel=f"{ch} ({unit})")
        ax.legend(fontsize=7, ncol=2)
    axs[-1].set(xlabel="t (s)")
    axs[0].set_title("Fig. 6: commanded, optimal and actual speeds")
    save(fig, "fig6_speeds.png")
    fig, ax = plt.subplots(figsize=(7, 4))
    window(ax)
    for c, log in logs.items():
        ax.semilogy(log.t, np.sqrt(log.x_e**2 + log.z_e**2 + log.theta_e**2) + 1e-12,
                    color=colours[c], label=c)  # fmt: skip
    ax.set(xlabel="t (s)", ylabel="||e|| (m, rad)", title="Fig. 7: error norms")
    ax.legend()
    save(fig, "fig7_error_norms.png")
    for fig_no, ch, unit in ((8, "u", "N"), (9, "q", "N m")):
        fig, ax = plt.subplots(figsize=(7, 4))
        window(ax)
        for c, log in logs.items():
            ax.plot(log.t, log[f"tau_{ch}"], color=colours[c], label=c, lw=0.8)
        ax.plot(p.t, p[f"tau_{ch}_max"], "r:", label="bounds (4)")
        ax.plot(p.t, p[f"tau_{ch}_min"], "r:")
        lim = 3 * max(abs(p[f"tau_{ch}_max"]).max(), abs(p[f"tau_{ch}_min"]).max())
        ax.set(ylim=(-lim, lim), xlabel="t (s)", ylabel=f"tau_{ch} ({unit})",
               title=f"Fig. {fig_no}: input tau_{ch} (clipped to 3x the bound for view)")
        ax.legend()
        save(fig, f"fig{fig_no}_tau_{ch}.png")
    return names


def _controllers_table(summaries: dict) -> pd.DataFrame:
    rows = []
    for c, s in summaries.items():
        tr, v = s["tracking"], s["input_violations"]
        rows.append({"controller": c, "final_norm": tr["final_norm"],
                     "time_to_band_s": tr["time_to_band_s"],
                     "rms_z_e": tr["z_e"]["rms"], "rms_theta_e": tr["theta_e"]["rms"],
                     "rms_z_e_last20": tr["z_e"]["rms_last20"],
                     "tau_u_excess_max": v["u"]["all"]["largest"],
                     "tau_u_excess_s": v["u"]["all"]["duration_s"],
                     "tau_u_excess_20_30_max": v["u"]["window_20_30"]["largest"],
                     "tau_q_excess_max": v["q"]["all"]["largest"],
                     "tau_q_excess_s": v["q"]["all"]["duration_s"],
                     "tau_q_excess_20_30_max": v["q"]["window_20_30"]["largest"],
                     "eso_rel_error_u": s["eso"]["u"]["relative"],
                     "eso_rel_error_q": s["eso"]["q"]["relative"]})  # fmt: skip
    return pd.DataFrame(rows)


def _s(t) -> str:
    return "never" if t is None else f"{t:.1f} s"


def _table(df: pd.DataFrame, folder: Path, name: str) -> str:
    """Write ``name``.csv and return the same numbers as Markdown (``%.6g`` in both)."""
    df.to_csv(folder / f"{name}.csv", index=False, float_format="%.6g")
    back = pd.read_csv(folder / f"{name}.csv")
    return back.to_markdown(index=False, floatfmt=".6g") + f"\n\n([{name}.csv]({name}.csv))\n"


def build_report(target: Path, quick: bool = False,
                 progress: Callable | None = None) -> Path:  # fmt: skip
    """Regenerate the study into ``target`` (replaced only when everything succeeded)."""
    from solvers.benchmark import run_benchmark, summarise
    from study.compare import run_compare
    from study.harness import closed_loop_benchmark

    target = Path(target)
    parent = target.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=parent))
    try:
        stages = ["closed loop", "scenarios", "analyses", "solver benchmark", "comparison",
                  "document"]  # fmt: skip
        it = iter(progress(stages) if progress else stages)
        sc = load_scenario("paper")
        if quick:
            sc = dataclasses.replace(sc, simulation=dataclasses.replace(
                sc.simulation, duration=40.0))  # fmt: skip
        next(it)
        logs = {c: simulate(sc, c) for c in ("proposed", "eso", "pi")}
        summaries = {c: summarise_run(log, sc.name, c, sc.disturbance.seed)
                     for c, log in logs.items()}  # fmt: skip
        figs = _plots(sc, logs, work)
        ctrl_md = _table(_controllers_table(summaries), work, "controllers")
        next(it)
        rows = []
        for name in scenario_names():
            s_ = load_scenario(name)
            if quick:
                s_ = dataclasses.replace(s_, simulation=dataclasses.replace(
                    s_.simulation, duration=20.0))  # fmt: skip
            for c in ("proposed", "eso"):
                sm = summarise_run(simulate(s_, c), name, c, s_.disturbance.seed)
                rows.append({"scenario": name, "controller": c,
                             "final_norm": sm["tracking"]["final_norm"],
                             "time_to_band_s": sm["tracking"]["time_to_band_s"],
                             "tau_u_excess_max": sm["input_violations"]["u"]["all"]["largest"],
                             "tau_q_excess_max": sm["input_violations"]["q"]["all"]["largest"],
                             "diverged_at_s": sm["diverged_at_s"]})  # fmt: skip
        scen_md = _table(pd.DataFrame(rows), work, "scenarios")
        next(it)
        an = analyse_scenario(load_scenario("paper"), quick=quick)
        an_figs = [f.name for f in write_figures(load_scenario("paper"), an, work)]
        (work / "analysis.json").write_text(json.dumps(an["json"], indent=2))
        an_md = format_analysis(an).replace("# Analyses of scenario paper\n", "")
        an_md = an_md.replace("## ", "### ")
        next(it)
        bench = summarise(run_benchmark(20 if quick else 100, 0, 1 if quick else 3))
        bench_cols = ["solver", "median_us", "p95_us", "max_us", "speedup", "iterations_median",
                      "max_objective_gap", "max_violation", "optimal_rate",
                      "infeasible_detected"]  # fmt: skip
        bench_md = _table(bench[bench_cols], work, "solver_benchmark")
        loop = closed_loop_benchmark(load_scenario("paper"), repeat=1 if quick else 3)
        next(it)
        # four scenarios keep the full report under 10 minutes on 2 cores; `auv-study compare`
        # runs every one
        scen = (["paper", "tight-energy"] if quick else
                ["paper", "tight-energy", "sine-seabed", "mismatched-masses"])
        compare_md = run_compare(work / "compare", scen, ["exact", "pnn", "clarabel",
                                                         "cvxpy-clarabel", "cvxpy-ecos",
                                                         "cvxpy-scs"], quick, True,
                                 say=lambda _s: None)  # fmt: skip
        compare_md = compare_md.replace("# Governor solvers: cross-validation\n", "")
        next(it)
        env_md = _table(_env(), work, "environment")
        p, e, pi = summaries["proposed"], summaries["eso"], summaries["pi"]
        q_ch = an["json"]["channels"]["q"]
        margins = list(an["theorem1"]["margin"].values())
        sweep = an["sweep"].set_index("k_q")["iae_theta_e"]

        def iae(k):
            return float(sweep.get(k, float("nan")))

        g = p["governor"]
        doc = [
            "# Constrained AUV path following: reproduction and solver study", "",
            "Regenerated by `auv-study report`" + (" --quick (shortened runs)" if quick else "")
            + f"; paper scenario: {sc.simulation.duration:g} s at {1 / sc.simulation.dt:g} Hz,"
            f" disturbance seed {sc.disturbance.seed}.", "",
            "## 1. Summary", "",
            f"- **Input bounds.** With the reference governor the inputs stayed inside their "
            f"bounds at every step whose problem was feasible (largest excess "
            f"{g['max_input_excess_when_feasible']:.2g}); the ESO-based law exceeded them by up "
            f"to {e['input_violations']['u']['all']['largest']:.3g} N and "
            f"{e['input_violations']['q']['all']['largest']:.3g} N m, the PI law by "
            f"{pi['input_violations']['u']['all']['largest']:.3g} N and "
            f"{pi['input_violations']['q']['all']['largest']:.3g} N m, in the transient and "
            f"during 20-30 s, as the paper claims (Figs. 8, 9; table 4).",
            f"- **Tracking.** All three settle: final error norms {p['tracking']['final_norm']:.3g}"
            f" (proposed), {e['tracking']['final_norm']:.3g} (ESO), "
            f"{pi['tracking']['final_norm']:.3g} (PI). Respecting the bounds costs time: the "
            f"proposed method enters the {p['tracking']['band']} band at "
            f"{_s(p['tracking']['time_to_band_s'])}, the ESO law at "
            f"{_s(e['tracking']['time_to_band_s'])}, the PI law at "
            f"{_s(pi['tracking']['time_to_band_s'])}.",
            f"- **ESO.** RMS of sigma_hat - sigma after 5 s is "
            f"{p['eso']['u']['relative']:.2f} (surge) and {p['eso']['q']['relative']:.2f} "
            f"(pitch) of sigma's RMS: it tracks, but not as closely as 'accurately' suggests.",
            f"- **PNN in the loop.** The network's answers are within "
            f"{g['gap_to_exact_max']:.2g} (relative objective) of the exact solution of the same "
            f"instance; the loop with the PNN governor runs at "
            f"{loop['overhead_ratio']:.2f}x the cost of the ESO-only loop "
            f"({loop['proposed_sim_s_per_s']:.0f} simulated s per s).",
            "- **Solvers.** See sections 6: the PNN (compiled Euler) is "
            f"{float(bench.loc[bench.solver == 'pnn', 'speedup'].iloc[0]):.0f}x faster than "
            "cvxpy with Clarabel at matching accuracy; Clarabel's own API with update() "
            f"{float(bench.loc[bench.solver == 'clarabel', 'speedup'].iloc[0]):.0f}x.",
            f"- **Guideline and theory.** The paper's k_q = {sc.gains.k_q:g} lies "
            f"{'inside' if q_ch['within_guideline'] else 'outside'} its own guideline "
            f"[{q_ch['guideline_low']:g}, {q_ch['guideline_high']:g}]; in the gain sweep the IAE "
            f"of theta_e is {iae(sc.gains.k_q):.3g} at k_q = {sc.gains.k_q:g} against "
            f"{iae(q_ch['guideline_high']):.3g} at the guideline's upper end. Theorem 1's bounds "
            f"hold with margins (bound / observed) from {min(margins):.2g} to "
            f"{max(margins):.2g} (section 5).", "",
            "## 2. Reproduction notes", "", NOTES_FILE.read_text().split("-->\n", 1)[1], "",
            "## 3. The figures of Sec. IV", "",
            *[f"![{f}]({f})" for f in figs], "",
            "## 4. The three controllers", "", ctrl_md,
            "## 5. python-control analyses", "", an_md, "",
            *[f"![{f}]({f})" for f in an_figs], "",
            "## 6. Solver comparison", "", "### Benchmark (seeded instance set)", "", bench_md,
            f"Closed loop: PNN governor {loop['proposed_wall_s']:.3f} s wall against ESO-only "
            f"{loop['eso_wall_s']:.3f} s for {loop['duration_s']:g} s simulated: overhead "
            f"{loop['overhead_ratio']:.2f}x.", "",
            f"### Cross-validation over {', '.join(scen)} ([compare/](compare/summary.md))", "",
            "Every shipped scenario: `auv-study compare --out DIR` (about 10 minutes).", "",
            compare_md.replace("\n## ", "\n#### "),
            "## 7. Every shipped scenario", "", scen_md,
            "## 8. Environment", "", env_md,
        ]
        (work / "index.md").write_text("\n".join(doc) + "\n")
        old = None
        if target.exists():
            old = parent / f".{target.name}.old"
            if old.exists():
                shutil.rmtree(old)
            target.rename(old)
        work.rename(target)
        if old is not None:
            shutil.rmtree(old)
        return target
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
