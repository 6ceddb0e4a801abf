"""The designed population of set-ups: the file's checks, the design, the flip points, the
paired effects, the sequential rule's labels, C5's counterfactual figure, and the command."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from study.cli import main
from study.experiments import claims as cl
from study.experiments import population as pp
from study.experiments.claimrun import looks
from study.model.scenario import load_scenario


def _write(tmp_path, text: str):
    p = tmp_path / "pop.toml"
    p.write_text(text)
    return p


# -- the file --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("body", "needle"),
    [
        ("[factors.a]\nkeys = ['initial.z']\nshift = [1.0, -1.0]\n", "factors.a.shift"),
        ("[factors.a]\nkeys = ['initial.nosuch']\nshift = [0.0, 1.0]\n", "initial.nosuch"),
        ("[factors.a]\nkeys = ['initial.z']\n", "exactly one of"),
        ("[factors.a]\nkeys = ['initial.z']\nshift = [0, 1]\nscale = [1, 2]\n", "exactly one"),
        ("[population]\ndesign = 'lhs'\n[factors.a]\nkeys=['initial.z']\nshift=[0,1]\n", "lhs"),
        ("[factors.seed]\nkeys = ['initial.z']\nshift = [0, 1]\n", "own columns"),
        ("[factors.a]\nkeys = ['disturbance.seed']\nshift = [0, 1]\n", "design's own"),
        (
            "[factors.a]\nkeys = ['initial.z']\nshift = [0, 1]\n"
            "[factors.b]\nkeys = ['initial.z']\nscale = [1, 2]\n",
            "another factor",
        ),
        ("[factors]\n", "at least one"),
        ("not toml [", "not valid TOML"),
    ],
)
def test_a_bad_population_is_one_line_naming_the_key(tmp_path, body, needle):
    keys = pp.scenario_keys(load_scenario("paper"))
    with pytest.raises(pp.PopulationError) as info:
        pp.load_population(_write(tmp_path, body), keys)
    msg = str(info.value)
    assert needle in msg and "\n" not in msg and "pop.toml" in msg


def test_an_oversized_population_file_is_refused_before_it_is_read(tmp_path):
    p = tmp_path / "big.toml"
    p.write_bytes(b"#" * (pp.MAX_POPULATION_BYTES + 1))
    with pytest.raises(pp.PopulationError, match="larger than"):
        pp.load_population(p)


def test_the_default_population_moves_keys_of_every_shipped_vertical_scenario():
    from study.model.scenario import scenario_names

    for name in scenario_names():
        pp.load_population(None, pp.scenario_keys(load_scenario(name)))  # a missing key raises


# -- the design ------------------------------------------------------------------------------
def test_design_applies_shift_scale_and_range_by_hand(tmp_path):
    spec = pp.load_population(
        _write(
            tmp_path,
            "[population]\nseed = 3\n"
            "[factors.depth]\nkeys = ['initial.z']\nshift = [-1.0, 1.0]\n"
            "[factors.noise]\nkeys = ['disturbance.sigma_u', 'disturbance.sigma_q']\n"
            "scale = [0.5, 2.0]\n"
            "[factors.ramp]\nkeys = ['disturbance.step_ramp']\nrange = [0.0, 2.0]\n",
        )
    )
    sc = load_scenario("paper")
    d = pp.design(spec, sc, 8)
    table, overrides = d.factors, d.overrides
    for row, ov in zip(table.to_dict("records"), overrides, strict=True):
        # the paper's z = 0, sigma_u = 0.05, sigma_q = 0.02: by hand from the factor values
        # (one addition or multiplication each: equal to one rounding, hence 1e-15)
        assert ov["initial.z"] == pytest.approx(0.0 + row["depth"], abs=1e-15)
        assert ov["disturbance.sigma_u"] == pytest.approx(0.05 * row["noise"], rel=1e-15)
        assert ov["disturbance.sigma_q"] == pytest.approx(0.02 * row["noise"], rel=1e-15)
        assert ov["disturbance.step_ramp"] == row["ramp"]
        assert -1 <= row["depth"] <= 1 and 0.5 <= row["noise"] <= 2 and 0 <= row["ramp"] <= 2
        # a fresh seed: outside the range of every shipped file's seeds
        assert ov["disturbance.seed"] == row["seed"] and row["seed"] >= 10**6
    # draw i does not depend on how many are asked for: a sequential run's sample grows
    bigger = pp.design(spec, sc, 32)
    more = bigger.factors
    pd.testing.assert_frame_equal(more.iloc[:8], table)
    assert bigger.key == d.key  # the design's key does not depend on how many draws
    # quasi-random: 32 Sobol points fill each half of every factor's range evenly (16 each),
    # where independent uniform draws would miss that by about 3 (binomial sd sqrt(32)/2)
    for f in ("depth", "ramp"):
        u = more[f] / 2.0 if f == "ramp" else (more[f] + 1) / 2  # back to [0, 1)
        assert ((u < 0.5).sum(), (u >= 0.5).sum()) == (16, 16)


# -- flip points -----------------------------------------------------------------------------
def test_flip_conditions_find_a_known_threshold_and_ignore_an_unrelated_factor():
    rng = np.random.default_rng(4)
    n = 120
    x = rng.uniform(-2, 2, n)
    noise = rng.uniform(0, 1, n)
    holds = x > -0.6  # the claim holds above -0.6, whatever "noise" is
    table = pd.DataFrame({"x": x, "noise": noise})
    (flip,) = pp.flip_conditions(table, holds, ["x", "noise"], seed=1)
    # the threshold lies between the neighbouring draws around -0.6
    below, above = x[x <= -0.6].max(), x[x > -0.6].min()
    assert below <= flip.threshold <= above
    assert flip.ci_low <= flip.threshold <= flip.ci_high and flip.ci_high - flip.ci_low < 0.5
    assert (flip.rate_below, flip.rate_above) == (0.0, 1.0)
    assert flip.n_below + flip.n_above == n
    assert "x above" in flip.words() and "100%" in flip.words()
    # nothing to find: every draw holds, or the outcome is unrelated to every factor
    assert pp.flip_conditions(table, np.ones(n, bool), ["x"]) == []
    coin = rng.uniform(0, 1, n) < 0.5
    assert pp.flip_conditions(table, coin, ["x", "noise"]) == []


# -- effects ---------------------------------------------------------------------------------
def test_paired_effects_are_medians_of_per_draw_differences():
    def figs(vals):
        return [dict.fromkeys(pp.EFFECT_METRICS.values(), v) for v in vals]

    per = {"proposed": figs([5.0, 7.0, 9.0]), "eso": figs([1.0, 2.0, 3.0])}
    effects = pp.paired_effects(per, ["eso", "pi"])  # no PI draws: no PI effect
    assert {e.versus for e in effects} == {"eso"} and len(effects) == len(pp.EFFECT_METRICS)
    for e in effects:
        # differences 4, 5, 6: the median 5; every bootstrap median lies in [4, 6]
        assert e.median == 5.0 and 4.0 <= e.ci_low <= 5.0 <= e.ci_high <= 6.0 and e.n == 3


# -- the sequential rule ---------------------------------------------------------------------
def test_the_command_line_cap_is_the_populations():
    from study.cli import _common

    assert _common.MAX_DRAWS == pp.MAX_DRAWS


def test_looks_double_from_25_to_the_cap():
    assert looks(200) == [25, 50, 100, 200]
    assert looks(25) == [25] and looks(10) == [10] and looks(60) == [25, 50, 60]


def test_family_wise_z_and_draws_to_hold_by_closed_form():
    from statistics import NormalDist

    z = cl.family_z(14, 4)
    assert z == pytest.approx(NormalDist().inv_cdf(1 - 0.05 / 112), rel=1e-12)
    # n of n holding: Wilson's lower end is n / (n + z^2) >= 0.9 from n = 9 z^2 = 99.3
    assert cl.draws_to_hold(z) == math.ceil(9 * z * z) == 100
    assert cl.rate_verdict(100, 0, 100, z) == cl.HOLDS
    assert cl.rate_verdict(99, 0, 99, z) == cl.UNDECIDED  # 30 of 30 is not "depends"
    assert cl.rate_verdict(30, 0, 30, z) == cl.UNDECIDED


def test_rate_verdict_decides_every_rate_clear_of_the_thresholds():
    z = cl.family_z(14, 4)
    assert cl.rate_verdict(0, 0, 25, z) == cl.FAILS  # upper end 0.31 <= 0.5
    assert cl.rate_verdict(140, 0, 200, z) == cl.PARTLY  # 70 %: [0.59, 0.79], clear of both
    assert cl.rate_verdict(0, 200, 200, z) == cl.PARTLY  # in part on every draw
    assert cl.rate_verdict(100, 0, 200, z) == cl.UNDECIDED  # 50 %: on the fails threshold
    assert cl.rate_verdict(178, 0, 200, z) == cl.UNDECIDED  # 89 %: on the holds threshold
    assert cl.rate_verdict(0, 0, 0, z) == cl.UNDECIDED


def test_not_applicable_draws_are_counted_apart():
    def c(v):
        return cl.Claim("C5", "t", "r", v, "f")

    draws = {0: [c(cl.HOLDS)], 1: [c(cl.NOT_APPLICABLE)], 2: [c(cl.FAILS)]}
    (r,) = cl.claim_rates(draws)
    assert (r.n, r.holds, r.fails, r.not_applicable, r.rate) == (2, 1, 1, 1, 0.5)
    (na,) = cl.claim_rates({0: [c(cl.NOT_APPLICABLE)]})
    assert na.verdict == cl.NOT_APPLICABLE and math.isnan(na.rate)


# -- C5's counterfactual ---------------------------------------------------------------------
def test_c5_counterfactual_inputs_by_hand():
    """Four periods, two in the window; the free minimiser's surge input by hand."""
    from study.sim import metrics

    sc = load_scenario("paper")
    v, g = sc.vehicle, sc.gains
    n = 4
    z = np.zeros(n)
    cols = {
        "t": np.arange(n, dtype=float),
        "governor_status": np.array(["optimal"] * n),
        "governor_gap": z,
        "governor_iterations": z,
        "governor_energy_active": z,
        "u": z.copy(),
        "q": z.copy(),
        "q_c": z.copy(),
        "q_o": z.copy(),
        "tau_q_cmd": z.copy(),
        "tau_q_min": -np.ones(n),
        "tau_q_max": np.ones(n),
        "tau_u_min": -np.ones(n),
        "tau_u_max": np.full(n, 4.0),
        # the answer u_o = 0.1 commands 3.9 N; the guidance asks u_c = 0.3
        "u_o": np.full(n, 0.1),
        "u_c": np.full(n, 0.3),
        "tau_u_cmd": np.full(n, 3.9),
    }
    win = np.array([False, True, True, False])
    masks = {"all": np.ones(n, bool), "transient": z.astype(bool), "window": win}
    exc = {"u": z, "q": z}
    speed = {"u_o": z, "q_o": z}
    out = metrics._governor(sc, cols, exc, speed, masks)
    # free minimiser (lam1 u_c + lam2 u) / (lam1 + lam2) = 0.15 with equal weights: its input
    # 3.9 + m_u k_u (0.15 - 0.1) = 3.9 + 31.4 * 2 * 0.05 = 7.04 N, 3.04 N beyond tau_u_max
    assert (v.nominal_m_u, g.k_u) == (31.4, 2.0)  # the paper scenario's, as used by hand
    # the hand value 3.04 N; a few roundings of O(1) terms: 1e-12 relative
    assert out["window_free_input_excess"] == pytest.approx(3.04, rel=1e-12)
    assert out["window_free_excess_steps"] == 2  # the window's two periods only
    assert out["window_free_excess_moved_share"] == 1.0  # the answer is 0.05 from it
    cols["u_o"] = np.full(n, 0.15)  # the answer is the minimiser: nothing moved
    cols["tau_u_cmd"] = np.full(n, 7.04)
    assert metrics._governor(sc, cols, exc, speed, masks)["window_free_excess_moved_share"] == 0


# -- the command -----------------------------------------------------------------------------
def test_claims_over_a_population_end_to_end_and_resumes(tmp_path, capsys):
    out = tmp_path / "c"
    args = ["claims", "--draws", "4", "--seeds", "3", "--tune", "2", "--workers", "1"]
    args += ["--out", str(out)]
    args += ["--set", "simulation.duration=40", "--json", str(tmp_path / "c.json")]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "# Claims over 4 set-ups and 3 seeds" in text
    assert "## Every controller tuned with the same budget" in text
    assert "cannot say 'holds'" in text  # 4 draws: the text says what they cannot decide
    records = json.loads((tmp_path / "c.json").read_text())
    ids = [r["id"] for r in records]
    assert ids[:3] == ["C1", "C2", "C3"] and "K1" in ids
    for r in records:
        assert {"population", "not_applicable", "noise_rate", "effects", "conditions"} <= set(r)
        assert r["population"] == 4 and r["n"] + r["not_applicable"] == 4
        assert r["verdict"] in cl.VERDICTS and r["noise_rate"]["n"] <= 3
        assert r["verdict"] != cl.HOLDS  # 4 draws cannot decide holds at any rate
        assert r["tuned_rate"]["n"] + r["tuned_rate"]["not_applicable"] == 4
    # the claims' words carry the scenario's own window, not a draw's moved one
    assert "(20-30 s)" in next(r["text"] for r in records if r["id"] == "C5")
    c1 = records[0]
    assert {e["versus"] for e in c1["effects"]} == {"eso", "pi"}
    assert set(c1["effects"][0]) == {"metric", "versus", "median", "ci_low", "ci_high", "n"}
    per_draw = pd.read_csv(out / "claims.csv")
    assert set(per_draw["sample"]) == {"population", "noise"}
    noise_seeds = sorted(set(per_draw.loc[per_draw["sample"] == "noise", "seed"]))
    assert noise_seeds == [2019, 2020, 2021]  # the own seed is noise run 0
    factors = pd.read_csv(out / "population.csv")
    assert len(factors) == 4 and "path_start" in factors and (factors["seed"] >= 10**6).all()
    # the tuned runs ran the tuned values: the proposed rows' summaries against tuning.json
    tuning = {t["controller"]: t for t in json.loads((out / "tuning.json").read_text())["tuned"]}
    assert set(tuning) == {"proposed", "eso", "pi"}
    for t in tuning.values():
        assert t["trials"] == 2 and t["tuned_score"] <= t["untuned_score"]  # trial 1 = untuned
    # run 0 of the tuned sample by hand: the draw's values, then the tuned proposed values
    from study.experiments import campaign as cp
    from study.experiments.claimrun import population_spec
    from study.sim.simulate import simulate

    spec = population_spec("paper", ["simulation.duration=40"], 4).spec
    ov = {k: d["values"][0] for k, d in spec.sample.items()} | tuning["proposed"]["tuned"]
    sc = load_scenario("paper", {"simulation.duration": 40.0}).with_overrides(ov)
    rows = cp.runs_table(out / "tuned")
    row = rows[(rows["run"] == 0) & (rows["controller"] == "proposed")].iloc[0]
    assert row["m.tracking.final_norm"] == simulate(sc, "proposed").summary.tracking.final_norm
    # a rerun into the same folder computes nothing (the tuning read back) and gives the
    # same records
    mtime = (out / "tuning.json").stat().st_mtime_ns
    assert main(args) == 0
    capsys.readouterr()
    assert json.loads((tmp_path / "c.json").read_text()) == records
    assert (out / "tuning.json").stat().st_mtime_ns == mtime


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--population", "no-such.toml"], "no-such.toml"),
        (["--draws", "0"], "--draws"),
        (["--draws", "5000"], "--draws"),
        (["--population", "{pop}"], "factors.a.keys"),
    ],
)
def test_claims_population_bad_input_is_one_line_exit_2(tmp_path, capsys, extra, needle):
    _write(tmp_path, "[factors.a]\nkeys = ['initial.nosuch']\nshift = [0.0, 1.0]\n")
    extra = [e.replace("{pop}", str(tmp_path / "pop.toml")) for e in extra]
    code = main(["claims", "--out", str(tmp_path / "o"), *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) >= 1 and needle in err[-1]
    assert not (tmp_path / "o").exists()  # before any work


def test_claims_refuses_a_folder_of_the_users(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    code = main(["claims", "--draws", "2", "--seeds", "2", "--tune", "0", "--out", str(out)])
    assert code == 2 and "did not write" in capsys.readouterr().err
    assert (out / "notes.txt").read_text() == "keep me" and len(list(out.iterdir())) == 1


def test_the_flip_search_keeps_its_family_wise_level_on_noise():
    """Thirteen factors of pure noise and a coin for the outcome, 60 times: a flip is reported
    at most as often as the 5 % level allows (with a margin for 60 trials: binomial, 3 sd is
    about 8 of 60). The Fisher test of the searched threshold reported one in 40 % of such
    trials."""
    rng = np.random.default_rng(11)
    names = [f"f{i}" for i in range(13)]
    found = 0
    for t in range(60):
        table = pd.DataFrame({n: rng.uniform(0, 1, 100) for n in names})
        coin = rng.uniform(0, 1, 100) < 0.5
        found += bool(pp.flip_conditions(table, coin, names, seed=t))
    assert found <= 8


def test_a_diverged_run_is_left_out_of_the_effects():
    from types import SimpleNamespace

    def summary(first, diverged=None):
        v = SimpleNamespace(largest=0.0)
        ch = SimpleNamespace(all=v)
        return SimpleNamespace(
            diverged_at_s=diverged,
            steps=500,
            dt=0.01,
            tracking=SimpleNamespace(first_band_s=first, transient_iae=1.0, norm_rms_last20=0.1),
            input_violations=SimpleNamespace(u=ch, q=ch),
        )

    # a run that never enters counts as entering at the end of the run, not of its summary
    assert pp.run_figures(summary(None), 100.0)["first_band"] == 100.0
    # a diverged run's summary ends at 5 s: it would look fast; its figures are NaN
    gone = pp.run_figures(summary(None, diverged=5.0), 100.0)
    assert all(math.isnan(v) for v in gone.values())
    per = {"proposed": [pp.run_figures(summary(30.0), 100.0)] * 2,
           "pi": [pp.run_figures(summary(20.0), 100.0), gone]}  # fmt: skip
    (e,) = [x for x in pp.paired_effects(per, ["pi"]) if x.metric.startswith("time")]
    assert e.n == 1 and e.median == 10.0


def test_a_larger_cap_is_the_same_campaign_spec():
    """The spec key hashes the design's key, not its values: `claims --draws 400` into the
    folder of a `--draws 200` run reuses the 200 rows (the first 200 draws are the same)."""
    from study.experiments import campaign as cp
    from study.experiments.claimrun import population_spec

    small = population_spec("paper", [], 200, validate=False)
    large = population_spec("paper", [], 400, validate=False)
    assert cp.spec_key(small.spec) == cp.spec_key(large.spec)
    pd.testing.assert_frame_equal(small.factors, large.factors.iloc[:200])
    other = population_spec("paper", ["vehicle.BG_W=2.0"], 200, validate=False)
    assert cp.spec_key(other.spec) != cp.spec_key(small.spec)  # another base: another design
