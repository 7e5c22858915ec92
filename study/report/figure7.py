"""The paper's Figure 7: frames of the clip with the participants' gaze and the model's choice, on held-out data.

Section 4.3 of the paper shows, for each experiment, frames "with accurate/correct
predictions (based on the test data)": a small red circle at each participant's gaze
and a small white star where the model says to look. Here the moments are chosen
from the train stage's ``predictions/<e>.csv`` (:func:`choose_moments`), whose every
row is a window of a fold's test situations, so no moment shows a frame the network
that answered it trained on. Each moment is drawn (:func:`draw_moment`) on the
stimulus frame: the screen clip scaled to the display's pixels, where the tracker
reports gaze and the areas of interest are; the VR clip's front 180 x 90 degrees of
its equirectangular picture, turned towards the predicted person where they stand
further out. Without a rendered clip (``stimuli.render: false``) the areas of
interest are outlined on a plain background instead.

:func:`add_figure7` writes the PNGs into the report's assets and puts them, with
their captions, into the models section.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from PIL import Image, ImageDraw

from study.errors import DataError
from study.participants.files import load_gaze, load_labels
from study.report.config import Figure7Options, ReportConfig
from study.report.sections import Section, experiment_title, read
from study.schedule.files import load_meta
from study.schedule.targets import TargetTracks
from study.stimuli.files import load_aois, load_clip_meta, load_frame
from study.train.files import load_metrics, load_predictions, predictions_file

__all__ = [
    "Moment",
    "View",
    "add_figure7",
    "choose_moments",
    "draw_moment",
    "held_out",
    "screen_view",
    "vr_centre",
    "vr_view",
]

FIGURE_WIDTH_PX = 960
"""Width of each figure (the display, or the VR crop, scaled to it)."""
DOT = (255, 0, 0)
"""The participants' gaze: small red circles (the paper's)."""
STAR = (255, 255, 255)
"""The model's choice: a small white star (the paper's)."""
OUTLINE = (0, 0, 0)
BACKGROUND = (48, 52, 58)
"""The plain background where the clip was not rendered."""
AOI_OUTLINE = (200, 205, 212)
DOT_RADIUS_PX = 6
STAR_RADIUS_PX = 13
VR_SPAN_DEG = (180.0, 90.0)
"""The VR figure's field: yaw and pitch spans of the crop of the equirectangular picture."""
VR_MARGIN_DEG = 10.0
"""How far inside the crop's edge the predicted person is kept (the crop turns with them)."""
ARCHITECTURE_NAMES = {"lstm": "LSTM", "transformer": "Transformer"}


@dataclass(frozen=True)
class View:
    """How a figure's pixels map to the data's coordinates.

    Screen: ``(x, y)`` display pixels scaled by ``scale``. VR: ``(yaw, pitch)``
    degrees (yaw positive right, pitch positive down, as the headset and the
    areas of interest give them) in a window of ``span_deg`` centred on
    ``centre_deg``.

    Attributes
    ----------
    kind : {"screen", "vr"}
    size_px : (int, int)
        The figure's width and height.
    scale : float
        Screen: figure pixels per display pixel.
    centre_deg, span_deg : (float, float)
        VR: the crop's centre and its yaw and pitch spans.
    """

    kind: str
    size_px: tuple[int, int]
    scale: float = 1.0
    centre_deg: tuple[float, float] = (0.0, 0.0)
    span_deg: tuple[float, float] = VR_SPAN_DEG

    def to_pixels(self, points: np.ndarray) -> np.ndarray:
        """Figure pixels (..., 2) of data points (..., 2); NaN stays NaN.

        Examples
        --------
        >>> vr_view().to_pixels(np.array([[0.0, 0.0], [90.0, -45.0]])).tolist()
        [[480.0, 240.0], [960.0, 0.0]]
        """
        points = np.asarray(points, dtype=np.float64)
        if self.kind == "screen":
            return points * self.scale
        width, height = self.size_px
        yaw = (points[..., 0] - self.centre_deg[0] + 180.0) % 360.0 - 180.0  # the crop may cross yaw 180
        x = (yaw + self.span_deg[0] / 2) * width / self.span_deg[0]
        y = (points[..., 1] - self.centre_deg[1] + self.span_deg[1] / 2) * height / self.span_deg[1]
        return np.stack([x, y], axis=-1)

    def inside(self, pixels: np.ndarray) -> np.ndarray:
        """Which figure pixels (..., 2) fall on the figure."""
        width, height = self.size_px
        x, y = pixels[..., 0], pixels[..., 1]
        return np.isfinite(x) & np.isfinite(y) & (x >= 0) & (x < width) & (y >= 0) & (y < height)

    def background(self, frame: np.ndarray | None) -> Image.Image:
        """The stimulus frame as this view shows it, or a plain background without one.

        Screen: the video frame scaled to the display's aspect and the figure's
        size. VR: the crop of the equirectangular frame (360 x 180 degrees,
        yaw 0 in the middle column, the top row straight up), scaled.
        """
        if frame is None:
            return Image.new("RGB", self.size_px, BACKGROUND)
        if self.kind == "screen":
            return Image.fromarray(frame).resize(self.size_px, Image.Resampling.BILINEAR)
        height_v, width_v = frame.shape[:2]
        # Column c of the picture is at yaw (c + 0.5) * 360 / W - 180: sample the crop's columns and rows there.
        n_cols = max(1, round(width_v * self.span_deg[0] / 360.0))
        n_rows = max(1, round(height_v * self.span_deg[1] / 180.0))
        yaw = self.centre_deg[0] - self.span_deg[0] / 2 + (np.arange(n_cols) + 0.5) * self.span_deg[0] / n_cols
        pitch = self.centre_deg[1] - self.span_deg[1] / 2 + (np.arange(n_rows) + 0.5) * self.span_deg[1] / n_rows
        cols = np.floor((yaw + 180.0) % 360.0 * width_v / 360.0).astype(np.int64) % width_v
        rows = np.clip(np.floor((pitch + 90.0) * height_v / 180.0).astype(np.int64), 0, height_v - 1)
        crop = np.ascontiguousarray(frame[rows][:, cols])
        return Image.fromarray(crop).resize(self.size_px, Image.Resampling.BILINEAR)


def screen_view(display_px: tuple[int, int], width_px: int = FIGURE_WIDTH_PX) -> View:
    """The view of the screen clip: the display (``width, height`` pixels) scaled to ``width_px``.

    Examples
    --------
    >>> screen_view((1920, 1080)).size_px
    (960, 540)
    """
    scale = width_px / display_px[0]
    return View("screen", (int(width_px), max(1, round(display_px[1] * scale))), scale=scale)


def vr_view(centre_yaw_deg: float = 0.0, width_px: int = FIGURE_WIDTH_PX) -> View:
    """The view of the VR clip: 180 x 90 degrees around ``centre_yaw_deg`` at eye level."""
    return View("vr", (int(width_px), int(width_px) // 2), centre_deg=(float(centre_yaw_deg), 0.0))


def vr_centre(star_yaw_deg: float | None) -> float:
    """The VR crop's centre yaw: straight ahead, turned just enough to keep the predicted person inside.

    Examples
    --------
    >>> vr_centre(30.0), vr_centre(95.0), vr_centre(-120.0), vr_centre(None)
    (0.0, 15.0, -40.0, 0.0)
    """
    if star_yaw_deg is None or not math.isfinite(star_yaw_deg):
        return 0.0
    reach = VR_SPAN_DEG[0] / 2 - VR_MARGIN_DEG
    return float(np.clip(0.0, star_yaw_deg - reach, star_yaw_deg + reach))


def _star(centre: np.ndarray, radius: float) -> list[tuple[float, float]]:
    """A five-pointed star's corners, a point up."""
    points = []
    for k in range(10):
        r = radius if k % 2 == 0 else radius * 0.45
        angle = -math.pi / 2 + k * math.pi / 5
        points.append((float(centre[0] + r * math.cos(angle)), float(centre[1] + r * math.sin(angle))))
    return points


def draw_moment(
    view: View,
    frame: np.ndarray | None,
    gaze: np.ndarray,
    star: np.ndarray | None,
    outlines: Sequence[tuple[str, np.ndarray]] = (),
) -> Image.Image:
    """One moment of Figure 7: the stimulus, a red circle per participant's gaze, a white star at the model's choice.

    Parameters
    ----------
    view : View
        :func:`screen_view` or :func:`vr_view`.
    frame : ndarray (height, width, 3) uint8, or None
        The clip's frame; None draws a plain background.
    gaze : ndarray, shape (n_participants, 2)
        Each participant's gaze on the frame in the view's coordinates; NaN rows are not drawn.
    star : ndarray, shape (2,), or None
        The predicted target's centre in the view's coordinates; None: no star.
    outlines : sequence of (name, box)
        Areas of interest to outline (``x_min, y_min, x_max, y_max`` in the view's
        coordinates; VR: yaw and pitch), for a frame without the clip.

    Returns
    -------
    PIL.Image.Image
        RGB, ``view.size_px``.

    Examples
    --------
    >>> image = draw_moment(screen_view((1920, 1080)), None, np.array([[960.0, 540.0]]), np.array([200.0, 300.0]))
    >>> image.getpixel((480, 270)), image.getpixel((100, 150))
    ((255, 0, 0), (255, 255, 255))
    """
    image = view.background(frame)
    draw = ImageDraw.Draw(image)
    for name, box in outlines:
        corners = view.to_pixels(np.asarray(box, dtype=np.float64).reshape(2, 2))
        if not np.isfinite(corners).all():
            continue
        (x0, y0), (x1, y1) = np.sort(corners, axis=0)
        draw.rectangle((x0, y0, x1, y1), outline=AOI_OUTLINE, width=2)
        draw.text((x0 + 4, y0 + 3), name, fill=AOI_OUTLINE)
    points = view.to_pixels(np.asarray(gaze, dtype=np.float64).reshape(-1, 2))
    for x, y in points[view.inside(points)]:
        r = DOT_RADIUS_PX
        draw.ellipse((x - r, y - r, x + r, y + r), fill=DOT, outline=OUTLINE, width=1)
    if star is not None:
        centre = view.to_pixels(np.asarray(star, dtype=np.float64))
        if view.inside(centre):
            draw.polygon(_star(centre, STAR_RADIUS_PX), fill=STAR, outline=OUTLINE, width=1)
    return image


# ---------------------------------------------------------------- which moments


def choose_moments(
    predictions: pd.DataFrame, count: int = 2, times: Sequence[float] = (), rate_hz: float | None = None
) -> pd.DataFrame:
    """The held-out windows to show: correct, most participants agreeing, from different situations.

    Parameters
    ----------
    predictions : DataFrame
        ``predictions/<e>.csv`` (:func:`study.train.files.load_predictions`): only
        windows of each fold's test situations.
    count : int
        How many moments to choose automatically.
    times : sequence of float
        Explicit times (seconds) instead: for each, the held-out window whose
        labelled frame is nearest to the frame on screen then (the earlier of
        two as near), correct or not.
    rate_hz : float, optional
        Frames per second, needed with ``times``.

    Returns
    -------
    DataFrame
        The chosen rows, by frame. Automatically: among the windows answered
        correctly on which a strict majority of the samples looked at one
        target, by that share, then by samples (a window the scene holds
        longer counts more), then the earlier frame; the best first, then
        each next best from a situation not shown yet with a predicted target
        not shown yet, else from a situation not shown yet. Fewer than
        ``count`` where too few qualify.

    Examples
    --------
    >>> table = pd.DataFrame({"situation": [1, 1, 2, 3], "frame": [10, 11, 30, 50], "predicted": ["a", "a", "a", "b"],
    ...     "correct": [1, 1, 1, 1], "n_samples": [15, 15, 15, 15], "n_majority": [15, 14, 14, 12]})
    >>> choose_moments(table, 2)["frame"].tolist()  # 15/15 first, then situation 3's other target before 14/15
    [10, 50]
    """
    if len(times):
        if rate_hz is None:
            raise ValueError("explicit times need the frame rate")
        chosen = []
        frames = predictions["frame"].to_numpy(dtype=np.int64)
        for time in times:
            wanted = math.floor(float(time) * rate_hz + 1e-6)  # the frame on screen at that time
            distance = np.abs(frames - wanted)
            best = np.flatnonzero(distance == distance.min())
            chosen.append(best[np.argmin(frames[best])])
        return predictions.iloc[sorted(set(chosen), key=lambda i: frames[i])].reset_index(drop=True)
    agree = predictions[(predictions["correct"] == 1) & (2 * predictions["n_majority"] > predictions["n_samples"])]
    agree = agree.assign(_share=agree["n_majority"] / agree["n_samples"])
    ranked = agree.sort_values(["_share", "n_samples", "frame"], ascending=[False, False, True], kind="stable")
    picked: list[int] = []
    situations: set[int] = set()
    targets: set[str] = set()
    while len(picked) < count:
        rest = ranked[~ranked["situation"].isin(situations)]
        if rest.empty:
            break
        fresh = rest[~rest["predicted"].isin(targets)]
        row = (fresh if len(fresh) else rest).iloc[0]
        picked.append(row.name)
        situations.add(int(row["situation"]))
        targets.add(str(row["predicted"]))
    out = predictions.loc[picked]
    return out.sort_values("frame", kind="stable").reset_index(drop=True)


def held_out(predictions: pd.DataFrame, folds: Sequence[Sequence[int]], path: Path | str = "predictions") -> None:
    """Check that every row is a window of its fold's test situations (the train stage's record of its folds).

    Raises
    ------
    DataError
        Naming the first row whose situation the fold's network trained on.

    Examples
    --------
    >>> held_out(pd.DataFrame({"fold": [1, 2], "situation": [4, 7], "frame": [9, 30]}), [[4, 5], [6, 7]])
    """
    tested = {fold: {int(s) for s in situations} for fold, situations in enumerate(folds, start=1)}
    for row in predictions.itertuples(index=False):
        if int(row.situation) not in tested.get(int(row.fold), set()):
            raise DataError(
                f"{path}: frame {int(row.frame)} (situation {int(row.situation)}) is not in test fold {int(row.fold)}"
                " of the train stage's folds: Figure 7 shows held-out frames only"
            )


# ---------------------------------------------------------------- the report's part


@dataclass(frozen=True)
class Moment:
    """One drawn moment: where its PNG is, and its caption."""

    experiment: str
    frame: int
    src: str
    caption: str


@dataclass
class _Inputs:
    """What one experiment's figures read, loaded once."""

    predictions: pd.DataFrame
    model: str
    rate_hz: float
    target_names: tuple[str, ...]
    tracks: TargetTracks
    clip: Mapping[str, Any]
    gaze: np.ndarray
    labels: np.ndarray
    frames: Any = field(repr=False)


def _star_point(tracks: TargetTracks, frame: int, target: int, kind: str) -> np.ndarray | None:
    """The predicted target's centre on ``frame``: the box centre (screen), the head's yaw and pitch (VR)."""
    if not bool(tracks.present[frame, target]):
        return None
    if kind == "screen":
        if tracks.box_px is None:
            return None
        box = tracks.box_px[frame, target]
        if not (box[2] > box[0] and box[3] > box[1]):
            return None
        return np.array([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2])
    # The head, where people look at a person; an AOI file without it: the figure's middle, else eye level.
    if tracks.pitch_deg is not None and np.isfinite(tracks.pitch_deg[frame, target]):
        return np.array([tracks.angle_deg[frame, target], tracks.pitch_deg[frame, target]])
    if tracks.extent_deg is not None:
        box = tracks.extent_deg[frame, target]
        return np.array([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2])
    return np.array([tracks.angle_deg[frame, target], 0.0])


def _outlines(tracks: TargetTracks, frame: int, kind: str) -> list[tuple[str, np.ndarray]]:
    """Every present target's area of interest on ``frame`` (screen boxes, VR yaw and pitch extents)."""
    boxes = tracks.box_px if kind == "screen" else tracks.extent_deg
    if boxes is None:
        return []
    return [(name, boxes[frame, k]) for k, name in enumerate(tracks.target_names) if bool(tracks.present[frame, k])]


def _render(experiment: str, inputs: _Inputs, chosen: pd.DataFrame, assets: Path) -> list[Moment]:
    """Draw each chosen moment of ``experiment`` into ``assets/figure7/``; the moments with their captions."""
    kind = "screen" if experiment == "screen" else "vr"
    folder = assets / "figure7"
    folder.mkdir(parents=True, exist_ok=True)
    moments = []
    for row in chosen.itertuples(index=False):
        frame = int(row.frame)
        target = inputs.target_names.index(str(row.predicted))
        star = _star_point(inputs.tracks, frame, target, kind)
        picture = inputs.frames(frame)
        if kind == "screen":
            clip = inputs.clip
            display = (
                int(clip.get("display_width_px", clip["width_px"])),
                int(clip.get("display_height_px", clip["height_px"])),
            )
            view = screen_view(display)
        else:
            view = vr_view(vr_centre(None if star is None else float(star[0])))
        outlines = _outlines(inputs.tracks, frame, kind) if picture is None else []
        gaze = inputs.gaze[:, frame, :]
        image = draw_moment(view, picture, gaze, star, outlines)
        name = f"{experiment}_frame{frame:06d}.png"
        image.save(folder / name, format="PNG", optimize=True)
        moments.append(
            Moment(experiment, frame, f"assets/figure7/{name}", _caption(experiment, row, inputs, view, star, picture))
        )
    return moments


def _caption(experiment: str, row: Any, inputs: _Inputs, view: View, star: Any, picture: Any) -> str:
    frame = int(row.frame)
    target = inputs.target_names.index(str(row.predicted))
    labels = inputs.labels[:, frame]
    looked = int((labels == target).sum())
    gaze = inputs.gaze[:, frame, :]
    has_gaze = np.isfinite(gaze).all(axis=1)
    shown = int(view.inside(view.to_pixels(gaze)).sum())
    text = (
        f"{experiment_title(experiment)}, {frame / inputs.rate_hz:.1f} s (frame {frame}, held out in test fold "
        f"{int(row.fold)}): {inputs.model} predicted {row.predicted}; {looked} of {len(labels)} participants "
        f"looked at {row.predicted}"
    )
    if str(row.majority) != str(row.predicted):
        text += f" (the participants' majority on this window: {row.majority})"
    text += "."
    if star is None:
        text += f" {row.predicted} is not in view on this frame (no star)."
    missing = int((~has_gaze).sum())
    if missing:
        text += f" {missing} participant{'s' if missing != 1 else ''} without gaze on this frame."
    if shown < int(has_gaze.sum()):
        text += f" {int(has_gaze.sum()) - shown} looked outside the region shown."
    if picture is None:
        text += " The clip was not rendered (stimuli.render: false): the areas of interest on a plain background."
    return text


def add_figure7(section: Section, inputs: Mapping[str, Path], config: ReportConfig, assets: Path) -> list[Moment]:
    """Put Figure 7 into the models section: each experiment's held-out moments, drawn, or a note why not.

    Parameters
    ----------
    section : Section
        The models section (gets ``figure7`` and its notes).
    inputs : mapping of str to Path
        The stage folders: ``train``, ``participants``, ``schedule`` and ``stimuli``.
    config : ReportConfig
        ``config.options.figure7`` says how many moments, or which times.
    assets : Path
        The report's assets folder.

    Returns
    -------
    list of Moment
    """
    options: Figure7Options = config.options.figure7
    moments: list[Moment] = []
    notes: list[str] = []
    for experiment in config.experiments():
        count, times = options.moments, {str(k): v for k, v in options.times.items()}.get(experiment, [])
        if count == 0 and not times:
            continue
        loaded = _load(experiment, inputs, notes)
        if loaded is None:
            continue
        chosen = choose_moments(loaded.predictions, count, times, loaded.rate_hz)
        if chosen.empty:
            notes.append(
                f"{experiment_title(experiment)}: no held-out window was predicted correctly with most participants "
                "agreeing; Figure 7 has no moment to show."
            )
            continue
        moments += _render(experiment, loaded, chosen, assets)
    section.figure7 = [{"src": m.src, "caption": m.caption} for m in moments]
    section.figure7_notes = notes
    return moments


def _load(experiment: str, inputs: Mapping[str, Path], notes: list[str]) -> _Inputs | None:
    """One experiment's predictions, areas of interest, clip, gaze and labels; None (with a note) where absent."""

    title = experiment_title(experiment)
    predictions = read(load_predictions, inputs["train"], experiment)
    if predictions is None:
        notes.append(
            f"{title}: the train stage recorded no test predictions (its network runs were kept from an earlier "
            "version of the stage); Figure 7 is left out. `study run PROTOCOL --force train` records them."
        )
        return None
    stimuli = inputs.get("stimuli")
    if stimuli is None:
        notes.append(f"{title}: no stimuli stage in this run; Figure 7 needs its areas of interest and clip.")
        return None
    info = read(load_metrics, inputs["train"])["experiments"][experiment]
    held_out(predictions, info["folds"], predictions_file(inputs["train"], experiment))
    chosen = info["predictor"]
    meta = read(load_meta, inputs["schedule"], experiment)
    names = meta.target_names
    gaze, gaze_ids = read(load_gaze, inputs["participants"], experiment)
    labels, label_ids = read(load_labels, inputs["participants"], experiment)
    if list(gaze_ids) != list(label_ids):
        raise DataError(
            f"{inputs['participants'] / experiment}: the gaze and the labels list other analysed participants"
        )
    return _Inputs(
        predictions=predictions,
        model=f"the fold's {ARCHITECTURE_NAMES.get(chosen['architecture'], chosen['architecture'])} "
        f"(window {chosen['window']})",
        rate_hz=meta.rate_hz,
        target_names=names,
        tracks=read(load_aois, stimuli, experiment, names),
        clip=read(load_clip_meta, stimuli, experiment),
        gaze=gaze,
        labels=labels,
        frames=lambda frame: load_frame(stimuli, experiment, frame),
    )
