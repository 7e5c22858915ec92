"""Writing folders so that a crash never leaves one half-written, nor replaces what the tool did not write."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from study.errors import StudyError

MARKER = ".study-output"
"""The file in an output folder that says which command wrote it (so that command may replace it)."""


def replace_dir(new: Path, target: Path) -> None:
    """Move folder ``new`` to ``target``, replacing an older ``target`` as atomically as a file system allows."""
    old = target.parent / f".{target.name}.old"
    shutil.rmtree(old, ignore_errors=True)
    if target.exists():
        os.replace(target, old)
    os.replace(new, target)
    shutil.rmtree(old, ignore_errors=True)


def check_output_dir(target: Path, writer: str, *, force: bool = False) -> Path:
    """The absolute output folder ``target``, once replacing it loses nothing the tool did not write.

    A folder may be replaced when it does not exist, is empty, or holds the
    :data:`MARKER` of ``writer`` (an earlier run of the same command); any
    other folder only with ``force``. A file, the current folder or one of
    its parents are never replaced.

    Parameters
    ----------
    target : Path
        The folder the user named (``-o``).
    writer : str
        The command, as the marker and the message name it (``study forms``).
    force : bool
        Replace a folder with other content (the user's ``--force``).

    Returns
    -------
    Path
        ``target`` made absolute (``-o .`` names the current folder by its name).

    Raises
    ------
    StudyError
        One line naming the folder and why it is kept.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (folder / "notes.txt").write_text("mine")
    >>> check_output_dir(folder, "study forms")
    Traceback (most recent call last):
    ...
    study.errors.StudyError: ...: holds files that study forms did not write (notes.txt); ...
    """
    target = Path(target).expanduser().absolute()
    resolved = target.resolve()
    here = Path.cwd().resolve()
    if resolved == here or resolved in here.parents:
        raise StudyError(f"{target}: is the current folder or holds it; name a folder of its own for {writer}")
    if target.is_symlink() or (target.exists() and not target.is_dir()):
        raise StudyError(f"{target}: is a file, not a folder; {writer} writes a folder (nothing was changed)")
    if not target.is_dir():
        return resolved
    entries = sorted(entry.name for entry in target.iterdir())
    if not entries or force:
        return resolved
    try:
        owner = (target / MARKER).read_text(encoding="utf-8").strip()
    except OSError:
        owner = None
    if owner == writer:
        return resolved
    shown = ", ".join(entries[:3]) + (f" and {len(entries) - 3} more" if len(entries) > 3 else "")
    raise StudyError(
        f"{target}: holds files that {writer} did not write ({shown}); name a new or empty folder, "
        "or pass --force to replace it (nothing was changed)"
    )


def check_output_file(target: Path, writer: str, first_line: str, *, force: bool = False) -> Path:
    """The absolute output file ``target``, once replacing it loses nothing the tool did not write.

    An existing file may be replaced when its first line starts with
    ``first_line`` (the header an earlier run of ``writer`` wrote), any other
    file only with ``force``; a folder never.

    Raises
    ------
    StudyError
        One line naming the path and why it is kept.
    """
    target = Path(target).expanduser().absolute()
    if target.is_dir():
        raise StudyError(f"{target}: is a folder; give {writer} a file name (e.g. {target / 'responses.csv'})")
    if not target.exists() or force:
        return target
    try:
        with open(target, encoding="utf-8-sig", errors="replace") as handle:
            head = handle.readline(len(first_line) + 1)
    except OSError:
        head = ""
    if head.startswith(first_line):
        return target
    raise StudyError(
        f"{target}: exists and is not an earlier output of {writer}; name a new file, or pass --force to "
        "replace it (nothing was changed)"
    )


@contextmanager
def atomic_dir(target: Path, marker: str | None = None) -> Iterator[Path]:
    """A temporary sibling folder that replaces ``target`` when the block succeeds.

    On an exception the temporary folder is removed and ``target`` is left as it
    was. The folder is a sibling so that relative links inside it stay valid
    after the rename. With ``marker``, the folder gets a :data:`MARKER` file
    naming the command that wrote it (see :func:`check_output_dir`).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> target = pathlib.Path(tempfile.mkdtemp()) / "forms"
    >>> with atomic_dir(target) as folder:
    ...     _ = (folder / "a.html").write_text("<p>a</p>")
    >>> sorted(p.name for p in target.iterdir())
    ['a.html']
    """
    # Absolute: `-o .` has no name of its own to make a sibling from.
    target = Path(target).absolute()
    target.parent.mkdir(parents=True, exist_ok=True)
    temporary = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        if marker is not None:
            (temporary / MARKER).write_text(marker + "\n", encoding="utf-8")
        yield temporary
    except BaseException:
        shutil.rmtree(temporary, ignore_errors=True)
        raise
    replace_dir(temporary, target)
