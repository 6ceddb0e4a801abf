"""The paper-style figures of any run: Figs. 3-9 of Sec. IV, for one run or several overlaid.

:func:`plot_run` takes a :class:`~study.sim.simulate.Run`, a loaded
:class:`~study.sim.results.RunResult`, a list of them or a mapping label -> run, with any
scenario and any controller. The first run is the *primary* one: Figs. 4-6 show its signals,
Figs. 3 and 7-9 overlay every run. A figure whose columns a run's log lacks (or holds only NaN)
leaves that run out; a figure no run can draw is returned skipped, with the reason.

No line hides another: run i is drawn with its own colour, dash pattern and width, the first
widest and translucent under the later ones, so two runs that coincide (the ESO-based
controller's input where the governor is inactive) show as a dashed line on a wide band.
Each figure's caption is returned with it; saved figures carry it as their description (PNG
and SVG metadata), and it is the figure's alt text wherever it is shown.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from study.errors import StudyError
from study.report.figures import COLOURS, CONTROLLER_NAMES, new_figure, save, style
from study.report.tables import fmt
from study.sim.metrics import BAND, error_norm, summarise_run

__all__ = ["FIGURES", "RunFigure", "UnknownFigure", "check_figures", "plot_run"]

# name -> the log columns it needs (of every run it draws)
FIGURES: dict[str, tuple[str, ...]] = {
    "fig3_path": ("x", "z", "x_d", "z_d", "theta_e"),
    "fig4_errors": ("t", "x_e", "z_e", "theta_e"),
    "fig5_sigma": ("t", "sigma_u", "sigma_u_hat", "sigma_q", "sigma_q_hat"),
    "fig6_speeds": ("t", "u", "u_c", "u_o", "q", "q_c", "q_o", "q_lower", "q_upper"),
    "fig7_error_norms": ("t", "x_e", "z_e", "theta_e"),
    "fig8_tau_u": ("t", "tau_u", "tau_u_min", "tau_u_max"),
    "fig9_tau_q": ("t", "tau_q", "tau_q_min", "tau_q_max"),
}
# run i's line: dash pattern and width (the first widest, under the others)
_DASHES = ("-", (0, (5, 2)), (0, (1.5, 1.5)), (0, (7, 2, 1.5, 2)), (0, (3, 1, 1, 1, 1, 1)))
_WIDTHS = (2.4, 1.3, 1.1, 1.0, 0.9)
_SPARE_COLOURS = ("C5", "C6", "C7", "C8", "C9")
_WORDS = {2: "two", 3: "three", 4: "four", 5: "five", 6: "six", 7: "seven", 8: "eight"}


class UnknownFigure(StudyError):
    """A figure name :data:`FIGURES` does not have (the message lists the valid ones)."""


@dataclass(frozen=True)
class RunFigure:
    """One paper-style figure of :func:`plot_run`.

    Attributes
    ----------
    name : str
        The figure's name (a key of :data:`FIGURES`; the file stem when saved).
    caption : str
        What the figure shows, with the run's numbers: its caption and alt text.
    figure : matplotlib.figure.Figure or None
        The figure, when nothing was saved (``out`` None); None when saved or skipped.
    paths : tuple of Path
        ``name.png`` and ``name.svg`` when saved.
    skipped : str or None
        Why the figure was not drawn (the columns no run has); None when drawn.
    """

    name: str
    caption: str
    figure: Figure | None = None
    paths: tuple[Path, ...] = ()
    skipped: str | None = None


@dataclass(frozen=True)
class _Entry:
    label: str
    log: pd.DataFrame
    scenario: Any
    summary: Any
    uses_governor: bool
    colour: str
    dash: Any
    width: float
    alpha: float

    @property
    def name(self) -> str:
        return CONTROLLER_NAMES.get(self.label, self.label)

    def line(self) -> dict:
        return {
            "color": self.colour,
            "ls": self.dash,
            "lw": self.width,
            "alpha": self.alpha,
            "label": self.name,
        }

    def has(self, cols: Iterable[str]) -> list[str]:
        """The columns of ``cols`` this run lacks (absent or only NaN)."""
        out = []
        for c in cols:
            if c not in self.log:
                out.append(c)
            elif pd.api.types.is_numeric_dtype(self.log[c]) and not self.log[c].notna().any():
                out.append(c)
        return out


def check_figures(names: Iterable[str] | None) -> tuple[str, ...]:
    """The figure names asked for, in :data:`FIGURES` order (all for None).

    Raises
    ------
    UnknownFigure
        For a name not in :data:`FIGURES`, listing the valid ones.
    """
    if names is None:
        return tuple(FIGURES)
    names = [n.strip() for n in names if n.strip()]
    for n in names:
        if n not in FIGURES:
            raise UnknownFigure(f"unknown figure {n!r}; valid: {', '.join(FIGURES)}")
    if not names:
        raise UnknownFigure(f"no figure named; valid: {', '.join(FIGURES)}")
    return tuple(n for n in FIGURES if n in names)


def labelled_runs(runs) -> list[tuple[str, Any]]:
    """``(label, run)`` of a run, a sequence or a mapping: runs of one controller told apart
    by their seed (and their place where the seed is shared)."""
    return _runs(runs)


def _runs(runs) -> list[tuple[str, Any]]:
    if isinstance(runs, Mapping):
        return [(str(k), r) for k, r in runs.items()]
    if isinstance(runs, Sequence) and not isinstance(runs, str):
        items = list(runs)
    else:
        items = [runs]
    labels = [str(r.controller) for r in items]
    out = []
    for i, (lab, r) in enumerate(zip(labels, items, strict=True)):
        if labels.count(lab) > 1:
            seed = r.scenario.seed
            lab = f"{lab} (seed {seed})"
            if sum(1 for x in items if x.scenario.seed == seed) > 1:
                lab = f"{lab} #{i + 1}"
        out.append((lab, r))
    return out


def _entries(runs) -> list[_Entry]:
    items = _runs(runs)
    if not items:
        raise StudyError("plot_run: no run to plot")
    out, spare = [], iter(_SPARE_COLOURS * 4)
    for i, (label, r) in enumerate(items):
        summary = getattr(r, "summary", None)
        if summary is None or callable(summary):
            summary = summarise_run(r)
        log = r.log
        x = pd.to_numeric(log["x"], errors="coerce") if "x" in log else None
        if x is not None and not x.notna().all():  # a diverged run: its finite part
            log = log[x.notna().to_numpy()]
        n = len(items)
        out.append(
            _Entry(
                label,
                log,
                r.scenario,
                summary,
                bool(r.uses_governor),
                COLOURS.get(label) or next(spare),
                _DASHES[i % len(_DASHES)] if n > 1 else "-",
                _WIDTHS[min(i, len(_WIDTHS) - 1)] if n > 1 else 1.2,
                0.55 if n > 1 and i == 0 else 1.0,
            )
        )
    return out


def _span(sc, t) -> tuple[float, float] | None:
    """The sudden-change window within the run's time (None where it falls outside)."""
    d = sc.disturbance
    t = pd.to_numeric(pd.Series(t), errors="coerce").dropna()
    if not len(t):
        return None
    lo, hi = max(d.step_start, float(t.min())), min(d.step_end, float(t.max()))
    return (lo, hi) if hi > lo else None


def _window(ax, e: _Entry) -> None:
    span = _span(e.scenario, e.log.t)
    if span is not None:
        ax.axvspan(*span, color="0.88", zorder=0, label="sudden changes")


def _several(entries: list[_Entry], what: str) -> str:
    """'the three controllers' / 'the proposed controller'."""
    if len(entries) == 1:
        return f"the {entries[0].name} controller"
    return f"the {_WORDS.get(len(entries), str(len(entries)))} {what}"


# -- the figures: each returns (figure, caption) -------------------------------------------
def _fig3(es: list[_Entry], p: _Entry):
    L = p.log
    with style():
        fig, ax = new_figure(6.4, 3.4)
        ax.plot(L.x_d, L.z_d, color="k", lw=0.8, label="desired path")  # thin: runs show on it
        for e in es:
            ax.plot(e.log.x, e.log.z, **e.line())
        ax.invert_yaxis()
        ax.set(xlabel=r"$x$ (m)", ylabel=r"$z$ (m, down)", title="Fig. 3: path following")
        ax.legend()
    x0, z0 = float(L.x.iloc[0]), float(L.z.iloc[0])
    xd, zd = float(L.x_d.iloc[0]), float(L.z_d.iloc[0])
    gap = math.hypot(x0 - xd, z0 - zd)
    th = math.degrees(float(L.theta_e.iloc[0]))
    who, runs = (
        ("each controller", "Every run starts")
        if len(es) > 1
        else (f"the {p.name} controller", "The run starts")
    )
    return fig, (
        f"The vehicle's path with {who} against the desired path "
        f"({p.scenario.path.kind}; the paper's Fig. 3). {runs} at x = {x0:.3g} m, "
        f"z = {z0:.3g} m; the path starts at x = {xd:.3g} m, z = {zd:.3g} m, "
        f"{gap:.2g} m away, with a pitch error of {th:.2g} degrees."
    )


def _fig4(es: list[_Entry], p: _Entry):
    L, sc = p.log, p.scenario
    with style():
        fig, axs = new_figure(6.4, 4.8, rows=3, sharex=True)
        for ax, col, lab in zip(
            axs,
            ("x_e", "z_e", "theta_e"),
            (r"$x_e$ (m)", r"$z_e$ (m)", r"$\theta_e$ (rad)"),
            strict=True,
        ):
            _window(ax, p)
            ax.plot(L.t, L[col])
            ax.set(ylabel=lab)
        axs[-1].set(xlabel=r"$t$ (s)")
        axs[0].set_title(f"Fig. 4: path-following errors ({p.name})")
    tr = p.summary.tracking
    has = _span(sc, L.t) is not None
    window = "; the grey band is the sudden-change window" if has else ""
    return fig, (
        f"Errors of the {p.name} controller (Fig. 4). ||e|| enters the "
        f"{tr.band} band at {fmt(tr.time_to_band_s)} s and "
        f"ends at {fmt(tr.final_norm)}{window}."
    )


def _fig5(es: list[_Entry], p: _Entry):
    L = p.log
    with style():
        fig, axs = new_figure(6.4, 4.0, rows=2, sharex=True)
        for ax, ch, lab in zip(
            axs, ("u", "q"), (r"$\sigma_u$ (m/s$^2$)", r"$\sigma_q$ (rad/s$^2$)"), strict=True
        ):
            _window(ax, p)
            ax.plot(
                L.t, L[f"sigma_{ch}"], lw=2.2, alpha=0.55, label=r"$\sigma$ (true, nominal masses)"
            )
            ax.plot(L.t, L[f"sigma_{ch}_hat"], "--", lw=1.0, label=r"$\hat\sigma$ (ESO)")
            ax.set(ylabel=lab)
        axs[0].legend(loc="upper right")
        axs[-1].set(xlabel=r"$t$ (s)")
        axs[0].set_title("Fig. 5: total uncertainty and its estimate")
    eso = p.summary.eso
    return fig, (
        f"The total uncertainty (12), with the nominal masses, against "
        f"the ESO's estimate (Fig. 5): relative RMS error after 5 s "
        f"{fmt(eso.u.relative)} (surge), {fmt(eso.q.relative)} "
        f"(pitch)."
    )


def _fig6(es: list[_Entry], p: _Entry):
    L, sc = p.log, p.scenario
    gov = p.uses_governor
    with style():
        fig, axs = new_figure(6.4, 4.4, rows=2, sharex=True)
        for ax, ch, lab in zip(axs, ("u", "q"), (r"$u$ (m/s)", r"$q$ (rad/s)"), strict=True):
            _window(ax, p)
            ax.plot(L.t, L[f"{ch}_c"], lw=2.2, alpha=0.45, label="commanded (9)")
            if gov:
                ax.plot(L.t, L[f"{ch}_o"], ls=(0, (5, 2)), lw=1.2, label="governor output")
            ax.plot(L.t, L[ch], lw=0.9, label="actual")
            if ch == "u":
                ax.axhline(sc.bounds.u_upper, color="r", ls=":", label="bounds (20)")
                ax.axhline(sc.bounds.u_lower, color="r", ls=":")
            else:
                ax.plot(L.t, L.q_upper, "r:", label="bounds (20)")
                ax.plot(L.t, L.q_lower, "r:")
            ax.set(ylabel=lab)
        axs[0].legend(ncol=2, loc="lower right")
        axs[-1].set(xlabel=r"$t$ (s)")
        axs[0].set_title(
            "Fig. 6: commanded, optimal and actual speeds"
            if gov
            else f"Fig. 6: commanded and actual speeds ({p.name})"
        )
    v = p.summary.velocity
    cmd_excess = max(v.u_c.transient.largest, v.q_c.transient.largest)
    if gov and p.summary.governor is not None:
        g = p.summary.governor
        gov_excess = max(g.max_u_o_excess_of_20_when_feasible, g.max_q_o_excess_of_20_when_feasible)
        return fig, (
            f"Commanded (9), governor and actual speeds (Fig. 6). The "
            f"commands leave the velocity bounds (20) by up to {fmt(cmd_excess)}"
            f" in the first 10 s; the governor's output by {fmt(gov_excess)}"
            f" on solved steps."
        )
    act = max(v.u.transient.largest, v.q.transient.largest)
    return fig, (
        f"Commanded (9) and actual speeds of the {p.name} controller, which has no governor "
        f"(Fig. 6). The commands leave the velocity bounds (20) by up to {fmt(cmd_excess)} in "
        f"the first 10 s, the actual speeds by {fmt(act)}."
    )


def _fig7(es: list[_Entry], p: _Entry):
    with style():
        fig, ax = new_figure(6.4, 3.4)
        _window(ax, p)
        for e in es:
            L = e.log
            ax.semilogy(L.t, error_norm(L.x_e, L.z_e, L.theta_e) + 1e-12, **e.line())
        ax.axhline(BAND, color="k", lw=0.6, ls=":", label=f"band {BAND:g}")
        ax.set(xlabel=r"$t$ (s)", ylabel=r"$\|e\|$ (m, rad)", title="Fig. 7: error norms")
        ax.legend(ncol=2)
    norms = "Error norms" if len(es) > 1 else "Error norm"
    return fig, (
        f"{norms} of {_several(es, 'controllers')} (Fig. 7); time to "
        "the band: "
        + ", ".join(f"{e.name} {fmt(e.summary.tracking.time_to_band_s)} s" for e in es)
        + "."
    )


def _fig_tau(es: list[_Entry], p: _Entry, no: int, ch: str, unit: str):
    L = p.log
    with style():
        fig, axs = new_figure(6.4, 4.8, rows=2, sharex=True)
        for k, ax in enumerate(axs):
            _window(ax, p)
            for e in es:
                ax.plot(e.log.t, e.log[f"tau_{ch}"], **e.line())
            ax.plot(L.t, L[f"tau_{ch}_max"], "r:", label="bounds (4)")
            ax.plot(L.t, L[f"tau_{ch}_min"], "r:")
            if k == 1:  # zoom on the bounds: the lower panel keeps the detail
                lim = 1.6 * max(abs(L[f"tau_{ch}_max"]).max(), abs(L[f"tau_{ch}_min"]).max())
                if np.isfinite(lim) and lim > 0:
                    ax.set_ylim(-lim, lim)
            ax.set(ylabel=rf"$\tau_{ch}$ ({unit})")
        axs[0].set_title(
            f"Fig. {no}: input " + rf"$\tau_{ch}$" + " (top: full range; bottom: near the bounds)"
        )
        # below the panels, off every line (inside the upper panel it covered the upper bound)
        handles, labels = axs[0].get_legend_handles_labels()
        fig.legend(handles, labels, ncol=len(labels), loc="outside lower center")
        axs[-1].set(xlabel=r"$t$ (s)")
    exc = {e.name: getattr(e.summary.input_violations, ch).all.largest for e in es}
    return fig, (
        f"The {'surge' if ch == 'u' else 'pitch'} input of "
        f"{_several(es, 'controllers')} (Fig. {no}), with the bounds (4). The upper panel "
        f"shows the whole excursion, the lower one the bounds: largest excess commanded "
        + ", ".join(f"{c} {fmt(x)} {unit}" for c, x in exc.items())
        + (
            " (the lines are the inputs applied: the actuators clip every command to (4))."
            if p.scenario.bounds.saturate
            else " (applied as commanded: the actuators do not saturate)."
        )
        + (
            f" The bounds drawn are the {p.name} run's: the pitch bounds move with each run's "
            "own speed."
            if ch == "q" and len(es) > 1
            else ""
        )
    )


_DRAW = {
    "fig3_path": _fig3,
    "fig4_errors": _fig4,
    "fig5_sigma": _fig5,
    "fig6_speeds": _fig6,
    "fig7_error_norms": _fig7,
    "fig8_tau_u": lambda es, p: _fig_tau(es, p, 8, "u", "N"),
    "fig9_tau_q": lambda es, p: _fig_tau(es, p, 9, "q", "N m"),
}
_PRIMARY_ONLY = {"fig4_errors", "fig5_sigma", "fig6_speeds"}


def plot_run(
    runs, figures: Iterable[str] | None = None, out: str | Path | None = None
) -> list[RunFigure]:
    """The figures of one run or several overlaid, of any model family.

    A vertical-plane run gets the paper-style figures (Figs. 3-9 of Sec. IV); a run of
    another family its family's (:meth:`study.report.family.ReportPart.plot_run`: 6-DOF's
    :data:`~study.report.figures3d.FIGURES3D`, the path in 3-D with plan and depth views, the
    track errors, the inputs against their bounds).

    Parameters
    ----------
    runs : Run, RunResult, sequence of them, or mapping label -> run
        Any scenario and controller of one family; the first is the primary run (Figs. 4-6).
        Runs of one controller are told apart by their seed.
    figures : iterable of str, optional
        Names of the family's figures (vertical: :data:`FIGURES`; default: all).
    out : path, optional
        A folder to save ``NAME.png`` (200 dpi) and ``NAME.svg`` into (created if missing);
        without it the figures are returned as :class:`~matplotlib.figure.Figure` objects.

    Returns
    -------
    list of RunFigure
        One per figure asked for, in :data:`FIGURES` order: drawn (with its caption) or
        skipped (with the reason).

    Raises
    ------
    UnknownFigure
        For a figure name that is not one of :data:`FIGURES`.
    """
    families = {getattr(r, "family", "vertical") for _, r in _runs(runs)}
    if len(families) > 1:
        raise StudyError(
            f"plot_run: runs of several model families ({', '.join(sorted(families))})"
        )
    if families and families != {"vertical"}:
        from study.family import get_family

        return get_family(families.pop()).report_part().plot_run(runs, figures, out)
    names = check_figures(figures)
    entries = _entries(runs)
    p = entries[0]
    folder = None
    if out is not None:
        from study.files import prepare_folder

        folder = prepare_folder(out)
    result = []
    for name in names:
        need = FIGURES[name]
        miss = p.has(need)
        if miss and name in _PRIMARY_ONLY | {"fig3_path"}:  # the primary draws the references
            result.append(RunFigure(name, "", skipped=f"{p.label}'s log has no {', '.join(miss)}"))
            continue
        drawn = [e for e in entries if not e.has(need)]
        left = [e for e in entries if e.has(need)]
        if not drawn:
            result.append(RunFigure(name, "", skipped=f"no run's log has {', '.join(need)}"))
            continue
        fig, caption = _DRAW[name](drawn if name not in _PRIMARY_ONLY else [p], p)
        if left and name not in _PRIMARY_ONLY:
            why = "; ".join(f"{e.name} (no {', '.join(e.has(need))})" for e in left)
            caption += f" Left out: {why}."
        if folder is None:
            result.append(RunFigure(name, caption, figure=fig))
        else:
            with style():  # the style's savefig settings (tight box, stable SVG ids)
                paths = save(fig, folder, name, description=caption)
            result.append(RunFigure(name, caption, paths=tuple(paths)))
    return result
