"""The study files that ship with the package: the protocols, the questionnaire and the analysis plan.

The repository keeps them where a researcher edits them (``protocols/``,
``questionnaires/``, ``analysis/`` beside ``study/``). A wheel carries them as
package data under ``study/bundled/<kind>/`` (``pyproject.toml`` maps the
packages ``study.bundled.<kind>`` onto those folders, so git holds each file
once). This module is the one place that knows both layouts: an installed
package reads its own copy, a checkout (run in place or installed with
``pip install -e .``) reads the repository's folders.

Paths are plain files on disk, not :mod:`importlib.resources` traversables: a
protocol records the absolute path of its questionnaire and plan, and the
stages hash and reopen them by that path.
"""

from __future__ import annotations

from pathlib import Path

from study.errors import StudyError

KINDS: tuple[str, ...] = ("protocols", "questionnaires", "analysis")
"""The kinds of bundled file, each a folder of YAML files."""

_PACKAGE = Path(__file__).resolve().parent


def bundled_dir(kind: str) -> Path:
    """The folder that holds the bundled files of one kind.

    Parameters
    ----------
    kind : str
        One of :data:`KINDS`.

    Returns
    -------
    Path
        ``study/bundled/<kind>`` in an installed wheel, ``<checkout>/<kind>`` in
        a source checkout. The path is returned even when neither exists (a
        broken install), so that a default built from it fails where it is
        used, with the path in the message.

    Examples
    --------
    >>> bundled_dir("protocols").name
    'protocols'
    """
    if kind not in KINDS:
        raise ValueError(f"unknown kind of bundled file {kind!r}; expected one of {', '.join(KINDS)}")
    installed = _PACKAGE / "bundled" / kind
    checkout = _PACKAGE.parent / kind
    # A wheel has study/bundled/; a checkout has the folders beside study/ and no bundled/ at all.
    if not installed.is_dir() and checkout.is_dir() and (_PACKAGE.parent / "pyproject.toml").is_file():
        return checkout
    return installed


def bundled(kind: str, name: str) -> Path:
    """The path of one bundled file.

    Parameters
    ----------
    kind : str
        One of :data:`KINDS`.
    name : str
        The file's name in that folder, e.g. ``"demo.yaml"``.

    Returns
    -------
    Path
        An existing file.

    Raises
    ------
    StudyError
        When the file is not among the bundled ones; the message lists those there are.

    Examples
    --------
    >>> bundled("analysis", "paper.yaml").is_file()
    True
    """
    path = bundled_dir(kind) / name
    if not path.is_file():
        present = ", ".join(p.name for p in sorted(bundled_dir(kind).glob("*.yaml"))) or "none"
        raise StudyError(f"no bundled {kind} file {name!r} (bundled: {present}) in {bundled_dir(kind)}")
    return path


def bundled_protocols() -> dict[str, Path]:
    """The bundled protocols by design name (``"demo"``, ``"paper"``).

    Examples
    --------
    >>> sorted(bundled_protocols())
    ['demo', 'paper', 'paper-with-baseline']
    """
    return {path.stem: path for path in sorted(bundled_dir("protocols").glob("*.yaml"))}


PAPER_PLAN: Path = bundled_dir("analysis") / "paper.yaml"
"""The paper's analysis plan: the default of ``analysis.plan``."""

DEFAULT_QUESTIONNAIRE: Path = bundled_dir("questionnaires") / "nao_gaze_evaluation.yaml"
"""The paper's questionnaire (Table 1): the default of ``survey.questionnaire``."""
