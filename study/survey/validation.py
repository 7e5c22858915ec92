"""Server-side validation of every submitted field, shared by the web app, imports and simulation.

A form arrives as a mapping of field names to strings (what a browser posts);
each parser returns typed values or raises :class:`FormError` listing every
problem by field, so that a web page can mark each one and an import can name
the row.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

from study.errors import DataError
from study.survey.instrument import Questionnaire


class FormError(DataError):
    """A submitted form has missing or invalid fields.

    Attributes
    ----------
    problems : dict of str to str
        Field name -> what is wrong with it, in the order of the form.
    """

    def __init__(self, problems: Mapping[str, str]) -> None:
        self.problems = dict(problems)
        super().__init__("; ".join(f"{field}: {message}" for field, message in self.problems.items()))


def _unexpected(form: Mapping[str, str], expected: Iterable[str], allowed: Iterable[str]) -> dict[str, str]:
    known = set(expected) | set(allowed)
    return {name: "unexpected field" for name in form if name not in known}


def parse_demographics(
    questionnaire: Questionnaire, form: Mapping[str, str], allowed: Iterable[str] = ()
) -> dict[str, int | str | None]:
    """Validate the demographics page.

    Parameters
    ----------
    questionnaire : Questionnaire
        Defines the questions, their types and ranges.
    form : mapping of str to str
        Field name (the demographic id) -> submitted text.
    allowed : iterable of str
        Further field names that may be present and are ignored (hidden fields).

    Returns
    -------
    dict
        Demographic id -> int (integer questions), option value (choice) or
        text; None for an optional question left empty.

    Raises
    ------
    FormError
        Listing every missing, malformed, out-of-range or unexpected field.

    Examples
    --------
    >>> from study.survey.instrument import Questionnaire
    >>> q = Questionnaire.model_validate({"id": "q", "title": "t", "consent": "c", "group_by": "g",
    ...     "scale": {"anchors": {1: "no", 5: "yes"}}, "items": [{"id": "s1", "text": "x"}],
    ...     "demographics": [{"id": "age", "label": "Age", "type": "integer", "min": 16},
    ...                      {"id": "g", "label": "G", "type": "choice", "options": ["a", "b"]}]})
    >>> parse_demographics(q, {"age": " 25 ", "g": "b"})
    {'age': 25, 'g': 'b'}
    >>> parse_demographics(q, {"age": "12", "g": "c"})
    Traceback (most recent call last):
    ...
    study.survey.validation.FormError: age: must be at least 16, got 12; g: must be one of a, b, got 'c'
    """
    problems: dict[str, str] = {}
    values: dict[str, int | str | None] = {}
    for question in questionnaire.demographics:
        text = (form.get(question.id) or "").strip()
        if not text:
            if question.required:
                problems[question.id] = "please answer this question"
            else:
                values[question.id] = None
            continue
        if question.type == "integer":
            try:
                number = int(text)
            except ValueError:
                problems[question.id] = f"must be a whole number, got {text[:40]!r}"
                continue
            if question.min is not None and number < question.min:
                problems[question.id] = f"must be at least {question.min}, got {number}"
            elif question.max is not None and number > question.max:
                problems[question.id] = f"must be at most {question.max}, got {number}"
            else:
                values[question.id] = number
        elif question.type == "choice":
            options = [o.value for o in question.options or ()]
            if text not in options:
                problems[question.id] = f"must be one of {', '.join(options)}, got {text[:40]!r}"
            else:
                values[question.id] = text
        else:
            if len(text) > question.max_length:
                problems[question.id] = f"must be at most {question.max_length} characters, got {len(text)}"
            else:
                values[question.id] = text
    problems.update(_unexpected(form, (d.id for d in questionnaire.demographics), allowed))
    if problems:
        raise FormError(problems)
    return values


def parse_ratings(
    questionnaire: Questionnaire,
    item_ids: Sequence[str],
    form: Mapping[str, str],
    field: str = "{item}",
    allowed: Iterable[str] = (),
) -> dict[str, int]:
    """Validate the ratings of one video: every item answered with a score on the scale.

    Parameters
    ----------
    questionnaire : Questionnaire
        Defines the scale.
    item_ids : sequence of str
        The items shown, in the order shown (problems are listed in that order).
    form : mapping of str to str
        Field name -> submitted text (a digit of the scale).
    field : str
        Field name of each item, with ``{item}`` for the item id.
    allowed : iterable of str
        Further field names that may be present and are ignored.

    Returns
    -------
    dict of str to int
        Item id -> score.

    Raises
    ------
    FormError
        Listing every unanswered, off-scale or unexpected field.
    """
    scale = questionnaire.scale
    problems: dict[str, str] = {}
    scores: dict[str, int] = {}
    for item_id in item_ids:
        name = field.format(item=item_id)
        text = (form.get(name) or "").strip()
        if not text:
            problems[name] = "please choose an answer"
            continue
        try:
            score = int(text)
        except ValueError:
            score = None
        if score is None or not scale.min <= score <= scale.max:
            problems[name] = f"must be a score from {scale.min} to {scale.max}, got {text[:40]!r}"
        else:
            scores[item_id] = score
    problems.update(_unexpected(form, (field.format(item=i) for i in item_ids), allowed))
    if problems:
        raise FormError(problems)
    return scores
