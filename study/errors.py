"""The two exception types a user can cause, defined once.

The command line turns either into one line on stderr and exit status 2;
anything else is a bug and keeps its traceback.
"""


class StudyError(Exception):
    """Base class for errors the user can act on."""


class ProtocolError(StudyError):
    """A protocol, questionnaire or analysis plan is malformed.

    The message names the file, the key path and what was expected, e.g.
    ``protocols/x.yaml:12: experiments.screen.window_sizes[1]: must be > 0, got -3``.
    """


class DataError(StudyError):
    """An input data file (recording, response CSV, form submission) is invalid.

    The message names the file and, where it applies, the line:
    ``data/p03.asc:18342: sample line has 3 columns, expected 4``.
    """
