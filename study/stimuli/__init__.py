"""The stimuli shown to participants, rendered from their schedules (paper sections 3.1.1 and 3.1.2).

The stage :func:`run` turns each configured experiment's schedule into the clip a lab
shows: the screen (2D) clip as an H.264 MP4 at the schedule's 24 fps, the VR clip as a
360-degree equirectangular MP4 at 25 fps with spherical metadata, both with the people's
voices; and, from the rendered geometry, every target's area of interest on every frame,
which labelling and the simulated participants use.
"""

from study._lazy import lazy_exports

# Public names and where they live, imported on first use (study/_lazy.py): reading a
# protocol imports study.stimuli.config, and must not import MuJoCo or ffmpeg.
_EXPORTS = {
    "ScreenStimuliConfig": "study.stimuli.config",
    "StimuliConfig": "study.stimuli.config",
    "VRStimuliConfig": "study.stimuli.config",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = sorted(_EXPORTS)
