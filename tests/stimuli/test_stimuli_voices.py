"""The clips' voices: talking runs, the speech timeline, espeak-ng, panning, the mix and its WAV."""

from __future__ import annotations

import shutil
import wave

import numpy as np
import pandas as pd
import pytest

from study.errors import DataError, StudyError
from study.schedule import ScreenScheduleConfig, VRScheduleConfig, build_schedule
from study.schedule.model import SCREEN_FEATURES, VR_FEATURES, Schedule
from study.schedule.vr import VOICE_LINES
from study.stimuli.voices import (
    CEILING,
    SCREEN_LINES,
    SPEECH_COLUMNS,
    VOICE,
    VOICE_PEAK,
    _fitted,
    build_voice_track,
    mix_voices,
    pan_gains,
    speech_timeline,
    synthesize,
    talking_runs,
    write_wav,
)

RATE = 48000
BIN = RATE // 50  # 20 ms
ALL_LINES = tuple(dict.fromkeys([*VOICE_LINES.values(), *SCREEN_LINES.values()]))


@pytest.fixture(scope="module")
def spoken() -> dict[str, np.ndarray]:
    """Every line either clip can say, synthesized once for the module."""
    return {line: synthesize(line, rate_hz=RATE) for line in ALL_LINES}


@pytest.fixture(scope="module")
def schedules() -> dict[str, Schedule]:
    return {
        "vr": build_schedule("vr", VRScheduleConfig(permutations=2), seed=0),
        "screen": build_schedule("screen", ScreenScheduleConfig(scenarios_by_people={2: 2, 3: 4, 4: 2}), seed=0),
    }


@pytest.fixture(scope="module")
def tracks(schedules, tmp_path_factory) -> dict[str, tuple[pd.DataFrame, np.ndarray, wave._wave_params]]:
    """Each schedule's voice track built and read back from its WAV: (timeline, samples (n, 2), WAV params)."""
    folder = tmp_path_factory.mktemp("voices")
    built = {}
    for name, schedule in schedules.items():
        timeline = build_voice_track(schedule, folder / name / "voices.wav", rate_hz=RATE)
        with wave.open(str(folder / name / "voices.wav"), "rb") as wav:
            params = wav.getparams()
            pcm = np.frombuffer(wav.readframes(wav.getnframes()), dtype="<i2").reshape(-1, params.nchannels)
        built[name] = (timeline, pcm.astype(np.float64) / 32767, params)
    return built


def _tiny_schedule(kind: str, n_frames: int, rate_hz: float, n_persons: int, situation: np.ndarray, events):
    names = SCREEN_FEATURES if kind == "screen" else VR_FEATURES
    features = np.zeros((n_frames, n_persons, len(names)), dtype=np.float32)
    return Schedule(
        experiment=kind,
        rate_hz=rate_hz,
        features=features,
        feature_names=names,
        target_names=tuple(f"person_{k + 1}" for k in range(n_persons)),
        situation=situation.astype(np.int32),
        positions=pd.DataFrame(),
        events=pd.DataFrame(events),
    )


# ------------------------------------------------------------------ the timeline


def test_hand_made_screen_timeline():
    # 10 frames a second. person_1 waves and talks over frames 10-39 (1.0-4.0 s) while walking
    # to the right one degree a frame; person_2 stands and talks over frames 20-29, then points
    # at the box and talks on over frames 30-49: a new run, as the line changes.
    schedule = _tiny_schedule("screen", 60, 10.0, 2, np.zeros(60), {"situation_id": [0]})
    f = {name: SCREEN_FEATURES.index(name) for name in SCREEN_FEATURES}
    features = schedule.features
    features[:, 0, f["angle_deg"]] = -60 + np.arange(60)
    features[:, 1, f["angle_deg"]] = 30
    features[10:40, 0, f["talking"]] = 1
    features[10:40, 0, f["waving"]] = 1
    features[20:50, 1, f["talking"]] = 1
    features[30:50, 1, f["pointing"]] = 1
    wave_line, stand_line, point_line = SCREEN_LINES["waving"], SCREEN_LINES["standing"], SCREEN_LINES["pointing"]

    runs = talking_runs(schedule)
    assert runs[["target", "start_frame", "stop_frame", "line"]].values.tolist() == [
        ["person_1", 10, 40, wave_line],
        ["person_2", 20, 30, stand_line],
        ["person_2", 30, 50, point_line],
    ]

    # person_1's 0.9 s line: 1.0-1.9, 2.4-3.3; a third at 3.8 s would have 0.2 s < 0.4 s left.
    # person_2's 1.5 s line is cut at 3.0 s; the 0.8 s box line: 3.0-3.8, then 4.3 cut at 5.0 s.
    timeline = speech_timeline(schedule, {wave_line: 0.9, stand_line: 1.5, point_line: 0.8})
    assert tuple(timeline.columns) == SPEECH_COLUMNS
    assert timeline.values.tolist() == [
        ["person_1", 1.0, 1.9, 1.0, 4.0, wave_line, -50.0],
        ["person_2", 2.0, 3.0, 2.0, 3.0, stand_line, 30.0],
        ["person_1", 2.4, 3.3, 1.0, 4.0, wave_line, -36.0],
        ["person_2", 3.0, 3.8, 3.0, 5.0, point_line, 30.0],
        ["person_2", 4.3, 5.0, 3.0, 5.0, point_line, 30.0],
    ]
    # A shorter minimum lets the 0.2 s third repetition in; a 1 s pause leaves person_2's second box line out.
    assert len(speech_timeline(schedule, {wave_line: 0.9, stand_line: 1.5, point_line: 0.8}, min_utterance_s=0.1)) == 6
    assert len(speech_timeline(schedule, {wave_line: 0.9, stand_line: 1.5, point_line: 0.8}, pause_s=1.0)) == 4


def test_vr_runs_split_where_the_line_changes_and_need_a_line():
    # Two situations of 20 frames; person_1 talks through both, with a new line in the second;
    # person_2 says the same line in both: one run across the boundary.
    situation = np.repeat([0, 1], 20)
    events = {
        "situation_id": [0, 1],
        "person_1_speech": [VOICE_LINES["standing"], VOICE_LINES["waving"]],
        "person_2_speech": [VOICE_LINES["crossed_arms"], VOICE_LINES["crossed_arms"]],
    }
    schedule = _tiny_schedule("vr", 40, 25.0, 2, situation, events)
    schedule.features[5:40, :, VR_FEATURES.index("talking")] = 1
    runs = talking_runs(schedule)
    assert runs[["target", "start_frame", "stop_frame", "line"]].values.tolist() == [
        ["person_1", 5, 20, VOICE_LINES["standing"]],
        ["person_2", 5, 40, VOICE_LINES["crossed_arms"]],
        ["person_1", 20, 40, VOICE_LINES["waving"]],
    ]
    assert runs["interval_end_s"].tolist() == [0.8, 1.6, 1.6]

    events["person_2_speech"] = [VOICE_LINES["crossed_arms"], ""]
    silent = _tiny_schedule("vr", 40, 25.0, 2, situation, events)
    silent.features[5:40, :, VR_FEATURES.index("talking")] = 1
    with pytest.raises(DataError, match=r"vr schedule: person_2 talks at 0\.80 s \(situation 1\)"):
        talking_runs(silent)


def test_real_timelines_lie_inside_the_talking_runs(schedules, spoken):
    durations = {line: len(samples) / RATE for line, samples in spoken.items()}
    for schedule in schedules.values():
        runs = talking_runs(schedule)
        timeline = speech_timeline(schedule, durations)
        assert len(runs) > 5 and len(timeline) > len(runs)
        # The runs cover exactly the talking frames.
        talking = schedule.features[:, :, schedule.feature_names.index("talking")] > 0.5
        covered = np.zeros_like(talking)
        for run in runs.itertuples():
            person = schedule.target_names.index(run.target)
            assert not covered[run.start_frame : run.stop_frame, person].any()
            covered[run.start_frame : run.stop_frame, person] = True
        assert np.array_equal(covered, talking)
        # Every utterance inside its run, one starting at every run's start, none overlapping.
        assert (timeline["start_s"] >= timeline["interval_start_s"]).all()
        assert (timeline["end_s"] <= timeline["interval_end_s"]).all()
        assert (timeline["end_s"] > timeline["start_s"]).all()
        starts = set(zip(timeline["target"], timeline["start_s"]))
        assert all((run.target, round(run.interval_start_s, 6)) in starts for run in runs.itertuples())
        for _, utterances in timeline.groupby("target"):
            assert (utterances["start_s"].to_numpy()[1:] >= utterances["end_s"].to_numpy()[:-1] - 1e-6).all()
        for _, repeats in timeline.groupby(["target", "interval_start_s"]):
            assert (repeats["start_s"].to_numpy()[1:] >= repeats["end_s"].to_numpy()[:-1] + 0.5 - 1e-6).all()
        # The angle is the speaker's on the utterance's first frame.
        angle = schedule.features[:, :, schedule.feature_names.index("angle_deg")]
        frames = np.floor(timeline["start_s"].to_numpy() * schedule.rate_hz + 1e-6).astype(int)
        persons = [schedule.target_names.index(t) for t in timeline["target"]]
        assert np.allclose(timeline["angle_deg"], angle[frames, persons])
    # VR says the events' lines of each situation; the screen says SCREEN_LINES.
    vr = schedules["vr"]
    timeline = speech_timeline(vr, durations)
    events = vr.events.set_index("situation_id")
    for row in timeline.itertuples():
        frame = int(np.floor(row.start_s * vr.rate_hz + 1e-6))
        assert row.line == events.loc[vr.situation[frame], f"{row.target}_speech"]
    assert set(timeline["line"]) == set(VOICE_LINES.values())
    assert set(speech_timeline(schedules["screen"], durations)["line"]) <= set(SCREEN_LINES.values())


# ------------------------------------------------------------------ synthesis


def test_synthesize_is_deterministic_and_plausibly_long(spoken):
    line = VOICE_LINES["standing"]
    again = synthesize(line, rate_hz=RATE)
    assert again.dtype == np.float32 and again.ndim == 1
    assert np.array_equal(again, spoken[line])
    assert float(np.abs(again).max()) == 1.0
    for text, samples in spoken.items():
        seconds, words = len(samples) / RATE, len(text.split())
        # Fluent speech: 2 to 7 words a second (espeak-ng's short function words are fast).
        assert words / 7 < seconds < words / 2, (text, seconds)
        # Trimmed: sound within the first and the last 15 ms (10 ms of margin are kept).
        edge = round(0.015 * RATE)
        assert np.abs(samples[:edge]).max() > 10 ** (-50 / 20)
        assert np.abs(samples[-edge:]).max() > 10 ** (-50 / 20)
    assert len(spoken[VOICE_LINES["conversation_reply"]]) > 2 * len(spoken[VOICE_LINES["standing"]])
    # The same speech at another rate lasts as long; a slower voice longer, by about the ratio.
    at_22k = synthesize(line, rate_hz=22050)
    assert abs(len(at_22k) / 22050 - len(again) / RATE) < 0.001
    slow = synthesize(line, rate_hz=RATE, words_per_minute=140)
    assert 1.1 < len(slow) / len(again) < 1.4


def test_synthesize_without_espeak_says_how_to_install(monkeypatch):
    real_which = shutil.which
    monkeypatch.setattr(shutil, "which", lambda name, *a, **k: None if name == "espeak-ng" else real_which(name))
    with pytest.raises(StudyError) as raised:
        synthesize("Hey, look at me over here")
    message = str(raised.value)
    assert "\n" not in message
    assert message.startswith("espeak-ng not found") and "apt-get install espeak-ng" in message


def test_synthesize_reports_a_bad_voice():
    # espeak-ng itself would speak with its default voice, without a word.
    with pytest.raises(StudyError, match="espeak-ng has no voice 'no-such-voice'"):
        synthesize("Hey", voice="no-such-voice")
    with pytest.raises(StudyError, match=r"espeak-ng has no variant 'm99' \(see espeak-ng --voices=variant\)"):
        synthesize("Hey", voice="en-us+m99")


# ------------------------------------------------------------------ panning, cuts, limiting


def _one(start_s: float, end_s: float, angle_deg: float, line: str = "tone") -> dict:
    return {"target": "person_1", "start_s": start_s, "end_s": end_s, "line": line, "angle_deg": angle_deg}


def test_pan_law_sets_the_channel_ratio(spoken):
    tone = np.sin(2 * np.pi * 440 * np.arange(RATE) / RATE).astype(np.float32)
    lines = {"tone": tone, "voice": spoken[VOICE_LINES["waving"]]}
    ratio = np.cos(np.pi / 12) / np.sin(np.pi / 12)  # -60 degrees: p = 1/6, angle p pi / 2 = 15 degrees
    assert ratio == pytest.approx(3.7320508)
    powers = []
    for angle in (-60.0, 0.0, 60.0):
        for line in lines:
            mix = mix_voices(pd.DataFrame([_one(0.5, 1.5, angle, line)]), lines, 2.0, rate_hz=RATE)
            left, right = np.sqrt((mix.astype(np.float64) ** 2).mean(axis=0))
            expected = {-60.0: ratio, 0.0: 1.0, 60.0: 1 / ratio}[angle]
            assert left / right == pytest.approx(expected, rel=1e-5), (angle, line)
            if line == "tone":
                powers.append(left**2 + right**2)
    # Constant power: as loud wherever the speaker stands.
    assert np.allclose(powers, powers[0], rtol=1e-5)
    left, right = pan_gains(np.array([-120.0, 135.0]))
    assert left.tolist() == [1.0, pytest.approx(0.0, abs=1e-15)] and right.tolist() == [0.0, 1.0]


def test_mix_places_cuts_and_fades(spoken):
    line = VOICE_LINES["standing"]
    samples = spoken[line].astype(np.float64)
    length = len(samples) / RATE
    timeline = pd.DataFrame([_one(0.25, 0.25 + length, -90.0, line), _one(3.0, 3.5, 90.0, line)])
    mix = mix_voices(timeline, spoken, 4.0, rate_hz=RATE).astype(np.float64)
    assert mix.shape == (4 * RATE, 2)
    begin = RATE // 4
    # The whole line, fully left, at its place; the cut one fully right, fading to 0 by 3.5 s.
    assert np.allclose(mix[begin : begin + len(samples), 0], VOICE_PEAK * samples, atol=1e-6)
    assert not mix[:begin, :].any() and not mix[begin + len(samples) : 3 * RATE, :].any()
    cut = mix[3 * RATE : int(3.5 * RATE), 1]
    assert np.allclose(cut[: int(0.45 * RATE)], VOICE_PEAK * samples[: int(0.45 * RATE)], atol=1e-6)
    assert np.abs(cut[-10:]).max() < 1e-3 * VOICE_PEAK
    assert not mix[int(3.5 * RATE) :, :].any() and not mix[3 * RATE :, 0].any()
    # An utterance running past the track's end is cut there.
    assert mix_voices(pd.DataFrame([_one(3.8, 3.8 + length, 0.0, line)]), spoken, 4.0, rate_hz=RATE).shape == (
        4 * RATE,
        2,
    )


def test_limiter_keeps_overlaps_below_the_ceiling_and_lone_voices_intact(spoken):
    line = VOICE_LINES["waving"]
    length = len(spoken[line]) / RATE
    # Four people at once in the middle of the screen (sum 4 x 0.5 x 0.707 = 1.41), one alone later.
    together = [_one(0.5, 0.5 + length, 0.0, line) for _ in range(4)]
    timeline = pd.DataFrame([*together, _one(3.0, 3.0 + length, 30.0, line)])
    mix = mix_voices(timeline, spoken, 5.0, rate_hz=RATE).astype(np.float64)
    assert np.abs(mix).max() <= CEILING + 1e-7
    unlimited = mix_voices(timeline, spoken, 5.0, rate_hz=RATE, ceiling=10.0).astype(np.float64)
    assert np.abs(unlimited).max() > 1.3
    assert np.array_equal(mix[int(2.9 * RATE) :], unlimited[int(2.9 * RATE) :])
    # The limited overlap is the same voice, only quieter: a gain <= 1, smooth, never below what it needs.
    inside = np.abs(unlimited[:, 0]) > 1e-3
    gain = mix[inside, 0] / unlimited[inside, 0]
    assert gain.max() <= 1 + 1e-6 and gain.min() > CEILING / 1.42


# ------------------------------------------------------------------ the track


def test_write_wav_round_trip(tmp_path):
    samples = np.array([[0.0, 1.0], [-1.0, 0.5], [1.7, -2.0], [0.25, -0.25]], dtype=np.float32)
    write_wav(tmp_path / "sub" / "x.wav", samples, 8000)
    with wave.open(str(tmp_path / "sub" / "x.wav"), "rb") as wav:
        assert (wav.getnchannels(), wav.getsampwidth(), wav.getframerate(), wav.getnframes()) == (2, 2, 8000, 4)
        pcm = np.frombuffer(wav.readframes(4), dtype="<i2").reshape(4, 2)
    # Scaled by 32767, rounded, clipped at full scale.
    assert pcm.tolist() == [[0, 32767], [-32767, 16384], [32767, -32767], [8192, -8192]]
    write_wav(tmp_path / "mono.wav", np.array([0.5, -0.5]), 8000)
    with wave.open(str(tmp_path / "mono.wav"), "rb") as wav:
        assert wav.getnchannels() == 1 and np.frombuffer(wav.readframes(2), dtype="<i2").tolist() == [16384, -16384]


def test_track_envelope_follows_the_talking_runs(schedules, tracks, spoken):
    for name, schedule in schedules.items():
        timeline, samples, params = tracks[name]
        assert (params.nchannels, params.sampwidth, params.framerate) == (2, 2, RATE)
        assert params.nframes == round(schedule.n_frames / schedule.rate_hz * RATE)
        # The lines as the track speaks them: a line longer than its typical run is spoken faster.
        runs = talking_runs(schedule)
        fitted = {line: _fitted(line, runs, rate_hz=RATE, voice=VOICE, words_per_minute=175) for line in spoken}
        durations = {line: len(x) / RATE for line, x in fitted.items()}
        pd.testing.assert_frame_equal(timeline, speech_timeline(schedule, durations))
        for line, x in fitted.items():
            typical = (runs.interval_end_s - runs.interval_start_s)[runs.line == line].median()
            if not np.isnan(typical):
                assert len(x) / RATE <= typical, (line, len(x) / RATE, typical)
            if len(x) < len(spoken[line]):  # sped up: the paper's conversation lines, 3.1 and 3.3 s at 175 wpm
                assert "exam" in line or "studied" in line
        assert np.abs(samples).max() <= CEILING + 1 / 32767

        n_bins = len(samples) // BIN
        rms = np.sqrt((samples[: n_bins * BIN] ** 2).mean(axis=1).reshape(n_bins, BIN).mean(axis=1))
        bin_start = np.arange(n_bins) * BIN / RATE
        bin_end = bin_start + BIN / RATE
        runs = talking_runs(schedule)
        inside = np.zeros(n_bins, dtype=bool)
        near = np.zeros(n_bins, dtype=bool)
        for run in runs.itertuples():
            inside |= (bin_start >= run.interval_start_s - 1e-9) & (bin_end <= run.interval_end_s + 1e-9)
            # Within 5 ms of a run: the edges, where an onset's margin or a fade may fall.
            near |= (bin_end > run.interval_start_s - 0.005) & (bin_start < run.interval_end_s + 0.005)
        outside = ~near
        # Heard within 0.1 s of every run's start (one 20 ms bin above -40 dBFS).
        onsets = []
        for run in runs.itertuples():
            first = int(round(run.interval_start_s * RATE / BIN))
            onsets.append(bool((rms[first : first + 5] > 0.01).any()))
        # Silent outside every run: exactly zero samples.
        silent_outside = float((rms[outside] == 0).mean())
        voiced_inside = float((rms[inside] > 0.01).mean())
        assert outside.sum() > 100 and all(onsets) and silent_outside == 1.0, name
        # Inside the runs the voice pauses between repetitions (0.5 s) and between words.
        assert voiced_inside > 0.6, (name, voiced_inside)
