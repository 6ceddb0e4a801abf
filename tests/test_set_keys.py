"""Every key of ``[set]``, ``[sample]`` and ``--set`` is applied to the run that records it, or
refused in one line with exit 2 before any work: a line break, a table as value, a key given
twice, a key both set and sampled, an unknown solver; in ``simulate``, ``claims``, ``campaign``,
``sensitivity`` and ``report``.

Each "applied" case reads the run's own record (``summary.json`` and ``scenario.toml`` of a
run folder, a campaign's rows, the ``scenario.toml`` that ``claims``, ``sensitivity`` and
``report`` write) and compares it with the same scenario loaded or simulated apart.
"""

from __future__ import annotations

import dataclasses
import json
import textwrap
import tomllib

import pandas as pd
import pytest

from study.cli import main
from study.experiments import campaign as cp
from study.model.scenario import ScenarioError, load_scenario, parse_overrides
from study.sim.metrics import summarise_run
from study.sim.simulate import simulate

from .conftest import one_line_error

_one_line = one_line_error


def _spec(tmp_path, body: str, name: str = "s") -> str:
    f = tmp_path / f"{name}.toml"
    f.write_text(textwrap.dedent(body))
    return str(f)


# -- parsing --set ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("items", "match"),
    [
        # a newline would let TOML read the rest as another key: the run would take 1e6 s
        (["governor.e_max=35\nsimulation.duration=1e6"], "governor.e_max: holds a line break"),
        (["governor.e_max=35\n"], "holds a line break"),
        (["governor.e_max=35\r"], "holds a line break"),
        (["governor.e_max=3\x005"], "control character"),
        (["governor={e_max=3}"], "governor: '{e_max=3}' is a table"),
        (["governor.e_max={a=1}"], "is a table"),
        (["path.coefficients=[{a=1}]"], "is a table"),
        (["governor.e_max=30", "governor.e_max=35"], "governor.e_max: given twice (30, then 35)"),
        ([" governor.e_max =30", "governor.e_max=30"], "given twice"),
    ],
)  # fmt: skip
def test_a_bad_set_item_is_refused_naming_its_key(items, match):
    with pytest.raises(ScenarioError, match=match.replace("(", r"\(").replace(")", r"\)")):
        parse_overrides(items)


def test_a_tab_and_an_escaped_newline_in_a_string_are_values():
    got = parse_overrides(['vehicle.label=\t"two\\nlines"', "governor.e_max=\t0.7"])
    assert got == {"vehicle.label": "two\nlines", "governor.e_max": 0.7}


def test_the_order_of_a_paths_keys_does_not_matter():
    """``path.kind`` given last used to drop the keys given before it (a new kind replaces the
    path's own keys); the kind is applied first now."""
    got = load_scenario("paper", parse_overrides(["path.depth=3.0", "path.slope=0.1",
                                                  "path.kind=line"])).path  # fmt: skip
    want = load_scenario("paper", {"path.kind": "line", "path.depth": 3.0, "path.slope": 0.1})
    assert got == want.path and got.kind == "line" and got.depth == 3.0 and got.slope == 0.1


BAD_SETS = [
    (["--set", "governor.e_max=35\nsimulation.duration=1e6"], "holds a line break"),
    (["--set", "governor={e_max=3}"], "is a table"),
    (["--set", "governor.e_max=0.6", "--set", "governor.e_max=0.7"], "given twice"),
    (["--set", "governor.solver=nosuch"], "unknown solver 'nosuch'"),
    (["--set", "governor.e_maxx=1"], "governor.e_maxx"),
]
COMMANDS = {
    "simulate": ["simulate", "--scenario", "paper"],
    "claims": ["claims", "--seeds", "2", "--draws", "2", "--tune", "0"],
    "sensitivity": ["sensitivity", "--quick"],
    "report": ["report", "--quick"],
}


@pytest.mark.parametrize("command", list(COMMANDS))
@pytest.mark.parametrize(("extra", "expect"), BAD_SETS)
def test_every_command_refuses_a_bad_set_in_one_line_before_any_work(
    tmp_path, capsys, command, extra, expect
):
    out = tmp_path / "out"
    code = main([*COMMANDS[command], *extra, "--out", str(out)])
    _one_line(capsys, code, expect)
    assert not out.exists()
    assert not list(tmp_path.glob(".out.*"))  # no staging folder either


@pytest.mark.parametrize(
    ("argv", "expect"),
    [
        (["--solver", "exact", "--set", "governor.solver=pnn"], "--solver and --set governor"),
        (["--mpc-solver", "ipopt", "--set", "mpc.solver=rti"], "--mpc-solver and --set mpc"),
        (["--seed", "3", "--set", "disturbance.seed=4"], "--seed and --set disturbance.seed"),
    ],
)
def test_simulate_refuses_an_option_and_its_key_both_given(tmp_path, capsys, argv, expect):
    out = tmp_path / "run"
    code = main(["simulate", "--scenario", "paper", *argv, "--out", str(out)])
    _one_line(capsys, code, expect)
    assert not out.exists()


@pytest.mark.parametrize("command", ["report", "sensitivity"])
def test_quick_refuses_a_duration_it_would_not_apply(tmp_path, capsys, command):
    out = tmp_path / "out"
    code = main([command, "--quick", "--set", "simulation.duration=3", "--out", str(out)])
    _one_line(capsys, code, "--quick runs 40 s of the scenario")
    assert not out.exists()


def test_the_3d_report_refuses_quick_with_a_duration(tmp_path, capsys):
    argv = ["report", "--scenario", "helix-3d", "--quick", "--set", "simulation.duration=3"]
    code = main([*argv, "--out", str(tmp_path / "r")])
    _one_line(capsys, code, "--quick runs 60 s of the scenario")


def test_the_report_refuses_a_set_that_a_shipped_scenario_cannot_take(tmp_path, capsys):
    # a polynomial's coefficients: sine-seabed's path is a sine (the table of scenarios runs
    # every shipped scenario with the report's --set)
    argv = ["report", "--quick", "--set", "path.coefficients=[4.0, 0.3]"]
    code = main([*argv, "--out", str(tmp_path / "r")])
    _one_line(capsys, code, "does not fit the shipped scenario sine-seabed")


# -- campaign specs --------------------------------------------------------------------------
NESTED = """
    base = "paper"
    runs = 2
    controllers = ["proposed"]
    [set]
    "simulation.duration" = 3.0
    [set.governor]
    e_max = 0.7
    [sample.governor]
    solver = { kind = "choice", values = ["exact", "pnn-paper"] }
"""


@pytest.mark.parametrize(
    ("body", "expect"),
    [
        # quoted and nested: the same key twice
        (NESTED.replace("[set.governor]", '"governor.e_max" = 0.6\n    [set.governor]'),
         "set.governor.e_max given twice (0.6 and 0.7)"),
        (NESTED.replace("[sample.governor]", '[sample]\n    "governor.solver" = '
                        '{ kind = "choice", values = ["exact"] }\n    [sample.governor]'),
         "sample.governor.solver given twice"),
        # set and sampled: the draw would silently win
        (NESTED.replace("solver = {", 'e_max = { kind = "uniform", low = 0.6, high = 0.9 }'
                        "\n    solver = {"),
         "governor.e_max is sampled ([sample]) and set ([set] governor.e_max)"),
        # a whole path sampled, one of its keys set
        (NESTED + '    [sample.path]\n    kind = "choice"\n    values = [{ kind = "line", '
                  'depth = 3.0, slope = 0.1 }]\n    [set.path]\n    speed = 0.3\n',
         "path is sampled ([sample]) and set ([set] path.speed)"),
        (NESTED.replace('"pnn-paper"', '"nosuch"'), "unknown solver 'nosuch'"),
        (NESTED.replace("e_max = 0.7", "e_maxx = 0.7"), "governor.e_maxx"),
        (NESTED.replace('["proposed"]', '["proposed", "nosuch"]'), "nosuch"),
    ],
)  # fmt: skip
def test_a_spec_key_that_would_not_apply_is_one_line(tmp_path, capsys, body, expect):
    out = tmp_path / "c"
    code = main(["campaign", _spec(tmp_path, body), "--out", str(out)])
    _one_line(capsys, code, expect)
    assert not out.exists()


def test_a_nested_set_table_is_its_dotted_keys_in_every_row(tmp_path):
    spec = cp.load_spec(_spec(tmp_path, NESTED))
    assert spec.fixed == {"simulation.duration": 3.0, "governor.e_max": 0.7}
    assert list(spec.sample) == ["governor.solver"]
    items = [(i, "proposed", f"k{i}") for i in range(2)]
    rows = cp._run_batch(spec, items, None)
    base = load_scenario("paper", {"simulation.duration": 3.0, "governor.e_max": 0.7})
    for _, r in rows.iterrows():
        name = cp.draw(spec, int(r["run"]))["governor.solver"]
        summary = json.loads(r["summary"])
        assert r["solver"] == name and summary["solver"] == name  # what ran, as logged
        assert summary["steps"] == 301  # 3 s at 100 Hz, the initial instant included
        ref = summarise_run(simulate(base, "proposed", solver=name))  # e_max 0.7, apart
        assert r["m.tracking.final_norm"] == ref.tracking.final_norm
    # the reference differs from the shipped e_max: the test can tell the key was applied
    other = summarise_run(simulate(base.with_overrides({"governor.e_max": 1.0}), "proposed"))
    assert other.tracking.final_norm != rows["m.tracking.final_norm"].iloc[0]


# -- what each command records ---------------------------------------------------------------
SETS = ["--set", "simulation.duration=3", "--set", "governor.e_max=0.7"]


def test_simulate_records_the_set_values_and_the_solver_that_ran(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["simulate", "--scenario", "paper", *SETS, "--set", "governor.solver=exact",
                 "--out", str(out)])  # fmt: skip
    assert code == 0
    capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    resolved = tomllib.loads((out / "scenario.toml").read_text())
    assert summary["solver"] == "exact" and summary["steps"] == 301
    assert summary["provenance"]["overrides"] == {
        "simulation.duration": 3,
        "governor.e_max": 0.7,
        "governor.solver": "exact",
    }
    assert resolved["governor"]["e_max"] == 0.7 and resolved["governor"]["solver"] == "exact"
    sc = load_scenario("paper", {"simulation.duration": 3.0, "governor.e_max": 0.7})
    ref = summarise_run(simulate(sc, "proposed", solver="exact"))
    assert summary["tracking"]["final_norm"] == ref.tracking.final_norm


def test_simulate_solver_option_is_the_solver_its_scenario_toml_names(tmp_path, capsys):
    """``--solver`` used to leave the scenario's own solver (pnn) in ``scenario.toml``."""
    out = tmp_path / "run"
    assert main(["simulate", "--scenario", "paper", "--solver", "exact", *SETS[:2],
                 "--out", str(out)]) == 0  # fmt: skip
    capsys.readouterr()
    assert json.loads((out / "summary.json").read_text())["solver"] == "exact"
    assert tomllib.loads((out / "scenario.toml").read_text())["governor"]["solver"] == "exact"
    # and the eso controller, which runs no governor, keeps the scenario's own
    out2 = tmp_path / "eso"
    assert main(["simulate", "--scenario", "paper", "--controller", "eso", "--solver", "exact",
                 *SETS[:2], "--out", str(out2)]) == 0  # fmt: skip
    capsys.readouterr()
    assert tomllib.loads((out2 / "scenario.toml").read_text())["governor"]["solver"] == "pnn"


def test_claims_records_the_set_values_and_the_solver_that_ran(tmp_path, capsys):
    out = tmp_path / "claims"
    argv = ["claims", "--seeds", "2", "--draws", "2", "--tune", "0", "--workers", "1", *SETS]
    argv += ["--set", "governor.solver=exact"]
    assert main([*argv, "--out", str(out)]) == 0
    capsys.readouterr()
    resolved = tomllib.loads((out / "scenario.toml").read_text())
    assert resolved["governor"]["e_max"] == 0.7 and resolved["simulation"]["duration"] == 3.0
    pop = cp.runs_table(out / "population")  # the set-ups ran the --set solver too
    assert set(pop.loc[pop["controller"] == "proposed", "solver"]) == {"exact"}
    rows = cp.runs_table(out / "noise")
    proposed = rows[rows["controller"] == "proposed"].sort_values("run")
    assert len(proposed) == 2 and set(proposed["solver"]) == {"exact"}
    sc = load_scenario("paper", {"simulation.duration": 3.0, "governor.e_max": 0.7})
    for _, r in proposed.iterrows():
        summary = json.loads(r["summary"])
        assert summary["solver"] == "exact" and summary["steps"] == 301
        seed = sc.disturbance.seed + int(r["run"])
        ref = summarise_run(simulate(sc.with_overrides({"disturbance.seed": seed}), "proposed",
                                     solver="exact"))  # fmt: skip
        assert r["m.tracking.final_norm"] == ref.tracking.final_norm


def test_sensitivity_runs_and_records_the_set_scenario(tmp_path, capsys, monkeypatch):
    """One factor (E_max) of the study over one seed: its cells vary the --set scenario."""
    from study.experiments import sensitivity as sens

    (f,) = [f for f in sens.FACTORS if f.name == "governor.e_max"]  # over 0.7 to 1.5
    monkeypatch.setattr(sens, "FACTORS", (f,))
    out = tmp_path / "sens"
    argv = ["sensitivity", "--quick", "--seeds", "1", "--workers", "1"]
    argv += ["--set", "governor.e_max=0.9", "--set", "governor.solver=exact"]
    assert main([*argv, "--out", str(out)]) == 0
    capsys.readouterr()
    resolved = tomllib.loads((out / "scenario.toml").read_text())
    assert resolved["governor"]["e_max"] == 0.9 and resolved["governor"]["solver"] == "exact"
    assert resolved["simulation"]["duration"] == 40.0  # --quick's runs
    table = pd.read_csv(out / "sensitivity.csv")
    assert sorted(set(table["value"])) == [0.7, 0.9, 1.5]  # the range's ends and the own
    own = table[table["own"].astype(bool)]
    assert set(own["value"]) == {0.9}  # the scenario's own cell is the --set value


def test_the_report_runs_the_set_scenario_and_records_it(tmp_path, monkeypatch):
    """The report's cheap seams: its settings, its scenario.toml and its campaigns' specs."""
    from study.report import build
    from study.report.section import Report, Section
    from study.report.sections.campaigns import campaign_specs

    sets = ["governor.e_max=0.7", "governor.solver=exact", "disturbance.sigma_u=0.02"]
    s = build.settings_for(quick=True, overrides=sets)
    want = load_scenario("paper", {**parse_overrides(sets), "simulation.duration": 40.0})
    assert s.scenario == want
    # compute writes scenario.toml before any section (none here)
    monkeypatch.setattr(build, "REPORT", Report("report", (Section("only"),)))
    build.compute(tmp_path, quick=True, overrides=sets)
    written = load_scenario(str(tmp_path / "scenario.toml"))
    assert dataclasses.replace(written, name=want.name) == want
    # the campaigns take the --set over their own [set] and solver, not over what they sample
    specs = campaign_specs("paper", quick=True, sets=parse_overrides(sets))
    for name, spec in specs.items():
        sampled = {k for k in spec.sample if k in ("governor.e_max", "disturbance.sigma_u")}
        assert spec.solver == "exact", name  # the specs' own solver = "pnn" replaced
        for key, value in parse_overrides(sets).items():
            if key in sampled:
                assert key not in spec.fixed
            else:
                assert spec.fixed[key] == value, (name, key)
    assert "governor.e_max" in specs["paths-and-bounds"].sample  # the case is exercised
    assert "disturbance.sigma_u" in specs["paper-mc"].sample
