"""Scenarios, the paper's claims on the closed loop, determinism and the simulate command."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from study.cli import main
from study.metrics import summarise_run
from study.scenario import ScenarioError, load_scenario, scenario_names
from study.simulate import LOG_COLUMNS, simulate

PAPER = load_scenario("paper")


# -- scenarios -------------------------------------------------------------------------------
def test_every_shipped_scenario_loads():
    names = scenario_names()
    for needed in ("paper", "no-disturbance", "printed-bounds", "sine-seabed",
                   "mismatched-masses", "tight-energy", "saturating"):
        assert needed in names
    for n in names:
        assert load_scenario(n).name == n


def test_inheritance_overrides_only_given_keys():
    tight = load_scenario("tight-energy")
    assert tight.governor.e_max == 0.5
    assert tight.governor.epsilon == PAPER.governor.epsilon
    assert tight.gains == PAPER.gains
    sine = load_scenario("sine-seabed")
    assert sine.path.kind == "sine" and sine.path.coefficients == ()


@pytest.mark.parametrize(
    ("body", "match"),
    [
        ('base = "paper"\n[gains]\nk_zz = 1.0\n', r"bad\.toml: unknown key gains\.k_zz"),
        ('base = "paper"\n[gains]\nk_x = "fast"\n', r"bad\.toml: gains\.k_x must be a number"),
        ('base = "paper"\n[oops]\na = 1\n', r"bad\.toml: unknown table \[oops\]"),
        ('base = "paper"\n[path]\nkind = "spiral"\n', r"bad\.toml: path\.kind must be one of"),
        ('base = "paper"\n[path]\nkind = "line"\ndepth = 1.0\n',
         r"bad\.toml: missing value path\.slope"),
        ('[gains]\nk_x = 1.0\n', r"bad\.toml: missing value vehicle\.m_u"),
        ('base = "paper"\n[simulation]\nsubsteps = 1.5\n',
         r"bad\.toml: simulation\.substeps must be an integer"),
        ('base = "nowhere"\n', r"unknown scenario 'nowhere'"),
        ("this is = = not toml", r"bad\.toml: not valid TOML"),
    ],
)
def test_malformed_scenarios_name_file_and_key(tmp_path, body, match):
    f = tmp_path / "bad.toml"
    f.write_text(body)
    with pytest.raises(ScenarioError, match=match):
        load_scenario(str(f))


def test_missing_value_without_base(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('[path]\nkind = "line"\ndepth = 1.0\nslope = 0.0\n')
    with pytest.raises(ScenarioError, match=r"bad\.toml: missing value vehicle\.m_u"):
        load_scenario(str(f))


# -- the paper's claims ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def runs():
    return {c: simulate(PAPER, c) for c in ("proposed", "eso", "pi")}


@pytest.fixture(scope="module")
def summaries(runs):
    return {c: summarise_run(df, "paper", c, PAPER.disturbance.seed) for c, df in runs.items()}


def test_log_has_the_contract_columns(runs):
    for df in runs.values():
        assert list(df.columns) == [*LOG_COLUMNS, "governor_status"]
        assert len(df) == round(PAPER.simulation.duration / PAPER.simulation.dt) + 1
        assert np.isfinite(df[["x", "z", "theta", "u", "w", "q"]].to_numpy()).all()


def test_proposed_stays_inside_the_input_bounds(summaries, runs):
    g = summaries["proposed"]["governor"]
    assert g["max_input_excess_when_feasible"] <= 1e-6  # the bound; seen ~1e-15
    assert g["max_q_o_excess_of_20_when_feasible"] <= 1e-9
    df = runs["proposed"]
    ok = df["governor_status"] == "optimal"
    assert ok.mean() > 0.99
    u_o = df.loc[ok, "u_o"]
    assert u_o.min() >= PAPER.bounds.u_lower - 1e-9 and u_o.max() <= PAPER.bounds.u_upper + 1e-9


@pytest.mark.parametrize("controller", ["eso", "pi"])
def test_baselines_exceed_bounds_in_transient_and_window(summaries, controller):
    v = summaries[controller]["input_violations"]
    for ch in ("u", "q"):
        assert v[ch]["transient"]["largest"] > 0.1
    assert max(v["u"]["window_20_30"]["largest"], v["q"]["window_20_30"]["largest"]) > 0.1


@pytest.mark.parametrize("controller", ["proposed", "eso", "pi"])
def test_errors_settle_in_a_small_neighbourhood(summaries, controller):
    tr = summaries[controller]["tracking"]
    assert tr["final_norm"] < 0.05
    assert tr["time_to_band_s"] is not None and tr["time_to_band_s"] < 60.0
    for c in ("x_e", "z_e", "theta_e"):
        assert tr[c]["rms_last20"] < 0.02


def test_eso_tracks_sigma(summaries):
    # after 5 s the ESO error is a fraction of sigma's own size (seen: 0.19 surge, 0.15 pitch)
    for ch in ("u", "q"):
        assert summaries["proposed"]["eso"][ch]["relative"] < 0.3


def test_loop_does_not_hinge_on_pnn_accuracy(summaries):
    assert summaries["proposed"]["governor"]["gap_to_exact_max"] < 1e-6


def test_exact_governor_gives_the_same_trajectory(runs):
    # the in-loop PNN answers are exact to ~1e-13, so the trajectories agree closely
    ex = simulate(PAPER, "proposed", solver="exact")
    dev = np.abs(ex[["x", "z", "theta"]].to_numpy() - runs["proposed"][["x", "z", "theta"]]
                 .to_numpy()).max()
    assert dev < 1e-6


def test_same_seed_same_log_other_seed_other_log(runs):
    again = simulate(PAPER, "eso")
    pd.testing.assert_frame_equal(again, runs["eso"])
    other = simulate(PAPER, "eso", seed=7)
    assert not np.allclose(other["sigma_u"], runs["eso"]["sigma_u"])


def test_mismatched_nominal_masses_only_reach_the_controllers():
    sc = load_scenario("mismatched-masses")
    df = simulate(sc, "proposed")
    s = summarise_run(df, sc.name, "proposed", sc.disturbance.seed)
    # the loop still settles, and the ESO's sigma_hat now differs from the true sigma of (12)
    # by the term tau (1/m - 1/m_nominal): relative error well above the matched case
    assert s["tracking"]["final_norm"] < 0.05
    assert s["eso"]["u"]["relative"] > 0.3


# -- the command -----------------------------------------------------------------------------
def test_simulate_command_writes_log_and_summary(tmp_path, capsys):
    f = tmp_path / "short.toml"
    f.write_text('base = "paper"\n[simulation]\nduration = 5.0\n')
    out = tmp_path / "run"
    assert main(["simulate", "--scenario", str(f), "--controller", "proposed", "--out",
                 str(out)]) == 0
    assert "short/proposed: 501 steps" in capsys.readouterr().out
    log = pd.read_csv(out / "timeseries.csv")
    assert list(log.columns) == [*LOG_COLUMNS, "governor_status"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["controller"] == "proposed" and summary["steps"] == 501
    assert math.isclose(summary["tracking"]["final_norm"],
                        float(np.sqrt(log.x_e**2 + log.z_e**2 + log.theta_e**2).iloc[-1]),
                        rel_tol=1e-12)


@pytest.mark.parametrize(
    ("args", "match"),
    [(["--scenario", "nowhere"], r"unknown scenario 'nowhere'"),
     (["--scenario", "paper", "--solver", "gurobi"], r"unknown solver 'gurobi'")],
)
def test_simulate_user_errors(tmp_path, capsys, args, match):
    import re

    assert main(["simulate", *args, "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(match, err[0])
    assert not (tmp_path / "r").exists()


def test_sine_seabed_proposed_holds_bounds_where_unconstrained_eso_diverges():
    # From a 3.5 m initial offset the ESO law with unbounded inputs pitches past -100 degrees
    # and loops (also at dt = 2 ms: not a discretisation artefact); the proposed law, whose
    # inputs the governor keeps inside their bounds, settles.
    sc = load_scenario("sine-seabed")
    eso = simulate(sc, "eso")
    assert eso.attrs["diverged_at_s"] is not None
    s_eso = summarise_run(eso, sc.name, "eso", sc.disturbance.seed)
    assert s_eso["diverged_at_s"] == eso.attrs["diverged_at_s"]
    json.dumps(s_eso, allow_nan=False)  # a diverged run still gives valid JSON
    prop = simulate(sc, "proposed")
    s = summarise_run(prop, sc.name, "proposed", sc.disturbance.seed)
    assert s["diverged_at_s"] is None
    assert s["tracking"]["final_norm"] < 0.05
    assert s["governor"]["max_input_excess_when_feasible"] <= 1e-6


def test_remus_restoring_moment_makes_the_paper_scenario_impossible():
    # REMUS's 5.86 N m restoring moment needs 2.4 N m at the path's -24 deg, the paper's pitch
    # bound gives ~1.0 N m: within its bounds the proposed law cannot hold the path; the ESO law
    # follows it only by exceeding tau_q by far.
    sc = load_scenario("remus-restoring")
    prop = summarise_run(simulate(sc, "proposed"), sc.name, "proposed", 0)
    eso = summarise_run(simulate(sc, "eso"), sc.name, "eso", 0)
    assert prop["governor"]["max_input_excess_when_feasible"] <= 1e-6
    assert prop["tracking"]["final_norm"] > 1.0
    assert eso["tracking"]["final_norm"] < 0.05
    assert eso["input_violations"]["q"]["all"]["largest"] > 1.0
