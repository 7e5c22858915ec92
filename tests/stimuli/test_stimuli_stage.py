"""The stimuli stage on the bundled demo: both clips read back, and what they show checked against the schedule."""

from __future__ import annotations

import subprocess
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest
import yaml

from study._video import read_frame, read_video_info
from study.progress import Progress
from study.protocol import load_protocol
from study.runner import run_protocol, stage_dir
from study.schedule import load_schedules
from study.stimuli.files import AOIS, clip_path, load_aois, load_clip_meta, load_speech

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """The demo protocol run up to its stimuli stage, both clips at the demo's sizes, the VR clip shortened.

    One VR permutation (6 situations, 30 s, against the demo's 4) holds what the VR checks need (speech, the
    projection, the metadata) for a quarter of the 360-degree clip's render time, the suite's longest set-up.
    """
    tmp = tmp_path_factory.mktemp("demo")
    data = yaml.safe_load((ROOT / "protocols" / "demo.yaml").read_text())
    data["experiments"]["vr"]["schedule"]["permutations"] = 1
    data["paths"] = {"runs": str(tmp / "runs"), "reports": str(tmp / "reports")}
    path = tmp / "demo.yaml"
    path.write_text(yaml.safe_dump(data))
    protocol = load_protocol(path)
    reports = run_protocol(protocol, until="stimuli", progress=Progress(quiet=True))
    assert [r.stage for r in reports] == ["schedule", "stimuli"]
    schedules = load_schedules(stage_dir(protocol, "schedule"))
    return protocol, stage_dir(protocol, "stimuli"), schedules, data


@pytest.mark.parametrize("experiment", ["screen", "vr"])
def test_the_clips_read_back_with_the_schedules_frames_size_rate_audio_and_projection(demo, experiment):
    _, folder, schedules, data = demo
    schedule = schedules[experiment]
    info = read_video_info(clip_path(folder, experiment))
    width = data["experiments"][experiment]["stimuli"]["width_px"]
    height = data["experiments"][experiment]["stimuli"].get("height_px", width // 2)
    assert (info.frames, info.width_px, info.height_px) == (schedule.n_frames, width, height)
    assert info.fps == schedule.rate_hz == (24.0 if experiment == "screen" else 25.0)
    assert (info.video_codec, info.pix_fmt, info.faststart) == ("h264", "yuv420p", True)
    assert (info.audio_codec, info.audio_rate_hz, info.audio_channels) == ("aac", 48000, 2)
    assert info.duration_s == pytest.approx(schedule.n_frames / schedule.rate_hz, abs=0.05)
    assert info.spherical == ("equirectangular" if experiment == "vr" else None)
    meta = load_clip_meta(folder, experiment)
    assert meta["rendered"] is True and meta["frames"] == schedule.n_frames
    assert meta["projection"] == ("cylindrical" if experiment == "screen" else "equirectangular")


def _runs(flags: np.ndarray) -> list[tuple[int, int]]:
    edges = np.flatnonzero(np.diff(np.concatenate([[0], flags.astype(np.int8), [0]])))
    return list(zip(edges[::2], edges[1::2]))


def test_a_waving_persons_arm_moves_in_the_frames_the_schedule_says(demo):
    """Above the shoulders, on the person's left, pixels change at the 2 Hz wave; standing still they do not."""
    _, folder, schedules, data = demo
    schedule = schedules["screen"]
    f = schedule.features
    aois = load_aois(folder, "screen", tuple(schedule.target_names))
    path = clip_path(folder, "screen")
    scale = data["experiments"]["screen"]["stimuli"]["width_px"] / 1920
    waving = (f[:, :4, 2] > 0) & (f[:, :4, 6] == 0)
    idle = (f[:, :4, 0] > 0) & (f[:, :4, 2:5].sum(axis=-1) == 0) & (f[:, :4, 6] == 0)
    checked = 0
    for person in range(4):
        wave_runs = [(a, b) for a, b in _runs(waving[:, person]) if b - a >= 48]
        idle_runs = [(a, b) for a, b in _runs(idle[:, person]) if b - a >= 48]
        if not wave_runs or not idle_runs:
            continue

        def motion(run, person=person):
            # A second into the run (the gesture built up, any step between near and far done), frames half a
            # wave apart (6 frames at 24 fps, the wave's 2 Hz), averaged over four such pairs: the encoder's
            # noise between two frames of a still picture is a fraction of a grey level.
            changes = []
            for k in range(run[0] + 24, run[0] + 28):
                x0, y0, x1, y1 = (aois.box_px[k, person] * scale).round().astype(int)
                top = slice(y0, y0 + max(4, (y1 - y0) // 3))
                a, b = read_frame(path, k)[top, x0:x1], read_frame(path, k + 6)[top, x0:x1]
                changes.append(float(np.abs(a.astype(float) - b.astype(float)).mean()))
            return float(np.mean(changes))

        moving, still = motion(wave_runs[0]), motion(idle_runs[0])
        assert moving > 1.5 and moving > 3 * still, (person, moving, still)
        checked += 1
    assert checked >= 2


def test_the_audio_track_speaks_in_the_schedules_speech_intervals(demo):
    _, folder, schedules, _ = demo
    for experiment in ("screen", "vr"):
        speech = load_speech(folder, experiment)
        schedule = schedules[experiment]
        decoded = subprocess.run(
            [imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-i", str(clip_path(folder, experiment))]
            + ["-map", "0:a", "-f", "s16le", "-ac", "2", "-ar", "48000", "-"],
            capture_output=True,
            check=True,
        ).stdout
        audio = np.frombuffer(decoded, dtype=np.int16).reshape(-1, 2).astype(float) / 32768
        assert len(audio) == pytest.approx(schedule.n_frames / schedule.rate_hz * 48000, abs=2048)
        rms = np.sqrt((audio[: len(audio) // 960 * 960].reshape(-1, 960, 2) ** 2).mean(axis=(1, 2)))  # 20 ms bins
        t = (np.arange(len(rms)) + 0.5) * 0.02
        inside = np.zeros(len(rms), dtype=bool)
        for row in speech.itertuples():
            inside |= (t >= row.interval_start_s - 0.04) & (t < row.interval_end_s + 0.04)
        assert np.percentile(rms[~inside], 99) < 0.003
        # Every talking interval is heard within its first 0.2 s.
        for row in speech.drop_duplicates("interval_start_s").itertuples():
            first = (t >= row.interval_start_s) & (t < row.interval_start_s + 0.2)
            assert rms[first].max() > 0.02, (experiment, row.target, row.interval_start_s)


def test_the_areas_of_interest_are_the_rendered_figures(demo):
    """Each person's box encloses the pixels that differ from the frame rendered without them."""
    from study.stimuli.render import Cylindrical, PanoramaRenderer, add_view_cameras
    from study.stimuli.scene import HIDDEN_M, StimulusScene, box_centre_m

    protocol, folder, schedules, _ = demo
    schedule = schedules["screen"]
    config = protocol.experiments.screen.schedule
    display = Cylindrical.from_schedule(config)
    aois = load_aois(folder, "screen", tuple(schedule.target_names))
    eye = np.array([0.0, 0.0, config.eye_height_m])
    scene = StimulusScene(
        schedule,
        config.eye_height_m,
        box_centre_m(config),
        config.box_size_m,
        cameras=lambda spec: add_view_cameras(spec, display, eye),
    )
    visible = np.argwhere(aois.visible[:, :4])
    picks = visible[np.linspace(0, len(visible) - 1, 6).astype(int)]
    with PanoramaRenderer(scene.model, scene.data, display) as renderer:
        for frame, person in picks:
            scene.pose(frame)
            with_person = renderer.render().copy()
            scene.data.mocap_pos[scene.mocap[person]] = HIDDEN_M
            scene._mujoco.mj_kinematics(scene.model, scene.data)
            without = renderer.render().copy()
            ys, xs = np.nonzero(np.abs(with_person.astype(int) - without.astype(int)).sum(axis=-1) > 0)
            x0, y0, x1, y1 = aois.box_px[frame, person]
            # Pixels the figure covers, against the box (pixel i covers [i, i + 1)); 2 px for the views' sampling.
            assert xs.min() >= x0 - 2 and xs.max() + 1 <= x1 + 2 and ys.min() >= y0 - 2 and ys.max() + 1 <= y1 + 2
            assert xs.min() <= x0 + 3 and xs.max() + 1 >= x1 - 3 and ys.min() <= y0 + 3 and ys.max() + 1 >= y1 - 3


def test_the_areas_of_interest_do_not_depend_on_rendering_the_clip(demo, tmp_path):
    # The labels and the simulated participants read only the areas of interest, so `render: false` (no video,
    # a small part of the stage's time) gives the same labels as the rendered clips.
    protocol, stimuli, _, data = demo
    data = yaml.safe_load(yaml.safe_dump(data))
    for experiment in ("screen", "vr"):
        data["experiments"][experiment].setdefault("stimuli", {})["render"] = False
    data["paths"] = {"runs": str(tmp_path / "runs"), "reports": str(tmp_path / "reports")}
    path = tmp_path / "demo.yaml"
    path.write_text(yaml.safe_dump(data))
    unrendered = load_protocol(path)
    run_protocol(unrendered, until="stimuli", progress=Progress(quiet=True))
    for experiment in ("screen", "vr"):
        assert load_clip_meta(stage_dir(unrendered, "stimuli"), experiment)["rendered"] is False
        assert load_clip_meta(stimuli, experiment)["rendered"] is True
        same = stage_dir(unrendered, "stimuli") / experiment / AOIS
        assert same.read_bytes() == (stimuli / experiment / AOIS).read_bytes(), experiment
