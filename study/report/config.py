"""The report stage's configuration: the protocol's ``report`` section, and the slice the stage gets.

The report describes the whole study, so its slice holds every earlier
stage's slice besides its own options: the report reruns whenever anything it
shows could have changed, and it never needs the protocol object itself.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, NonNegativeFloat

from study._config import StrictModel
from study.analysis.config import AnalysisConfig
from study.dataset.config import DatasetConfig
from study.participants.config import ParticipantsConfig
from study.robot.config import RobotConfig
from study.schedule.config import ScheduleConfig
from study.survey.config import SurveyConfig
from study.train.config import TrainConfig


class Figure7Options(StrictModel):
    """The protocol's ``report.figure7``: which held-out moments the paper's Figure 7 shows."""

    moments: Annotated[int, Field(ge=0, le=12)] = Field(
        2,
        description="Moments per experiment, chosen from the best network's held-out test windows: predicted "
        "correctly, most participants agreeing, from different situations (the paper shows 2; 0 leaves the "
        "figure out).",
    )
    times: dict[Literal["screen", "vr"], list[NonNegativeFloat]] = Field(
        default_factory=dict,
        description="Explicit times in seconds per experiment instead (the paper's: screen [22, 113], vr [68, 340]); "
        "each shows the held-out window nearest to it, correct or not.",
    )


class ReportOptions(StrictModel):
    """The protocol's ``report`` section: what the report shows."""

    title: str | None = Field(None, description="Page title (default: the protocol's description, else its name).")
    error_bars: Literal["ci95", "se", "sd"] = Field(
        "ci95",
        description="Error bars of the questionnaire point plots: the 95% confidence interval of the mean "
        "(t-based, the default), the standard error, or the standard deviation (as Table 2 reports).",
    )
    figure7: Figure7Options = Field(
        default_factory=Figure7Options,
        description="The paper's Figure 7: frames of the clip with the participants' gaze (red circles) and the "
        "best network's choice (a white star), on held-out test windows only.",
    )


class StudyFacts(StrictModel):
    """Who the study is: the protocol's name, description, seed and file."""

    name: str
    description: str = ""
    seed: int
    # A path in a slice is hashed by content: the report reruns when the protocol text does.
    source: Path | None = Field(None, description="The protocol file, shown in full in the report.")


class ReportConfig(StrictModel):
    """The report stage's slice: its options, the study's facts and every earlier stage's slice."""

    options: ReportOptions
    study: StudyFacts
    schedule: ScheduleConfig
    participants: ParticipantsConfig
    dataset: DatasetConfig
    train: TrainConfig
    robot: RobotConfig
    survey: SurveyConfig
    analysis: AnalysisConfig
    preregistration: Path | None = Field(
        None, description="The prereg.json the study was registered under (the protocol's preregistration)."
    )
    preregistration_sha256: str | None = Field(
        None, description="Or only the hash of its settings (`preregistration: sha256:<hex>`)."
    )
    # Hashed by content, as every path of a slice: the report reruns after each `study power`.
    power: Path | None = Field(
        None,
        description="The power.json `study power` wrote into the run (runs/<name>/power/), where it has run: the "
        "report shows a pilot's effects and the gaze models' power from its folder.",
    )

    def experiments(self) -> list[str]:
        """The configured experiments' names, screen first."""
        return self.schedule.names()
