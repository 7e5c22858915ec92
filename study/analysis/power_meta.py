"""What ``study power`` records of a run in ``power.json`` and ``gaze_power.json``, as typed records.

``study power`` (:mod:`study.commands.power`) writes each record field by field, in its fields'
order, as an indented JSON mapping (``to_json``); :func:`study.analysis.files.load_power_settings` and
:func:`study.analysis.files.load_gaze_power` read them back as the same records, which the report's
planning sections read by attribute.
"""

from __future__ import annotations

from dataclasses import dataclass

from study._records import record_json


@dataclass(frozen=True)
class PilotSource:
    """The pilot run whose responses gave the effects (``study power --pilot RUN``)."""

    run: str
    """The pilot's run folder."""
    responses: str
    """Its survey stage's ``responses.csv``."""
    sha256: str
    """The responses' SHA-256 when ``study power`` read them (the report prints its first 12 digits
    beside the file)."""


@dataclass(frozen=True)
class OrdinalJobs:
    """Where the CLMM's chunks of simulated studies ran: the engine, the jobs and their time."""

    engine: dict[str, object]
    """The engine as the manifest records it (:attr:`study.train.jobs.JobRecorder.engine`; its keys differ by
    engine: ``kind`` always, then the local workers or the Dask scheduler's)."""
    jobs: int
    """The jobs that ran."""
    wall_s: float
    """Their wall-clock seconds, summed."""
    cpu_s: float
    """Their CPU seconds, summed."""
    workers: list[str]
    """The workers that ran them, sorted."""


@dataclass(frozen=True)
class PowerRecord:
    """``power.json``: the inputs and their SHA-256, the settings, the seconds taken, every output's SHA-256."""

    protocol: str
    """The protocol file (or the protocol's name)."""
    plan: str
    """The analysis plan's file."""
    plan_sha256: str
    """The plan's SHA-256 when ``study power`` ran (the report says where the plan changed since)."""
    statements: list[str]
    """The statements the plan analyses."""
    planned: dict[str, int]
    """The planned respondents per between level, in the plan's order."""
    alpha: float
    """The plan's significance level."""
    corrections: list[str]
    """The plan's corrections across the statements."""
    apriori: dict[str, object]
    """The plan's ``apriori`` section as used: a ``model_dump(mode="json")`` of
    :class:`study.analysis.apriori_plan.AprioriPower` (the pilot's effects in it, with ``--pilot``)."""
    seconds: float
    """The seconds ``study power`` took."""
    ordinal_jobs: OrdinalJobs | None
    """Where the CLMM's simulations ran; None where the plan asks for none (no ``apriori.ordinal``)."""
    pilot: PilotSource | None
    """The pilot the effects came from; None where they are the plan's."""
    outputs: dict[str, str]
    """Every other file of the folder by name, with its SHA-256 (``power.json`` changes whenever one does)."""

    def to_json(self) -> str:
        """The record as ``power.json``'s text: an indented JSON mapping, the fields in order."""
        return record_json(self)


@dataclass(frozen=True)
class GazePowerSettings:
    """``gaze_power.json``: how ``study power --gaze`` compared the gaze models over folds."""

    models: list[str]
    """The models compared, pairwise."""
    networks: bool
    """Whether networks were trained (else the figures are the baselines' and the oracle's)."""
    note: str
    """What was trained, as the outputs say it."""
    participants: list[int]
    """The simulated participants per experiment, the grid (``apriori.gaze.participants``)."""
    replications: int
    """Seeded groups simulated per count."""
    difference: float
    """The declared difference in test top-1 the participants needed are for."""
    target: float
    """The power sought."""
    alpha: float
    """The plan's significance level."""
    folds: int
    """The situation-grouped folds the models were evaluated on (``models.folds``)."""
    test: str
    """The test whose power is given (:data:`study.commands.gaze_power.TEST`)."""
    seed: int
    """The simulation's seed (derived from the protocol's, keys ``power``, ``gaze``)."""
    seconds: float
    """The seconds the sweep took."""

    def to_json(self) -> str:
        """The record as ``gaze_power.json``'s text: an indented JSON mapping, the fields in order."""
        return record_json(self)
