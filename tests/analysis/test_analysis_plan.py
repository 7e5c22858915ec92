"""Analysis plans: every shipped plan loads, and malformed plans are refused with file:line: key."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from study.analysis import PAPER_PLAN, AnalysisConfig, load_plan
from study.errors import ProtocolError

# The shipped plans lie beside the paper's (wherever the package keeps them).
PLANS = sorted(PAPER_PLAN.parent.glob("*.yaml"))


@pytest.mark.parametrize("path", PLANS, ids=[p.name for p in PLANS])
def test_every_shipped_plan_loads(path):
    plan = load_plan(path)
    assert plan.name == path.stem


def test_paper_plan_is_the_papers(paper_plan):
    assert paper_plan.factors.within.name == "model"
    assert list(paper_plan.factors.within.levels) == ["screen", "vr"]
    assert list(paper_plan.factors.between.levels) == ["novice", "expert"]
    assert paper_plan.tests.mixed_anova.ss_type == 3
    assert paper_plan.alpha == 0.05
    assert paper_plan.corrections == ["holm"]
    items = [item for items in paper_plan.tests.reliability.subscales.values() for item in items]
    assert items == [f"s{k}" for k in range(1, 11)]


def test_default_config_points_to_the_paper_plan():
    assert AnalysisConfig().plan == PAPER_PLAN
    assert PAPER_PLAN.name == "paper.yaml" and PAPER_PLAN.is_file()


GOOD = """\
name: t
factors:
  within:
    name: model
    levels: {screen: 2D, vr: VR}
  between:
    name: knowledge
    levels: {novice: Novices, expert: Experts}
"""

BAD = [
    ("name: t\nfactors: {}\n", r"t\.yaml:2: factors\.within: required key is missing"),
    (GOOD + "colour: red\n", r"t\.yaml:9: colour: unknown key"),
    (
        GOOD.replace("{screen: 2D, vr: VR}", "{screen: 2D}"),
        r"t\.yaml:5: factors\.within\.levels: a factor needs at least 2 levels, got 1",
    ),
    (
        GOOD.replace("{novice: Novices, expert: Experts}", "{novice: N, expert: E, x: X}"),
        r"t\.yaml:2: factors: between: the mixed ANOVA here takes exactly 2 levels, got 3",
    ),
    (
        GOOD.replace("{screen: 2D, vr: VR}", "{screen: 2D, vr: VR, robot: R}") + "tests:\n  crossover: {}\n",
        r"t\.yaml:1: tests\.crossover needs a within factor with 2 levels, model has 3",
    ),
    (
        GOOD + "tests:\n  sphericity:\n    correction: lower\n",
        r"t\.yaml:11: tests\.sphericity\.correction: must be one of 'GG', 'HF' or 'none', got 'lower'",
    ),
    (
        GOOD + "tests:\n  bayes:\n    r: 0\n",
        r"t\.yaml:11: tests\.bayes\.r: must be a positive number, got 0",
    ),
    (
        GOOD + "outputs:\n  exports:\n    spss: maybe\n",
        r"t\.yaml:11: outputs\.exports\.spss: must be true or false, got 'maybe'",
    ),
    (GOOD + "alpha: 1.5\n", r"t\.yaml:9: alpha: must be < 1.0, got 1.5"),
    (
        GOOD + "tests:\n  mixed_anova:\n    ss_type: 1\n",
        r"t\.yaml:11: tests\.mixed_anova\.ss_type: must be one of 2 or 3, got 1",
    ),
    (
        GOOD + "corrections: [holm, tukey]\n",
        r"t\.yaml:9: corrections\[1\]: must be one of 'holm', .* or 'fdr_by', got 'tukey'",
    ),
    (GOOD + "tests:\n  power:\n    sizes: [36, 18]\n", r"t\.yaml:11: tests\.power\.sizes: .*strictly increasing"),
    (GOOD + "tests:\n  power:\n    simulations: 2\n", r"t\.yaml:11: tests\.power\.simulations: must be >= 10, got 2"),
    (
        GOOD + "tests:\n  reliability:\n    subscales: {a: [s1]}\n",
        r"t\.yaml:11: tests\.reliability\.subscales\.a: list should have at least 2 items",
    ),
    (
        GOOD + "dependent_variables: {include: [s1, s2]}\ntests:\n  reliability:\n    subscales: {a: [s1, s3]}\n",
        r"t\.yaml:1: tests\.reliability\.subscales\.a: s3 not in dependent_variables\.include",
    ),
    (
        GOOD.replace("name: knowledge", "name: model"),
        r"t\.yaml:2: factors: the within and the between factor must be different",
    ),
    ("name: t\nfactors: [1, 2\n", r"t\.yaml:3: malformed YAML: expected ',' or ']'"),
    ("- just\n- a list\n", r"t\.yaml: expected a mapping of keys at the top level, got list"),
]


@pytest.mark.parametrize("text, message", BAD)
def test_malformed_plan_is_refused(tmp_path, text, message):
    path = tmp_path / "t.yaml"
    path.write_text(text)
    with pytest.raises(ProtocolError, match=message):
        load_plan(path)


def test_missing_plan_file(tmp_path):
    with pytest.raises(ProtocolError, match=r"nothere\.yaml: file not found"):
        load_plan(tmp_path / "nothere.yaml")


def test_protocol_section_checks_its_plan_when_loaded(tmp_path):
    # The protocol's `analysis` section validates the plan it names while the protocol is
    # loaded, and the error names the plan's own file and line.
    (tmp_path / "plan.yaml").write_text(GOOD + "alpha: 2\n")
    with pytest.raises(ProtocolError, match=r"plan\.yaml:9: alpha: must be < 1.0, got 2"):
        AnalysisConfig.model_validate({"plan": "plan.yaml"}, context={"base_dir": tmp_path})
    (tmp_path / "plan.yaml").write_text(GOOD)
    config = AnalysisConfig.model_validate({"plan": "plan.yaml"}, context={"base_dir": tmp_path})
    assert config.plan == tmp_path / "plan.yaml"


def test_protocol_section_naming_a_missing_plan_is_refused(tmp_path):
    with pytest.raises(ValidationError, match=r"file not found: .*none\.yaml"):
        AnalysisConfig.model_validate({"plan": "none.yaml"}, context={"base_dir": tmp_path})


@pytest.mark.parametrize(
    "plan_key, plan_text, message",
    [
        ("plan.yaml", GOOD + "alpha: 3\n", r"plan\.yaml:9: alpha: must be < 1.0, got 3"),
        ("nope.yaml", None, r"p\.yaml:6: analysis\.plan: file not found: .*nope\.yaml"),
    ],
)
def test_loading_a_protocol_checks_its_plan(tmp_path, plan_key, plan_text, message):
    from study.protocol import load_protocol

    if plan_text is not None:
        (tmp_path / "plan.yaml").write_text(plan_text)
    (tmp_path / "p.yaml").write_text(f"name: p\nseed: 1\nexperiments:\n  screen: {{}}\nanalysis:\n  plan: {plan_key}\n")
    with pytest.raises(ProtocolError, match=message):
        load_protocol(tmp_path / "p.yaml")
