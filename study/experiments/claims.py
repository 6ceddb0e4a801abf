"""The paper's claims C1-C11 as verdicts computed from runs by stated numeric rules, and the
checks that hold by construction, as rates over disturbance seeds.

Each :class:`Claim` has the paper's words, the rule that decides ``holds`` / ``partly`` /
``fails``, the verdict and the figure it rests on, for one draw (one disturbance realisation:
the proposed, ESO-based and PI runs of one scenario). Nothing here is fixed text about the
result: the verdict and the figure come from the summaries given and, for C11 and the gain
check, from :func:`claim_analysis`.

**Claims and checks.** A *claim* (``Kind.CLAIM``) is an empirical statement of the paper that
a run can contradict. A *check* (``Kind.CHECK``) holds by construction where the construction
is right, and is counted so that a broken construction shows: the governor's output inside
(20) (the box (21) is (20) intersected with what (4) allows, so only the steps where the two
cannot both hold, ``relaxed_velocity``, may leave (20): they are counted), the proposed inputs
inside (4) (the box (21) is built from (17) with the same sigma_hat the law uses), and the
paper's gain guideline (constants of the scenario).

**Rates.** :func:`claim_rates` turns the verdicts of many draws into a :class:`ClaimRate` per
claim: the counts (a draw without the claim's premise is ``not applicable``, counted apart),
the hold rate with its Wilson interval at a family-wise quantile (:func:`family_z`:
Bonferroni over the claims and checks and the looks of a sequential run), the verdict of the
scenario's own seed, and a verdict on the rate (:data:`RATE_RULE`): ``holds`` if the hold
rate's interval starts at >= 0.9, ``fails`` if that of (holds + partly) ends at <= 0.5,
``partly`` if the hold rate's interval ends below 0.9 and that of (holds + partly) starts above
0.5, otherwise ``undecided`` at that n. ``auv-study claims``
(:func:`study.experiments.claimrun.run_claims`) runs the draws over a designed population and
over seeds alone; campaigns evaluate the same rules per draw.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
from dataclasses import dataclass
from typing import Any

from study.sim.metrics import BAND, EXCESS_TOL
from study.sim.summary import RunSummary

__all__ = [
    "CHECK_WHY",
    "CELL_RULE",
    "CLAIMS",
    "CLAIM_TEXTS",
    "VERTICAL_CLAIMS",
    "C6_TIE",
    "C8_RATIO",
    "DEPENDS",
    "FAILS",
    "HOLDS",
    "NOT_APPLICABLE",
    "PARTLY",
    "RATE_RULE",
    "UNDECIDED",
    "VERDICTS",
    "Claim",
    "ClaimInfo",
    "ClaimRate",
    "Effect",
    "Kind",
    "claim_analysis",
    "cell_verdict",
    "claim_rates",
    "draw_claims",
    "draws_to_hold",
    "family_z",
    "evaluate_claims",
    "evaluate_draw",
    "rate_verdict",
    "run_properties",
    "wilson",
]

HOLDS, PARTLY, FAILS, DEPENDS = "holds", "partly", "fails", "depends"
# a draw without the claim's premise (C5 with nothing to correct, C11 with no interval), and a
# rate whose interval has not decided by the last draw
NOT_APPLICABLE, UNDECIDED = "not applicable", "undecided"
VERDICTS = (HOLDS, PARTLY, FAILS, UNDECIDED, NOT_APPLICABLE)
# C6: a transient IAE within 5 % of the proposed run's is a tie (about the spread of the
# transient over disturbance seeds on the paper scenario: settling times within 0.4 s of 10-19 s)
C6_TIE = 0.05
# C8: "alike" as a ratio of the largest to the smallest steady RMS (the paper gives no number:
# within half again holds, within 2.5x partly; chosen here, not tuned to a result)
C8_RATIO = (1.5, 2.5)
# ... unless all three are below a fiftieth of the band (1e-3): errors that small are alike
# whatever their ratio (without disturbances 1e-5 against 3e-5 would "fail")
C8_FLOOR = BAND / 50
# The verdict on a rate (module docstring).
RATE_HOLDS_LOW, RATE_FAILS_HIGH = 0.9, 0.5
# Family-wise 95 %: Bonferroni over the intervals on the first screen (14: C1-C11, K1-K3) and
# the looks of a sequential run (claimrun.LOOKS)
FAMILY_ALPHA, FAMILY_INTERVALS = 0.05, 14


def family_z(intervals: int = FAMILY_INTERVALS, looks: int = 1, alpha: float = FAMILY_ALPHA):
    """The two-sided normal quantile of a Bonferroni family of ``intervals x looks``
    intervals at family-wise level ``1 - alpha`` (2.91 for 14 x 1, 3.32 for 14 x 4)."""
    from statistics import NormalDist

    return NormalDist().inv_cdf(1.0 - alpha / (2.0 * intervals * looks))


Z_95 = 1.959964  # a single 95 % interval (the sensitivity cells' and 3-D figures' own)
RATE_RULE = (
    f"holds if the interval of the hold rate starts at >= {RATE_HOLDS_LOW:g}; fails if that "
    f"of the rate of holds or partly ends at <= {RATE_FAILS_HIGH:g}; partly if the hold "
    f"rate's interval ends below {RATE_HOLDS_LOW:g} and that of holds or partly starts above "
    f"{RATE_FAILS_HIGH:g} (it holds on some set-ups or in part); otherwise undecided at that "
    "n. Draws without the claim's premise are not applicable and left out of the rate"
)
# A sensitivity cell has 10-20 seeds, too few for the interval rule to say "holds" (20 of 20
# gives a lower end of 0.84; it takes 35 of 35): a cell is judged on its rates themselves.
CELL_RULE = (
    f"holds if the hold rate is >= {RATE_HOLDS_LOW:g}; partly if the rate of holds or partly "
    f"is; fails if that rate is <= {RATE_FAILS_HIGH:g}; otherwise depends"
)


class Kind(enum.Enum):
    """An empirical claim of the paper, or a check that holds by construction."""

    CLAIM = "claim"
    CHECK = "check"


@dataclass(frozen=True)
class ClaimInfo:
    """What a claim (or check) of a model family is, once for every use: its id, kind, the
    paper's words (``text``), the first screen's few words (``short``) and, for a check, why
    it holds by construction (``why``: what a failure would reveal). Its rule and verdict
    come with each evaluation (:class:`Claim`)."""

    id: str
    kind: Kind
    text: str
    short: str
    why: str = ""
    favours: str = ""  # whose side the claim takes, when it holds


# the vertical plane's claims: C1-C11 of the paper, the checks K1-K3
VERTICAL_CLAIMS: tuple[ClaimInfo, ...] = (
    ClaimInfo(
        "C1",
        Kind.CLAIM,
        "the AUV tracks the path despite the disturbances (Fig. 3)",
        "the proposed controller tracks the path",
        favours="the proposed controller",
    ),
    ClaimInfo(
        "C2",
        Kind.CLAIM,
        "the errors converge to a small neighbourhood of the origin (Fig. 4)",
        "its errors settle in a small neighbourhood",
        favours="the proposed controller",
    ),
    ClaimInfo(
        "C3",
        Kind.CLAIM,
        "the ESO estimates the total uncertainty accurately, also through the sudden changes "
        "(Fig. 5)",
        "the ESO tracks sigma, also in the window",
        favours="the ESO (every ESO-based law)",
    ),
    ClaimInfo(
        "C4",
        Kind.CLAIM,
        "in the transient the guidance commands break the velocity bounds (Fig. 6)",
        "without the governor the commands break (20) in the transient",
        favours="the governor (there is something to correct)",
    ),
    ClaimInfo(
        "C5",
        Kind.CLAIM,
        "during the sudden changes ({window}) the governor modifies the guidance to keep the "
        "input bounds (Fig. 6)",
        "the governor changes its answer in the window",
        favours="the proposed controller",
    ),
    ClaimInfo(
        "C6",
        Kind.CLAIM,
        "PI and ESO-based control have faster transients (Fig. 7)",
        "PI and ESO-based settle sooner than the proposed controller",
        favours="the baselines",
    ),
    ClaimInfo(
        "C7",
        Kind.CLAIM,
        "ESO-based control performs better than PI (Fig. 7)",
        "ESO-based tracks better than PI",
        favours="the ESO-based baseline over PI",
    ),
    ClaimInfo(
        "C8",
        Kind.CLAIM,
        "in the steady phase the three methods track alike (Fig. 7)",
        "all three end with alike steady errors",
        favours="none (a tie)",
    ),
    ClaimInfo(
        "C9",
        Kind.CLAIM,
        "PI and ESO-based control break the input bounds, in the transient and under the "
        "disturbances (Figs. 8, 9)",
        "PI and ESO-based break the input bounds (4)",
        favours="the proposed controller (the baselines break the bounds)",
    ),
    ClaimInfo(
        "C10",
        Kind.CLAIM,
        "the proposed method costs more computation, affordable in real time (Sec. IV)",
        "the governor's computation fits the period",
        favours="the proposed controller",
    ),
    ClaimInfo(
        "C11",
        Kind.CLAIM,
        "the tracking errors are ultimately bounded as Theorem 1 states",
        "Theorem 1's bounds hold",
        favours="the proposed controller",
    ),
    ClaimInfo(
        "K1",
        Kind.CHECK,
        "the governor's output keeps the velocity bounds (20) (Fig. 6)",
        "the governor's output stays inside (20)",
        "the box (21) is (20) intersected with the speeds (4) allows, so the governor's "
        "answer lies in (20) unless the two cannot both hold; then the project relaxes (20) "
        "(status relaxed_velocity), and those steps are counted here",
    ),
    ClaimInfo(
        "K2",
        Kind.CHECK,
        "the proposed method never breaks the input bounds (4) (Figs. 8, 9)",
        "the proposed inputs stay inside (4)",
        "the box (21) maps (4) through the law (17) with the same sigma_hat the law then "
        "uses, so any answer of (22) inside (21) gives inputs inside (4); a failure is a solver "
        "answer outside its own box",
    ),
    ClaimInfo(
        "K3",
        Kind.CHECK,
        "the gains follow the paper's own guideline omega_o/10 <= k <= omega_o/5",
        "the gains follow the guideline",
        "the gains are constants of the scenario (the paper's), not an outcome of a run",
    ),
)
CLAIMS = {c.id: c for c in VERTICAL_CLAIMS}
# the paper's words and the checks' reasons by id (views of VERTICAL_CLAIMS)
CLAIM_TEXTS = {c.id: c.text.format(window="its window") for c in VERTICAL_CLAIMS}
CHECK_WHY = {c.id: c.why for c in VERTICAL_CLAIMS if c.kind is Kind.CHECK}


@dataclass(frozen=True)
class Claim:
    """One claim's (or check's) verdict on one draw."""

    id: str
    text: str
    rule: str
    verdict: str
    figure: str
    kind: Kind = Kind.CLAIM


def _fmt(v) -> str:
    if v is None:
        return "never"
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def _settle(s: RunSummary) -> float | None:
    return s.tracking.settle_transient_s


def _excess(s: RunSummary, ch: str, window: str) -> float:
    return getattr(getattr(s.input_violations, ch), window).largest


def evaluate_claims(summaries: dict[str, RunSummary], analysis: dict | None = None) -> list[Claim]:
    """C1-C11 and the checks K1-K3 for one draw, from the summaries of ``proposed``, ``eso``
    and ``pi`` (and :func:`claim_analysis` of the proposed run for C11 and K3)."""
    p, e, pi = summaries["proposed"], summaries["eso"], summaries["pi"]
    g = p.governor
    out = []

    w0, w1 = p.windows.window_s

    def add(cid, rule, verdict, figure):
        info = CLAIMS[cid]
        text = info.text.format(window=f"{w0:g}-{w1:g} s")  # the scenario's own window
        out.append(Claim(cid, text, rule, verdict, figure, info.kind))

    fin = p.tracking.final_norm
    tb = p.tracking.time_to_band_s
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
    rel = max(eso.u.relative_to_variation or math.inf, eso.q.relative_to_variation or math.inf)

    def in_window(ch) -> float | None:  # the window's RMS error over the run's std(sigma)
        w = ch.window.rms_error
        return None if w is None or not ch.std_sigma else w / ch.std_sigma

    wins = [x for x in (in_window(eso.u), in_window(eso.q)) if x is not None]
    rel_w = max(wins) if wins else None
    worst = max(rel, rel_w if rel_w is not None else 0.0)
    lags = [x for x in (eso.u.step_lag_s, eso.q.step_lag_s) if x is not None]
    add(
        "C3",
        "holds if RMS(sigma_hat - sigma) is <= 0.2 of sigma's standard deviation (its "
        "variation, what an estimator has to follow) in both channels, over the run after "
        "5 s and inside the sudden-change window alone (partly if both are <= 0.5); the lag "
        "through the sudden changes is reported",
        HOLDS if worst <= 0.2 else PARTLY if worst <= 0.5 else FAILS,
        f"error / std(sigma): {_fmt(rel)} over the run, "
        + (f"{_fmt(rel_w)} in the window" if rel_w is not None else "no window in the run")
        + f"; lag at the sudden changes {_fmt(max(lags)) + ' s' if lags else 'n/a (no step)'}",
    )
    v = p.velocity
    cmd_exc = max(v.u_c.transient.largest, v.q_c.transient.largest)
    add(
        "C4",
        f"holds if u_c or q_c exceed (20) in the first 10 s by > {EXCESS_TOL:g} (the "
        "governor's side is check K1)",
        HOLDS if cmd_exc > EXCESS_TOL else FAILS,
        f"commands beyond (20) by up to {_fmt(cmd_exc)} in the transient",
    )
    need, share = g.window_free_excess_steps, g.window_free_excess_moved_share
    add(
        "C5",
        "on the proposed run's own counterfactual: not applicable if the inputs law (17) would "
        "command from (22)'s unconstrained minimiser stay inside (4) throughout the "
        "sudden-change window (nothing to correct); otherwise holds if the governor's answer "
        "moves from that minimiser (by > 1e-6) on every period that needs it, partly if on "
        "some, fails if on none (the proposed inputs' side is check K2)",
        NOT_APPLICABLE
        if not need or share is None
        else HOLDS
        if share >= 1.0
        else PARTLY
        if share > 0.0
        else FAILS,
        f"the unconstrained minimiser would break (4) by up to "
        f"{_fmt(g.window_free_input_excess)} in {need} periods of the window; the answer moved "
        f"on {_fmt(100 * share) if share is not None else 0} % of them",
    )

    def earlier(a, b):  # a enters strictly before b (never is after any time)
        return a is not None and (b is None or a < b)

    def faster(b: RunSummary) -> bool:  # both measures, ties and diverged runs not faster
        lower = b.tracking.transient_iae < (1 - C6_TIE) * p.tracking.transient_iae
        return (
            b.diverged_at_s is None
            and lower
            and earlier(b.tracking.first_band_s, p.tracking.first_band_s)
        )

    quick = [faster(e), faster(pi)]
    add(
        "C6",
        f"holds if the ESO-based and the PI run both have a transient IAE of ||e|| (before "
        f"the sudden-change window) more than {C6_TIE:.0%} below the proposed run's and enter "
        f"||e|| <= {BAND} first before it, with no cutoff (partly if one of them does; a "
        "diverged run is never faster; not applicable when the proposed run starts in the "
        "band)",
        NOT_APPLICABLE
        if p.tracking.first_band_s == 0.0  # it starts in the band: there is no transient
        else HOLDS
        if all(quick)
        else PARTLY
        if any(quick)
        else FAILS,
        f"transient IAE: proposed {_fmt(p.tracking.transient_iae)}, ESO-based "
        f"{_fmt(e.tracking.transient_iae)}, PI {_fmt(pi.tracking.transient_iae)}; first in "
        f"the band at: proposed {_fmt(p.tracking.first_band_s)} s, ESO-based "
        f"{_fmt(e.tracking.first_band_s)} s, "
        f"PI {_fmt(pi.tracking.first_band_s)} s",
    )
    ie, ip = e.tracking.norm_iae, pi.tracking.norm_iae
    better = [ie < ip, earlier(_settle(e), _settle(pi)) or _settle(e) == _settle(pi)]
    add(
        "C7",
        "holds if the ESO-based run has the smaller IAE of ||e|| and settles no later than "
        "PI (partly if one of the two)",
        HOLDS if all(better) else PARTLY if any(better) else FAILS,
        f"IAE of ||e||: ESO-based {_fmt(ie)}, PI {_fmt(ip)}",
    )
    rms = [s.tracking.norm_rms_last20 for s in (p, e, pi)]
    height = max(s.tracking.norm_max for s in (p, e, pi))
    spread = (max(rms) - min(rms)) / height if height > 0 else 0.0
    ratio = max(rms) / max(min(rms), 1e-300)
    seen = HOLDS if spread <= 0.01 else PARTLY if spread <= 0.05 else FAILS
    add(
        "C8",
        f"holds if the largest RMS of ||e|| over the last 20 % of the three runs is at most "
        f"{C8_RATIO[0]:g} times the smallest, or all are <= {C8_FLOOR:g} (partly: "
        f"{C8_RATIO[1]:g} times): 'alike' "
        "relative to the errors themselves; the figure-resolution reading (the RMS differ by "
        "<= 1 % of the largest ||e||, about a line's width on Fig. 7's axis; partly 5 %) is "
        "reported beside it, not used: a larger transient would make it easier to pass",
        HOLDS
        if ratio <= C8_RATIO[0] or max(rms) <= C8_FLOOR
        else PARTLY
        if ratio <= C8_RATIO[1]
        else FAILS,
        "RMS ||e|| last 20 %: " + ", ".join(_fmt(r) for r in rms) + f" (ratio {_fmt(ratio)}); "
        f"figure-resolution reading: spread {spread:.2%} of {_fmt(height)}, {seen}",
    )
    base_t = min(max(_excess(s, "u", "transient"), _excess(s, "q", "transient")) for s in (e, pi))
    base_w = min(max(_excess(s, "u", "window"), _excess(s, "q", "window")) for s in (e, pi))
    add(
        "C9",
        f"holds if ESO-based and PI both exceed (4) by > {EXCESS_TOL:g} in the transient and "
        "in the sudden-change window (partly if in the transient only; the proposed side is "
        "check K2)",
        HOLDS
        if base_t > EXCESS_TOL and base_w > EXCESS_TOL
        else PARTLY
        if base_t > EXCESS_TOL
        else FAILS,
        f"smallest baseline excess: {_fmt(base_t)} (transient), {_fmt(base_w)} (window)",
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
        f"p99 {_fmt(p99 * 1e6 if p99 else None)} µs of a {dt * 1e3:g} ms period; "
        f"{_fmt(ratio_ct)}x the ESO law's median (measured in the {ct.measured_in} loop)",
    )
    if analysis is not None and "theorem1" not in analysis:
        why = analysis.get("theorem1_skipped", "the run is too short for the interval")
        add(
            "C11",
            "not applicable when the run has no interval after the onset of the sudden "
            "changes to check Theorem 1's bounds on",
            NOT_APPLICABLE,
            why,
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
    u_o_exc, q_o_exc = g.max_u_o_excess_of_20_when_feasible, g.max_q_o_excess_of_20_when_feasible
    relaxed = g.q_o_outside_20_relaxed_steps
    solved_exc = max(u_o_exc, q_o_exc)
    add(
        "K1",
        f"holds if u_o, q_o never leave (20) by > {EXCESS_TOL:g}; partly if they leave it only "
        "on relaxed_velocity steps (where (20) and (4) cannot both hold); fails if on any "
        "solved step",
        FAILS
        if solved_exc > EXCESS_TOL
        else PARTLY
        if relaxed and g.max_q_o_excess_of_20_relaxed > EXCESS_TOL
        else HOLDS,
        f"solved steps beyond (20) by {_fmt(solved_exc)}; {relaxed} relaxed steps beyond it by "
        f"up to {_fmt(g.max_q_o_excess_of_20_relaxed)} rad/s; the energy bound binds in "
        f"{g.energy_active_share:.1%} of periods"
        + (
            f" ({_fmt(g.energy_active_from_s)}-{_fmt(g.energy_active_to_s)} s), u_o at most "
            f"{_fmt(g.u_o_range[1])} m/s"
            if g.energy_active_steps
            else ""
        ),
    )
    p_all = g.max_input_excess_when_feasible
    add(
        "K2",
        f"holds if the proposed inputs never exceed (4) by > {EXCESS_TOL:g} on the steps "
        "the governor answered",
        FAILS if p_all > EXCESS_TOL else HOLDS,
        f"largest excess {_fmt(p_all)}",
    )
    if analysis is not None and "channels" in analysis:
        ch = analysis["channels"]
        within = [bool(ch[c]["within_guideline"]) for c in ("u", "q")]
        add(
            "K3",
            "holds if k_u and k_q both lie in [omega_o/10, omega_o/5] (partly if one does)",
            HOLDS if all(within) else PARTLY if any(within) else FAILS,
            f"k_u = {_fmt(ch['u']['gain'])} {'inside' if within[0] else 'outside'} "
            f"[{_fmt(ch['u']['guideline_low'])}, {_fmt(ch['u']['guideline_high'])}], k_q = "
            f"{_fmt(ch['q']['gain'])} {'inside' if within[1] else 'outside'}",
        )
    return out


def claim_analysis(sc, proposed_log) -> dict:
    """What C11 and K3 need beyond the summaries: the gain guideline of the scenario's gains
    and :func:`study.experiments.analysis.theorem1_check` of the proposed run's log.

    JSON-ready (plain floats and strings): campaigns store it per draw.
    """
    from study.experiments import analysis as an
    from study.sim.metrics import jsonable

    g = sc.gains
    channels = {
        ch: {**an.guideline(k1, k2, k), "gain": k}
        for ch, (k1, k2, k) in {"u": (g.k1_u, g.k2_u, g.k_u), "q": (g.k1_q, g.k2_q, g.k_q)}.items()
    }
    out: dict[str, Any] = {"channels": channels}
    try:
        out["theorem1"] = an.theorem1_check(sc, proposed_log)
    except (ValueError, FloatingPointError) as exc:  # a run too short for the interval
        out["theorem1_skipped"] = f"not checked: {exc}"
    return json.loads(json.dumps(jsonable(out)))


def evaluate_draw(sc) -> list[Claim]:
    """Run the proposed, ESO-based and PI controllers on ``sc`` and decide every claim."""
    from study.sim.metrics import summarise_run
    from study.sim.simulate import simulate

    runs = {c: simulate(sc, c) for c in ("proposed", "eso", "pi")}
    summaries = {c: summarise_run(r) for c, r in runs.items()}
    return evaluate_claims(summaries, claim_analysis(sc, runs["proposed"].log))


def wilson(k: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """The Wilson score interval of a proportion k/n at the normal quantile ``z`` (95 %:
    1.96; NaN for n = 0)."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def rate_verdict(holds: int, partly: int, n: int, z: float | None = None) -> str:
    """The verdict on a rate by :data:`RATE_RULE` at the quantile ``z`` (default
    :func:`family_z` of one look); ``undecided`` for n = 0."""
    if n == 0:
        return UNDECIDED
    z = family_z() if z is None else z
    h_lo, h_hi = wilson(holds, n, z)
    a_lo, a_hi = wilson(holds + partly, n, z)
    if h_lo >= RATE_HOLDS_LOW:
        return HOLDS
    if a_hi <= RATE_FAILS_HIGH:
        return FAILS
    if h_hi < RATE_HOLDS_LOW and a_lo > RATE_FAILS_HIGH:
        return PARTLY
    return UNDECIDED


def draws_to_hold(z: float) -> int:
    """The fewest draws at which a claim holding on every one is decided ``holds``: the Wilson
    lower end n / (n + z^2) reaches :data:`RATE_HOLDS_LOW` (about 9 z^2)."""
    return math.ceil(RATE_HOLDS_LOW * z * z / (1.0 - RATE_HOLDS_LOW) - 1e-9)


def cell_verdict(holds: int, partly: int, n: int) -> str:
    """The verdict on a sensitivity cell's rates by :data:`CELL_RULE`."""
    if n == 0:
        return DEPENDS
    if holds / n >= RATE_HOLDS_LOW:
        return HOLDS
    either = (holds + partly) / n
    if either >= RATE_HOLDS_LOW:
        return PARTLY
    if either <= RATE_FAILS_HIGH:
        return FAILS
    return DEPENDS


@dataclass(frozen=True)
class Effect:
    """A paired difference over the draws: the median of ``metric`` of the proposed run minus
    that of ``versus`` on the same draw, with its bootstrap 95 % interval."""

    metric: str
    versus: str
    median: float
    ci_low: float
    ci_high: float
    n: int

    def record(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class ClaimRate:
    """One claim's (or check's) verdicts over the draws.

    ``n`` counts the draws where it applies (``not_applicable`` the others); ``rate`` is
    holds / n with its Wilson interval ``ci_low``-``ci_high`` at the quantile ``z`` (a
    family-wise one: :func:`family_z`); ``verdict`` is :func:`rate_verdict` (``not
    applicable`` when no draw had the premise); ``seed_verdict`` and ``seed_figure`` are those
    of the scenario's own seed (None when it is not among the draws). A population run adds
    ``population`` (set-ups drawn), ``noise`` (the same claim's rate over disturbance seeds
    alone: a record of this class's fields), ``tuned`` (the same over the set-ups with every
    controller tuned, :mod:`study.experiments.tuning`), ``effects`` (:class:`Effect`) and
    ``conditions`` (where the verdict flips, in words).
    """

    id: str
    kind: Kind
    text: str
    rule: str
    n: int
    holds: int
    partly: int
    fails: int
    rate: float
    ci_low: float
    ci_high: float
    verdict: str
    seed_verdict: str | None
    seed_figure: str | None
    not_applicable: int = 0
    z: float = Z_95
    population: int = 0
    noise: dict | None = None
    tuned: dict | None = None
    effects: tuple[Effect, ...] = ()
    conditions: tuple[str, ...] = ()

    def record(self) -> dict[str, Any]:
        """The JSON record (``kind`` as its value)."""
        return {
            "id": self.id,
            "kind": self.kind.value,
            "text": self.text,
            "rule": self.rule,
            "n": self.n,
            "holds": self.holds,
            "partly": self.partly,
            "fails": self.fails,
            "not_applicable": self.not_applicable,
            "rate": self.rate,
            "ci_low": self.ci_low,
            "ci_high": self.ci_high,
            "z": self.z,
            "verdict": self.verdict,
            "seed_verdict": self.seed_verdict,
            "seed_figure": self.seed_figure,
            "population": self.population,
            "noise_rate": self.noise,
            "tuned_rate": self.tuned,
            "effects": [e.record() for e in self.effects],
            "conditions": list(self.conditions),
        }


def _order(cid: str) -> tuple[int, int]:
    return (cid[0] == "K", int(cid[1:]))


def claim_rates(
    draws: dict[Any, list[Claim]], own: Any = None, z: float | None = None
) -> list[ClaimRate]:
    """Per claim, the counts and rates over ``draws`` (draw key -> its claims) at the quantile
    ``z`` (default :func:`family_z`); ``own`` is the key of the scenario's own seed (its
    verdict is reported beside the rate)."""
    z = family_z() if z is None else z
    by_id: dict[str, list[Claim]] = {}
    for claims in draws.values():
        for c in claims:
            by_id.setdefault(c.id, []).append(c)
    own_claims = {c.id: c for c in draws.get(own, [])} if own is not None else {}
    out = []
    for cid in sorted(by_id, key=_order):
        cs = by_id[cid]
        na = sum(c.verdict == NOT_APPLICABLE for c in cs)
        n = len(cs) - na
        h = sum(c.verdict == HOLDS for c in cs)
        pa = sum(c.verdict == PARTLY for c in cs)
        lo, hi = wilson(h, n, z)
        mine = own_claims.get(cid)
        first = next((c for c in cs if c.verdict != NOT_APPLICABLE), cs[0])  # its rule's words
        out.append(
            ClaimRate(
                cid,
                first.kind,
                first.text,
                first.rule,
                n,
                h,
                pa,
                n - h - pa,
                h / n if n else math.nan,
                lo,
                hi,
                NOT_APPLICABLE if n == 0 else rate_verdict(h, pa, n, z),
                mine.verdict if mine else None,
                mine.figure if mine else None,
                not_applicable=na,
                z=z,
            )
        )
    return out


# The campaign columns a draw's claims are rebuilt from (study.experiments.campaign._run_batch).
SUMMARY_COLUMN, ANALYSIS_COLUMN = "summary", "analysis"
DRAW_CONTROLLERS = ("proposed", "eso", "pi")


def draw_claims(table) -> dict[int, list[Claim]]:
    """The claims of every draw of a campaign table (run -> claims) whose proposed, ESO-based
    and PI rows all finished (``ok`` or ``diverged``), rebuilt from their stored summaries.

    A draw with a missing or failed row is left out: its claims are not decided (the
    campaign's error counts say how many).
    """
    out: dict[int, list[Claim]] = {}
    if table.empty or SUMMARY_COLUMN not in table:
        return out
    rows = table[table["controller"].isin(DRAW_CONTROLLERS) & table["status"].ne("error")]
    # only the columns read: a groupby's itertuples over every metric column costs seconds
    cols = ["run", "controller", SUMMARY_COLUMN] + (
        [ANALYSIS_COLUMN] if ANALYSIS_COLUMN in rows else []
    )
    draws: dict[int, dict[str, tuple]] = {}
    for r in rows[cols].itertuples(index=False, name=None):
        draws.setdefault(int(r[0]), {})[r[1]] = r
    for run in sorted(draws):
        by = draws[run]
        if set(by) != set(DRAW_CONTROLLERS):
            continue
        summaries = {c: RunSummary.from_dict(json.loads(by[c][2])) for c in DRAW_CONTROLLERS}
        raw = by["proposed"][3] if len(cols) > 3 else None
        analysis = json.loads(raw) if isinstance(raw, str) else None
        out[run] = evaluate_claims(summaries, analysis)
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
