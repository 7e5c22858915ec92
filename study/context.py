"""What every stage shares: the context it runs in and the declaration of the files it publishes.

A stage is ``study/<stage>/stage.py: run(config, ctx) -> str``: a function of
its typed slice of the protocol (``config``) and of the folders its upstream
stages completed (``ctx.inputs``), writing only into ``ctx.output`` and
returning one summary line. Each stage declares what it writes in
``study/<stage>/files.py`` as a tuple of :class:`Published`, with the loaders
that downstream stages and the report use, so that no stage spells another
stage's file names.
"""

from __future__ import annotations

import fnmatch
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from study._manifest import MANIFEST
from study.progress import Progress


@dataclass(frozen=True)
class StageContext:
    """What a stage function gets besides its configuration.

    Attributes
    ----------
    stage : str
        The stage's name.
    seed : int
        This stage's seed, derived from the protocol seed and the stage name;
        derive further generators with :func:`study.seeds.make_rng`.
    inputs : Mapping[str, Path]
        The completed output folder of each upstream stage, by stage name.
    output : Path
        The (temporary) folder to write into; it exists and is empty.
    progress : Progress
        Progress bars for long steps.
    protocol_name : str
        The protocol's ``name`` (written into provenance records).
    run_dir : Path or None
        The run's folder (``runs/<protocol name>/``), for what lives outside
        every stage folder (the web survey's database). The runner always sets
        it; a stage called on its own (a test) may leave it out.
    """

    stage: str
    seed: int
    inputs: Mapping[str, Path]
    output: Path
    progress: Progress
    protocol_name: str
    run_dir: Path | None = None


@dataclass(frozen=True)
class Published:
    """One kind of file a stage writes into its folder.

    Attributes
    ----------
    pattern : str
        The path relative to the stage folder, with ``<e>`` for an experiment
        name, ``<m>`` for a window size and other ``<...>`` placeholders for
        one path component (``<e>/features.npy``, ``<e>_w<m>.npz``).
    description : str
        What the file holds, in a sentence (docs/architecture.md lists them).
    optional : bool
        True when some protocols do not produce it (an extra the plan asks for).
    """

    pattern: str
    description: str
    optional: bool = False

    def matches(self, relative: str) -> bool:
        """Whether a file's path relative to the stage folder is one of these files.

        Examples
        --------
        >>> Published("<e>/raw/", "").matches("vr/raw/P01.csv"), Published("<e>_w<m>.npz", "").matches("vr/x.npz")
        (True, False)
        """
        # Compared component by component: a placeholder stands for one path component.
        want = re.sub(r"<[^>]+>", "*", self.pattern).rstrip("/").split("/")
        have = relative.split("/")
        if self.pattern.endswith("/"):
            if len(have) <= len(want):
                return False
            have = have[: len(want)]
        elif len(have) != len(want):
            return False
        return all(fnmatch.fnmatchcase(h, w) for h, w in zip(have, want, strict=True))


def _files(folder: Path) -> list[str]:
    """Every file under ``folder`` but the manifest, as sorted paths relative to it."""
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file() and p.name != MANIFEST)


def undeclared_files(folder: Path, published: tuple[Published, ...] | list[Published]) -> list[str]:
    """Files under a stage folder that none of its :class:`Published` entries describes (the manifest aside)."""
    return [n for n in _files(folder) if not any(f.matches(n) for f in published)]


def missing_files(folder: Path, published: tuple[Published, ...] | list[Published]) -> list[str]:
    """Patterns of non-optional :class:`Published` entries that no file under ``folder`` matches."""
    names = _files(folder)
    return [f.pattern for f in published if not f.optional and not any(f.matches(n) for n in names)]
