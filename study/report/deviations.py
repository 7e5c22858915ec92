"""What was registered, and how a run deviates from it: the report's "Deviations from the preregistration".

``study prereg`` writes a :class:`Registration` (``prereg.json``) beside the
document: every setting of the study flattened to ``key: value`` (the analysis
plan's keys under ``plan.``, a named file by its content's SHA-256), the
planned respondents per group, the declared exclusion rules and the tests.
The protocol's ``preregistration`` key names that file (or, as
``sha256:<hex>``, only the hash of one); the report compares what ran with it
(:func:`deviations`) and lists every difference, or says there is none.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import Field

from study._config import StrictModel
from study._manifest import hash_file
from study.analysis.plan import AnalysisPlan
from study.errors import DataError
from study.report.config import ReportConfig

__all__ = ["Deviation", "Registration", "deviations", "load_registration", "registration_of", "report_settings"]

REGISTRATION_VERSION = 1


class Registration(StrictModel):
    """What a preregistration fixed: ``prereg.json``."""

    version: int = REGISTRATION_VERSION
    name: str = Field(description="The protocol's name.")
    settings: dict[str, str] = Field(description="Every setting, flattened: dotted key -> JSON value.")
    planned: dict[str, int] = Field(description="Planned respondents per between level.")
    exclusions: list[str] = Field(description="The declared exclusion rules.")
    tests: list[str] = Field(description="The tests and corrections declared.")
    files: dict[str, str] = Field(description="Input file -> SHA-256 (protocol, questionnaire, plan).")

    @property
    def sha256(self) -> str:
        """The hash of the registered settings (what ``preregistration: sha256:<hex>`` names)."""
        return hashlib.sha256(json.dumps(self.settings, sort_keys=True).encode()).hexdigest()


@dataclass(frozen=True)
class Deviation:
    """One difference between the registration and what ran.

    Attributes
    ----------
    kind : str
        ``setting``, ``sample``, ``exclusion`` or ``test``.
    key : str
        The setting, group, rule or test concerned.
    registered, ran : str
        What the registration says and what the run did.
    """

    kind: str
    key: str
    registered: str
    ran: str


def flatten(value: Any, prefix: str = "") -> dict[str, str]:
    """A nested JSON-like value as dotted keys -> JSON text (lists whole: an order change is a change).

    Examples
    --------
    >>> flatten({"a": {"b": 1, "c": [1, 2]}, "d": None})
    {'a.b': '1', 'a.c': '[1, 2]', 'd': 'null'}
    """
    if isinstance(value, Mapping):
        out: dict[str, str] = {}
        for key, item in value.items():
            out.update(flatten(item, f"{prefix}{key}."))
        return out
    return {prefix.rstrip("."): json.dumps(value, sort_keys=True)}


def report_settings(config: ReportConfig) -> dict[str, Any]:
    """The study's settings as the report's slice holds them, less its display options, file and registration.

    Also less ``power``: ``study power``'s results are planning, not a setting of the study (a power analysis
    run after the registration is no deviation from it).
    """
    return config.model_dump(
        mode="json",
        exclude={
            "options": True,
            "study": {"source"},
            "preregistration": True,
            "preregistration_sha256": True,
            "power": True,
        },
    )


def _tests(plan: AnalysisPlan) -> list[str]:
    tests = [name for name, value in plan.tests if value is not None]
    tests += [f"correction {method}" for method in plan.corrections]
    return tests


def registration_of(
    settings: Mapping[str, Any], files: Mapping[str, Path], plan: AnalysisPlan, planned: Mapping[str, int], name: str
) -> Registration:
    """The registration of a study as it is now.

    Parameters
    ----------
    settings : mapping
        The study's settings as JSON-like data (the report slice's dump), without paths of its own.
    files : mapping of str to Path
        The input files by role (``protocol``, ``questionnaire``, ``plan``); their hashes replace
        the paths in ``settings`` wherever a setting names one of them.
    plan : AnalysisPlan
        The analysis plan; its keys go under ``plan.``.
    planned : mapping of str to int
        The planned respondents per between level.
    name : str
        The protocol's name.
    """
    hashes = {role: hash_file(path) for role, path in files.items() if path.is_file()}
    by_path = {str(path): hashes[role] for role, path in files.items() if role in hashes}
    flat = {
        key: by_path.get(json.loads(value), value) if _is_text(value) else value
        for key, value in flatten(settings).items()
    }
    flat.update(flatten(plan.model_dump(mode="json"), "plan."))
    return Registration(
        name=name,
        settings=flat,
        planned=dict(planned),
        exclusions=list(plan.exclusions),
        tests=_tests(plan),
        files=hashes,
    )


def _is_text(value: str) -> bool:
    return value.startswith('"')


def load_registration(path: Path) -> Registration:
    """Read ``prereg.json`` (or the folder holding it).

    Raises
    ------
    DataError
        One line naming the file, where it is missing or not a registration.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "prereg.json"
    try:
        return Registration.model_validate_json(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise DataError(f"{path}: cannot read the preregistration ({error.strerror or error})") from None
    except ValueError as error:
        first = str(error).splitlines()[0]
        raise DataError(f"{path}: not a preregistration written by study prereg ({first})") from None


def deviations(
    registered: Registration, current: Registration, recruited: Mapping[str, int] | None, excluded: Mapping[str, int]
) -> list[Deviation]:
    """Every difference between what was registered and what ran.

    Parameters
    ----------
    registered : Registration
        The preregistration.
    current : Registration
        :func:`registration_of` the run's settings.
    recruited : mapping of str to int or None
        Respondents with responses per between level (None: the survey has none yet).
    excluded : mapping of str to int
        Respondents each exclusion rule of the run caught.

    Examples
    --------
    >>> base = dict(name="x", planned={"a": 2}, exclusions=[], tests=["mixed_anova"], files={})
    >>> old = Registration(settings={"plan.alpha": "0.05"}, **base)
    >>> new = Registration(settings={"plan.alpha": "0.01"}, **base)
    >>> [(d.kind, d.key, d.registered, d.ran) for d in deviations(old, new, {"a": 1}, {})]
    [('setting', 'plan.alpha', '0.05', '0.01'), ('sample', 'a', '2 planned', '1 recruited')]
    """
    found = []
    # a test added or dropped, a rule or a correction is listed once, below, not as its settings too
    switched = {f"plan.tests.{t}" for t in set(registered.tests) ^ set(current.tests)}
    covered = ("plan.exclusions", "plan.corrections")
    for key in sorted(set(registered.settings) | set(current.settings)):
        before, after = registered.settings.get(key), current.settings.get(key)
        if key in covered or any(key == s or key.startswith(s + ".") for s in switched):
            continue
        if before != after:
            found.append(Deviation("setting", key, before or "(absent)", after or "(absent)"))
    for level in list(dict.fromkeys([*registered.planned, *current.planned])):
        planned = registered.planned.get(level, 0)
        if recruited is not None and recruited.get(level, 0) != planned:
            found.append(Deviation("sample", level, f"{planned} planned", f"{recruited.get(level, 0)} recruited"))
    for rule in current.exclusions:
        if rule not in registered.exclusions:
            caught = excluded.get(rule)
            ran = "applied" + (f", {caught} respondents excluded" if caught is not None else "")
            found.append(Deviation("exclusion", rule, "not declared", ran))
    for rule in registered.exclusions:
        if rule not in current.exclusions:
            found.append(Deviation("exclusion", rule, "declared", "not applied"))
    for test in current.tests:
        if test not in registered.tests:
            found.append(Deviation("test", test, "not registered", "added"))
    for test in registered.tests:
        if test not in current.tests:
            found.append(Deviation("test", test, "registered", "dropped"))
    return found
