"""Device readers and framing: recordings in the devices' own formats in, stimulus frames out.

* :func:`read_eyelink` reads an SR Research EyeLink ASC file into an
  :class:`EyeLinkRecording` (samples, messages, events, blocks, frame sync);
  :func:`read_gaze_csv` reads the plain gaze CSV into the same type, and so do
  :func:`read_tobii_pro_lab`, :func:`read_titta`, :func:`read_titta_hdf5` (Tobii), :func:`read_iohub`
  (PsychoPy), :func:`read_pupil_core`, :func:`read_neon` (Pupil Labs) and :func:`read_begaze` (SMI);
  :func:`read_screen_recording` picks the reader a file needs (:mod:`study.ingest.formats`).
  :func:`read_edf` reads the EDF itself (through eyelinkio's edfapi) into the same type.
* :func:`bin_to_frames` averages the valid samples of each 24 fps frame,
  42/42/41 samples at 1000 Hz as in the paper, aligned on the frame-sync messages.
* :func:`read_headset` reads an Oculus Quest head-orientation CSV (Euler angles
  or Unity quaternions); :func:`resample_headset` puts it on the 0.04 s time base;
  :func:`read_eye_headset` reads an eye-tracked headset's log (head pose and
  eye-in-head gaze) as gaze in the world.

The formats are described in docs/formats.md.
"""

from study._lazy import lazy_exports

# Public names and where they live, imported on first use: loading a protocol
# imports this package (for its config module) and must stay fast.
_EXPORTS = {
    "EyeLinkRecording": "study.ingest.recording",
    "FRAME_COLUMNS": "study.ingest.framing",
    "HEADSET_COLUMNS": "study.ingest.headset",
    "VFRAME_PATTERN": "study.ingest.recording",
    "bin_to_frames": "study.ingest.framing",
    "frame_sample_counts": "study.ingest.framing",
    "frame_sync_from_messages": "study.ingest.recording",
    "clip_start_sync": "study.ingest.clip",
    "detect_format": "study.ingest.formats",
    "read_begaze": "study.ingest.smi",
    "read_eye_headset": "study.ingest.eyegaze",
    "read_edf": "study.ingest.edf",
    "read_eyelink": "study.ingest.eyelink",
    "read_gaze_csv": "study.ingest.gaze_csv",
    "read_headset": "study.ingest.headset",
    "read_iohub": "study.ingest.iohub",
    "read_neon": "study.ingest.neon",
    "read_pupil_core": "study.ingest.pupil",
    "read_screen_recording": "study.ingest.formats",
    "read_titta": "study.ingest.tobii",
    "read_titta_hdf5": "study.ingest.tobii",
    "read_tobii_pro_lab": "study.ingest.tobii",
    "resample_headset": "study.ingest.headset",
    "unity_quaternion_to_euler": "study.ingest.headset",
    "wrap_deg": "study.ingest.headset",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = sorted(_EXPORTS)
