"""Sound: a microphone array's channels -> direction of arrival, voice activity, and who of the bodies talks.

The direction comes from pyroomacoustics' SRP-PHAT or MUSIC over the array's geometry
(:data:`MIC_ARRAYS`), the voice activity from webrtcvad (``webrtcvad-wheels``), and
:class:`TalkerTracker` gives the speech to the body whose angle, seen from the array, is
nearest the direction, with hysteresis (on after a few frames of speech, off after a pause).
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from study.errors import DataError
from study.perception.config import SoundConfig

SPEED_OF_SOUND_M_S = 343.0
"""In air at 20 degrees C."""


@dataclass(frozen=True)
class MicArray:
    """A microphone array's geometry: each microphone in the array's frame (x forward, y left, z up), metres.

    ``linear``: all microphones on one line across the array, which hears front and back alike;
    its directions are then searched in front only (-90 to 90 degrees).
    """

    name: str
    positions_m: np.ndarray
    linear: bool


def _ring(n: int, radius_m: float) -> np.ndarray:
    angles = 2 * np.pi * np.arange(n) / n
    return np.stack([radius_m * np.cos(angles), radius_m * np.sin(angles), np.zeros(n)], axis=1)


MIC_ARRAYS = {
    # Kinect's four microphones on one line across the bar, at -113, 36, 76 and 113 mm from its centre
    # (I. Tashev, "Kinect: audio", Microsoft Research, 2011; the layout Kinect v2 keeps). Positive:
    # the sensor's left, the robot's left when the sensor faces forward.
    "kinect_v2": MicArray("kinect_v2", np.array([[0.0, y, 0.0] for y in (0.113, 0.076, 0.036, -0.113)]), True),
    # ReSpeaker 4-Mic Array: a square, each microphone 32 mm from the centre (ODAS' configuration
    # respeaker_4_mic_array.cfg, introlab/odas).
    "respeaker_4mic": MicArray("respeaker_4mic", _ring(4, 0.032), False),
    # ReSpeaker 6-Mic Circular Array: a ring of radius 46.3 mm (ODAS' respeaker_6_mic_array.cfg).
    "respeaker_6mic": MicArray("respeaker_6mic", _ring(6, 0.0463), False),
}
"""Every supported microphone array by the name a protocol gives it (``robot.perception.sensors.sound.array``)."""


def read_wav(path: Path, array: MicArray) -> tuple[int, np.ndarray]:
    """A multichannel WAV file as its rate and samples, shape (samples, microphones), float in [-1, 1].

    Raises
    ------
    DataError
        ``<path>: ...``: not a WAV file, or not one channel per microphone of the array.
    """
    from scipy.io import wavfile

    try:
        rate, data = wavfile.read(path)
    except (OSError, ValueError) as error:
        raise DataError(f"{path}: not a readable WAV file ({error})") from None
    data = data.reshape(len(data), -1)
    n_mics = len(array.positions_m)
    if data.shape[1] != n_mics:
        raise DataError(f"{path}: {data.shape[1]} channels, the {array.name} array has {n_mics} microphones")
    if np.issubdtype(data.dtype, np.integer):
        scale = float(np.iinfo(data.dtype).max)
        return int(rate), data.astype(np.float64) / scale
    return int(rate), data.astype(np.float64)


def record_device(array: MicArray, seconds: float, rate_hz: int, device: int | str | None = None) -> np.ndarray:
    """Record ``seconds`` from a live microphone array through ``sounddevice``; shape (samples, microphones)."""
    import sounddevice

    channels = len(array.positions_m)
    samples = sounddevice.rec(int(seconds * rate_hz), samplerate=rate_hz, channels=channels, device=device)
    sounddevice.wait()
    return np.asarray(samples, dtype=np.float64)


class ArrayAudio(Protocol):
    """Where a frame's sound comes from: a recording (:class:`RecordedArray`) or a live array (:class:`LiveArray`)."""

    rate_hz: int

    def window(self, t_s: float, length_s: float) -> np.ndarray | None:
        """The ``length_s`` of samples ending at the frame of time ``t_s``, shape (samples, microphones).

        None where there is no full window (before the recording's start or past its end).
        """
        ...


class RecordedArray:
    """A recording's samples, a frame's window cut at the frame's time (time 0 the bodies stream's).

    Examples
    --------
    >>> audio = RecordedArray(1000, np.arange(3000.0).reshape(-1, 1))
    >>> audio.window(1.0, 0.25)[[0, -1], 0].tolist()
    [750.0, 999.0]
    >>> audio.window(0.1, 0.25) is None  # the window would start before the recording
    True
    """

    def __init__(self, rate_hz: int, samples: np.ndarray) -> None:
        self.rate_hz, self.samples = rate_hz, samples

    def window(self, t_s: float, length_s: float) -> np.ndarray | None:
        stop = int(round(t_s * self.rate_hz))
        start = stop - int(round(length_s * self.rate_hz))
        if start < 0 or stop > len(self.samples):
            return None
        return self.samples[start:stop]


class LiveArray:
    """A live microphone array through ``sounddevice.InputStream``: the newest samples, a frame's window from them.

    Parameters
    ----------
    device : int or str
        The sounddevice input (an index or a name).
    array : MicArray
        Its geometry: the stream opens with one channel per microphone.
    rate_hz : int
        The sample rate asked of the device (``robot.perception.sensors.sound.sample_rate_hz``).
    keep_s : float
        How much of the newest sound is kept (at least a frame's window).

    Raises
    ------
    DataError
        ``--audio <device>: ...``: no such input, or it cannot record the array's channels at the rate.

    Notes
    -----
    A live frame is perceived as it arrives, so its window is the newest ``length_s`` of sound
    whatever the frame's time stamp (the sensor's clock is not the sound card's).
    """

    def __init__(self, device: int | str, array: MicArray, rate_hz: int, keep_s: float = 2.0) -> None:
        try:
            import sounddevice
        except OSError as error:  # the wheel is there, PortAudio is not (scripts/setup.sh installs libportaudio2)
            raise DataError(f"--audio {device}: sounddevice cannot load PortAudio ({error})") from None

        self.rate_hz, self.device = rate_hz, device
        channels = len(array.positions_m)
        self._buffer = np.zeros((int(keep_s * rate_hz), channels))
        self._filled = 0
        self._lock = threading.Lock()
        try:
            self._stream = sounddevice.InputStream(
                device=device, channels=channels, samplerate=rate_hz, dtype="float32", callback=self._callback
            )
        except (sounddevice.PortAudioError, ValueError) as error:
            what = " ".join(str(error).split())
            raise DataError(
                f"--audio {device}: cannot record {channels} channels at {rate_hz} Hz from it ({what})"
            ) from None

    def _callback(self, indata: np.ndarray, frames: int, time_info: object, status: object) -> None:
        """sounddevice's callback thread: the block goes to the end of the buffer."""
        block = np.asarray(indata, dtype=float)[-len(self._buffer) :]
        with self._lock:
            self._buffer = np.roll(self._buffer, -len(block), axis=0)
            self._buffer[-len(block) :] = block
            self._filled = min(self._filled + len(block), len(self._buffer))

    def start(self) -> None:
        """Start recording.

        Raises
        ------
        DataError
            ``--audio <device>: cannot start recording (...)``: the device went away since it opened.
        """
        import sounddevice

        try:
            self._stream.start()
        except sounddevice.PortAudioError as error:
            raise DataError(f"--audio {self.device}: cannot start recording ({' '.join(str(error).split())})") from None

    def window(self, t_s: float, length_s: float) -> np.ndarray | None:
        n = int(round(length_s * self.rate_hz))
        with self._lock:
            if self._filled < n:
                return None
            return self._buffer[-n:].copy()

    def close(self) -> None:
        """Stop and close the stream."""
        self._stream.stop()
        self._stream.close()


class SoundLocalizer:
    """Direction of arrival and voice activity of one window of an array's samples.

    Parameters
    ----------
    array : MicArray
    config : SoundConfig
    rate_hz : int
        The samples' rate.
    """

    def __init__(self, array: MicArray, config: SoundConfig, rate_hz: int) -> None:
        import pyroomacoustics
        import webrtcvad

        self.array = array
        self.config = config
        self.rate_hz = rate_hz
        azimuth = np.radians(np.arange(-90.0, 90.5, 1.0) if array.linear else np.arange(0.0, 360.0, 1.0))
        self.doa = pyroomacoustics.doa.algorithms[config.method](
            array.positions_m[:, :2].T, rate_hz, config.nfft, c=SPEED_OF_SOUND_M_S, num_src=1, azimuth=azimuth
        )
        self.azimuth_deg = np.degrees(azimuth)
        low, high = config.freq_range_hz
        bins = np.arange(config.nfft // 2 + 1)
        self._bins = bins[(bins * rate_hz / config.nfft >= low) & (bins * rate_hz / config.nfft <= high)]
        # Steering vectors of the grid, (bins, microphones, directions): pyroomacoustics' own.
        grid = np.arange(len(azimuth))
        self._steer = np.stack([self.doa.mode_vec[self._bins, :, n] for n in grid], axis=-1)
        self._vad = webrtcvad.Vad(config.vad_aggressiveness)
        self._levels: deque[float] = deque(maxlen=config.noise_floor_windows)
        self._stft = pyroomacoustics.transform.stft.analysis

    def spectra(self, samples: np.ndarray) -> np.ndarray:
        """The STFT of a window, shape (microphones, frequencies, frames), as pyroomacoustics' DOA takes it."""
        nfft = self.config.nfft
        return self._stft(samples, nfft, nfft // 2).transpose(2, 1, 0)

    def srp_phat(self, spectra: np.ndarray) -> np.ndarray:
        """The SRP-PHAT cost over the grid (:attr:`azimuth_deg`), as pyroomacoustics' ``SRP`` computes it.

        pyroomacoustics evaluates each direction in a Python loop (about 40 ms for 360 directions);
        this is the same sum, of every bin's PHAT-weighted cross-spectrum's quadratic form in the
        steering vector, in one batched product (tests/perception/test_perception_sound.py checks
        it against ``pyroomacoustics.doa.SRP`` on the same spectra).
        """
        weighted = spectra[:, self._bins, :]
        weighted = weighted / np.maximum(np.abs(weighted), 1e-14)
        bins_first = weighted.transpose(1, 0, 2)
        cross = bins_first @ np.conj(bins_first).transpose(0, 2, 1)
        quadratic = np.sum(np.conj(self._steer) * (cross @ self._steer), axis=(0, 1))
        return np.real(quadratic)

    def direction_deg(self, samples: np.ndarray) -> float:
        """The direction of the loudest source in a window, degrees in the array's frame (positive: left).

        ``samples``: shape (samples, microphones), at least ``nfft`` long. SRP-PHAT through
        :meth:`srp_phat`; MUSIC through pyroomacoustics.
        """
        spectra = self.spectra(samples)
        if self.config.method == "SRP":
            angle = float(self.azimuth_deg[int(np.argmax(self.srp_phat(spectra)))])
        else:
            self.doa.locate_sources(spectra, freq_bins=list(self._bins))
            angle = float(np.degrees(self.doa.azimuth_recon[0]))
        return (angle + 180.0) % 360.0 - 180.0

    def is_speech(self, samples: np.ndarray) -> bool:
        """Whether a window is speech: half its 30 ms frames are to webrtcvad, and it is above the noise floor.

        webrtcvad alone calls steady loud noise speech; the window's level must also be
        ``energy_gate_db`` above the noise floor, the 5th percentile of the last
        ``noise_floor_windows`` windows' levels (once a tenth of that many were heard).
        """
        from scipy.signal import resample_poly

        level = float(np.sqrt(np.mean(samples[:, 0] ** 2)) + 1e-12)
        self._levels.append(level)
        if len(self._levels) * 10 >= self.config.noise_floor_windows:
            floor = float(np.percentile(self._levels, 5))
            if level < floor * 10 ** (self.config.energy_gate_db / 20):
                return False
        mono = samples[:, 0]
        rate = self.config.sample_rate_hz
        if self.rate_hz != rate:
            mono = resample_poly(mono, rate, self.rate_hz)
        pcm = (np.clip(mono, -1, 1) * 32767).astype("<i2")
        step = rate * 30 // 1000
        frames = [pcm[k : k + step].tobytes() for k in range(0, len(pcm) - step + 1, step)]
        if not frames:
            return False
        return sum(self._vad.is_speech(frame, rate) for frame in frames) * 2 >= len(frames)


class TalkerTracker:
    """Who talks, frame by frame: speech from a direction -> the body nearest it, with hysteresis.

    Parameters
    ----------
    config : SoundConfig

    Examples
    --------
    >>> tracker = TalkerTracker(SoundConfig(talk_on_frames=2, talk_off_frames=2))
    >>> bodies = {"a": 30.0, "b": -40.0}
    >>> [sorted(tracker.update(d, bodies)) for d in (28.0, 33.0, None, None, -41.0)]
    [[], ['a'], ['a'], [], []]
    """

    def __init__(self, config: SoundConfig) -> None:
        self.config = config
        self._heard: dict[str, int] = {}
        self._quiet: dict[str, int] = {}
        self._talking: set[str] = set()

    def nearest(self, direction_deg: float, body_angles_deg: dict[str, float]) -> str | None:
        """The body whose angle is nearest the direction, if within ``max_talker_angle_deg``."""
        best, best_gap = None, self.config.max_talker_angle_deg
        for body_id, angle in body_angles_deg.items():
            gap = abs((angle - direction_deg + 180.0) % 360.0 - 180.0)
            if gap <= best_gap:
                best, best_gap = body_id, gap
        return best

    def update(self, direction_deg: float | None, body_angles_deg: dict[str, float]) -> set[str]:
        """One frame: the direction of the speech heard (None: no speech) and each body's angle from the array."""
        speaker = None if direction_deg is None else self.nearest(direction_deg, body_angles_deg)
        for body_id in list(self._heard):
            if body_id not in body_angles_deg:
                self._heard.pop(body_id)
                self._quiet.pop(body_id, None)
                self._talking.discard(body_id)
        for body_id in body_angles_deg:
            if body_id == speaker:
                self._heard[body_id] = self._heard.get(body_id, 0) + 1
                self._quiet[body_id] = 0
            else:
                self._quiet[body_id] = self._quiet.get(body_id, 0) + 1
                self._heard.setdefault(body_id, 0)
                if self._quiet[body_id] >= self.config.talk_off_frames:
                    self._heard[body_id] = 0
            if self._heard[body_id] >= self.config.talk_on_frames:
                self._talking.add(body_id)
            if self._quiet[body_id] >= self.config.talk_off_frames:
                self._talking.discard(body_id)
        return set(self._talking)


__all__ = [
    "MIC_ARRAYS",
    "ArrayAudio",
    "LiveArray",
    "MicArray",
    "RecordedArray",
    "SoundLocalizer",
    "TalkerTracker",
    "read_wav",
    "record_device",
]
