"""The report builds from a completed run: self-contained, every table as CSV, each section's origin."""

from __future__ import annotations

import json
import re
import shutil

import pandas as pd
import pytest

from study.commands.report import build_reports
from study.errors import DataError, StudyError
from study.protocol import load_protocol

from _report_data import make_run


def _links(page: str) -> list[str]:
    return re.findall(r'(?:src|href)="([^"#][^"]*)"', page)


def test_report_folder_is_self_contained(built):
    protocol, index = built
    assert index == protocol.paths.reports / protocol.name / "index.html"
    page = index.read_text()
    links = _links(page)
    assert links, "the page links nothing"
    for link in links:
        assert not re.match(r"^[a-z]+://", link), f"external link {link}"
        assert (index.parent / link).is_file(), f"missing {link}"
    # every table has its CSV, and every CSV in tables/ is linked from the page
    csvs = sorted(p.relative_to(index.parent).as_posix() for p in (index.parent / "tables").glob("*.csv"))
    assert csvs == sorted({link for link in links if link.startswith("tables/")})
    assert len(csvs) >= 20
    assert page.count("<table") == len(csvs)
    # the two videos, the plots and the train figures
    assert page.count("<video") == 2
    assert {
        "assets/plots/statements.svg",
        "assets/plots/subscales.svg",
        "assets/figures/screen_accuracy.svg",
        "assets/figures/vr_accuracy.svg",
    } <= set(links)
    assert (index.parent / "manifest.json").is_file()  # written by the runner: the stage completed


def test_table2_in_the_page_matches_the_analysis(built):
    protocol, index = built
    page = index.read_text()
    table2 = pd.read_csv(protocol.run_dir / "analysis" / "table2.csv")
    assert (index.parent / "tables" / "table2.csv").read_text() == table2.to_csv(index=False, float_format="%.10g")
    for _, row in table2.iterrows():
        for cell in ("screen_novice", "screen_expert", "vr_novice", "vr_expert"):
            assert f"{row[cell + '_mean']:.2f} ({row[cell + '_sd']:.2f})" in page
    significant = int((table2[["p_model", "p_knowledge", "p_interaction"]] < 0.05).to_numpy().sum())
    table2_html = page[page.index('<table class="table2">') :]
    table2_html = table2_html[: table2_html.index("</table>")]
    assert table2_html.count("<b>") == significant
    # the paper's design: its own Table 2 is shown beside the run's
    assert "The paper&#39;s own Table 2" in page and "3.83 (1.21)" in page
    assert "Type III sums of squares" in page


def test_each_section_says_where_its_data_come_from(built):
    _, index = built
    page = index.read_text()
    badges = re.findall(r'<section id="(\w+)">\s*<h2>[^<]*<span class="origin (\w+)"', page)
    assert dict(badges) == {
        "schedule": "generated",
        "participants": "simulated",
        "models": "simulated",
        "robot": "simulated",
        "survey": "simulated",
        "analysis": "simulated",
        "apriori": "generated",
    }
    assert "Beyond the paper" in page and "Holm correction" in page and "Cronbach" in page
    assert "Simulated power" in page and "Mann-Whitney" in page


def test_provenance(built):
    protocol, index = built
    page = index.read_text()
    import hashlib

    assert hashlib.sha256(protocol.source.read_bytes()).hexdigest() in page
    assert f"<dd>{protocol.seed}</dd>" in page
    versions = pd.read_csv(index.parent / "tables" / "versions.csv")
    assert {"study", "numpy", "pingouin", "statsmodels", "torch"} <= set(versions["package"])
    stages = pd.read_csv(index.parent / "tables" / "stages.csv")
    assert stages["stage"].tolist() == [
        "schedule",
        "stimuli",
        "participants",
        "dataset",
        "train",
        "robot",
        "survey",
        "analysis",
    ]


def test_a_protocol_without_the_vr_experiment(tmp_path):
    protocol = make_run(tmp_path, name="screenonly", experiments=("screen",), experts=3, novices=5, clmm=False)
    index = build_reports([protocol.source])
    page = index.read_text()
    assert "The protocol has no vr experiment: nothing to show for it." in page
    assert (index.parent / "tables" / "qc_screen.csv").is_file()
    assert not (index.parent / "tables" / "qc_vr.csv").exists()
    assert "vr_accuracy" not in page


@pytest.mark.slow
def test_the_report_says_the_respondents_rated_filmed_sessions(tmp_path):
    protocol = make_run(tmp_path, name="filmed", experts=3, novices=5, clmm=False, films=True)
    index = build_reports([protocol.source])
    page = index.read_text()
    assert "Filmed sessions of the robot (robot.films)" in page and "They rated filmed sessions of the robot" in page
    films = pd.read_csv(index.parent / "tables" / "robot_films.csv")
    assert list(films.condition) == ["screen", "vr"] and list(films.source) == ["screen_take.mp4", "vr_take.mp4"]
    assert films.source_sha256.nunique() == 2 and all(sha in page for sha in films.source_sha256)
    # The films play in the page as the renders do: the blinded files copied beside it.
    served = sorted(p.name for p in (index.parent / "assets" / "videos").iterdir())
    assert served == sorted(films.name) and all(re.fullmatch(r"video_[0-9a-f]{8}\.mp4", n) for n in served)


def test_failures_keep_the_previous_report(tmp_path):
    protocol = make_run(tmp_path, experts=3, novices=5, clmm=False)
    index = build_reports([protocol.source])
    before = index.read_bytes()
    # a file missing from a completed stage: one line naming it, and the old report stays
    summary = protocol.run_dir / "train" / "summary.csv"
    kept = summary.read_bytes()
    summary.unlink()
    with pytest.raises(DataError, match=r"train/summary\.csv: missing from a completed stage folder"):
        build_reports([protocol.source])
    assert index.read_bytes() == before
    assert not any(p.name.endswith(".partial") for p in index.parent.parent.iterdir())
    summary.write_bytes(kept)
    # a stage that has not completed
    (protocol.run_dir / "robot" / "manifest.json").unlink()
    with pytest.raises(StudyError, match=r"stage report needs the output of stage robot, which has not completed"):
        build_reports([protocol.source])
    assert index.read_bytes() == before


def test_comparison_page(tmp_path, built):
    # A copy of the session's run (its paths are relative), which the second run and the comparison join.
    root = shutil.copytree(built[0].source.parent, tmp_path / "runs")
    first = load_protocol(root / built[0].source.name)
    second = make_run(root, name="second", experts=4, novices=4, seed=2, clmm=False)
    index = build_reports([first.source, second.source])
    assert index == first.paths.reports / "compare-handmade-second" / "index.html"
    page = index.read_text()
    for link in _links(page):
        assert (index.parent / link).is_file(), link
    assert 'href="../handmade/index.html"' in page and "not built yet" in page  # second has no report yet
    groups = pd.read_csv(index.parent / "tables" / "expertise_groups.csv")
    assert sorted(groups["protocol"].unique()) == ["handmade", "second"] and len(groups) == 20
    # each group's mean over both videos, weighted by the cell counts, read back from the analysis
    cells = pd.read_csv(first.run_dir / "analysis" / "cells.csv")
    s1 = cells[(cells.statement == "s1") & (cells.between == "expert")]
    expected = (s1["mean"] * s1["n"]).sum() / s1["n"].sum()
    got = groups[(groups.protocol == "handmade") & (groups.statement == "s1")]["Experts"].item()
    assert got == pytest.approx(expected)
    assert "handmade: Experts" in page and "second: p" in page
    models = pd.read_csv(index.parent / "tables" / "models.csv")
    assert set(models["protocol"]) == {"handmade", "second"}
    # an incomplete run is refused, and the page built before stays whole
    before = index.read_bytes()
    (second.run_dir / "analysis" / "manifest.json").unlink()
    with pytest.raises(StudyError, match=r"protocol second: stage analysis has not completed"):
        build_reports([first.source, second.source])
    assert index.read_bytes() == before
    assert not (index.parent.parent / ".compare-handmade-second.partial").exists()


def test_analysis_json_names_the_type(built):
    protocol, _ = built
    meta = json.loads((protocol.run_dir / "analysis" / "analysis.json").read_text())
    assert meta["ss_type"] == 3 and meta["source"] == "simulated"


def test_the_apriori_power_section_shows_the_plans_table_and_curves(built):
    protocol, index = built
    page = index.read_text()
    section = page[page.index('<section id="apriori">') :]
    section = section[: section.index("</section>")]
    assert "A-priori power and sample size" in section and "assets/plots/apriori_curves.svg" in section
    table = pd.read_csv(index.parent / "tables" / "apriori.csv", dtype={"statement": str})
    # the paper's plan: f = 0.25 for every effect of the ten statements, Holm at alpha / 10
    assert len(table) == 30 and set(table["alpha"]) == {0.005}
    planned = protocol.survey.respondents.experts + protocol.survey.respondents.novices
    assert set(table["n_planned"]) == {planned}
    assert (index.parent / "assets" / "plots" / "apriori_curves.svg").read_text().startswith("<?xml")
