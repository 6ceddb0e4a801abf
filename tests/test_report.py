"""``auv-study report --quick``: sections, image links, tables equal to their CSV files."""

from __future__ import annotations

import io
import re

import pandas as pd
import pytest

from study.cli import main

SECTIONS = ("## 1. Summary", "## 2. Reproduction notes", "## 3. The figures of Sec. IV",
            "## 4. The three controllers", "## 5. python-control analyses",
            "## 6. Solver comparison", "## 7. Every shipped scenario", "## 8. Environment")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("r") / "reports"
    assert main(["report", "--quick", "--out", str(out)]) == 0
    return out


def test_every_section_and_image(report):
    text = (report / "index.md").read_text()
    for s in SECTIONS:
        assert s in text
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert len(images) >= 11  # Figs. 3-9 and the four analysis figures
    for img in images:
        assert (report / img).stat().st_size > 1000
    for link in re.findall(r"\]\(([^)!]+\.(?:csv|md))\)", text):
        assert (report / link).exists()


def _markdown_table_after(text: str, csv_name: str) -> pd.DataFrame:
    """The Markdown table printed just before the link to ``csv_name``."""
    block = text.split(f"([{csv_name}]({csv_name}))")[0].rstrip().split("\n\n")[-1]
    lines = [ln for ln in block.splitlines() if ln.startswith("|")]
    rows = [[c.strip() for c in ln.strip("|").split("|")] for ln in lines]
    header, body = rows[0], rows[2:]
    return pd.read_csv(io.StringIO("\n".join(",".join(r) for r in [header, *body])))


@pytest.mark.parametrize("name", ["controllers.csv", "scenarios.csv", "solver_benchmark.csv"])
def test_tables_equal_their_csv(report, name):
    text = (report / "index.md").read_text()
    shown = _markdown_table_after(text, name)
    csv = pd.read_csv(report / name)
    assert list(shown.columns) == list(csv.columns)
    for col in csv.columns:
        if pd.api.types.is_numeric_dtype(csv[col]):
            # both carry 6 significant digits (%.6g in the CSV, .6g in the table)
            pd.testing.assert_series_equal(shown[col].astype(float), csv[col].astype(float),
                                           check_names=False, rtol=1e-9)
        else:
            assert list(shown[col].astype(str)) == list(csv[col].astype(str))


def test_failed_report_keeps_the_previous_one(report, monkeypatch, capsys):
    before = (report / "index.md").read_text()
    import study.report as rep

    def boom(*_a, **_k):
        raise RuntimeError("simulated stage failure")

    monkeypatch.setattr(rep, "analyse_scenario", boom)
    assert main(["report", "--quick", "--out", str(report)]) == 2
    assert "previous report kept: simulated stage failure" in capsys.readouterr().err
    assert (report / "index.md").read_text() == before
    assert not [p for p in report.parent.iterdir() if p.name.startswith(".reports.")]
