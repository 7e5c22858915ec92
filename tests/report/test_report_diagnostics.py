"""The analysis diagnostics in the questionnaire section: beside the ANOVA, only where there are any."""

from __future__ import annotations

import html

import pandas as pd
import pytest

from study.commands.report import build_reports

import _report_data


def _analysis(page: str) -> str:
    section = page[page.index('<section id="analysis"') :]
    return section[: section.index("</section>")]


@pytest.mark.slow
def test_a_constant_and_a_separated_statement_are_explained_beside_their_tables(tmp_path, monkeypatch):
    """One run (the stage and the report take a quarter of a minute) with s2 constant and s3 separated."""
    plain = _report_data.responses

    def degenerate(experts: int, novices: int, seed: int = 0) -> pd.DataFrame:
        data = plain(experts, novices, seed)
        data.loc[data["statement"] == "s2", "score"] = 4
        # every expert's s3 answer 4 or 5, every novice's 1 or 2: the CLMM's knowledge coefficient is infinite
        s3 = data["statement"] == "s3"
        expert = data["knowledge"] == "expert"
        data.loc[s3 & expert, "score"] = 4 + (data.loc[s3 & expert, "score"] > 3)
        data.loc[s3 & ~expert, "score"] = 1 + (data.loc[s3 & ~expert, "score"] > 3)
        return data

    monkeypatch.setattr(_report_data, "responses", degenerate)
    protocol = _report_data.make_run(tmp_path)
    stage = pd.read_csv(protocol.run_dir / "analysis" / "diagnostics.csv", dtype={"statement": str})
    clmm = stage[stage["analysis"] == "clmm"]
    assert clmm.loc[clmm["statement"] == "s3", "reason"].str.contains("separation").any()
    build_reports([protocol.source])
    index = protocol.report_dir / "index.html"
    section = html.unescape(_analysis(index.read_text()))
    # s2: every analysis explained beside the ANOVA
    assert 'href="tables/diagnostics.csv"' in section
    assert "Statement s2: see the diagnostics table below for what their rows mean." in section
    assert "every respondent answered 4: no variance to analyse" in section
    page_table = pd.read_csv(index.parent / "tables" / "diagnostics.csv", dtype={"statement": str})
    pd.testing.assert_frame_equal(page_table, stage)
    assert set(page_table.loc[page_table["analysis"] != "clmm", "statement"]) == {"s2"}
    assert {"s2", "s3"} <= set(clmm["statement"])
    # s3 (and any other CLMM note): named beside the CLMM tables
    flagged = ", ".join(dict.fromkeys(clmm["statement"]))
    assert f"Statement {flagged}: see the diagnostics table for which of their CLMM numbers" in section


def test_no_anova_note_where_the_anova_estimated_everything(built):
    # the report's twelve respondents: every ANOVA number is an estimate; only the CLMM has notes (s4's
    # respondent SD of 10.4, s5's knowledge groups separated and its full model's singular Hessian)
    protocol, index = built
    section = html.unescape(_analysis(index.read_text()))
    assert "see the diagnostics table below for what their rows mean" not in section
    stage = pd.read_csv(protocol.run_dir / "analysis" / "diagnostics.csv", dtype={"statement": str})
    assert set(stage["analysis"]) == {"clmm"} and set(stage["status"]) == {"note"}
    assert set(stage["statement"]) == {"s4", "s5"} and 'href="tables/anova.csv"' in section
    assert "Statement s5, s4: see the diagnostics table for which of their CLMM numbers" in section
