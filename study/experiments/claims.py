"""The paper's claims C1-C12 as verdicts computed from a run's data by stated numeric rules.

Each :class:`Claim` has the paper's words, the rule that decides ``holds`` / ``partly`` /
``fails``, the verdict and the figure it rests on. Nothing here is fixed text about the result:
the verdict and the figure come from the summaries given (``summarise_run`` of the proposed,
ESO-based and PI runs of one scenario) and, for C11-C12, from the analyses.

The same rules, applied per run (:func:`run_properties`), give the hold rates of campaigns.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from study.sim.metrics import BAND, EXCESS_TOL
from study.sim.summary import RunSummary

__all__ = ["CLAIM_TEXTS", "Claim", "evaluate_claims", "run_properties"]

HOLDS, PARTLY, FAILS = "holds", "partly", "fails"

CLAIM_TEXTS = {
    "C1": "the AUV tracks the path despite the disturbances (Fig. 3)",
    "C2": "the errors converge to a small neighbourhood of the origin (Fig. 4)",
    "C3": "the ESO estimates the total uncertainty accurately, also through the sudden changes "
    "(Fig. 5)",
    "C4": "in the transient the commands break the velocity bounds; the governor's output does "
    "not (Fig. 6)",
    "C5": "during 20-30 s the governor modifies the guidance to keep the input bounds (Fig. 6)",
    "C6": "PI and ESO-based control have faster transients (Fig. 7)",
    "C7": "ESO-based control performs better than PI (Fig. 7)",
    "C8": "in the steady phase the three methods track alike (Fig. 7)",
    "C9": "PI and ESO-based control break the input bounds, in the transient and under the "
    "disturbances; the proposed method never does (Figs. 8, 9)",
    "C10": "the proposed method costs more computation, affordable in real time (Sec. IV)",
    "C11": "the tracking errors are ultimately bounded as Theorem 1 states",
    "C12": "the gains follow the paper's own guideline omega_o/10 <= k <= omega_o/5",
}


@dataclass(frozen=True)
class Claim:
    id: str
    text: str
    rule: str
    verdict: str
    figure: str


def _fmt(v) -> str:
    if v is None:
        return "never"
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def _tb(s: RunSummary) -> float | None:
    return s.tracking.time_to_band_s


def _excess(s: RunSummary, ch: str, window: str) -> float:
    return getattr(getattr(s.input_violations, ch), window).largest


def evaluate_claims(summaries: dict[str, RunSummary], analysis: dict | None = None) -> list[Claim]:
    """C1-C12 for one scenario from the summaries of ``proposed``, ``eso`` and ``pi``."""
    p, e, pi = summaries["proposed"], summaries["eso"], summaries["pi"]
    g = p.governor
    out = []

    def add(cid, rule, verdict, figure):
        out.append(Claim(cid, CLAIM_TEXTS[cid], rule, verdict, figure))

    fin = p.tracking.final_norm
    tb = _tb(p)
    add(
        "C1",
        f"holds if the proposed run enters and stays in ||e|| <= {BAND} (partly if its "
        f"final ||e|| <= {2 * BAND})",
        HOLDS if tb is not None else PARTLY if fin <= 2 * BAND else FAILS,
        f"final ||e|| {_fmt(fin)}, in the band from {_fmt(tb)} s",
    )
    mx = p.tracking.norm_max_last20
    add(
        "C2",
        f"holds if the largest ||e|| over the last 20 % is <= {BAND / 5:g} (partly if <= {BAND:g})",
        HOLDS if mx <= BAND / 5 else PARTLY if mx <= BAND else FAILS,
        f"largest ||e|| over the last 20 %: {_fmt(mx)}",
    )
    eso = p.eso
    rel = max(eso.u.relative or math.inf, eso.q.relative or math.inf)
    relw = max((eso.u.window.relative or 0.0), (eso.q.window.relative or 0.0))
    add(
        "C3",
        "holds if RMS(sigma_hat - sigma)/RMS(sigma) after 5 s is <= 0.2 in both channels "
        "and <= 0.3 within the sudden-change window (partly if <= 0.5 and <= 0.6)",
        HOLDS if rel <= 0.2 and relw <= 0.3 else PARTLY if rel <= 0.5 and relw <= 0.6 else FAILS,
        f"relative error {_fmt(rel)} overall, {_fmt(relw)} in the window",
    )
    v = p.velocity
    cmd_exc = max(v.u_c.transient.largest, v.q_c.transient.largest)
    gov_exc = max(g.max_u_o_excess_of_20_when_feasible, g.max_q_o_excess_of_20_when_feasible)
    add(
        "C4",
        f"holds if u_c or q_c exceed (20) in the first 10 s by > {EXCESS_TOL:g} and "
        f"u_o, q_o never do on solved steps (partly if the commands stay inside)",
        FAILS if gov_exc > EXCESS_TOL else HOLDS if cmd_exc > EXCESS_TOL else PARTLY,
        f"commands beyond (20) by up to {_fmt(cmd_exc)}; governor output by {_fmt(gov_exc)}",
    )
    e_win = max(_excess(e, "u", "window"), _excess(e, "q", "window"))
    p_win = max(_excess(p, "u", "window"), _excess(p, "q", "window"))
    mod = max(g.window_max_modification_u, g.window_max_modification_q)
    add(
        "C5",
        "holds if the ESO law exceeds (4) in the window, the proposed does not, and "
        "a constraint moves the governor's answer from (22)'s unconstrained minimiser "
        "there by > 1e-6 (partly if the ESO law stays inside: nothing to correct)",
        FAILS if p_win > EXCESS_TOL else HOLDS if e_win > EXCESS_TOL and mod > 1e-6 else PARTLY,
        f"ESO law beyond (4) by {_fmt(e_win)} in the window; proposed by {_fmt(p_win)}; "
        f"constraints moved the answer by up to {_fmt(mod)} there",
    )

    def earlier(a, b):  # a reaches the band strictly before b
        return a is not None and (b is None or a < b)

    faster = [earlier(_tb(e), tb), earlier(_tb(pi), tb)]
    add(
        "C6",
        "holds if the ESO-based and the PI run both enter the band before the proposed "
        "(partly if one does)",
        HOLDS if all(faster) else PARTLY if any(faster) else FAILS,
        f"time to band: proposed {_fmt(tb)} s, ESO-based {_fmt(_tb(e))} s, PI {_fmt(_tb(pi))} s",
    )
    ie, ip = e.tracking.norm_iae, pi.tracking.norm_iae
    better = [ie < ip, earlier(_tb(e), _tb(pi)) or _tb(e) == _tb(pi)]
    add(
        "C7",
        "holds if the ESO-based run has the smaller IAE of ||e|| and enters the band no "
        "later than PI (partly if one of the two)",
        HOLDS if all(better) else PARTLY if any(better) else FAILS,
        f"IAE of ||e||: ESO-based {_fmt(ie)}, PI {_fmt(ip)}",
    )
    rms = [s.tracking.norm_rms_last20 for s in (p, e, pi)]
    ratio = max(rms) / max(min(rms), 1e-300)
    add(
        "C8",
        "holds if the RMS of ||e|| over the last 20 % of the three runs are within a "
        "factor 3 (partly: 10)",
        HOLDS if ratio <= 3 else PARTLY if ratio <= 10 else FAILS,
        "RMS ||e|| last 20 %: " + ", ".join(_fmt(r) for r in rms) + f" (ratio {_fmt(ratio)})",
    )
    base_t = min(max(_excess(s, "u", "transient"), _excess(s, "q", "transient")) for s in (e, pi))
    base_w = min(max(_excess(s, "u", "window"), _excess(s, "q", "window")) for s in (e, pi))
    p_all = g.max_input_excess_when_feasible
    add(
        "C9",
        f"holds if ESO-based and PI both exceed (4) by > {EXCESS_TOL:g} in the "
        "transient and in the window while the proposed never does on solved steps "
        "(partly if the baselines exceed in the transient only)",
        FAILS
        if p_all > EXCESS_TOL
        else HOLDS
        if base_t > EXCESS_TOL and base_w > EXCESS_TOL
        else PARTLY
        if base_t > EXCESS_TOL
        else FAILS,
        f"smallest baseline excess: {_fmt(base_t)} (transient), {_fmt(base_w)} (window); "
        f"proposed {_fmt(p_all)}",
    )
    ct = p.control_time
    ce = e.control_time
    dt = p.dt
    p99 = ct.p99_s
    ratio_ct = (ct.p50_s / ce.p50_s) if ct.p50_s and ce.p50_s else None
    add(
        "C10",
        "holds if the proposed controller's per-step time p99 is <= 10 % of the period "
        "(partly if <= the period); its ratio to the ESO law is the 'more computation'",
        FAILS if p99 is None else HOLDS if p99 <= 0.1 * dt else PARTLY if p99 <= dt else FAILS,
        f"p99 {_fmt(p99 * 1e6 if p99 else None)} us of a {dt * 1e3:g} ms period; "
        f"{_fmt(ratio_ct)}x the ESO law's median (measured in the {ct.measured_in} loop)",
    )
    if analysis is not None and "theorem1" in analysis:
        # theorem1_check: bounds at theta_bar -> 1 (the infimum over 0 < theta_bar < 1), the
        # inputs' sizes and the observed errors from one interval
        th = analysis["theorem1"]
        holds_all = all(th["observed"][k] <= th["bounds"][k] for k in th["bounds"])
        margins = {k: th["bounds"][k] / th["observed"][k] for k in th["bounds"]}
        worst = min(margins, key=margins.get)
        since = th.get("after_s")
        add(
            "C11",
            "holds if every observed ||E_i|| from "
            + (f"{_fmt(since)} s" if since is not None else "the onset")
            + " (the onset of the sudden changes) to the end is within its Theorem 1 "
            "bound, taken at theta_bar -> 1 (the infimum over the admissible "
            "0 < theta_bar < 1) with sigma*, l_o*, l_b* from the same interval, and the "
            "smallest margin (bound / observed) is < 100 (partly: within, but the bound "
            "is uninformative)",
            FAILS if not holds_all else HOLDS if margins[worst] < 100 else PARTLY,
            f"smallest margin {_fmt(margins[worst])} ({worst})"
            + (f", sigma* {_fmt(th['sigma_star'])}" if "sigma_star" in th else ""),
        )
    if analysis is not None and "channels" in analysis:
        ch = analysis["channels"]
        within = [bool(ch[c]["within_guideline"]) for c in ("u", "q")]
        add(
            "C12",
            "holds if k_u and k_q both lie in [omega_o/10, omega_o/5] (partly if one does)",
            HOLDS if all(within) else PARTLY if any(within) else FAILS,
            f"k_u = {_fmt(ch['u']['gain'])} {'inside' if within[0] else 'outside'} "
            f"[{_fmt(ch['u']['guideline_low'])}, {_fmt(ch['u']['guideline_high'])}], k_q = "
            f"{_fmt(ch['q']['gain'])} {'inside' if within[1] else 'outside'}",
        )
    return out


def run_properties(s: RunSummary) -> dict[str, bool]:
    """Claim-type properties of one run (for campaign hold rates)."""
    tr = s.tracking
    out = {
        "tracked": tr.time_to_band_s is not None and s.diverged_at_s is None,
        "settled_small": tr.norm_max_last20 <= BAND / 5,
        "input_bounds_kept": max(
            s.input_violations.u.all.largest,
            s.input_violations.q.all.largest,
        )
        <= EXCESS_TOL,
        "input_bounds_kept_in_window": max(
            s.input_violations.u.window.largest,
            s.input_violations.q.window.largest,
        )
        <= EXCESS_TOL,
        "eso_accurate": max(s.eso.u.relative or math.inf, s.eso.q.relative or math.inf) <= 0.2,
        "no_chatter": s.actuator.q.rms_above_1hz <= 0.1,
    }
    if s.governor is not None:
        out["input_bounds_kept"] = s.governor.max_input_excess_when_feasible <= EXCESS_TOL
    return out
