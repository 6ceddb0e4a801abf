"""Claims as rates: the metrics the new rules read (by hand), the rate rule, the draws of a
campaign rebuilt from their stored summaries, the bisection of flip points, and the command."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from study.cli import main
from study.errors import StudyError
from study.experiments import claims as cl
from study.experiments.sensitivity import Factor, locate_flips
from study.sim import metrics


# -- the metrics -----------------------------------------------------------------------------
def test_settle_time_needs_the_hold_and_ignores_what_follows_the_window():
    dt = 0.01
    t = np.arange(0, 30, dt)
    norm = np.ones_like(t)
    norm[(t >= 5) & (t < 6)] = 0.0  # a pass through the band, 1 s: shorter than the hold
    norm[(t >= 8) & (t < 20)] = 0.0  # settles at 8 s
    norm[t >= 25] = 0.0
    # the first stay of 2 s (200 samples) starts at 8 s
    assert metrics.settle_time(t, norm, before=20.0) == pytest.approx(8.0)
    # the last entry into the band (the old rule) would be 25 s; a later excursion is ignored
    assert metrics.settle_time(t, norm, before=7.0) is None  # nothing settles before 7 s
    # no stay of 13 s anywhere (8-20 s is 12 s, 25-30 s is 5 s)
    assert metrics.settle_time(t, norm, before=30.0, hold=13.0) is None


def test_settle_time_band_edge_counts_as_inside():
    t = np.arange(0, 10, 0.1)
    norm = np.full(t.size, metrics.BAND)  # exactly on the band: inside (<=)
    assert metrics.settle_time(t, norm, before=5.0) == 0.0
    assert metrics.settle_time(t, norm * 1.0001, before=5.0) is None


def test_lag_recovers_a_known_delay():
    # sigma_hat is sigma delayed by 0.23 s: the search returns 0.23 to the sample
    dt = 0.01
    t = np.arange(0, 40, dt)
    s = np.where((t >= 20) & (t < 30), 0.5, 0.0) + 0.05 * np.sin(0.7 * t)
    k = 23
    sh = np.concatenate([np.zeros(k), s[:-k]])
    assert metrics._lag(t, s, sh, 20.0, dt) == pytest.approx(k * dt)
    assert metrics._lag(t, s, s, 20.0, dt) == 0.0


def test_summary_eso_relative_to_variation_by_hand(monkeypatch):
    """RMS(err)/std(sigma) on a run whose log is set by hand, against numpy directly."""
    from study.model.scenario import load_scenario
    from study.sim.simulate import simulate

    sc = load_scenario("paper", {"simulation.duration": 40.0})
    run = simulate(sc, "eso")
    s = metrics.summarise_run(run)
    cols = run.columns
    m = cols["t"] >= metrics.ESO_SETTLE
    err = cols["sigma_q_hat"][m] - cols["sigma_q"][m]
    want = np.sqrt(np.mean(err**2)) / np.std(cols["sigma_q"][m])
    # the same sums in another order: rounding only, far below 1e-12 of a ratio of order 0.1
    assert s.eso.q.relative_to_variation == pytest.approx(want, rel=1e-12)
    # the static part of sigma is not in it: relative (over the RMS) is the smaller ratio
    assert s.eso.q.relative <= s.eso.q.relative_to_variation


# -- the rate rule ---------------------------------------------------------------------------
def test_cell_verdict_on_the_rates_themselves():
    assert cl.cell_verdict(18, 0, 20) == cl.HOLDS  # 0.9 on the edge
    assert cl.cell_verdict(17, 1, 20) == cl.PARTLY
    assert cl.cell_verdict(5, 5, 20) == cl.FAILS  # 0.5 on the edge
    assert cl.cell_verdict(6, 5, 20) == cl.DEPENDS


def test_rate_verdict_by_the_wilson_interval():
    z = 1.959964  # a single 95 % interval, to check the rule's edges by hand
    # 100 of 100: lower end n / (n + z^2) = 0.9631 >= 0.9: holds
    assert cl.wilson(100, 100, z)[0] == pytest.approx(100 / (100 + z * z), rel=1e-12)
    assert cl.rate_verdict(100, 0, 100, z) == cl.HOLDS
    # 20 of 20: lower end 0.839 < 0.9: not enough draws to say holds, nor anything else
    assert cl.rate_verdict(20, 0, 20, z) == cl.UNDECIDED
    # 0 of 100 hold or partly: upper end z^2 / (n + z^2) = 0.037 <= 0.5: fails
    assert cl.rate_verdict(0, 0, 100, z) == cl.FAILS
    # 25 hold + 25 partly of 100: the holds-or-partly interval [0.40, 0.60] straddles 0.5
    assert cl.rate_verdict(25, 25, 100, z) == cl.UNDECIDED
    # 30 + 30: [0.502, 0.69] starts above 0.5 and the hold rate's ends below 0.9: partly
    assert cl.rate_verdict(30, 30, 100, z) == cl.PARTLY
    # 1 hold + 99 partly: at least in part on every draw, rarely whole: partly
    assert cl.rate_verdict(1, 99, 100, z) == cl.PARTLY
    # 85 hold + 5 partly + 10 fail: the hold interval [0.77, 0.91] straddles 0.9: undecided
    assert cl.rate_verdict(85, 5, 100, z) == cl.UNDECIDED
    # 70 hold of 100: [0.60, 0.78], clear of both thresholds: partly (on some draws)
    assert cl.rate_verdict(70, 0, 100, z) == cl.PARTLY
    assert cl.rate_verdict(0, 0, 0, z) == cl.UNDECIDED
    # the default quantile is the family-wise one of 14 intervals x 1 look (z = 2.91, z^2 =
    # 8.49): 100 of 100 has the lower end 100 / 108.49 = 0.922 (holds), 70 of 70 0.892 (not)
    assert cl.family_z() > z and cl.rate_verdict(100, 0, 100) == cl.HOLDS
    assert cl.wilson(70, 70, cl.family_z())[0] < 0.9 and cl.rate_verdict(70, 0, 70) == cl.UNDECIDED


def _claim(cid, verdict, figure=""):
    kind = cl.Kind.CHECK if cid.startswith("K") else cl.Kind.CLAIM
    return cl.Claim(cid, cl.CLAIM_TEXTS[cid], "rule", verdict, figure, kind)


def test_claim_rates_counts_and_own_seed():
    draws = {
        0: [_claim("C1", "holds", "mine"), _claim("K2", "holds")],
        1: [_claim("C1", "partly"), _claim("K2", "holds")],
        2: [_claim("C1", "fails"), _claim("K2", "holds")],
    }
    rates = {r.id: r for r in cl.claim_rates(draws, own=0)}
    c1 = rates["C1"]
    assert (c1.n, c1.holds, c1.partly, c1.fails) == (3, 1, 1, 1)
    assert c1.rate == pytest.approx(1 / 3)
    assert (c1.ci_low, c1.ci_high) == cl.wilson(1, 3, cl.family_z())
    assert c1.seed_verdict == "holds" and c1.seed_figure == "mine"
    assert rates["K2"].kind is cl.Kind.CHECK
    assert [r.id for r in cl.claim_rates(draws)] == ["C1", "K2"]  # claims before checks
    rec = c1.record()
    assert set(rec) >= {"id", "rule", "n", "holds", "partly", "fails", "rate", "ci_low",
                        "ci_high", "verdict", "seed_verdict"}  # fmt: skip


# -- a campaign's draws ----------------------------------------------------------------------
def test_draw_claims_rebuild_the_direct_verdicts():
    """Claims from the stored JSON summaries equal the claims from the runs themselves."""
    from study.model.scenario import load_scenario
    from study.sim.metrics import jsonable, summarise_run
    from study.sim.simulate import simulate

    sc = load_scenario("paper", {"simulation.duration": 40.0, "disturbance.seed": 7})
    runs = {c: simulate(sc, c) for c in cl.DRAW_CONTROLLERS}
    sums = {c: summarise_run(r) for c, r in runs.items()}
    analysis = cl.claim_analysis(sc, runs["proposed"].log)
    direct = cl.evaluate_claims(sums, analysis)
    rows = [
        {
            "run": 3,
            "controller": c,
            "status": "ok",
            cl.SUMMARY_COLUMN: json.dumps(jsonable(sums[c])),
            cl.ANALYSIS_COLUMN: json.dumps(analysis) if c == "proposed" else None,
        }
        for c in cl.DRAW_CONTROLLERS
    ]
    # a draw with a failed row is left out, not decided
    rows.append({"run": 4, "controller": "proposed", "status": "error"})
    got = cl.draw_claims(pd.DataFrame(rows))
    assert list(got) == [3]
    assert [(c.id, c.verdict, c.figure) for c in got[3]] == [
        (c.id, c.verdict, c.figure) for c in direct
    ]


# -- flip points -----------------------------------------------------------------------------
def test_bisection_locates_a_known_flip_to_the_precision():
    """A fake claim that holds below x = 0.37 (unit scale) and fails above it."""
    f = Factor("fake", 0.0, 10.0, lambda sc, v: {})
    flip = 3.7

    def counts(v):
        return {"C1": [20, 0, 20] if v < flip else [0, 0, 20]}

    grid = [0.0, 2.5, 5.0, 7.5, 10.0]
    verdicts = {"fake": {v: {"C1": cl.cell_verdict(*counts(v)["C1"])} for v in grid}}
    seen = []

    def run(points):
        seen.extend(v for _, v in points)
        return [counts(v) for _, v in points], []

    # a cell of 20 of 20 holds (on its rate), 0 of 20 fails: the flip is between them
    brackets, cells, _ = locate_flips([f], verdicts, run, precision=0.05)
    assert len(brackets) == 1
    _, cid, lo, hi, v_lo, v_hi = brackets[0]
    assert cid == "C1" and (v_lo, v_hi) == ("holds", "fails")
    assert hi - lo <= 0.05 and lo <= flip / 10 <= hi
    # from a 0.25-wide bracket to <= 0.05: three halvings, one cell each
    assert cells == 3 == len(seen)


def test_log_factor_bisects_in_its_own_scale():
    f = Factor("ratio", 0.1, 10.0, lambda sc, v: {}, log=True)
    assert f.to_unit(1.0) == pytest.approx(0.5)
    assert f.from_unit(0.5) == pytest.approx(1.0)
    assert f.from_unit(f.to_unit(3.3)) == pytest.approx(3.3)


# -- the command (tests/test_population.py runs it end to end) --------------------------------
@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--seeds", "0"], "--seeds"),
        (["--scenario", "no-such"], "no-such"),
        (["--set", "gains.k_q=-1"], "k_q"),
    ],
)
def test_claims_bad_input_is_one_line_exit_2(tmp_path, capsys, extra, needle):
    code = main(["claims", "--out", str(tmp_path / "o"), *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) >= 1 and needle in err[-1]
    assert not (tmp_path / "o").exists()  # before any work


# -- messages --------------------------------------------------------------------------------
def test_a_controller_returning_a_float_is_one_line(tmp_path, capsys):
    """A user controller whose step() returns one number: a StudyError naming it, exit 2."""
    from study.model.scenario import load_scenario
    from study.registry import CONTROLLERS, register_controller
    from study.sim.simulate import simulate

    class OneNumber:
        def reset(self, setup):
            pass

        def step(self, m):
            return 1.0

    register_controller("one-number", OneNumber, replace=True)
    try:
        sc = load_scenario("paper", {"simulation.duration": 1.0})
        with pytest.raises(StudyError) as info:
            simulate(sc, "one-number")
        assert "OneNumber" in str(info.value) and "returned 1.0 (float)" in str(info.value)
    finally:
        CONTROLLERS.unregister("one-number")


def test_a_diverged_simulate_exits_3(tmp_path, capsys):
    # a proportional pitch gain of 1e5 at 50 Hz: the sampled loop is unstable (its discrete
    # pole lies far outside the unit circle), the state leaves the finite range in periods;
    # on unsaturated actuators (saturating ones clip it to a bounded chatter)
    out = tmp_path / "run"
    args = ["simulate", "--scenario", "paper-unsaturated", "--controller", "pi"]
    args += ["--out", str(out)]
    args += ["--set", "simulation.duration=20", "--set", "simulation.dt=0.02"]
    assert main([*args, "--set", "gains.kp_q=1e5"]) == 3
    err = capsys.readouterr().err
    assert "diverged at" in err and (out / "summary.json").exists()
    assert main([*args, "--set", "gains.kp_q=33.32"]) == 0  # the paper's gain: no divergence
    assert "diverged" not in capsys.readouterr().err


def test_bisection_finds_both_flips_when_a_third_verdict_lies_between():
    """holds below 0.3, fails in [0.3, 0.42), partly above: a grid of 0 and 0.5 sees only
    holds -> partly; the midpoints reveal the fails band and both of its edges are located."""
    f = Factor("fake", 0.0, 1.0, lambda sc, v: {})

    def counts(v):
        return {"C1": [20, 0, 20] if v < 0.3 else [0, 0, 20] if v < 0.42 else [0, 20, 20]}

    verdicts = {"fake": {v: {"C1": cl.cell_verdict(*counts(v)["C1"])} for v in (0.0, 0.5)}}

    def run(points):
        return [counts(v) for _, v in points], []

    brackets, _, _ = locate_flips([f], verdicts, run, precision=0.05)
    found = sorted((b[2], b[3], b[4], b[5]) for b in brackets)
    assert len(found) == 2
    (lo1, hi1, a1, b1), (lo2, hi2, a2, b2) = found
    assert (a1, b1) == ("holds", "fails") and lo1 <= 0.3 <= hi1 and hi1 - lo1 <= 0.05
    assert (a2, b2) == ("fails", "partly") and lo2 <= 0.42 <= hi2 and hi2 - lo2 <= 0.05
