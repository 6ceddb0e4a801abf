"""A campaign's files, Markdown and figures (``auv-study campaign``, the report's campaigns).

:func:`write_campaign` writes a :class:`~study.experiments.campaign.CampaignResult` into its
folder: ``summary.json`` (the statistics), the figures (:func:`draw_figures`: ECDFs of the
largest input excess and the final error, and the final error against each sampled number) and
``summary.md`` (:func:`render_summary`). :func:`hold_rates` is the hold-rate table of both. A
campaign of any model family has the same files; what differs (the columns its figures plot,
the words of its summary, its claims) comes from the family's report part
(:mod:`study.report.family`).
Every file is written aside and renamed; a full disk is one line (:class:`OutputError`), the
runs already in ``runs.parquet`` kept.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from study.experiments.campaign import CampaignResult
from study.files import OutputError, write_text
from study.report.figures import (
    COLOURS,
    CONTROLLER_NAMES,
    LINES,
    MARKERS,
    new_figure,
    save,
    style,
)
from study.report.tables import fmt, interval_text, markdown_table
from study.sim.metrics import jsonable

__all__ = [
    "claims_table",
    "describe_sample",
    "draw_figures",
    "hold_rates",
    "render_summary",
    "write_campaign",
]


def describe_sample(sample: dict) -> str:
    """A spec's ``[sample]`` in words, from the distributions themselves."""
    parts = []
    for key, d in sample.items():
        kind = d.get("kind")
        if kind == "uniform":
            parts.append(f"{key} uniform in [{fmt(d['low'])}, {fmt(d['high'])}]")
        elif kind == "normal":
            parts.append(
                f"{key} normal (mean {fmt(d['mean'])}, std {fmt(d['std'])}) within "
                f"[{fmt(d.get('low', -math.inf))}, {fmt(d.get('high', math.inf))}]"
            )
        elif kind == "choice":
            vals = d["values"]
            kinds = [v.get("kind", "?") if isinstance(v, dict) else fmt(v) for v in vals]
            parts.append(f"{key} one of {len(vals)} ({', '.join(kinds)})")
        elif kind == "integers":
            parts.append(f"{key} integers in [{d['low']}, {d['high']})")
        elif kind == "loguniform":
            parts.append(f"{key} log-uniform in [{fmt(d['low'])}, {fmt(d['high'])}]")
        elif kind == "index":
            parts.append(f"{key} = {d['start']} + the run's index")
        else:
            parts.append(f"{key} ({kind})")
    return "; ".join(parts)


def hold_rates(stats: dict, display_names: bool = False) -> pd.DataFrame:
    """Per controller and property: the share of runs it holds in and its Wilson interval.

    ``display_names``: the controllers' printed names and the report's column names; else the
    registry names and ``summary.md``'s, with the number of runs.
    """
    rows = []
    for c, e in stats["controllers"].items():
        for p, r in e["hold_rates"].items():
            interval = f"[{r['ci95'][0]:.1%}, {r['ci95'][1]:.1%}]"
            if display_names:
                rows.append(
                    {
                        "controller": CONTROLLER_NAMES.get(c, c),
                        "property": p,
                        "holds in": f"{r['share']:.1%}",
                        "95 % interval": interval,
                    }
                )
            else:
                rows.append(
                    {
                        "controller": c,
                        "property": p,
                        "holds in": f"{r['share']:.1%}",
                        "95 % CI": interval,
                        "runs": r["n"],
                    }
                )
    return pd.DataFrame(rows)


def claims_table(stats: dict) -> pd.DataFrame | None:
    """Per claim of ``stats["claims"]``: the verdict on the rate, counts and the interval."""
    recs = stats.get("claims")
    if not recs:
        return None
    return pd.DataFrame(
        [
            {
                "claim": f"{r['id']}: {r['text']}",
                "verdict": r["verdict"],
                "holds / partly / fails": f"{r['holds']} / {r['partly']} / {r['fails']}",
                "hold rate [95 %]": interval_text(r["rate"], r["ci_low"], r["ci_high"]),
            }
            for r in recs
        ]
    )


def render_summary(result: CampaignResult, figures: list[str]) -> str:
    """``summary.md``: hold rates, quantiles, parameters tied to failures, ``figures`` linked."""
    spec, table, stats = result.spec, result.table, result.statistics
    from study.family import get_family

    part = get_family(spec.family).report_part()
    words = part.campaign_lines(spec, stats)
    base = " ".join(words.get("base", [spec.base]))
    lines = [
        f"# Campaign {spec.name}",
        "",
        f"{spec.runs} runs of {base} x {len(spec.controllers)} controllers "
        f"({', '.join(spec.controllers)}), master seed {spec.seed}; sampled: "
        f"{', '.join(spec.sample) or 'nothing'}. {stats.get('rows', len(table))} of "
        f"{stats.get('expected_rows', len(table))} rows (spec key {stats.get('spec_key', '?')}: "
        f"this spec's rows with run < {spec.runs}); "
        f"{stats.get('computed_this_invocation', 0)} computed in this invocation in "
        f"{fmt(stats.get('wall_s_this_invocation', 0.0))} s.",
        "",
    ]
    if words.get("setup"):
        lines += [*words["setup"], ""]
    retry, missing = stats.get("retryable", 0), stats.get("missing", 0)
    lines += [
        "A failed run is final when the model failed (a StudyError or ValueError from the "
        "scenario, any other exception of the code, a diverged run) and counts as a failure "
        "below; it is transient when the machine failed (OSError such as a full disk, "
        "MemoryError, a killed worker): left out of these statistics and retried by a rerun.",
        "",
    ]
    if retry or missing:
        lines += [
            f"**Incomplete:** {retry} transient failures and {missing} rows never written are "
            "left out; run the same command again to compute them.",
            "",
        ]
    orows = [  # a record written before the outcomes were counted has no "status"
        {
            "controller": c,
            "runs": e["rows"],
            **({"tracked": e["tracked"]} if "tracked" in e else {}),
            **{f"status {k}": int(v) for k, v in sorted(e["status"].items())},
            **(
                {"(4) broken": _broken(e["input_bounds_broken"])}
                if "input_bounds_broken" in e
                else {}
            ),
            **({"contract": e["contract"]} if "contract" in e else {}),
            "failures": e["failures"],
        }
        for c, e in stats["controllers"].items()
        if "status" in e and "rows" in e
    ]
    if orows:
        lines += [
            "## Run outcomes",
            "",
            "Per controller: how the runs ended (``diverged``: the state left the finite range; "
            "its quantiles below are over the part before"
            + "".join(f"; {w}" for w in words.get("outcomes", []))
            + "), how many broke the input bounds (4) (with the Wilson 95 % interval), and "
            "the failures by the controller's own contract:",
            "",
            *[
                f"- {c} (`{e['contract']}`): {e['contract_rule']}."
                for c, e in stats["controllers"].items()
                if "contract" in e
            ],
            "",
            markdown_table(pd.DataFrame(orows).fillna(0)),
            "",
        ]
    lines += ["## Hold rates (Wilson 95 % intervals)", ""]
    if words.get("hold_rates"):
        lines += [*words["hold_rates"], ""]
    lines += [markdown_table(hold_rates(stats)), ""]
    ct = claims_table(stats)
    if ct is not None:
        lines += [*words["claims_title"], "", *words["claims"], "", markdown_table(ct), ""]
    qrows = []
    for c, e in stats["controllers"].items():
        for m, q in e["quantiles"].items():
            qrows.append({"controller": c, "metric": m, **q})
    if qrows:
        lines += ["## Quantiles of the metrics", "", markdown_table(pd.DataFrame(qrows)), ""]
    lines += _association_lines(stats, part.campaign_figures.failure)
    if figures:
        lines += ["## Figures", ""]
        captions = part.campaign_figures.captions
        for f in figures:
            lines += [f"![{captions.get(f, f)}]({f}.png)", "", f"*{captions.get(f, f)}*", ""]
    return "\n".join(lines)


def _broken(b: dict) -> str:
    """``k (share [lo, hi])`` of the runs that broke (4)."""
    if not b.get("n"):
        return "-"
    return f"{b['runs']} ({b['share']:.1%} [{b['ci95'][0]:.1%}, {b['ci95'][1]:.1%}])"


def _association_lines(stats: dict, failure: str) -> list[str]:
    """The section naming, per controller, the sampled parameters that separate its failed
    runs (:func:`study.experiments.campaign.failure_association`): the test, p-value, effect."""
    from study.experiments.campaign import ASSOCIATION_P

    ctrls = stats["controllers"]
    if not ctrls:
        return []
    lines = [
        "## Sampled parameters most associated with failures",
        "",
        failure
        + " Per controller, each sampled parameter tested between its failed and other runs: "
        "a number by the Mann-Whitney U test (effect: the AUC, P(failed run's value > "
        "other's); 0.5 is no association), a choice by Fisher's exact test (two values) or "
        f"the chi-square test (more; effect: the failure share at each value). p < "
        f"{ASSOCIATION_P:g} separates; the five smallest p-values are listed.",
        "",
    ]
    arows = []
    for c, e in ctrls.items():
        n, k = e.get("rows", 0), e.get("failures", 0)
        sep = e.get("separating")
        if not n:
            continue
        if k == 0:
            lines.append(f"- {c}: no run failed, so nothing separates its failed runs.")
        elif k == n:
            lines.append(
                f"- {c}: every run failed, so no parameter separates its failed runs from the "
                "others (the association needs both)."
            )
        elif sep is not None:
            said = ", ".join(sep) if sep else f"no parameter at p < {ASSOCIATION_P:g}"
            lines.append(f"- {c}: {k} of {n} runs failed; separated by {said}.")
        for a in e.get("associated_with_failure", []):
            arows.append(
                {
                    "controller": c,
                    "failures": k,
                    "parameter": a["parameter"],
                    **(
                        {"test": a["test"], "p-value": a["p_value"], "effect": a["effect"]}
                        if "test" in a  # a record of before the tests has auc or shares
                        else {x: v for x, v in a.items() if x not in ("parameter", "strength")}
                    ),
                }
            )
    lines.append("")
    if arows:
        lines += [markdown_table(pd.DataFrame(arows)), ""]
    return lines


def few_draws(n: int, z: float | None = None) -> str:
    """A sentence when ``n`` draws are too few for a rate to be judged ``holds`` at the
    quantile ``z`` (default: the vertical claims' family-wise one)."""
    from study.experiments.claims import draws_to_hold, family_z, wilson

    z = family_z() if z is None else z
    need = draws_to_hold(z)
    if n == 0 or n >= need:
        return ""
    return (
        f" With {n} draws even a claim that holds in every one has a family-wise interval "
        f"starting at {wilson(n, n, z)[0]:.2f}, so no verdict is holds: that takes {need} "
        "draws or more (`--runs`)."
    )


def write_campaign(out: Path, result: CampaignResult) -> str:
    """``summary.json``, the figures and ``summary.md`` into ``out``; returns the Markdown.

    The figures are drawn into a temporary folder inside ``out`` and renamed into place.

    Raises
    ------
    OutputError
        If a file cannot be written (a full disk): one line; ``runs.parquet`` is untouched.
    """
    out = Path(out)
    work = None
    try:
        write_text(out / "summary.json", json.dumps(jsonable(result.statistics), indent=2) + "\n")
        work = Path(tempfile.mkdtemp(prefix=".figures-", dir=out))
        figures = draw_figures(work, result)
        for f in sorted(work.iterdir()):
            os.replace(f, out / f.name)
        text = render_summary(result, figures)
        write_text(out / "summary.md", text)
    except (OSError, OutputError) as exc:  # a full disk, from the writers or the figures
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise OutputError(
            f"{out}: cannot write the summary ({why}); the runs in "
            f"{out / 'runs.parquet'} are kept, a rerun writes it without recomputing them"
        ) from None
    finally:
        if work is not None:
            with contextlib.suppress(OSError):
                shutil.rmtree(work)
    return text


def draw_figures(out: Path, result: CampaignResult) -> list[str]:
    """``ecdf`` and ``final_norm_vs_samples`` (PNG and SVG) into ``out``; returns their names.

    Nothing is drawn for an empty table or one without final errors. A 3-D campaign's input
    panel is the share of periods outside (4) on a linear axis (most runs keep them: 0).
    """
    table = result.table
    from study.family import get_family

    cf = get_family(result.spec.family).report_part().campaign_figures
    final = cf.final
    if table.empty or final not in table:
        return []
    names = []
    panels = cf.excess_panels()
    with style():
        # one unit per axis: a panel per input-bound figure, the final error last
        fig, axs = new_figure(3.5 * (len(panels) + 1), 3.0, cols=len(panels) + 1)
        axs = np.atleast_1d(axs).ravel()
        for c, g in table.groupby("controller", sort=False):
            fin = pd.to_numeric(g[final], errors="coerce").dropna().to_numpy()
            series = [excess(g) for _, excess in panels] + [fin]
            for ax, x in zip(axs, series, strict=True):
                x = np.sort(x)
                if x.size:
                    ax.step(
                        np.maximum(x, 1e-16) if cf.excess_log and ax is not axs[-1] else x,
                        np.arange(1, x.size + 1) / x.size,
                        where="post",
                        color=COLOURS.get(c),
                        label=CONTROLLER_NAMES.get(c, c),
                        **LINES.get(c, {}),
                    )
        for ax, (label, _) in zip(axs, panels, strict=False):
            ax.set(xscale="log" if cf.excess_log else "linear", xlabel=label)
        axs[0].set(ylabel="share of runs")
        axs[-1].set(xscale="log", xlabel=cf.final_label)
        axs[0].legend()
        save(fig, out, "ecdf")
        names.append("ecdf")
        samples = [
            c
            for c in table.columns
            if c.startswith("sample.")
            and pd.to_numeric(table[c], errors="coerce").notna().all()
            # a seed drawn as start + run says nothing on an axis
            and result.spec.sample.get(c[7:], {}).get("kind") != "index"
        ]
        if samples:
            k = len(samples)
            fig, axs = new_figure(
                3.0 * min(k, 3), 2.6 * math.ceil(k / 3), rows=math.ceil(k / 3), cols=min(k, 3)
            )
            axs = np.atleast_1d(axs).ravel()
            for ax, s in zip(axs, samples, strict=False):
                for c, g in table.groupby("controller", sort=False):
                    ax.plot(
                        pd.to_numeric(g[s]),
                        pd.to_numeric(g[final], errors="coerce"),
                        MARKERS.get(c, "."),
                        ms=3,
                        mfc="none",
                        alpha=0.7,
                        color=COLOURS.get(c),
                        label=CONTROLLER_NAMES.get(c, c),
                    )
                ax.set(xlabel=s[7:], ylabel=cf.samples_label, yscale="log")
            for ax in axs[k:]:  # the grid's unused panels
                ax.set_visible(False)
            axs[0].legend()
            save(fig, out, "final_norm_vs_samples")
            names.append("final_norm_vs_samples")
    return names
