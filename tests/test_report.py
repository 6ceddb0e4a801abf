"""The report command: what it writes, that it links what it says, and whose folders it touches."""

from __future__ import annotations

import os
import re
import threading
from pathlib import Path

import pytest

from study.cli import main
from study.files import OutputError, folder_target, replace_folder
from study.report.build import MARKER

SECTIONS = [
    "## 1. How the timings were taken",
    "## 2. Reproduction notes",
    "## 3. The set-up, and the claims as verdicts",
    "## 4. The figures of Sec. IV",
    "## 5. The controllers side by side",
    "## 6. Governor and network against MPC",
    "## 7. python-control analyses",
    "## 8. The governor problem across solvers",
    "## 9. Campaigns under uncertainty",
    "## 10. Which conclusions hinge on which choice",
    "## 11. Beyond the vertical plane: 6-DOF path following in 3-D",
    "## 12. Every shipped scenario",
    "## 13. Environment",
]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """The quick report as on a machine without a C compiler: the 2-D and 3-D MPCs' CasADi
    functions interpreted in this process (``jit_options`` gives none), the same figures and
    tables from the same code. Each MPC set-up would otherwise cost 2 to 12 s of C
    compilation, for runs of a few seconds (the JIT is tested in test_user_files and
    test_mpc)."""
    import study.control.mpc as mpc

    out = tmp_path_factory.mktemp("rep") / "reports"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(mpc, "_compiler_available", lambda: False)
        assert main(["report", "--quick", "--out", str(out)]) == 0
    return out


def test_every_section_in_order(report):
    text = (report / "index.md").read_text()
    positions = [text.index(s) for s in SECTIONS]
    assert positions == sorted(positions)


FIRST_SCREEN = 40  # lines: title, the answer, the terms, the methods and the claims tables


def test_the_first_screen_answers_the_question(report):
    lines = (report / "index.md").read_text().splitlines()
    first = lines[: lines.index("") + 1]
    screen = "\n".join(lines[:FIRST_SCREEN])
    # a quick report says so in its title
    assert "QUICK CHECK" in lines[0]
    # the answer in plain words: what to deploy, the one ratio convention, the terms
    assert "**Deploy " in screen and "times slower than the fastest" in screen
    assert "faster than" not in screen and "x_pnn" not in screen
    for term in ("PNN: projection neural network", "ESO: extended state observer", "the band:"):
        assert term in screen, term
    for cid in [f"C{i}:" for i in range(1, 12)]:  # the paper's claims; checks are in section 3
        assert cid in screen, cid
    verdicts = re.findall(r"\| C\d+: [^|]+\| (\w+)", screen)
    assert len(verdicts) == 11 and all(
        v in ("holds", "partly", "fails", "undecided", "not") for v in verdicts
    )
    # the verdicts are rates over set-ups, beside those over seeds alone, and say so
    assert "set-ups drawn around this scenario" in screen and "seeds alone" in screen
    assert len(first) <= 3
    # one p99 figure on the first screen (C10's, of the compiled loop); microseconds as µs
    assert len(re.findall(r"p99 \d", screen)) == 1
    assert " us " not in screen and "(us)" not in screen
    # no table on the first screen wider than 8 columns
    for line in lines[:FIRST_SCREEN]:
        if line.startswith("|"):
            assert len(re.findall(r"(?<!\\)\|", line)) - 1 <= 8  # escaped pipes are text


def test_a_failing_shipped_scenario_shows_on_the_first_screen(report):
    """Every shipped scenario where the proposed controller ends outside the band is named
    in the answer (section 12's table is the reference)."""
    import pandas as pd

    text = (report / "index.md").read_text()
    screen = "\n".join(text.splitlines()[:FIRST_SCREEN])
    s = pd.read_csv(report / "scenarios.csv")
    s = s[s.controller == "proposed"]
    bad = s[s.time_to_band_s.isna() | (s.final_norm > 0.05) | s.diverged_at_s.notna()]
    for name in bad.scenario:
        assert f"{name} (" in screen, name
    if bad.empty:
        assert "ends in the band on every shipped scenario" in screen


def test_every_link_resolves(report):
    text = (report / "index.md").read_text()
    links = re.findall(r"\]\(([^)#]+)\)", text)
    assert len(links) > 20
    for link in links:
        assert (report / link).exists(), link
    for png in report.glob("*.png"):
        assert png.with_suffix(".svg").exists(), png  # every figure also as SVG


def test_the_html_page_renders_every_figure_and_table(report):
    html = (report / "index.html").read_text()
    assert html.startswith("<!DOCTYPE html>")
    srcs = re.findall(r'<img[^>]+src="([^"]+)"', html)
    md_images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", (report / "index.md").read_text())
    assert srcs == md_images and all((report / s).exists() for s in srcs)
    assert html.count("<table>") == (report / "index.md").read_text().count("\n|:") + (
        (report / "index.md").read_text().count("\n|-")
    )
    for href in re.findall(r'<a href="([^"#]+)"', html):
        assert (report / href).exists(), href
    # a table of contents whose every entry is a heading's anchor
    toc = re.search(r'<nav class="toc">(.*?)</nav>', html, re.S)
    assert toc is not None
    anchors = re.findall(r'href="#([^"]+)"', toc.group(1))
    ids = set(re.findall(r'<h[23] id="([^"]+)"', html))
    assert len(anchors) >= len(SECTIONS) and set(anchors) <= ids
    # alt text from the caption, never the file name
    for alt, src in re.findall(r'<img alt="([^"]*)" src="([^"]+)"', html):
        assert alt and alt != Path(src).stem and len(alt) > 20, src


def test_raw_tables_are_kept_out_of_version_control(report):
    ignore = (report / ".gitignore").read_text()
    assert "compare/results.csv" in ignore and (report / "compare" / "results.csv").exists()
    assert (report / MARKER).exists()


def test_a_users_folder_is_never_replaced(tmp_path, capsys):
    mine = tmp_path / "mydata"
    mine.mkdir()
    (mine / "thesis.txt").write_text("years of work")
    assert main(["report", "--quick", "--out", str(mine)]) == 2
    err = capsys.readouterr().err
    assert "did not write" in err and len(err.strip().splitlines()) == 1
    assert (mine / "thesis.txt").read_text() == "years of work"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mydata"]  # nothing left beside it


@pytest.mark.parametrize(
    ("scenario", "message"),
    [("no-such-scenario", "no-such-scenario"), ("missing.toml", "missing.toml")],
)
def test_report_refuses_a_bad_scenario_before_any_work(tmp_path, capsys, scenario, message):
    out = tmp_path / "rep"
    assert (
        main(
            [
                "report",
                "--scenario",
                str(tmp_path / scenario) if "." in scenario else scenario,
                "--out",
                str(out),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not out.exists()


def test_report_runs_the_campaigns_on_the_users_scenario(tmp_path):
    """The campaigns' base becomes the user's file (an absolute path, for the workers), and
    each draw is validated against it."""
    from study.report.build import campaign_specs

    mine = tmp_path / "mine.toml"
    mine.write_text('base = "paper"\n[governor]\ne_max = 0.7\n')
    specs = campaign_specs(str(mine), quick=True)
    assert {"paper-mc", "paths-and-bounds"} <= set(specs)
    assert all(s.base == str(mine.resolve()) for s in specs.values())
    # a scenario that does not validate is refused before any campaign is built
    bad = tmp_path / "bad.toml"
    bad.write_text('base = "paper"\n[governor]\nno_such_key = 1.0\n')
    with pytest.raises(Exception, match="no_such_key"):
        campaign_specs(str(bad), quick=True)


def test_report_refuses_a_file_and_the_working_directory(tmp_path, monkeypatch, capsys):
    f = tmp_path / "f"
    f.write_text("x")
    assert main(["report", "--out", str(f)]) == 2
    monkeypatch.chdir(tmp_path)
    assert main(["report", "--out", "."]) == 2  # it holds f: not a report
    assert "did not write" in capsys.readouterr().err


def _build(text):
    def build(work: Path) -> None:
        (work / "index.md").write_text(text)

    return build


def test_replace_folder_swaps_an_earlier_output_and_follows_a_symlink(tmp_path):
    target = tmp_path / "R"
    replace_folder(target, _build("one"), MARKER)
    replace_folder(target, _build("two"), MARKER)
    assert (target / "index.md").read_text() == "two"
    link = tmp_path / "link"
    link.symlink_to(target)
    replace_folder(link, _build("three"), MARKER)
    assert link.is_symlink() and (target / "index.md").read_text() == "three"
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.endswith(".lock")) == [
        "R",
        "link",
    ]  # no temporary or old folder left


def test_a_failed_build_leaves_the_previous_output_and_no_temporary(tmp_path):
    target = tmp_path / "R"
    replace_folder(target, _build("good"), MARKER)

    def broken(work: Path) -> None:
        (work / "partial").write_text("half")
        raise RuntimeError("stage failed")

    with pytest.raises(RuntimeError, match="stage failed"):
        replace_folder(target, broken, MARKER)
    assert (target / "index.md").read_text() == "good" and not (target / "partial").exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".R.build")] == []


def test_a_killed_builds_temporary_folder_is_removed_by_the_next(tmp_path):
    stale = tmp_path / ".R.build-abc"
    stale.mkdir()
    (stale / ".pid").write_text("999999999")  # no such process
    replace_folder(tmp_path / "R", _build("x"), MARKER)
    assert not stale.exists()


def test_concurrent_builds_into_one_folder_end_whole(tmp_path):
    target = tmp_path / "R"
    errors = []

    def run(k):
        try:
            replace_folder(target, _build(f"run {k}"), MARKER)
        except Exception as exc:  # noqa: BLE001 - collected for the assertion
            errors.append(exc)

    threads = [threading.Thread(target=run, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert re.fullmatch(r"run \d", (target / "index.md").read_text())
    assert sorted(p.name for p in target.iterdir()) == [MARKER, "index.md"]


def test_folder_target_names_why_it_refuses(tmp_path):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "a").write_text("a")
    with pytest.raises(OutputError, match=r"holds files this command did not write"):
        folder_target(tmp_path / "full", MARKER)
    with pytest.raises(OutputError, match=r"does not exist"):
        folder_target(tmp_path / "missing" / "new", MARKER)
    if os.geteuid() == 0:
        return  # root may write anywhere: the permission check cannot be exercised
    os.chmod(tmp_path, 0o500)
    try:
        with pytest.raises(OutputError, match=r"not writable"):
            folder_target(tmp_path / "new", MARKER)
    finally:
        os.chmod(tmp_path, 0o700)


def test_a_campaigns_sample_is_described_from_its_distributions():
    """The report's description of a campaign's draws is built from the spec, not written by
    hand: each distribution's numbers appear as written in this hand-made sample."""
    from study.report.campaign import describe_sample

    sample = {
        "initial.x": {"kind": "uniform", "low": -14.0, "high": -6.0},
        "initial.z": {"kind": "normal", "mean": 0.0, "std": 1.5, "low": -3.0, "high": 3.0},
        "path": {"kind": "choice", "values": [{"kind": "line"}, {"kind": "sine"}]},
        "disturbance.seed": {"kind": "integers", "low": 0, "high": 10},
    }
    assert describe_sample(sample) == (
        "initial.x uniform in [-14, -6]; initial.z normal (mean 0, std 1.5) within [-3, 3]; "
        "path one of 2 (line, sine); disturbance.seed integers in [0, 10)"
    )
