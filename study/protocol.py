"""The protocol: one YAML file that describes a whole gaze study.

:func:`load_protocol` reads and validates a protocol. Every problem a user can
cause is reported as one :class:`~study.errors.ProtocolError` line that names
the file, the line, the key path and what was expected::

    protocols/x.yaml:14: experiments.screen.window_sizes[1]: must be > 0, got -3

Relative paths inside a protocol resolve against the protocol file's folder.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from pydantic import Field, PrivateAttr, model_validator

from study._config import RelativePath, StrictModel
from study._yaml import load_yaml_model
from study.analysis.config import AnalysisConfig
from study.dataset.config import WindowSizes
from study.ingest.config import ScreenIngestConfig, VRIngestConfig
from study.participants.config import ScreenParticipantsConfig, VRParticipantsConfig
from study.report.config import ReportOptions
from study.robot.config import RobotConfig
from study.schedule.config import ScreenScheduleConfig, VRScheduleConfig
from study.survey.config import SurveyConfig
from study.train.config import TrainConfig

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
    paths: Paths = Field(default_factory=dict, json_schema_extra={"hashed": False})
    experiments: Experiments
    models: TrainConfig = Field(default_factory=dict)
    robot: RobotConfig = Field(default_factory=dict)
    survey: SurveyConfig = Field(default_factory=dict)
    analysis: AnalysisConfig = Field(default_factory=dict)
    report: ReportOptions = Field(default_factory=dict)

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
    protocol = load_yaml_model(path, Protocol, context={"base_dir": path.resolve().parent})
    protocol._source = path.resolve()
    return protocol
