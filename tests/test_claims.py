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


def test_c8_spread_against_the_figure_height(base):
    # spread = (max - min of the steady RMS) / the largest ||e|| of the three runs
    s = copy.deepcopy(base)
    for c in ("proposed", "eso", "pi"):
        s[c]["tracking"]["norm_max"] = 1.0
    for c, r in zip(("proposed", "eso", "pi"), (0.001, 0.011, 0.005), strict=True):
        s[c]["tracking"]["norm_rms_last20"] = r  # spread 0.010: on the holds edge
    assert verdicts(s)["C8"] == "holds"
    s["eso"]["tracking"]["norm_rms_last20"] = 0.0111
    assert verdicts(s)["C8"] == "partly"
    s["eso"]["tracking"]["norm_rms_last20"] = 0.051  # spread 0.050
    assert verdicts(s)["C8"] == "partly"
    s["eso"]["tracking"]["norm_rms_last20"] = 0.0512
    assert verdicts(s)["C8"] == "fails"
    s["pi"]["tracking"]["norm_max"] = 2.0  # a taller axis: the same spread is half as much
    assert verdicts(s)["C8"] == "partly"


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


def _eso(s, u, q):
    s["proposed"]["eso"]["u"]["relative_to_variation"] = u
    s["proposed"]["eso"]["q"]["relative_to_variation"] = q


def test_c3_relative_to_the_variation_thresholds(base):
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
    # the static part of sigma no longer counts: only relative_to_variation decides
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


def test_c5_window_rule(base):
    s = copy.deepcopy(base)
    for c, x in (("eso", 2 * EXCESS_TOL), ("proposed", 0.0)):
        for ch in ("u", "q"):
            s[c]["input_violations"][ch]["window"]["largest"] = x
    g = s["proposed"]["governor"]
    g["window_max_modification_u"], g["window_max_modification_q"] = 2e-6, 0.0
    assert verdicts(s)["C5"] == "holds"
    g["window_max_modification_u"] = 1e-6  # the governor changed nothing that counts
    assert verdicts(s)["C5"] == "partly"
    for ch in ("u", "q"):
        s["eso"]["input_violations"][ch]["window"]["largest"] = EXCESS_TOL  # nothing to correct
    assert verdicts(s)["C5"] == "fails"
    g["window_max_modification_q"] = 1e-3  # a correction without a need: partly
    assert verdicts(s)["C5"] == "partly"


def _bands(s, proposed, eso, pi):
    for c, t in (("proposed", proposed), ("eso", eso), ("pi", pi)):
        s[c]["tracking"]["settle_transient_s"] = t
        s[c]["tracking"]["time_to_band_s"] = 99.0  # the last entry no longer decides C6, C7


def test_c6_both_baselines_faster(base):
    s = copy.deepcopy(base)
    _bands(s, 18.0, 10.0, 13.0)
    assert verdicts(s)["C6"] == "holds"
    _bands(s, 18.0, 10.0, 18.0)  # a tie is not faster
    assert verdicts(s)["C6"] == "partly"
    _bands(s, 18.0, None, 19.0)  # never in the band is never faster
    assert verdicts(s)["C6"] == "fails"
    _bands(s, None, 30.0, None)  # the proposed never enters: any entry is earlier
    assert verdicts(s)["C6"] == "partly"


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
