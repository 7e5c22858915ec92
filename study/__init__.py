"""study: run a whole human-robot-interaction gaze study from one YAML protocol.

The stages (schedule, participants, dataset, train, robot, survey, analysis,
report) are plain functions of their slice of the protocol and of the files the
stages before them wrote; :mod:`study.runner` wires them together.
"""

__version__ = "0.1.0"
