"""Time robot.films' import of a 2-minute filmed session on each of its paths (issue 26).

Makes three 120-s films of 640 x 480 at 25 fps with sound (ffmpeg's test pattern and a tone):
an MJPEG AVI with PCM sound (re-encoded), an H.264 MP4 with its index at the end (remuxed) and a
browser-safe H.264 MP4 (copied stream by stream), and times :func:`study.robot.films.import_film`
on each: the full decode that checks the frames, the conversion and the served file's header.
Each time is printed beside the film's own length, as a ratio (below 1: faster than playing it).

Run: ``.venv/bin/python benchmarks/film_import.py``
"""

from __future__ import annotations

import subprocess
import tempfile
import time
from pathlib import Path

import imageio_ffmpeg

from study.robot.config import FilmsConfig
from study.robot.films import import_film

DURATION_S = 120.0
"""The paper's videos: two comparable 2-minute sessions."""
SOURCE = [
    *("-f", "lavfi", "-i", f"testsrc2=size=640x480:rate=25:duration={DURATION_S:g}"),
    *("-f", "lavfi", "-i", f"sine=frequency=440:duration={DURATION_S:g}"),
]
H264 = ["-c:v", "libx264", "-preset", "veryfast", "-pix_fmt", "yuv420p", "-c:a", "aac"]
FILMS = {
    "mjpeg.avi": ["-c:v", "mjpeg", "-q:v", "5", "-c:a", "pcm_s16le"],
    "moov_last.mp4": H264,
    "browser_safe.mp4": [*H264, "-movflags", "+faststart"],
}


def main() -> None:
    ffmpeg = [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-y"]
    with tempfile.TemporaryDirectory() as folder:
        for name, codecs in FILMS.items():
            source = Path(folder) / name
            subprocess.run([*ffmpeg, *SOURCE, *codecs, str(source)], check=True)
            start = time.perf_counter()
            served = Path(folder) / f"served_{name}.mp4"
            film = import_film("screen", source, served, FilmsConfig(videos={}), DURATION_S)
            seconds = time.perf_counter() - start
            print(
                f"{name:18s} {film.action:11s} {seconds:6.1f} s for a {DURATION_S:g}-s film "
                f"({seconds / DURATION_S:.2f} x its length)"
            )


if __name__ == "__main__":
    main()
