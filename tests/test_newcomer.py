"""What a newcomer trips over first: a mistyped scenario behind a missing argument, Dask's port
warnings, a timing column that does not say its loop."""

from __future__ import annotations

import json
import socket
import sys
import warnings

import pytest

from study.cli import main


@pytest.fixture
def unload_horizontal():
    """A test that loads the horizontal plug-in (--plugin examples.horizontal) removes its
    family afterwards, so later tests see the built-in families only."""
    yield
    from study.family import FAMILIES, unregister_family

    if "horizontal" in FAMILIES:
        unregister_family("horizontal")
    for name in [m for m in sys.modules if m.startswith("examples.horizontal")]:
        del sys.modules[name]


def test_a_mistyped_scenario_is_named_before_a_missing_argument(capsys, unload_horizontal):
    # --out is missing too: the error names the typo, with its hint, not the missing --out
    assert main(["simulate", "--scenario", "papr"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown scenario 'papr'" in err[0] and "'paper'" in err[0]
    assert "--out" not in err[0]
    # a known scenario: the missing argument, as argparse says it
    assert main(["simulate", "--scenario", "paper"]) == 2
    assert "the following arguments are required: --out" in capsys.readouterr().err
    # with a --plugin the name may be the plugin's: the missing argument is what is known
    assert main(["simulate", "--plugin", "examples.horizontal", "--scenario", "papr"]) == 2
    assert "required: --out" in capsys.readouterr().err


def test_a_local_cluster_takes_a_free_dashboard_port_without_a_warning():
    """With port 8787 taken (another Dask), the campaigns' cluster starts quietly (it printed
    "Port 8787 is already in use" once per cluster)."""
    from study.experiments.campaign import _connect

    blocker = socket.socket()
    try:
        blocker.bind(("127.0.0.1", 8787))
        blocker.listen()
    except OSError:
        pass  # taken already: the same situation
    try:
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            client, cluster = _connect(None, 1, 30.0)
            client.close()
            cluster.close()
        assert not [w for w in seen if "already in use" in str(w.message)]
    finally:
        blocker.close()


def test_the_campaign_timing_column_names_its_loop(tmp_path, capsys):
    spec = tmp_path / "tiny.toml"
    spec.write_text(
        'name = "tiny"\nbase = "paper"\nruns = 1\nseed = 1\ncontrollers = ["eso"]\n'
        '[set]\n"simulation.duration" = 5.0\n'
        '[sample]\n"disturbance.seed" = { kind = "integers", low = 1, high = 9 }\n'
    )
    out = tmp_path / "c"
    assert main(["campaign", str(spec), "--workers", "1", "--out", str(out)]) == 0
    capsys.readouterr()
    stats = json.loads((out / "summary.json").read_text())
    labels = list(stats["controllers"]["eso"]["quantiles"])
    assert "control time p99 (µs), compiled loop" in labels


def test_list_names_every_scenario_solver_and_controller(capsys):
    from solvers.registry import SOLVER_NAMES, SOLVER_SUMMARIES
    from study.model.scenario import scenario_names
    from study.registry import CONTROLLERS

    assert main(["list"]) == 0
    text = capsys.readouterr().out
    lines = text.splitlines()
    for name in scenario_names():  # each shipped scenario on a line of its own, described
        (row,) = [ln for ln in lines if ln.strip().split(" ")[0] == name]
        assert len(row.split(None, 1)) == 2, row
    assert "helix-3d" in text and "paper-mc" in text and "vertical.toml" in text
    for name in SOLVER_NAMES:  # every built-in solver summarised in one line
        assert SOLVER_SUMMARIES[name] and f"  {name} " in text
    assert ", ".join(CONTROLLERS.names()) in text
    assert main(["list", "paths"]) == 0
    only = capsys.readouterr().out
    assert "polynomial, line, sine" in only and "helix" in only and "solvers" not in only


def test_list_shows_a_plugins_registrations(capsys, unload_horizontal):
    assert main(["list", "--plugin", "examples.horizontal"]) == 0
    text = capsys.readouterr().out
    assert "examples.horizontal" in text.split("plug-ins loaded:")[1]
    assert "horizontal-line" in text  # the plug-in family's scenarios are listed too


def test_a_run_summary_reads_as_a_table():
    from study.model.scenario import load_scenario
    from study.sim.simulate import simulate

    s = simulate(load_scenario("paper", {"simulation.duration": 5.0}), "eso").summary
    frame = s.to_frame()
    flat = s.flat()
    assert list(frame.index) == list(flat) and frame.loc["tracking.final_norm", "value"] == (
        s.tracking.final_norm
    )
    assert frame.index.name == "figure" and len(frame) > 50
