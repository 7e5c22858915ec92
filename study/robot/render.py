"""Rendering the scene into frames (third-person view, robot's-eye inset, caption) and MP4 files.

Renderers hold OpenGL contexts; :class:`FrameRenderer` closes them explicitly (a ``with``
block), so nothing is freed by the garbage collector at interpreter exit, where OSMesa and
EGL contexts can fail noisily.
"""

from __future__ import annotations

import logging
import queue
import threading
from pathlib import Path

import imageio_ffmpeg
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from study._mujoco import backend_in_use, import_mujoco
from study.robot.config import VideoConfig
from study.robot.scene import Scene

log = logging.getLogger("study")

QUEUE_FRAMES = 8
"""Frames that may wait for the encoder."""

INSET_FRACTION = 0.26
"""Width of the robot's-eye inset as a fraction of the frame width."""


class FrameRenderer:
    """Render frames of a :class:`~study.robot.scene.Scene`.

    Parameters
    ----------
    scene : Scene
    width_px, height_px : int
    video : VideoConfig
        Shadows, multisampling, the inset and the caption.
    camera : str, optional
        A camera of scene.xml: ``front`` (three-quarter front view), ``overview`` (behind the
        robot) or ``eyes`` (the robot's view); default: ``video.camera``.

    Examples
    --------
    >>> with FrameRenderer(scene, 320, 240, VideoConfig()) as renderer:  # doctest: +SKIP
    ...     image = renderer.render(caption="t = 0.0 s")
    """

    def __init__(
        self, scene: Scene, width_px: int, height_px: int, video: VideoConfig, camera: str | None = None
    ) -> None:
        self.scene = scene
        self.width_px, self.height_px = width_px, height_px
        self.video = video
        model = scene.model
        # The offscreen buffer's multisampling is fixed when the GL context is made.
        model.vis.quality.offsamples = video.multisamples
        # An offscreen buffer larger than the frame costs time on every frame (OSMesa).
        model.vis.global_.offwidth = width_px
        model.vis.global_.offheight = height_px
        self.camera = model.camera(camera if camera is not None else video.camera).id
        self._renderers: list = []  # mujoco.Renderer objects, closed by close()
        self._main = self._open(height_px, width_px)
        self._inset = None
        if video.inset:
            inset_w = max(16, int(width_px * INSET_FRACTION) // 2 * 2)
            inset_h = max(12, int(inset_w * height_px / width_px) // 2 * 2)
            self._inset = self._open(inset_h, inset_w)
        self._frame = np.empty((height_px, width_px, 3), dtype=np.uint8)
        self._font = _font(max(10, height_px // 24)) if video.caption else None
        self.backend = backend_in_use()

    def _open(self, height: int, width: int):
        mujoco = import_mujoco()
        renderer = mujoco.Renderer(self.scene.model, height, width)
        self._renderers.append(renderer)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.video.shadows
        return renderer

    def __enter__(self) -> FrameRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Free the OpenGL contexts (idempotent)."""
        while self._renderers:
            self._renderers.pop().close()

    def render(self, caption: str | None = None) -> np.ndarray:
        """The current scene as an RGB frame (height, width, 3); the array is reused by the next call."""
        data = self.scene.data
        self._main.update_scene(data, camera=self.camera)
        self._main.render(out=self._frame)
        if self._inset is not None:
            self._inset.update_scene(data, camera=self.scene.eyes_camera)
            inset = self._inset.render()
            h, w = inset.shape[:2]
            # Bottom right, above the caption strip: floor there, the people stand higher up.
            margin = max(2, self.width_px // 100)
            bottom = self.height_px - (_caption_height(self.height_px) if self._font is not None else 0) - margin
            top, left = bottom - h, self.width_px - w - margin
            self._frame[top - 2 : top + h + 2, left - 2 : left + w + 2] = 255
            self._frame[top : top + h, left : left + w] = inset
        if self._font is not None and caption:
            _draw_caption(self._frame, caption, self._font)
        return self._frame


def _font(size_px: int) -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    try:
        return ImageFont.load_default(size=size_px)
    except (TypeError, OSError, ImportError):  # Pillow without FreeType: the fixed bitmap font
        return ImageFont.load_default()


def _caption_height(height_px: int) -> int:
    return max(14, int(height_px * 0.075))


def _draw_caption(frame: np.ndarray, text: str, font) -> None:
    """Darken a strip at the bottom of ``frame`` and write ``text`` on it, in place."""
    height = frame.shape[0]
    strip_h = _caption_height(height)
    strip = frame[height - strip_h :]
    strip[:] = (strip.astype(np.uint16) * 2 // 7).astype(np.uint8)
    image = Image.fromarray(strip)
    ImageDraw.Draw(image).text((strip_h // 3, strip_h // 2), text, fill=(255, 255, 255), font=font, anchor="lm")
    strip[:] = np.asarray(image)


class VideoWriter:
    """Write RGB frames to an H.264 MP4 through imageio-ffmpeg (whose wheel ships ffmpeg).

    The file carries no metadata (``-map_metadata -1``, bit-exact muxing): nothing in it
    tells which condition it shows, and the same frames always give the same bytes.

    Frames go to ffmpeg from a background thread through a short queue: a 640 x 480 frame is
    14 times a pipe's buffer, so writing it directly would make rendering wait for the
    encoder on every frame instead of running beside it (about 1.9x faster on 2 cores).

    Parameters
    ----------
    path : Path
    width_px, height_px : int
        Even frame sizes.
    fps : int
    crf : int
    preset : str
        x264 settings (:class:`~study.robot.config.VideoConfig`).
    """

    def __init__(
        self, path: Path, width_px: int, height_px: int, fps: int, crf: int = 20, preset: str = "veryfast"
    ) -> None:
        self.path = Path(path)
        self.frames = 0
        self._writer = imageio_ffmpeg.write_frames(
            str(self.path),
            (width_px, height_px),
            fps=fps,
            codec="libx264",
            pix_fmt_in="rgb24",
            pix_fmt_out="yuv420p",
            quality=None,
            macro_block_size=2,
            ffmpeg_log_level="error",
            output_params=[
                "-preset",
                preset,
                "-crf",
                str(crf),
                "-map_metadata",
                "-1",
                "-fflags",
                "+bitexact",
                "-flags:v",
                "+bitexact",
                "-movflags",
                "+faststart",
            ],
        )
        self._writer.send(None)  # start ffmpeg
        self._queue: queue.Queue[np.ndarray | None] = queue.Queue(maxsize=QUEUE_FRAMES)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._feed, name="ffmpeg-feed", daemon=True)
        self._thread.start()

    def _feed(self) -> None:
        try:
            while (frame := self._queue.get()) is not None:
                self._writer.send(frame)
        except BaseException as error:  # noqa: BLE001  (re-raised in the caller's thread)
            self._error = error
            while self._queue.get() is not None:  # keep the producer from blocking
                pass

    def write(self, frame: np.ndarray) -> None:
        """Queue one RGB frame (height, width, 3) of uint8; it is copied."""
        if self._error is not None:
            raise self._error
        self._queue.put(np.array(frame, dtype=np.uint8, order="C", copy=True))
        self.frames += 1

    def close(self) -> None:
        """Finish the file (waits for ffmpeg); re-raises an error of the encoder."""
        if self._writer is None:
            return
        self._queue.put(None)
        self._thread.join()
        writer, self._writer = self._writer, None
        if self._error is not None:
            raise self._error
        writer.close()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_video_info(path: Path) -> tuple[int, int, int]:
    """(frame count, width, height) of a video, by decoding it with imageio-ffmpeg."""
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = reader.__next__()
    width, height = meta["size"]
    count = sum(1 for _ in reader)
    return count, width, height
