"""Printable per-respondent forms and their manifest (``study forms PROTOCOL``).

One self-contained HTML file per respondent code (styles inlined, no script, no
CDN; print CSS puts each video on its own page), showing the respondent's video
order as 'Video 1', 'Video 2' and each video's statements in their order, and
``manifest.csv``: code, planned group, sequence, the condition and blinded file
of each video position, and the statement order of each.
"""

from __future__ import annotations

import base64
import os
from collections.abc import Mapping, Sequence
from functools import lru_cache
from pathlib import Path

import jinja2
import pandas as pd

from study.robot.files import Video
from study.survey.counterbalance import Assignment
from study.survey.instrument import Questionnaire


@lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    """The jinja2 environment of the survey's templates (``study/survey/templates``)."""
    return jinja2.Environment(
        loader=jinja2.PackageLoader("study.survey", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"], default_for_string=True, default=True),
        undefined=jinja2.StrictUndefined,
        trim_blocks=False,
        lstrip_blocks=False,
    )


def render(template: str, **context: object) -> str:
    """Render one of the survey's templates."""
    return environment().get_template(template).render(**context)


def manifest_table(assignments: Sequence[Assignment], videos: Mapping[str, Video] | None) -> pd.DataFrame:
    """The manifest: one row per respondent code.

    Columns ``code, group, slot, sequence, form``, then per video position
    ``p``: ``video_p_model``, ``video_p_file`` (the blinded name, empty without
    videos) and ``video_p_statements`` (item ids in the order shown, separated
    by spaces).
    """
    records = []
    for a in assignments:
        record: dict[str, object] = {
            "code": a.code,
            "group": a.group,
            "slot": a.slot,
            "sequence": a.sequence,
            "form": f"{a.code}.html",
        }
        for position, (condition, order) in enumerate(zip(a.conditions, a.permutations, strict=True), start=1):
            record[f"video_{position}_model"] = condition
            record[f"video_{position}_file"] = videos[condition].name if videos else ""
            record[f"video_{position}_statements"] = " ".join(order)
        records.append(record)
    return pd.DataFrame.from_records(records)


def write_forms(
    output: Path,
    questionnaire: Questionnaire,
    assignments: Sequence[Assignment],
    videos: Mapping[str, Video] | None,
    embed_videos: bool = False,
    manifest: Path | None = None,
) -> list[Path]:
    """Write ``<code>.html`` for every assignment into ``output`` and the manifest CSV.

    Parameters
    ----------
    output : Path
        Folder for the forms (created).
    questionnaire : Questionnaire
        The instrument.
    assignments : sequence of Assignment
        The planned assignments.
    videos : mapping of str to Video, or None
        The robot stage's videos by condition; without them the forms say that
        the researcher shows each video.
    embed_videos : bool
        Embed the videos as data URIs (large) instead of linking to their files.
    manifest : Path, optional
        Where the manifest goes (default: ``output / "manifest.csv"``).

    Returns
    -------
    list of Path
        The forms written.
    """
    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    sources = _video_sources(output, videos, embed_videos)
    written = []
    for assignment in assignments:
        shown = zip(assignment.conditions, assignment.permutations, strict=True)
        sections = [
            {"position": position, "order": order, "src": sources.get(condition)}
            for position, (condition, order) in enumerate(shown, start=1)
        ]
        html = render("form.html.j2", questionnaire=questionnaire, code=assignment.code, videos=sections)
        path = output / f"{assignment.code}.html"
        path.write_text(html, encoding="utf-8")
        written.append(path)
    manifest_table(assignments, videos).to_csv(manifest or output / "manifest.csv", index=False)
    return written


def _video_sources(output: Path, videos: Mapping[str, Video] | None, embed: bool) -> dict[str, str]:
    if not videos:
        return {}
    if embed:
        return {
            c: "data:video/mp4;base64," + base64.b64encode(v.path.read_bytes()).decode("ascii")
            for c, v in videos.items()
        }
    # A relative link keeps the run folder movable as a whole.
    return {c: Path(os.path.relpath(v.path.resolve(), output.resolve())).as_posix() for c, v in videos.items()}
