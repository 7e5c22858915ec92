"""Device readers and framing: recordings in the devices' own formats in, stimulus frames out.

* :func:`read_eyelink` reads an SR Research EyeLink ASC file into an
  :class:`EyeLinkRecording` (samples, messages, events, blocks, frame sync);
  :func:`read_gaze_csv` reads the plain gaze CSV into the same type.
* :func:`bin_to_frames` averages the valid samples of each 24 fps frame,
  42/42/41 samples at 1000 Hz as in the paper, aligned on the frame-sync messages.
* :func:`read_headset` reads an Oculus Quest head-orientation CSV (Euler angles
  or Unity quaternions); :func:`resample_headset` puts it on the 0.04 s time base.

The formats are described in docs/formats.md.
"""

from study.ingest.eyelink import read_eyelink
from study.ingest.framing import FRAME_COLUMNS, bin_to_frames, frame_sample_counts
from study.ingest.gaze_csv import read_gaze_csv
from study.ingest.headset import HEADSET_COLUMNS, read_headset, resample_headset, unity_quaternion_to_euler, wrap_deg
from study.ingest.recording import VFRAME_PATTERN, EyeLinkRecording, frame_sync_from_messages

__all__ = [
    "FRAME_COLUMNS",
    "HEADSET_COLUMNS",
    "VFRAME_PATTERN",
    "EyeLinkRecording",
    "bin_to_frames",
    "frame_sample_counts",
    "frame_sync_from_messages",
    "read_eyelink",
    "read_gaze_csv",
    "read_headset",
    "resample_headset",
    "unity_quaternion_to_euler",
    "wrap_deg",
]
