"""The stimuli stage: each experiment's clip, its areas of interest and its voices, from its schedule."""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from study.context import StageContext
from study.errors import DataError
from study.progress import Progress
from study.schedule.model import Schedule, load_schedules
from study.schedule.targets import target_tracks
from study.stimuli.aois import SCREEN_AOI_COLUMNS, VR_AOI_COLUMNS, aoi_table, screen_aois, vr_aois
from study.stimuli.config import ScreenStimuli, StimuliConfig, VRStimuli
from study.stimuli.files import AOIS, CLIP, CLIP_META, SPEECH
from study.stimuli.scene import StimulusScene, box_centre_m

AUDIO_RATE_HZ = 48000


def _clip_plan(section: ScreenStimuli | VRStimuli) -> dict[str, Any]:
    """The projections, eye height and box of one experiment's clip."""
    from study.stimuli.render import Cylindrical, Equirectangular

    clip = section.stimuli
    if isinstance(section, ScreenStimuli):
        schedule = section.schedule
        display = Cylindrical.from_schedule(schedule)
        width = clip.width_px or schedule.frame_width_px
        height = clip.height_px or schedule.frame_height_px
        return {
            "display": display,
            "video": display.scaled(width, height),
            "eye_height_m": schedule.eye_height_m,
            "box_m": box_centre_m(schedule),
            "box_size_m": schedule.box_size_m,
        }
    return {
        "display": None,
        "video": Equirectangular(clip.width_px),
        "eye_height_m": clip.eye_height_m,
        "box_m": None,
        "box_size_m": 0.0,
    }


def build_stimulus(
    name: str, schedule: Schedule, section: ScreenStimuli | VRStimuli, folder: Path, progress: Progress
) -> str:
    """Write one experiment's ``aois.csv``, ``speech.csv``, ``clip.mp4`` and ``clip.json`` into ``folder``.

    Returns
    -------
    str
        The experiment's part of the stage's summary line.
    """
    from study.stimuli.render import add_view_cameras

    clip = section.stimuli
    plan = _clip_plan(section)
    video = plan["video"]
    folder.mkdir(parents=True)
    eye_m = np.array([0.0, 0.0, plan["eye_height_m"]])
    cameras = (lambda spec: add_view_cameras(spec, video, eye_m)) if clip.render else None
    scene = StimulusScene(schedule, plan["eye_height_m"], plan["box_m"], plan["box_size_m"], cameras=cameras)
    tracks = target_tracks(schedule)
    targets = tuple(schedule.target_names)

    if isinstance(section, ScreenStimuli):
        boxes = screen_aois(scene, targets, plan["display"], tracks.present)
        values = {"angle_deg": tracks.angle_deg, "distance_m": tracks.distance_m}
        values.update({c: boxes[..., k] for k, c in enumerate(SCREEN_AOI_COLUMNS[4:])})
        columns = SCREEN_AOI_COLUMNS[:4] + ("angle_deg", "distance_m") + SCREEN_AOI_COLUMNS[4:]
    else:
        values = {"distance_m": tracks.distance_m, **vr_aois(scene, targets, tracks.present)}
        # An absent person keeps the schedule's angle of their place, as every TargetTracks does:
        # labelling never looks at them, and a simulated head still turning there needs a number.
        values["angle_deg"] = np.where(tracks.present, values["angle_deg"], tracks.angle_deg)
        columns = VR_AOI_COLUMNS
    table = aoi_table(targets, schedule.rate_hz, tracks.present, values)
    table[list(columns)].to_csv(folder / AOIS, index=False, float_format="%.6g")

    meta: dict[str, Any] = {
        "experiment": schedule.experiment,
        "rendered": clip.render,
        "frames": schedule.n_frames,
        "fps": schedule.rate_hz,
        "duration_s": schedule.n_frames / schedule.rate_hz,
        "projection": "cylindrical" if isinstance(section, ScreenStimuli) else "equirectangular",
        "width_px": video.width_px,
        "height_px": video.height_px,
        "eye_height_m": plan["eye_height_m"],
        "voices": clip.voices,
        "multisamples": clip.multisamples,
        "shadows": clip.shadows,
        "crf": clip.crf,
        "preset": clip.preset,
    }
    if plan["display"] is not None:
        meta.update(
            display_width_px=plan["display"].width_px,
            display_height_px=plan["display"].height_px,
            field_of_view_deg=plan["display"].field_of_view_deg,
            focal_px=plan["display"].focal_px,
        )
    words = []
    with tempfile.TemporaryDirectory(prefix="study-voices-") as scratch:
        wav = None
        if clip.voices:
            from study.stimuli.voices import build_voice_track

            wav = Path(scratch) / "voices.wav"
            speech = build_voice_track(schedule, wav, rate_hz=AUDIO_RATE_HZ)
            speech.to_csv(folder / SPEECH, index=False, float_format="%.6g")
            words.append(f"{len(speech)} utterances")
        if clip.render:
            seconds = _render_clip(name, scene, video, clip, schedule.rate_hz, wav, folder / CLIP, progress)
            # Timings go to the summary line (the manifest), never into a file: same inputs, same bytes.
            fps = schedule.n_frames / seconds
            words.insert(0, f"{video.width_px}x{video.height_px} clip in {seconds:.0f} s ({fps:.1f} fps)")
        else:
            words.insert(0, "not rendered")
    (folder / CLIP_META).write_text(json.dumps(meta, indent=2) + "\n")
    unit = "frames" if schedule.experiment == "screen" else "steps"
    return f"{name}: {schedule.n_frames} {unit}, " + ", ".join(words)


def _render_clip(name, scene, video, clip, fps, wav, path: Path, progress: Progress) -> float:
    """Render every frame of ``scene`` into ``path`` (with the voices of ``wav``); the seconds it took."""
    from study.stimuli.render import ClipWriter, Equirectangular, PanoramaRenderer

    started = time.perf_counter()
    with (
        PanoramaRenderer(
            scene.model, scene.data, video, multisamples=clip.multisamples, shadows=clip.shadows
        ) as renderer,
        ClipWriter(
            path, video.width_px, video.height_px, fps, audio_wav=wav, crf=clip.crf, preset=clip.preset
        ) as writer,
    ):
        for frame in progress.track(range(scene.n_frames), f"stimuli: rendering the {name} clip"):
            scene.pose(frame)
            writer.write(renderer.render())
    if writer.frames != scene.n_frames:
        raise RuntimeError(f"{path}: wrote {writer.frames} frames, the schedule has {scene.n_frames}")
    if isinstance(video, Equirectangular):
        from study.stimuli.spherical import inject_spherical

        inject_spherical(path)
    return time.perf_counter() - started


def run(config: StimuliConfig, ctx: StageContext) -> str:
    """The stimuli stage: every configured experiment's clip, areas of interest and voices.

    Parameters
    ----------
    config : StimuliConfig
        Per experiment, its schedule's settings (the screen clip's camera) and its
        ``stimuli`` section.
    ctx : StageContext
        Reads ``ctx.inputs["schedule"]``; writes ``ctx.output / <e> /`` (the files of
        :data:`study.stimuli.files.PUBLISHES`).

    Returns
    -------
    str
        One part per experiment joined by ``; ``, e.g. ``screen: 15360 frames, 1920x1080 clip in
        412 s (37.3 fps), 388 utterances``.
    """
    schedules = load_schedules(ctx.inputs["schedule"])
    parts = []
    for name, section in config.items():
        if name not in schedules:
            raise DataError(f"{ctx.inputs['schedule']}: no {name} schedule; rerun the schedule stage")
        parts.append(build_stimulus(name, schedules[name], section, ctx.output / name, ctx.progress))
    return "; ".join(parts)
