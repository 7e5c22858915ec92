"""The survey's plan: the questionnaire a protocol names and who is planned to answer it, in which order.

The stage, the printable forms and the import of a form tool's export all
need the same two things from ``survey``: the questionnaire, checked against
the respondent groups the protocol counts, and the counterbalanced assignment
of every planned respondent code (``E01``.., ``N01``..). Both live here, in the
stage's package, so that the stage and the commands above the runner agree.
"""

from __future__ import annotations

from study.errors import ProtocolError
from study.survey.config import SurveyConfig
from study.survey.counterbalance import Assignment, plan_assignments
from study.survey.i18n import load_translations
from study.survey.instrument import Questionnaire, load_questionnaire

__all__ = ["load_survey", "planned"]


def load_survey(config: SurveyConfig) -> Questionnaire:
    """The questionnaire of ``config``, checked against the respondent groups of the protocol.

    Parameters
    ----------
    config : SurveyConfig
        The protocol's ``survey`` section.

    Returns
    -------
    Questionnaire
        The instrument ``survey.questionnaire`` names.

    Raises
    ------
    ProtocolError
        If the questionnaire or one of its translations is malformed, or its
        grouping question lacks a group the protocol counts respondents of
        (expert, novice).
    """
    questionnaire = load_questionnaire(config.questionnaire)
    # The translations beside it are checked with it (study validate, the stage), not first by `study serve`.
    load_translations(config.questionnaire, questionnaire)
    missing = [g for g in config.respondents.counts() if g not in questionnaire.groups]
    if missing:
        raise ProtocolError(
            f"{config.questionnaire}: group_by: question {questionnaire.group_by!r} needs an option "
            f"{missing[0]!r} (survey.respondents counts that group), has {', '.join(questionnaire.groups)}"
        )
    return questionnaire


def planned(config: SurveyConfig, questionnaire: Questionnaire, seed: int) -> list[Assignment]:
    """The planned respondents' assignments (codes E01.., N01..), as in ``manifest.csv``.

    Parameters
    ----------
    config : SurveyConfig
        The protocol's ``survey`` section (respondent counts and conditions).
    questionnaire : Questionnaire
        The instrument (its item ids are permuted per video).
    seed : int
        The survey stage's seed: the same seed gives the same forms, the same
        import mapping and the same simulated respondents.

    Returns
    -------
    list of Assignment
        One per planned respondent, experts first.
    """
    return plan_assignments(config.respondents.counts(), config.conditions, questionnaire.item_ids, seed)
