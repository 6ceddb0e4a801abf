"""Scenarios, the closed loop's properties, compiled against Python, and the simulate command."""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pandas as pd
import pytest

from study.cli import main
from study.model.scenario import (
    MAX_STEPS,
    ScenarioError,
    dump_toml,
    load_scenario,
    parse_overrides,
    scenario_names,
)
from study.sim.metrics import EXCESS_TOL, summarise_run
from study.sim.simulate import LOG_COLUMNS, simulate
from study.sim.summary import RunSummary

PAPER = load_scenario("paper")


# -- scenarios -------------------------------------------------------------------------------
def test_every_shipped_scenario_loads_and_round_trips_through_its_dump(tmp_path):
    for n in scenario_names():
        sc = load_scenario(n)
        f = tmp_path / f"{n}.toml"
        f.write_text(dump_toml(sc))
        back = load_scenario(str(f))
        assert back.vehicle == sc.vehicle and back.governor == sc.governor
        assert back.path == sc.path and back.disturbance == sc.disturbance


def test_shipped_sudden_changes_have_a_finite_rate_and_a_file_without_the_key_a_hard_step(tmp_path):
    # Assumption 2 needs a bounded disturbance rate: every shipped scenario inherits the paper's
    # raised-cosine onset and offset
    for n in scenario_names():
        assert load_scenario(n).disturbance.step_ramp == PAPER.disturbance.step_ramp > 0
    # a resolved file of an earlier version (no step_ramp) keeps meaning the hard step
    text = dump_toml(PAPER).replace(f"step_ramp = {PAPER.disturbance.step_ramp!r}\n", "")
    assert "step_ramp" not in text
    f = tmp_path / "old.toml"
    f.write_text(text)
    assert load_scenario(str(f)).disturbance.step_ramp == 0.0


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
        (
            'base = "paper"\n[path]\nkind = "line"\ndepth = 1.0\n',
            r"bad\.toml: missing value path\.slope",
        ),
        ("[gains]\nk_x = 1.0\n", r"bad\.toml: \d+ errors: missing value vehicle\."),
        (
            'base = "paper"\n[simulation]\nsubsteps = 1.5\n',
            r"bad\.toml: simulation\.substeps must be an integer",
        ),
        ('base = "nowhere"\n', r"unknown scenario 'nowhere'"),
        ("this is = = not toml", r"bad\.toml: not valid TOML"),
        # values out of range: each names the key
        ('base = "paper"\n[governor]\ne_max = nan\n', r"governor\.e_max must be finite"),
        ('base = "paper"\n[gains]\nk_x = inf\n', r"gains\.k_x must be finite"),
        ('base = "paper"\n[bounds]\nu_upper = nan\n', r"bounds\.u_upper must be finite"),
        ('base = "paper"\n[bounds]\ntau_u_max = -inf\n', r"bounds\.tau_u_max must be finite"),
        ('base = "paper"\n[vehicle]\nm_u = -31.4\n', r"vehicle\.m_u must be > 0"),
        ('base = "paper"\n[governor]\nlam1_u = -1.0\n', r"governor\.lam1_u must be >= 0"),
        ('base = "paper"\n[simulation]\ndt = nan\n', r"simulation\.dt must be finite"),
        ('base = "paper"\n[simulation]\nduration = inf\n', r"simulation\.duration must be finite"),
        ('base = "paper"\n[simulation]\ndt = 200.0\n', r"simulation\.dt = 200\.0 must be <="),
        ('base = "paper"\n[gains]\nk_q = 0.0\n', r"gains\.k_q must be > 0"),
        ('base = "paper"\n[vehicle]\nnominal_m_q = 0\n', r"vehicle\.nominal_m_q must be > 0"),
        ('base = "paper"\n[governor]\nepsilon = 1e-12\n', r"governor\.epsilon = 1e-12 gives"),
        ('base = "paper"\n[simulation]\nduration = 1e7\n', rf"more than {MAX_STEPS}"),
        ('base = "paper"\n[disturbance]\nseed = -1\n', r"disturbance\.seed must be an integer in"),
        ('base = "paper"\n[disturbance]\nstep_ramp = -1\n', r"disturbance\.step_ramp must be >= 0"),
        (
            'base = "paper"\n[disturbance]\nstep_ramp = 5.0\n',
            r"disturbance\.step_ramp = 5\.0 must be < half the window",
        ),
        (
            'base = "paper"\n[disturbance]\nstep_end = 20.0\n',
            r"disturbance\.step_ramp = 0\.5 must be < half the window .* = 0 s, or 0",
        ),
    ],
)
def test_malformed_scenarios_name_file_and_key(tmp_path, body, match):
    f = tmp_path / "bad.toml"
    f.write_text(body)
    with pytest.raises(ScenarioError, match=match):
        load_scenario(str(f))


def test_unreadable_inputs_are_scenario_errors(tmp_path):
    (tmp_path / "d.toml").mkdir()
    with pytest.raises(ScenarioError, match=r"is a folder"):
        load_scenario(str(tmp_path / "d.toml"))
    (tmp_path / "latin.toml").write_bytes(b'base = "paper"\n# caf\xe9\n')
    with pytest.raises(ScenarioError, match=r"not UTF-8"):
        load_scenario(str(tmp_path / "latin.toml"))


def test_a_folder_named_like_a_scenario_does_not_shadow_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper").mkdir()
    assert load_scenario("paper").vehicle == PAPER.vehicle


def test_base_resolves_relative_to_the_including_file(tmp_path, monkeypatch):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "parent.toml").write_text('base = "paper"\n[governor]\ne_max = 0.7\n')
    (tmp_path / "sub" / "child.toml").write_text('base = "parent.toml"\n[gains]\nk_x = 0.2\n')
    other = tmp_path / "elsewhere"
    other.mkdir()
    (other / "parent.toml").write_text('base = "paper"\n[governor]\ne_max = 0.1\n')
    monkeypatch.chdir(other)  # a same-named file in the working directory must not be used
    sc = load_scenario(str(tmp_path / "sub" / "child.toml"))
    assert sc.governor.e_max == 0.7 and sc.gains.k_x == 0.2


def test_overrides_parse_as_toml_values():
    assert parse_overrides(["governor.e_max=0.9", "path.kind=line", "bounds.saturate=true"]) == {
        "governor.e_max": 0.9,
        "path.kind": "line",
        "bounds.saturate": True,
    }
    with pytest.raises(ScenarioError, match=r"without underscores"):
        parse_overrides(["vehicle.m_u=3_1.4"])  # TOML and Python's float() would read 31.4
    with pytest.raises(ScenarioError, match=r"unknown key governor\.emax"):
        load_scenario("paper", parse_overrides(["governor.emax=1"]))


# -- the closed loop ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def runs():
    return {c: simulate(PAPER, c) for c in ("proposed", "eso", "pi")}


@pytest.fixture(scope="module")
def summaries(runs):
    return {c: summarise_run(r) for c, r in runs.items()}


def test_log_has_the_contract_columns(runs):
    for r in runs.values():
        assert tuple(r.log.columns[: len(LOG_COLUMNS)]) == LOG_COLUMNS
        assert len(r.log) == PAPER.n_steps and r.loop == "compiled"


def test_proposed_stays_inside_the_input_bounds(summaries):
    g = summaries["proposed"].governor
    # rounding of the answer (1e-15) times m k: far below the 1e-6 of a violation
    assert g.max_input_excess_when_feasible <= 1e-9
    assert g.max_u_o_excess_of_20_when_feasible <= 1e-9
    # the only steps outside (20) are the relaxed ones at rest, where q(0) = 0.1 > q_upper
    assert g.q_o_outside_20_steps == g.q_o_outside_20_relaxed_steps


@pytest.mark.parametrize("controller", ["eso", "pi"])
def test_baselines_exceed_the_input_bounds_in_the_transient(summaries, controller):
    v = summaries[controller].input_violations
    assert v.u.transient.largest > 1.0 and v.q.transient.largest > 1.0


@pytest.mark.parametrize("controller", ["proposed", "eso", "pi"])
def test_errors_settle_in_a_small_neighbourhood(summaries, controller):
    tr = summaries[controller].tracking
    assert tr.time_to_band_s is not None and tr.final_norm < 0.02


def test_eso_tracks_sigma_with_the_nominal_masses(summaries):
    e = summaries["proposed"].eso
    assert e.u.relative < 0.25 and e.q.relative < 0.1


def test_energy_constraint_binds_in_the_transient_only(runs, summaries):
    log = runs["proposed"].log
    active = log["governor_energy_active"].to_numpy() > 0
    assert 0.01 < active.mean() < 0.2
    assert not active[log.t.to_numpy() > 60].any()  # cruise at 0.21 m/s needs 0.69 J < 0.85 J


def test_pnn_answers_match_the_oracle_in_the_loop(summaries):
    assert summaries["proposed"].governor.gap_max <= 1e-9  # the check's relative gap


def test_exact_governor_gives_the_same_trajectory(runs):
    exact = simulate(PAPER, "proposed", solver="exact")
    dev = np.abs(exact.log[["x", "z"]].to_numpy() - runs["proposed"].log[["x", "z"]].to_numpy())
    assert dev.max() < 1e-6  # the PNN's answers are within 1e-12 of the oracle's


def test_same_seed_same_log_other_seed_other_log(runs):
    again = simulate(PAPER, "proposed")
    np.testing.assert_array_equal(again.raw[:, :-1], runs["proposed"].raw[:, :-1])
    other = simulate(PAPER, "proposed", seed=7)
    assert np.abs(other.log.z.to_numpy() - runs["proposed"].log.z.to_numpy()).max() > 1e-4


@pytest.mark.parametrize("name", scenario_names())
@pytest.mark.parametrize("solver", ["exact", "pnn"])
def test_compiled_loop_equals_python_loop(name, solver):
    # the same kernels in the same order: the logs agree to rounding (the control time apart)
    sc = load_scenario(name, {"simulation.duration": 30.0})
    a = simulate(sc, "proposed", solver=solver, loop="compiled")
    b = simulate(sc, "proposed", solver=solver, loop="python")
    cols = [c for c in a.log.columns if c not in ("control_time_s", "governor_status")]
    A, B = a.log[cols].to_numpy(), b.log[cols].to_numpy()
    assert np.nanmax(np.abs(A - B)) <= 1e-9
    assert (a.log.governor_status == b.log.governor_status).all()


def test_mismatched_nominal_masses_reach_only_the_controllers():
    sc = load_scenario("mismatched-masses")
    s = summarise_run(simulate(sc, "proposed"))
    # sigma of (12) with the nominal masses is what the ESO estimates: still accurate
    assert s.eso.u.relative < 0.3 and s.eso.q.relative < 0.15
    assert s.tracking.time_to_band_s is not None


def test_tight_energy_lags_along_the_path_within_the_budget():
    sc = load_scenario("tight-energy")
    run = simulate(sc, "proposed")
    s = summarise_run(run)
    assert s.governor.energy_active_share > 0.9
    # u_o <= sqrt(2 e_max / m_u) = 0.178 m/s < the path's 0.21: the vehicle lags, x_e < 0
    assert run.log.u_o.max() <= math.sqrt(2 * 0.5 / sc.vehicle.nominal_m_u) + 1e-9
    assert run.log.x_e.iloc[-1] < -0.02


def test_printed_bounds_relax_only_at_the_start():
    run = simulate(load_scenario("printed-bounds"), "proposed")
    st, t = run.log.governor_status.to_numpy(), run.log.t.to_numpy()
    relaxed = t[st == "relaxed_velocity"]
    assert relaxed.size > 0 and relaxed.max() < 2.0  # only while the vehicle is slow
    assert "unsolvable" not in set(st)  # the vehicle never goes backwards here


def test_saturating_actuators_keep_the_eso_law_inside_the_bounds():
    """The paper scenario saturates: the plant receives the ESO law's inputs clipped to (4)
    (read from the log, against the bounds of each period), while the law's commands beyond
    (4) are what the summary measures (C9), as in the paper's unsaturated reading."""
    run = simulate(load_scenario("paper"), "eso")
    log = run.log
    for ch in ("u", "q"):
        applied, cmd = log[f"tau_{ch}"].to_numpy(), log[f"tau_{ch}_cmd"].to_numpy()
        lo, hi = log[f"tau_{ch}_min"].to_numpy(), log[f"tau_{ch}_max"].to_numpy()
        assert ((applied >= lo) & (applied <= hi)).all()
        assert np.array_equal(applied, np.clip(cmd, lo, hi))  # the clip itself, exactly
    s = summarise_run(run)
    beyond = max(
        np.max(log["tau_q_cmd"] - log["tau_q_max"]), np.max(log["tau_u_cmd"] - log["tau_u_max"])
    )
    assert s.input_violations.q.all.largest > 1.0 and beyond > 1.0  # it asks for more
    assert s.tracking.time_to_band_s is not None
    unsat = simulate(load_scenario("paper-unsaturated"), "eso").log
    assert np.array_equal(unsat["tau_q"].to_numpy(), unsat["tau_q_cmd"].to_numpy())


def test_pi_anti_windup_holds_the_integral_only_while_saturated_further():
    """Conditional integration by hand: beyond the upper bound with a negative error (which
    would raise tau further) the integral is held; otherwise it advances as pi_law's."""
    from study.control.laws import pi_law, pi_law_clamped

    kp, ki, dt = 2.0, 1.0, 0.1
    # e = v - v_c = -1: pi_law gives tau = 2 + (0.5 + 0.1) = 2.6 > hi = 1: held at 0.5
    assert pi_law(kp, ki, dt, -0.5, 0.0, 1.0) == (2.0 + 0.6, -0.6)
    assert pi_law_clamped(kp, ki, dt, -0.5, 0.0, 1.0, -1.0, 1.0) == (2.0 + 0.5, -0.5)
    # beyond the bound too (tau = -2 + 4.9 = 2.9) but e = +1 lowers tau: it integrates
    tau, integ = pi_law_clamped(kp, ki, dt, -5.0, 1.0, 0.0, -1.0, 1.0)
    assert tau > 1.0 and (tau, integ) == pi_law(kp, ki, dt, -5.0, 1.0, 0.0)
    assert integ == pytest.approx(-4.9, abs=1e-15)
    # inside the bounds: pi_law's answer exactly
    assert pi_law_clamped(kp, ki, dt, 0.0, 0.1, 0.0, -10.0, 10.0) == pi_law(
        kp, ki, dt, 0.0, 0.1, 0.0
    )


def test_sine_seabed_proposed_holds_where_unconstrained_eso_diverges():
    sc = load_scenario("sine-seabed", {"bounds.saturate": False})
    p, e = summarise_run(simulate(sc, "proposed")), summarise_run(simulate(sc, "eso"))
    assert p.diverged_at_s is None and p.tracking.final_norm < 0.05
    assert e.diverged_at_s is not None


def test_remus_restoring_moment_makes_the_scenario_impossible():
    from study.experiments.analysis import vehicle_at_cruise

    sc = load_scenario("remus-restoring")
    assert not vehicle_at_cruise(sc)["physically_possible"]
    s = summarise_run(simulate(sc, "proposed"))
    assert s.tracking.final_norm > 1.0  # within its bounds it cannot hold the path
    assert s.governor.max_input_excess_when_feasible <= EXCESS_TOL


# -- the simulate command ----------------------------------------------------------------------
def test_simulate_command_writes_log_summary_and_resolved_scenario(tmp_path, capsys):
    out = tmp_path / "run"
    assert (
        main(
            [
                "simulate",
                "--scenario",
                "paper",
                "--controller",
                "eso",
                "--set",
                "simulation.duration=20",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())  # strict JSON: no bare NaN
    assert summary["controller"] == "eso" and summary["steps"] == 2001
    assert RunSummary.from_dict(summary).steps == 2001  # the file reads back as the record
    assert "NaN" not in (out / "summary.json").read_text()
    resolved = tomllib.loads((out / "scenario.toml").read_text())
    assert resolved["simulation"]["duration"] == 20.0 and "base" not in resolved
    assert load_scenario(str(out / "scenario.toml")).vehicle == PAPER.vehicle
    header = list(pd.read_parquet(out / "timeseries.parquet").columns)
    assert header[: len(LOG_COLUMNS)] == list(LOG_COLUMNS)
    assert "paper/eso: 2001 steps" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--scenario", "nope"], r"unknown scenario 'nope'"),
        (["--scenario", "paper", "--solver", "gurobi"], r"unknown solver 'gurobi'"),
        (["--scenario", "paper", "--seed", "-1"], r"--seed: -1 is negative"),
        (["--scenario", "paper", "--set", "gains.k_x=-1"], r"gains\.k_x must be > 0"),
        (["--scenario", "paper", "--set", "oops"], r"expected TABLE\.KEY=VALUE"),
    ],
)
def test_simulate_user_errors_are_one_line_exit_2(tmp_path, capsys, args, match):
    import re

    assert main(["simulate", *args, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(match, err[0])
    assert not (tmp_path / "x").exists()  # refused before any work
