"""Writing folders so that a crash never leaves one half-written."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def replace_dir(new: Path, target: Path) -> None:
    """Move folder ``new`` to ``target``, replacing an older ``target`` as atomically as a file system allows."""
    old = target.parent / f".{target.name}.old"
    shutil.rmtree(old, ignore_errors=True)
    if target.exists():
        os.replace(target, old)
    os.replace(new, target)
    shutil.rmtree(old, ignore_errors=True)


@contextmanager
def atomic_dir(target: Path) -> Iterator[Path]:
    """A temporary sibling folder that replaces ``target`` when the block succeeds.

    On an exception the temporary folder is removed and ``target`` is left as it
    was. The folder is a sibling so that relative links inside it stay valid
    after the rename.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> target = pathlib.Path(tempfile.mkdtemp()) / "forms"
    >>> with atomic_dir(target) as folder:
    ...     _ = (folder / "a.html").write_text("<p>a</p>")
    >>> sorted(p.name for p in target.iterdir())
    ['a.html']
    """
    target.parent.mkdir(parents=True, exist_ok=True)
    temporary = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        yield temporary
    except BaseException:
        shutil.rmtree(temporary, ignore_errors=True)
        raise
    replace_dir(temporary, target)
