"""The claims' rules at their thresholds, on summaries whose numbers are set by hand."""

from __future__ import annotations

import copy

import pytest

from study.experiments.claims import evaluate_claims, run_properties
from study.model.scenario import load_scenario
from study.sim.metrics import BAND, EXCESS_TOL, summarise_run
from study.sim.simulate import simulate
from study.sim.summary import RunSummary


@pytest.fixture(scope="module")
def base():
    sc = load_scenario("paper", {"simulation.duration": 40.0})
    # the JSON form, so a test can set a number by hand; verdicts() reads it back strictly
    return {c: summarise_run(simulate(sc, c)).to_dict() for c in ("proposed", "eso", "pi")}


def verdicts(s, analysis=None):
    records = {c: RunSummary.from_dict(v) for c, v in s.items()}
    return {c.id: c.verdict for c in evaluate_claims(records, analysis)}


def test_c1_follows_the_band_rule(base):
    s = copy.deepcopy(base)
    s["proposed"]["tracking"]["time_to_band_s"] = 12.0
    assert verdicts(s)["C1"] == "holds"
    s["proposed"]["tracking"]["time_to_band_s"] = None
    s["proposed"]["tracking"]["final_norm"] = 2 * BAND  # on the partly edge
    assert verdicts(s)["C1"] == "partly"
    s["proposed"]["tracking"]["final_norm"] = 2 * BAND * 1.001
    assert verdicts(s)["C1"] == "fails"


def test_c9_is_the_baselines_and_k2_the_proposed(base):
    s = copy.deepcopy(base)
    for c in ("eso", "pi"):
        for w in ("transient", "window"):
            s[c]["input_violations"]["q"][w]["largest"] = 1.0
    s["proposed"]["governor"]["max_input_excess_when_feasible"] = 0.0
    assert verdicts(s)["C9"] == "holds" and verdicts(s)["K2"] == "holds"
    s["pi"]["input_violations"]["u"]["window"]["largest"] = 0.0
    s["pi"]["input_violations"]["q"]["window"]["largest"] = 0.0  # PI inside in the window
    assert verdicts(s)["C9"] == "partly"
    for c in ("eso", "pi"):
        for ch in ("u", "q"):
            s[c]["input_violations"][ch]["transient"]["largest"] = EXCESS_TOL  # not beyond
    assert verdicts(s)["C9"] == "fails"
    # the proposed breaking (4) is the check's failure, whatever the baselines do
    s["proposed"]["governor"]["max_input_excess_when_feasible"] = 2 * EXCESS_TOL
    assert verdicts(s)["K2"] == "fails"


def test_c8_relative_ratio_decides_and_the_figure_reading_is_reported(base):
    # the verdict: largest / smallest steady RMS against 1.5 (holds) and 2.5 (partly)
    s = copy.deepcopy(base)
    for c in ("proposed", "eso", "pi"):
        s[c]["tracking"]["norm_max"] = 1.0
    for c, r in zip(("proposed", "eso", "pi"), (0.002, 0.003, 0.0025), strict=True):
        s[c]["tracking"]["norm_rms_last20"] = r  # ratio 1.5: on the holds edge
    assert verdicts(s)["C8"] == "holds"
    s["eso"]["tracking"]["norm_rms_last20"] = 0.00301
    assert verdicts(s)["C8"] == "partly"
    s["eso"]["tracking"]["norm_rms_last20"] = 0.005  # ratio 2.5
    assert verdicts(s)["C8"] == "partly"
    s["eso"]["tracking"]["norm_rms_last20"] = 0.00501
    assert verdicts(s)["C8"] == "fails"
    # errors a fiftieth of the band or less are alike whatever their ratio (no disturbance)
    for c, r in zip(("proposed", "eso", "pi"), (1e-5, 3e-5, 1e-3), strict=True):
        s[c]["tracking"]["norm_rms_last20"] = r
    assert verdicts(s)["C8"] == "holds"
    s["pi"]["tracking"]["norm_rms_last20"] = 1.01e-3
    assert verdicts(s)["C8"] == "fails"
    for c, r in zip(("proposed", "eso", "pi"), (0.002, 0.00501, 0.0025), strict=True):
        s[c]["tracking"]["norm_rms_last20"] = r  # back to the case above
    # a taller transient no longer helps: PI's 4.1x at spread 0.4 % of the axis still fails
    s["eso"]["tracking"]["norm_rms_last20"] = 0.0082
    s["pi"]["tracking"]["norm_max"] = 2.0
    records = {c: RunSummary.from_dict(v) for c, v in s.items()}
    (c8,) = [c for c in evaluate_claims(records) if c.id == "C8"]
    # spread (0.0082 - 0.002) / 2.0 = 0.31 %: the figure-resolution reading says holds
    assert c8.verdict == "fails" and "ratio 4.1" in c8.figure
    assert "spread 0.31% of 2, holds" in c8.figure


def test_c11_and_k3_come_from_the_analysis(base):
    an = {
        "theorem1": {"observed": {"E1": 1.0, "E2": 1.0}, "bounds": {"E1": 50.0, "E2": 2.0}},
        "channels": {
            c: {"within_guideline": w, "gain": 1.0, "guideline_low": 1.0, "guideline_high": 2.0}
            for c, w in (("u", True), ("q", False))
        },
    }
    v = verdicts(base, an)
    assert v["C11"] == "holds" and v["K3"] == "partly"
    an["theorem1"]["observed"]["E2"] = 3.0  # a bound broken
    assert verdicts(base, an)["C11"] == "fails"
    an["theorem1"]["observed"] = {"E1": 0.01, "E2": 0.001}  # margins 5000, 2000: uninformative
    assert verdicts(base, an)["C11"] == "partly"
    assert "C11" not in verdicts(base)  # no analysis, no verdict
    # an analysis without the interval (a run that ends before it): not applicable, with why
    skipped = {"channels": an["channels"], "theorem1_skipped": "not checked: too short"}
    records = {c: RunSummary.from_dict(v) for c, v in base.items()}
    (na,) = [c for c in evaluate_claims(records, skipped) if c.id == "C11"]
    assert na.verdict == "not applicable" and na.figure == "not checked: too short"
    # the rule names the interval, the figure the error with the smallest margin and sigma*
    an["theorem1"] |= {"after_s": 20.0, "sigma_star": 0.2, "observed": {"E1": 1.0, "E2": 1.0}}
    records = {c: RunSummary.from_dict(v) for c, v in base.items()}
    (c11,) = [c for c in evaluate_claims(records, an) if c.id == "C11"]
    assert "from 20 s" in c11.rule and "theta_bar -> 1" in c11.rule
    assert c11.figure == "smallest margin 2 (E2), sigma* 0.2" and c11.verdict == "holds"


def test_run_properties_use_the_governor_figure_for_the_proposed(base):
    s = copy.deepcopy(base["proposed"])
    s["input_violations"]["q"]["all"]["largest"] = 5.0  # e.g. an unsolvable step's hold
    s["governor"]["max_input_excess_when_feasible"] = 0.0
    assert run_properties(RunSummary.from_dict(s))["input_bounds_kept"]
    e = copy.deepcopy(base["eso"])
    e["input_violations"]["q"]["all"]["largest"] = 5.0
    assert not run_properties(RunSummary.from_dict(e))["input_bounds_kept"]


def test_c2_band_fifth_thresholds(base):
    s = copy.deepcopy(base)
    s["proposed"]["tracking"]["norm_max_last20"] = BAND / 5  # on the holds edge
    assert verdicts(s)["C2"] == "holds"
    s["proposed"]["tracking"]["norm_max_last20"] = BAND / 5 * 1.001
    assert verdicts(s)["C2"] == "partly"
    s["proposed"]["tracking"]["norm_max_last20"] = BAND
    assert verdicts(s)["C2"] == "partly"
    s["proposed"]["tracking"]["norm_max_last20"] = BAND * 1.001
    assert verdicts(s)["C2"] == "fails"


def _eso(s, u, q, win_u=0.0, win_q=0.0):
    for ch, whole, win in (("u", u, win_u), ("q", q, win_q)):
        e = s["proposed"]["eso"][ch]
        e["relative_to_variation"] = whole
        e["std_sigma"] = 2.0
        e["window"]["rms_error"] = win * 2.0  # the window's error over the run's std(sigma)


def test_c3_over_the_run_and_inside_the_window(base):
    s = copy.deepcopy(base)
    _eso(s, 0.2, 0.1)  # on the holds edge
    assert verdicts(s)["C3"] == "holds"
    _eso(s, 0.1, 0.21)
    assert verdicts(s)["C3"] == "partly"
    _eso(s, 0.5, 0.5)
    assert verdicts(s)["C3"] == "partly"
    _eso(s, 0.51, 0.1)
    assert verdicts(s)["C3"] == "fails"
    _eso(s, None, 0.1)  # sigma never varies: no evidence of accuracy
    assert verdicts(s)["C3"] == "fails"
    # accurate over the run, not in the window: the window decides (0.32 of std: partly)
    _eso(s, 0.1, 0.1, win_u=0.32)
    assert verdicts(s)["C3"] == "partly"
    _eso(s, 0.1, 0.1, win_q=0.51)
    assert verdicts(s)["C3"] == "fails"
    # the static part of sigma no longer counts: only the variation decides
    _eso(s, 0.1, 0.1)
    s["proposed"]["eso"]["q"]["relative"] = 0.9
    assert verdicts(s)["C3"] == "holds"


def test_c4_commands_and_k1_governor_output(base):
    s = copy.deepcopy(base)
    v, g = s["proposed"]["velocity"], s["proposed"]["governor"]
    v["u_c"]["transient"]["largest"] = 2 * EXCESS_TOL
    v["q_c"]["transient"]["largest"] = 0.0
    g["max_u_o_excess_of_20_when_feasible"] = g["max_q_o_excess_of_20_when_feasible"] = 0.0
    g["q_o_outside_20_relaxed_steps"], g["max_q_o_excess_of_20_relaxed"] = 0, 0.0
    assert verdicts(s)["C4"] == "holds" and verdicts(s)["K1"] == "holds"
    v["u_c"]["transient"]["largest"] = EXCESS_TOL  # not beyond the tolerance
    assert verdicts(s)["C4"] == "fails"
    # relaxed steps beyond (20) are counted: partly, not holds
    g["q_o_outside_20_relaxed_steps"], g["max_q_o_excess_of_20_relaxed"] = 60, 0.04
    assert verdicts(s)["K1"] == "partly"
    g["max_q_o_excess_of_20_when_feasible"] = 2 * EXCESS_TOL  # a solved step outside
    assert verdicts(s)["K1"] == "fails"


def test_c5_on_the_proposed_runs_counterfactual(base):
    s = copy.deepcopy(base)
    g = s["proposed"]["governor"]
    g["window_free_input_excess"], g["window_free_excess_steps"] = 0.1, 40
    g["window_free_excess_moved_share"] = 1.0
    assert verdicts(s)["C5"] == "holds"
    g["window_free_excess_moved_share"] = 0.5  # moved on half the periods that needed it
    assert verdicts(s)["C5"] == "partly"
    g["window_free_excess_moved_share"] = 0.0
    assert verdicts(s)["C5"] == "fails"
    # nothing to correct: not applicable, never fails, whatever the separate ESO run did
    g["window_free_input_excess"], g["window_free_excess_steps"] = 0.0, 0
    g["window_free_excess_moved_share"] = None
    for ch in ("u", "q"):
        s["eso"]["input_violations"][ch]["window"]["largest"] = 1.0
    assert verdicts(s)["C5"] == "not applicable"


def test_c5_text_names_the_scenarios_window(base):
    s = copy.deepcopy(base)
    for c in s:
        s[c]["windows"]["window_s"] = [35.0, 42.5]
    records = {c: RunSummary.from_dict(v) for c, v in s.items()}
    (c5,) = [c for c in evaluate_claims(records) if c.id == "C5"]
    assert "(35-42.5 s)" in c5.text and "20-30" not in c5.text


def _transient(s, iae, first):
    for c, x, t in zip(("proposed", "eso", "pi"), iae, first, strict=True):
        s[c]["tracking"]["transient_iae"] = x
        s[c]["tracking"]["first_band_s"] = t
        s[c]["tracking"]["settle_transient_s"] = 99.0  # the held settling no longer decides C6


def test_c6_transient_iae_and_first_entry(base):
    s = copy.deepcopy(base)
    _transient(s, (8.0, 2.0, 3.0), (18.0, 10.0, 13.0))
    assert verdicts(s)["C6"] == "holds"
    _transient(s, (8.0, 2.0, 7.7), (18.0, 10.0, 13.0))  # PI within 5 % of the IAE: a tie
    assert verdicts(s)["C6"] == "partly"
    _transient(s, (8.0, 2.0, 3.0), (18.0, 10.0, 18.0))  # an entry at the same time is a tie
    assert verdicts(s)["C6"] == "partly"
    _transient(s, (8.0, 2.0, 3.0), (18.0, None, None))  # never in the band is never faster
    assert verdicts(s)["C6"] == "fails"
    # no cutoff: entries at 60 s and 70 s still count when the proposed enters at 80 s
    _transient(s, (20.8, 19.6, 19.0), (80.0, 60.0, 70.0))
    assert verdicts(s)["C6"] == "holds"
    _transient(s, (8.0, 2.0, 3.0), (None, 30.0, 40.0))  # the proposed never enters
    assert verdicts(s)["C6"] == "holds"
    s["eso"]["diverged_at_s"] = 45.0  # a diverged run is never faster, whatever came before
    assert verdicts(s)["C6"] == "partly"
    s["eso"]["diverged_at_s"] = None
    _transient(s, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))  # all start in the band: no transient
    assert verdicts(s)["C6"] == "not applicable"


def _bands(s, proposed, eso, pi):
    for c, t in (("proposed", proposed), ("eso", eso), ("pi", pi)):
        s[c]["tracking"]["settle_transient_s"] = t
        s[c]["tracking"]["time_to_band_s"] = 99.0  # the last entry no longer decides C7


def test_c7_iae_and_band(base):
    s = copy.deepcopy(base)
    s["eso"]["tracking"]["norm_iae"], s["pi"]["tracking"]["norm_iae"] = 2.0, 3.0
    _bands(s, 18.0, 10.0, 10.0)  # a tie in the band counts as no later
    assert verdicts(s)["C7"] == "holds"
    s["eso"]["tracking"]["norm_iae"] = 3.0  # equal IAE is not smaller
    assert verdicts(s)["C7"] == "partly"
    _bands(s, 18.0, 12.0, 10.0)
    assert verdicts(s)["C7"] == "fails"


def test_c10_time_against_the_period(base):
    s = copy.deepcopy(base)
    dt = s["proposed"]["dt"]
    ct = s["proposed"]["control_time"]
    ct["p99_s"] = 0.1 * dt  # on the holds edge
    assert verdicts(s)["C10"] == "holds"
    ct["p99_s"] = 0.1 * dt * 1.001
    assert verdicts(s)["C10"] == "partly"
    ct["p99_s"] = dt * 1.001
    assert verdicts(s)["C10"] == "fails"
    ct["p99_s"] = None  # untimed: no evidence
    assert verdicts(s)["C10"] == "fails"
