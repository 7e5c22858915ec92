"""The protocol: one YAML file that describes a whole gaze study.

:func:`load_protocol` reads and validates a protocol. Every problem a user can
cause is reported as one :class:`~study.errors.ProtocolError` line that names
the file, the line, the key path and what was expected::

    protocols/x.yaml:14: experiments.screen.window_sizes[1]: must be > 0, got -3

Relative paths inside a protocol resolve against the protocol file's folder.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import yaml
from pydantic import Field, PositiveInt, PrivateAttr, ValidationError, model_validator

from study._config import RelativePath, StrictModel
from study.analysis.config import AnalysisConfig
from study.errors import ProtocolError
from study.ingest.config import ScreenIngestConfig, VRIngestConfig
from study.models.config import ModelsConfig
from study.participants.config import ScreenParticipantsConfig, VRParticipantsConfig
from study.report.config import ReportConfig
from study.robot.config import RobotConfig
from study.schedule.config import ScreenScheduleConfig, VRScheduleConfig
from study.survey.config import SurveyConfig

WindowSizes = Annotated[list[PositiveInt], Field(min_length=1)]


# Sections default to an empty mapping, not to an instance: validating the
# mapping (validate_default) passes the protocol's folder to the path fields in
# it, so a left-out section still resolves its paths against the protocol file.


class ScreenExperiment(StrictModel):
    """The screen (2D animation) experiment with an EyeLink eye tracker."""

    schedule: ScreenScheduleConfig = Field(default_factory=dict)
    participants: ScreenParticipantsConfig = Field(default_factory=dict)
    ingest: ScreenIngestConfig = Field(default_factory=dict)
    window_sizes: WindowSizes = Field(
        default_factory=lambda: [12, 24, 48],
        description="Frames per training window: 0.5, 1 and 2 s at 24 fps, as in the paper.",
    )


class VRExperiment(StrictModel):
    """The VR (3D animation) experiment with an Oculus Quest headset."""

    schedule: VRScheduleConfig = Field(default_factory=dict)
    participants: VRParticipantsConfig = Field(default_factory=dict)
    ingest: VRIngestConfig = Field(default_factory=dict)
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
    def _at_least_one(self) -> "Experiments":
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
    paths: Paths = Field(default_factory=dict, json_schema_extra={"hashed": False})
    experiments: Experiments
    models: ModelsConfig = Field(default_factory=dict)
    robot: RobotConfig = Field(default_factory=dict)
    survey: SurveyConfig = Field(default_factory=dict)
    analysis: AnalysisConfig = Field(default_factory=dict)
    report: ReportConfig = Field(default_factory=dict)

    # Not part of the schema (and so never hashed): where the protocol was read from.
    _source: Path | None = PrivateAttr(default=None)

    @property
    def source(self) -> Path | None:
        """The protocol file this protocol was read from, if any."""
        return self._source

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
        malformed YAML, an unknown key, a wrong type or an impossible value.

    Examples
    --------
    >>> protocol = load_protocol("protocols/demo.yaml")  # doctest: +SKIP
    >>> protocol.experiments.screen.window_sizes  # doctest: +SKIP
    [12, 24]
    """
    path = Path(path)
    data, lines = read_yaml_mapping(path)
    try:
        protocol = Protocol.model_validate(data, context={"base_dir": path.resolve().parent})
    except ValidationError as error:
        raise ProtocolError(format_validation_error(path, error, lines)) from None
    protocol._source = path.resolve()
    return protocol


def read_yaml_mapping(path: Path) -> tuple[dict[str, Any], dict[tuple, int]]:
    """Read a YAML file that must hold a mapping.

    Returns the data and a map from key path (a tuple of keys and list indices)
    to the 1-based line where that value starts, for error messages.

    Raises
    ------
    ProtocolError
        If the file is missing, is not valid YAML or is not a mapping.
    """
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ProtocolError(f"{path}: file not found") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as error:
        raise ProtocolError(f"{path}: cannot read: {error}") from None
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise ProtocolError(f"{path}{where}: malformed YAML: {problem}") from None
    if not isinstance(data, dict):
        raise ProtocolError(f"{path}: expected a mapping of keys at the top level, got {type(data).__name__}")
    lines: dict[tuple, int] = {}
    _collect_lines(node, (), lines)
    return data, lines


def _collect_lines(node: yaml.Node | None, key: tuple, lines: dict[tuple, int]) -> None:
    if node is None:
        return
    lines[key] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            child = key + (_scalar(key_node),)
            _collect_lines(value_node, child, lines)
            lines[child] = key_node.start_mark.line + 1
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            _collect_lines(item, key + (index,), lines)


def _scalar(node: yaml.Node) -> Any:
    value = yaml.safe_load(yaml.serialize(node)) if isinstance(node, yaml.ScalarNode) else node.value
    return value


def format_validation_error(path: Path, error: ValidationError, lines: dict[tuple, int]) -> str:
    """One line for the first error of a pydantic ValidationError.

    ``file:line: key.path[index]: what was expected, got value`` with a count of
    further errors, if any.
    """
    errors = error.errors(include_url=False)
    first = errors[0]
    loc = _user_loc(first["loc"])
    line = _line_for(loc, lines)
    where = f"{path}:{line}" if line else f"{path}"
    key = format_loc(loc)
    message = _describe(first)
    more = f" (and {len(errors) - 1} more problem{'s' if len(errors) > 2 else ''})" if len(errors) > 1 else ""
    return f"{where}: {key + ': ' if key else ''}{message}{more}"


def _user_loc(loc: tuple) -> tuple:
    # pydantic inserts the tag of a union member ("ScreenExperiment", "int") and
    # validator names into loc; the user only knows their own keys.
    return tuple(part for part in loc if not (isinstance(part, str) and (part[:1].isupper() or "[" in part or part in {"function-after", "function-plain", "constrained-str"})))


def format_loc(loc: tuple) -> str:
    """``('experiments', 'screen', 'window_sizes', 1)`` -> ``experiments.screen.window_sizes[1]``."""
    text = ""
    for part in loc:
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            text += f".{part}" if text else str(part)
    return text


def _line_for(loc: tuple, lines: dict[tuple, int]) -> int | None:
    for end in range(len(loc), -1, -1):
        if loc[:end] in lines:
            return lines[loc[:end]]
    return None


_EXPECTED = {
    "int_type": "must be an integer",
    "int_parsing": "must be an integer",
    "int_from_float": "must be a whole number",
    "float_type": "must be a number",
    "float_parsing": "must be a number",
    "bool_type": "must be true or false",
    "bool_parsing": "must be true or false",
    "string_type": "must be a string",
    "list_type": "must be a list",
    "dict_type": "must be a mapping of keys",
    "model_type": "must be a mapping of keys",
    "model_attributes_type": "must be a mapping of keys",
    "missing": "required key is missing",
    "extra_forbidden": "unknown key",
    "path_type": "must be a path",
}


def _describe(error: dict[str, Any]) -> str:
    kind = error["type"]
    ctx = error.get("ctx") or {}
    got = error.get("input")
    if kind == "extra_forbidden":
        return "unknown key"
    if kind == "missing":
        return "required key is missing"
    if kind in {"greater_than", "greater_than_equal", "less_than", "less_than_equal"}:
        op = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}[kind]
        bound = ctx.get({"greater_than": "gt", "greater_than_equal": "ge", "less_than": "lt", "less_than_equal": "le"}[kind])
        # An integer bound comes from an integer field (PositiveInt); a float field has 0.0.
        if kind == "greater_than" and bound == 0:
            message = "must be a positive integer" if isinstance(bound, int) else "must be a positive number"
        else:
            message = f"must be {op} {bound}"
    elif kind == "literal_error":
        message = f"must be one of {ctx.get('expected')}"
    elif kind == "string_pattern_mismatch":
        message = f"must match the pattern {ctx.get('pattern')}"
    elif kind in {"too_short", "too_long"}:
        message = error["msg"].replace("List", "list").replace("Value", "value")
    elif kind == "value_error":
        message = str(ctx.get("error", error["msg"]))
    elif kind in _EXPECTED:
        message = _EXPECTED[kind]
    else:
        message = error["msg"][:1].lower() + error["msg"][1:]
    if isinstance(got, (dict, list)) or got is None:
        return message
    return f"{message}, got {_short(got)}"


def _short(value: Any) -> str:
    text = repr(value) if isinstance(value, str) else str(value)
    return text if len(text) <= 60 else text[:57] + "..."

