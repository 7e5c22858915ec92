"""Server-side validation of every submitted field, shared by the web app, imports and simulation.

A form arrives as a mapping of field names to strings (what a browser posts);
each parser returns typed values or raises :class:`FormError` listing every
problem by field, so that a web page can mark each one and an import can name
the row.

Numbers are ASCII digits 0-9, or for a typed number (an age) the digits of
one Arabic-script keyboard throughout: Persian (U+06F0-U+06F9, what a Persian
keyboard types on the Persian form) or Arabic-Indic (U+0660-U+0669), read as
0-9. Python's ``int()`` also takes full-width and mathematical digits, mixed
scripts and ``1_6``, which no one types as an age on purpose: those are refused.
Scores come from the form's own radio buttons and must be ASCII.

Free text refuses control characters (NUL, line breaks) and the
bidirectional embeddings, overrides and isolates (U+202A-U+202E, U+2066-U+2069)
that make a cell read differently from what it holds; the zero-width
non-joiner of Persian and the left-to-right and right-to-left marks are text.
"""

from __future__ import annotations

import re
import unicodedata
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


_INTEGER = re.compile(r"-?[0-9]{1,9}")
_SCORE = re.compile(r"[0-9]{1,3}")
_BIDI_CONTROLS = set("\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069")
_EXCERPT = 40
OTHER_FIELDS = "(form)"


def ascii_integer(text: str, pattern: re.Pattern[str] = _INTEGER) -> int | None:
    """The integer ``text`` spells in ASCII digits 0-9 (an optional leading minus), else None.

    Examples
    --------
    >>> ascii_integer("27"), ascii_integer("\u0662\u0667"), ascii_integer("2_7"), ascii_integer("+27")
    (27, None, None, None)
    """
    return int(text) if pattern.fullmatch(text) else None


_KEYBOARD_DIGITS = (
    str.maketrans("\u06f0\u06f1\u06f2\u06f3\u06f4\u06f5\u06f6\u06f7\u06f8\u06f9", "0123456789"),
    str.maketrans("\u0660\u0661\u0662\u0663\u0664\u0665\u0666\u0667\u0668\u0669", "0123456789"),
)


def typed_integer(text: str) -> int | None:
    """The integer a respondent typed: ASCII digits, or Persian or Arabic-Indic digits throughout, else None.

    Examples
    --------
    >>> typed_integer("27"), typed_integer("\u06f2\u06f7"), typed_integer("\u0662\u0667")
    (27, 27, 27)
    >>> typed_integer("\u06f2\u0667"), typed_integer("\uff12\uff17"), typed_integer("2_7")
    (None, None, None)
    """
    for table in _KEYBOARD_DIGITS:
        converted = text.translate(table)
        # One script throughout: a mixture of Persian and ASCII (or Arabic-Indic) digits is a typing accident.
        if converted != text and converted.isascii() and not any(c in "0123456789" for c in text):
            return ascii_integer(converted)
    return ascii_integer(text)


def control_character(text: str) -> str | None:
    """The first control or bidirectional-override character of ``text`` as ``U+XXXX``, or None."""
    for char in text:
        if char in _BIDI_CONTROLS or unicodedata.category(char) in ("Cc", "Zl", "Zp") or char == "\ufeff":
            return f"U+{ord(char):04X}"
    return None


def echoed(
    questionnaire: Questionnaire, form: Mapping[str, str], problems: Mapping[str, str]
) -> tuple[dict[str, str], dict[str, str]]:
    """What an error page may show of a refused demographics form: the questions' own fields, bounded.

    Parameters
    ----------
    questionnaire : Questionnaire
    form : mapping of str to str
        The submitted fields.
    problems : mapping of str to str
        :attr:`FormError.problems`.

    Returns
    -------
    values : dict of str to str
        Each question's submitted text, cut to its ``max_length`` (40 characters
        for a number or a choice); nothing for fields the page does not ask for.
    problems : dict of str to str
        The problems of the questions, and at most one more, under
        :data:`OTHER_FIELDS`, that counts the other fields without naming them.
    """
    questions = {q.id: q for q in questionnaire.demographics}
    values = {
        name: text[: questions[name].max_length if questions[name].type == "text" else _EXCERPT]
        for name, text in form.items()
        if name in questions
    }
    shown = {name: message for name, message in problems.items() if name in questions}
    others = sum(1 for name in problems if name not in questions)
    if others:
        shown[OTHER_FIELDS] = f"{others} field{'s' if others > 1 else ''} that this page does not ask for"
    return values, shown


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
            number = typed_integer(text)
            if number is None:
                problems[question.id] = f"must be a whole number, got {text[:_EXCERPT]!r}"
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
            bad = control_character(text)
            if len(text) > question.max_length:
                problems[question.id] = f"must be at most {question.max_length} characters, got {len(text)}"
            elif bad is not None:
                problems[question.id] = f"must not contain the control character {bad}"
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
        score = ascii_integer(text, _SCORE)
        if score is None or not scale.min <= score <= scale.max:
            problems[name] = f"must be a score from {scale.min} to {scale.max}, got {text[:40]!r}"
        else:
            scores[item_id] = score
    problems.update(_unexpected(form, (field.format(item=i) for i in item_ids), allowed))
    if problems:
        raise FormError(problems)
    return scores
