"""The protocol: one YAML file that describes a whole gaze study.

:func:`load_protocol` reads and validates a protocol. Every problem a user can
cause is reported as one :class:`~study.errors.ProtocolError` line that names
the file, the line, the key path and what was expected::

    protocols/x.yaml:14: experiments.screen.window_sizes[1]: must be > 0, got -3

Relative paths inside a protocol resolve against the protocol file's folder.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Generic, TypeVar

from pydantic import Field, PrivateAttr, ValidationInfo, field_validator, model_validator

from study._config import RelativePath, StrictModel, default_section, resolve_relative
from study._yaml import KeyPath, format_loc, load_yaml_model_with_lines, read_yaml_mapping
from study.analysis.config import AnalysisConfig
from study.analysis.plan import AnalysisPlan, Factor, load_plan
from study.dataset.config import WindowSizes
from study.errors import DataError, ProtocolError
from study.ingest.config import ScreenIngestConfig, VRIngestConfig
from study.participants.config import ScreenParticipantsConfig, VRParticipantsConfig
from study.report.config import ReportOptions
from study.report.deviations import load_registration
from study.robot.config import FilmsConfig, RobotConfig
from study.schedule.config import ScreenScheduleConfig, VRScheduleConfig
from study.stimuli.config import ScreenStimuliConfig, VRStimuliConfig
from study.survey.config import SurveyConfig
from study.survey.files import ANSWER_COLUMNS, ANSWER_KEYS
from study.survey.instrument import Questionnaire
from study.survey.plan import load_survey
from study.train.config import TrainConfig

ScheduleT = TypeVar("ScheduleT")
StimuliT = TypeVar("StimuliT")
ParticipantsT = TypeVar("ParticipantsT")
IngestT = TypeVar("IngestT")


class _Experiment(StrictModel, Generic[ScheduleT, StimuliT, ParticipantsT, IngestT]):
    """What every experiment configures: the sections of the stages that run per experiment.

    Each section defaults to an empty mapping (:func:`study._config.default_section`),
    so a left-out section still resolves its paths against the protocol file.
    """

    schedule: ScheduleT = default_section()
    stimuli: StimuliT = default_section()
    participants: ParticipantsT = default_section()
    ingest: IngestT = default_section()


class ScreenExperiment(
    _Experiment[ScreenScheduleConfig, ScreenStimuliConfig, ScreenParticipantsConfig, ScreenIngestConfig]
):
    """The screen (2D animation) experiment with an EyeLink eye tracker."""

    window_sizes: WindowSizes = Field(
        default_factory=lambda: [12, 24, 48],
        description="Frames per training window: 0.5, 1 and 2 s at 24 fps, as in the paper.",
    )


class VRExperiment(_Experiment[VRScheduleConfig, VRStimuliConfig, VRParticipantsConfig, VRIngestConfig]):
    """The VR (3D animation) experiment with an Oculus Quest headset."""

    window_sizes: WindowSizes = Field(
        default_factory=lambda: [30],
        description="Time steps per training window. The paper calls its VR window "
        "'1 second (30 frames)' although its time step is 0.04 s; 30 steps (1.2 s) "
        "is kept because the paper's parameter counts depend on it.",
    )


class Experiments(StrictModel):
    """The two experiments; leave one out to run the other alone."""

    screen: ScreenExperiment | None = None
    vr: VRExperiment | None = None

    @model_validator(mode="after")
    def _at_least_one(self) -> Experiments:
        if self.screen is None and self.vr is None:
            raise ValueError("at least one experiment (screen or vr) is needed")
        return self

    def items(self) -> list[tuple[str, ScreenExperiment | VRExperiment]]:
        """The configured experiments as (name, config) pairs, screen first."""
        return [(name, exp) for name, exp in (("screen", self.screen), ("vr", self.vr)) if exp is not None]


class Paths(StrictModel):
    """Where runs and reports are written, relative to the protocol file."""

    runs: RelativePath = RelativePath("../runs")
    reports: RelativePath = RelativePath("../reports")


class Protocol(StrictModel):
    """A whole gaze study. See ``protocols/paper.yaml`` for every key with its default."""

    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")]
    description: str = ""
    seed: Annotated[int, Field(ge=0)]
    # Where outputs go is not part of any stage's inputs: never hash the run folders.
    paths: Paths = default_section(json_schema_extra={"hashed": False})
    experiments: Experiments
    models: TrainConfig = default_section()
    robot: RobotConfig = default_section()
    survey: SurveyConfig = default_section()
    analysis: AnalysisConfig = default_section()
    report: ReportOptions = default_section()
    preregistration: str | None = Field(
        None,
        description="The preregistration this study was registered under: the prereg.json (or its folder) that "
        "`study prereg` wrote, relative to the protocol file, or `sha256:<hex>` of one; the report lists every "
        "deviation from it.",
    )

    # Not part of the schema (and so never hashed): where the protocol was read from.
    _source: Path | None = PrivateAttr(default=None)
    # The line of each key path in that file, for checks made after loading (the runner's).
    _lines: dict[KeyPath, int] = PrivateAttr(default_factory=dict)

    @field_validator("preregistration")
    @classmethod
    def _registration(cls, value: str | None, info: ValidationInfo) -> str | None:
        if value is None:
            return None
        if value.startswith("sha256:"):
            if not re.fullmatch(r"sha256:[0-9a-f]{64}", value):
                raise ValueError(f"a hash is sha256: and 64 lowercase hex digits, got {value!r}")
            return value
        path = resolve_relative(Path(value), info)
        try:
            load_registration(path)
        except DataError as error:
            raise ValueError(str(error)) from None
        return str(path)

    @property
    def source(self) -> Path | None:
        """The protocol file this protocol was read from, if any."""
        return self._source

    def where(self, *loc: object) -> str:
        """``file:line: key.path`` of a key of this protocol, for an error line (the key alone without a file).

        Examples
        --------
        >>> protocol = load_protocol("protocols/demo.yaml")  # doctest: +SKIP
        >>> protocol.where("paths", "runs")  # doctest: +SKIP
        'protocols/demo.yaml: paths.runs'
        """
        return format_loc(loc) if self._source is None else _key_at(self._source, self._lines, loc)

    @property
    def run_dir(self) -> Path:
        """The folder that holds this protocol's stage outputs."""
        return self.paths.runs / self.name

    @property
    def report_dir(self) -> Path:
        """The folder that holds this protocol's built report."""
        return self.paths.reports / self.name


def load_protocol(path: str | Path) -> Protocol:
    """Read and validate a protocol file.

    Parameters
    ----------
    path : str or Path
        A YAML protocol.

    Returns
    -------
    Protocol
        The validated, frozen protocol, with paths resolved against the
        protocol file's folder.

    Raises
    ------
    ProtocolError
        With one line naming the file, line and key path, for a missing file,
        malformed YAML, an unknown key, a wrong type or an impossible value
        (a ``name`` too long for the run folder, :data:`MAX_NAME`);
        and for what only the files together show (:func:`check_protocol`): a
        missing or broken questionnaire, an analysis plan that does not fit
        the questionnaire or the conditions, a window longer than its
        stimulus, more folds than situations, a group without respondents.

    Examples
    --------
    >>> protocol = load_protocol("protocols/demo.yaml")  # doctest: +SKIP
    >>> protocol.experiments.screen.window_sizes  # doctest: +SKIP
    [12, 24]
    """
    path = Path(path)
    protocol, lines = load_yaml_model_with_lines(path, Protocol, context={"base_dir": path.resolve().parent})
    protocol._source = path.resolve()
    protocol._lines = lines
    check_protocol(protocol, path, lines)
    return protocol


# ---------------------------------------------------------------- checks across files


MAX_NAME = 255 - len(".") - len(".partial")
"""The longest protocol ``name``: the file system's 255-byte NAME_MAX, less what the runner adds to it.

The name is a folder (``<runs>/<name>``, ``<reports>/<name>``), and the report
stage is built in ``<reports>/.<name>.partial`` (:func:`study.runner.run_protocol`;
the ``.<name>.old`` it replaces is shorter). The name is ASCII, so characters are bytes.
"""


MAX_STIMULUS = 1_000_000
"""Most frames (screen) or time steps (VR) a stimulus may have: 11.6 h at 24 fps, 65 times the paper's."""


def check_protocol(protocol: Protocol, path: Path, lines: dict[KeyPath, int]) -> None:
    """The checks that need more than one file or section, made when the protocol is loaded.

    So that ``study validate`` finds what the survey, dataset, train or
    analysis stage would otherwise find after an hour of training: the
    questionnaire (missing or broken), the analysis plan against the
    questionnaire's statements and groups and the protocol's conditions, each
    window against its stimulus, the folds against the situations, and
    respondents in every group the plan compares.

    Raises
    ------
    ProtocolError
        One line naming the file (the protocol, the questionnaire or the plan),
        the line and the key.
    """

    def where(*loc: object) -> str:
        return _key_at(path, lines, loc)

    if len(protocol.name) > MAX_NAME:
        raise ProtocolError(
            f"{where('name')}: must be at most {MAX_NAME} characters, got {len(protocol.name)} (the name is the run "
            "and report folders' name; a file name has at most 255 bytes, with the runner's .partial suffix)"
        )
    for name, experiment in protocol.experiments.items():
        frames, situations, unit = _stimulus(experiment)
        if frames > MAX_STIMULUS:
            raise ProtocolError(
                f"{where('experiments', name, 'schedule')}: a stimulus of {frames:,} {unit} is longer than the "
                f"{MAX_STIMULUS:,} the tool handles (the paper's has 15,342 frames); use fewer or shorter scenarios"
            )
        for index, window in enumerate(experiment.window_sizes):
            if window >= frames:
                raise ProtocolError(
                    f"{where('experiments', name, 'window_sizes', index)}: a window of {window} {unit} is not "
                    f"shorter than the {name} stimulus ({frames} {unit}); no {unit[:-1]} would be left to predict"
                )
        if protocol.models.folds > situations:
            raise ProtocolError(
                f"{where('models', 'folds')}: {protocol.models.folds} folds need at least as many social situations; "
                f"the {name} stimulus has {situations}"
            )
    survey = protocol.survey
    if survey.questionnaire.is_absolute() and not survey.questionnaire.is_file():
        raise ProtocolError(f"{where('survey', 'questionnaire')}: file not found: {survey.questionnaire}")
    # A broken questionnaire raises ProtocolError naming its own file and line.
    questionnaire = load_survey(survey)
    unknown = survey.import_.unknown_demographics(d.id for d in questionnaire.demographics)
    if unknown:
        raise ProtocolError(
            f"{where('survey', 'import', 'demographics', unknown[0])}: not a demographic of questionnaire "
            f"{questionnaire.id} ({', '.join(d.id for d in questionnaire.demographics)})"
        )
    counts = survey.respondents.counts()
    if sum(counts.values()) == 0:
        raise ProtocolError(f"{where('survey', 'respondents')}: no respondents planned (experts and novices are 0)")
    films = protocol.robot.films
    if films is not None:
        _check_films(films, survey.conditions, where)
        rendered = protocol.robot.conditions
        if rendered is not None and set(rendered) != set(films.videos):
            raise ProtocolError(
                f"{where('robot', 'conditions')}: {', '.join(rendered)}, but robot.films films "
                f"{', '.join(films.videos)}; with robot.films nothing is rendered: leave robot.conditions out"
            )
    plan_path = protocol.analysis.plan
    if plan_path.is_absolute():
        _check_plan(protocol, questionnaire, load_plan(plan_path), plan_path, where)


def _check_films(films: FilmsConfig, conditions: list[str], where: Callable[..., str]) -> None:
    """Every survey condition filmed exactly once, by a file of its own."""
    named = ", ".join(conditions)
    for condition, file in films.videos.items():
        if condition not in conditions:
            raise ProtocolError(
                f"{where('robot', 'films', 'videos', condition)}: {condition!r} is not a condition of "
                f"survey.conditions ({named})"
            )
        twin = next((c for c, f in films.videos.items() if c != condition and f == file), None)
        if twin is not None:
            raise ProtocolError(
                f"{where('robot', 'films', 'videos', condition)}: the same file as condition {twin!r} ({file.name}); "
                "each condition needs a film of its own"
            )
    missing = [c for c in conditions if c not in films.videos]
    if missing:
        raise ProtocolError(
            f"{where('robot', 'films', 'videos')}: no film for condition {missing[0]!r}; name every condition of "
            f"survey.conditions ({named}) once"
        )


def _stimulus(experiment: ScreenExperiment | VRExperiment) -> tuple[int, int, str]:
    """The stimulus' length (frames or steps), its number of social situations, and the unit."""
    schedule = experiment.schedule
    if isinstance(schedule, ScreenScheduleConfig):
        per_scenario = schedule.scenario_s * schedule.fps
        frames = schedule.n_frames if schedule.n_frames is not None else schedule.full_frames
        situations = min(schedule.n_scenarios, math.ceil(frames / per_scenario))
        return frames, situations, "frames"
    situations = schedule.situations_per_permutation * schedule.n_permutations
    return round(situations * schedule.situation_s / schedule.step_s), situations, "steps"


def _check_plan(
    protocol: Protocol,
    questionnaire: Questionnaire,
    plan: AnalysisPlan,
    plan_path: Path,
    where: Callable[..., str],
) -> None:
    """The analysis plan against the columns and values the survey stage's responses.csv will have."""
    _, plan_lines = read_yaml_mapping(plan_path)

    def at(*loc: object) -> str:
        return _key_at(plan_path, plan_lines, loc)

    # The grouping question's answers are the knowledge column, not a column of their own.
    demographics = [d for d in questionnaire.demographics if d.id != questionnaire.group_by]
    columns = (*ANSWER_KEYS, *ANSWER_COLUMNS, *(d.id for d in demographics))
    dv = plan.dependent_variables
    named = {
        ("subject",): plan.subject,
        ("factors", "within", "name"): plan.factors.within.name,
        ("factors", "between", "name"): plan.factors.between.name,
        ("dependent_variables", "column"): dv.column,
        ("dependent_variables", "by"): dv.by,
    }
    for loc, column in named.items():
        if column not in columns:
            raise ProtocolError(
                f"{at(*loc)}: {column!r} is not a column of the survey's responses.csv (columns: {', '.join(columns)})"
            )
    # The values each column can take, where the protocol and the questionnaire decide them.
    values = {
        "model": (list(protocol.survey.conditions), "survey.conditions of the protocol"),
        "knowledge": (questionnaire.groups, f"the groups of questionnaire {questionnaire.id}"),
        "statement": (questionnaire.item_ids, f"the statements of questionnaire {questionnaire.id}"),
        "subscale": (list(questionnaire.subscales), f"the subscales of questionnaire {questionnaire.id}"),
    }
    for question in demographics:
        if question.type == "choice" and question.options:
            values[question.id] = ([o.value for o in question.options], f"the options of question {question.id}")
    for side, factor in (("within", plan.factors.within), ("between", plan.factors.between)):
        _check_levels(factor, values, at("factors", side, "levels"))
    if dv.by in values:
        known, what = values[dv.by]
        checks: list[tuple[KeyPath, str]] = []
        if dv.include != "all":
            checks = [(("dependent_variables", "include", i), item) for i, item in enumerate(dv.include)]
        if plan.tests.reliability is not None:
            checks += [
                (("tests", "reliability", "subscales", name, i), item)
                for name, items in plan.tests.reliability.subscales.items()
                for i, item in enumerate(items)
            ]
        for key_path, item in checks:
            if item not in known:
                raise ProtocolError(f"{at(*key_path)}: {item!r} is not one of {what} ({', '.join(known)})")
    if plan.apriori is not None:
        _check_apriori(plan, questionnaire.item_ids if dv.by == "statement" else None, at)
    if plan.factors.between.name == "knowledge":
        counts = protocol.survey.respondents.counts()
        for level in plan.factors.between.levels:
            if counts.get(level, 0) == 0:
                key = {"expert": "experts", "novice": "novices"}.get(level, level)
                raise ProtocolError(
                    f"{where('survey', 'respondents', key)}: 0 respondents, but the analysis plan "
                    f"{plan_path} compares {level} with the other group"
                )


def _check_apriori(plan: AnalysisPlan, items: list[str] | None, at: Callable[..., str]) -> None:
    """The plan's ``apriori`` section against the statements and the factors' levels."""
    if plan.apriori is None:
        return
    within, between = plan.factors.within, plan.factors.between
    if plan.apriori.ordinal is not None and len(within.levels) != 2:
        raise ProtocolError(
            f"{at('apriori', 'ordinal')}: the CLMM's simulated power takes a within factor with 2 levels, "
            f"{within.name} has {len(within.levels)}"
        )
    for item, assumption in plan.apriori.statements.items():
        if items is not None and item != "default" and item not in items:
            raise ProtocolError(
                f"{at('apriori', 'statements', item)}: not a statement of the questionnaire "
                f"(statements: {', '.join(items)}, or default)"
            )
        smallest = 1 / max(1, len(within.levels) - 1)
        if assumption.epsilon < smallest:
            raise ProtocolError(
                f"{at('apriori', 'statements', item, 'epsilon')}: must be at least 1/(k-1) = {smallest:.4g} "
                f"for {len(within.levels)} levels of {within.name}, got {assumption.epsilon}"
            )
        if assumption.means is None:
            continue
        if list(assumption.means) != list(within.levels) and set(assumption.means) != set(within.levels):
            raise ProtocolError(
                f"{at('apriori', 'statements', item, 'means')}: needs one entry per level of {within.name} "
                f"({', '.join(within.levels)}), got {', '.join(assumption.means)}"
            )
        for level, cells in assumption.means.items():
            if set(cells) != set(between.levels):
                raise ProtocolError(
                    f"{at('apriori', 'statements', item, 'means', level)}: needs one mean per level of "
                    f"{between.name} ({', '.join(between.levels)}), got {', '.join(cells) or 'none'}"
                )


def _check_levels(factor: Factor, values: dict[str, tuple[list[str], str]], at: str) -> None:
    if factor.name not in values:
        return
    known, what = values[factor.name]
    unknown = [level for level in factor.levels if level not in known]
    if unknown:
        raise ProtocolError(f"{at}: level {unknown[0]!r} of {factor.name} is not one of {what} ({', '.join(known)})")


def _key_at(path: Path, lines: dict[KeyPath, int], loc: KeyPath) -> str:
    """``file:line: key.path`` of a key, the line being the key's or its nearest parent's; no line if none has one."""
    line = _line(lines, loc)
    return f"{path}:{line}: {format_loc(loc)}" if line else f"{path}: {format_loc(loc)}"


def _line(lines: dict[KeyPath, int], loc: KeyPath) -> int | None:
    for end in range(len(loc), 0, -1):
        if loc[:end] in lines:
            return lines[loc[:end]]
    return None
