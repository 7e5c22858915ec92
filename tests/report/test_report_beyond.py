"""The questionnaire section's analyses beyond the paper, in the page and as CSV (the session's built run)."""

from __future__ import annotations

import html

import pandas as pd


def _beyond(page: str) -> str:
    section = page[page.index('<section id="analysis"') :]
    section = section[: section.index("</section>")]
    return section[section.index('<div class="beyond">') :]


def test_every_analysis_beyond_the_paper_is_in_the_page_with_its_csv(built):
    protocol, index = built
    beyond = _beyond(index.read_text())
    for name in (
        "effect_sizes",
        "pairwise",
        "art",
        "crossover",
        "clmm_anova",
        "clmm_coefficients",
        "clmm_nominal",
        "bayes",
        "assumptions",
        "apa",
        "exports",
    ):
        assert f'href="tables/{name}.csv"' in beyond, name
        assert (index.parent / "tables" / f"{name}.csv").is_file(), name
    analysis = protocol.run_dir / "analysis"
    # the page's tables are the stage's, row for row
    for name in ("effect_sizes", "crossover", "clmm_anova", "bayes"):
        stage = pd.read_csv(analysis / f"{name}.csv", dtype={"statement": str})
        page_table = pd.read_csv(index.parent / "tables" / f"{name}.csv", dtype={"statement": str})
        assert len(page_table) == len(stage) and page_table["statement"].tolist() == stage["statement"].tolist()
    assert 'src="assets/plots/qq.svg"' in beyond and (index.parent / "assets" / "plots" / "qq.svg").is_file()
    for name in ("analysis.R", "responses_long.sav", "responses_wide.sav"):
        assert f'href="assets/exports/{name}"' in beyond
        assert (index.parent / "assets" / "exports" / name).read_bytes() == (analysis / name).read_bytes()


def test_the_apa_sentences_and_the_crossover_note(built):
    protocol, index = built
    beyond = html.unescape(_beyond(index.read_text()))
    apa = pd.read_csv(protocol.run_dir / "analysis" / "apa.csv", dtype=str)
    first = apa.iloc[0]
    # APA's own number style survives the round trip through the CSV (".12", not "0.12")
    assert first["np2"].startswith(".") or first["np2"].startswith("1")
    assert f"{first['label']}: {first['source']}, {first['text']};" in beyond
    assert beyond.count("<li>Statement ") == apa["statement"].nunique()
    crossover = pd.read_csv(protocol.run_dir / "analysis" / "crossover.csv", dtype={"statement": str})
    sequence = crossover[crossover["effect"] == "sequence"]
    n = int((sequence["p_unc"] < 0.05).sum())
    assert "A significant sequence effect would mean that the order of the two videos changed the ratings" in beyond
    assert f"the sequence effect has p < 0.05 for {n} of {len(sequence)} statements" in beyond


def test_the_clmm_p_stand_beside_the_anova_p(built):
    protocol, index = built
    beside = pd.read_csv(protocol.run_dir / "analysis" / "clmm_anova.csv", dtype={"statement": str})
    anova = pd.read_csv(protocol.run_dir / "analysis" / "anova.csv", dtype={"statement": str})
    assert beside["anova_p"].tolist() == anova["p_unc"].tolist()
    assert beside["clmm_p"].between(0, 1).all()
    agree = int(((beside["anova_p"] < 0.05) == (beside["clmm_p"] < 0.05)).sum())
    assert f"The two agree on p < 0.05 for {agree} of {len(beside)} effects." in html.unescape(index.read_text())
