"""Which reader a screen recording needs, told from its suffix and its first bytes, and reading it.

* ``eyelink``: a ``.asc`` file, and any file no other rule claims (:func:`study.ingest.read_eyelink`).
* ``tobii_pro_lab``: a header naming ``Recording timestamp`` (Tobii Studio: ``RecordingTimestamp``)
  (:func:`study.ingest.tobii.read_tobii_pro_lab`).
* ``titta``: a header naming ``system_time_stamp`` and ``left_`` or ``right_gaze_point_on_display_area_x``
  (:func:`study.ingest.tobii.read_titta`).
* ``titta_hdf5``: an HDF5 file with a ``gaze`` table, as Titta saves it (:func:`study.ingest.tobii.read_titta_hdf5`).
* ``iohub``: another HDF5 file (``.hdf5``, ``.h5``, or HDF5's signature) with ioHub's ``/data_collection/events``
  (:func:`study.ingest.iohub.read_iohub`).
* ``pupil_core``: a header naming ``gaze_timestamp`` with ``norm_pos_x`` (Pupil Player's
  ``gaze_positions.csv``) or ``x_norm`` (its surface gaze) (:func:`study.ingest.pupil.read_pupil_core`).
* ``begaze``: a first line ``## [BeGaze]`` or ``## [iView]`` (:func:`study.ingest.smi.read_begaze`).
* ``neon``: a Pupil Labs Neon recording folder, or its ``info.json`` (:func:`study.ingest.neon.read_neon`).
* ``gaze_csv``: any other ``.csv`` or ``.tsv``, or a header naming ``time_ms`` (:func:`study.ingest.read_gaze_csv`).
"""

from __future__ import annotations

from pathlib import Path

from study.errors import DataError
from study.ingest.neon import is_neon_recording, neon_files
from study.ingest.recording import EyeLinkRecording

FORMATS = ("eyelink", "gaze_csv", "tobii_pro_lab", "titta", "iohub", "pupil_core", "begaze", "titta_hdf5", "neon")
"""Every screen recording format, as ``qc.csv``'s ``device`` column names it."""

_TEXT_SUFFIXES = (".csv", ".tsv", ".txt")


def _first_line(path: Path) -> str:
    """The first non-empty line of a text file ('' if unreadable)."""
    try:
        with open(path, "rb") as file:
            head = file.read(4096).decode("utf-8", errors="replace").lstrip("\ufeff")
    except OSError:
        return ""
    return next((line.strip() for line in head.splitlines() if line.strip()), "")


def _header_words(path: Path) -> list[str]:
    """The first non-empty, non-comment line's cells (lower case, unit suffixes kept), '' if unreadable."""
    try:
        with open(path, "rb") as file:
            head = file.read(65536)
    except OSError:
        return []
    if head.startswith((b"\xff\xfe", b"\xfe\xff")):
        text = head.decode("utf-16", errors="replace")
    else:
        text = head.decode("utf-8", errors="replace").lstrip("\ufeff")
    first = next((line for line in text.splitlines() if line.strip() and not line.startswith("#")), "")
    for delimiter in ("\t", ";"):
        first = first.replace(delimiter, ",")
    return [w.replace('"', "").strip().lower() for w in first.split(",")]


HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def _is_hdf5(path: Path) -> bool:
    try:
        with open(path, "rb") as file:
            return file.read(8) == HDF5_SIGNATURE
    except OSError:
        return False


def _hdf5_format(path: Path) -> str:
    """``titta`` for a file with Titta's ``gaze`` table, else ``iohub`` (whose reader refuses what is not)."""
    import h5py

    try:
        with h5py.File(path, "r") as file:
            return "titta_hdf5" if "gaze" in file and "data_collection" not in file else "iohub"
    except OSError:
        return "iohub"


def detect_format(path: str | Path) -> str:
    """The format of a screen recording (one of :data:`FORMATS`).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    str

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (folder / "a.tsv").write_text("Recording timestamp [ms]\\tSensor\\n")
    >>> _ = (folder / "b.csv").write_text("time_ms,x_px,y_px\\n")
    >>> detect_format(folder / "a.tsv"), detect_format(folder / "b.csv"), detect_format(folder / "c.ASC")
    ('tobii_pro_lab', 'gaze_csv', 'eyelink')
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".asc":
        return "eyelink"
    if (path.name == "info.json" or path.is_dir()) and is_neon_recording(path):
        return "neon"
    if _is_hdf5(path):
        return _hdf5_format(path)
    if _first_line(path).startswith(("## [BeGaze]", "## [iView]")):
        return "begaze"
    words = _header_words(path)
    bare = {w.split("[")[0].strip() for w in words}
    if "recording timestamp" in bare or "recordingtimestamp" in bare:
        return "tobii_pro_lab"
    display_x = {"left_gaze_point_on_display_area_x", "right_gaze_point_on_display_area_x"}
    if "system_time_stamp" in bare and bare & display_x:
        return "titta"
    if "gaze_timestamp" in bare and bare & {"norm_pos_x", "x_norm"}:
        return "pupil_core"
    if suffix in (".csv", ".tsv") or "time_ms" in bare:
        return "gaze_csv"
    return "eyelink"


def recording_files(path: str | Path, fmt: str | None = None) -> tuple[Path, list[Path]]:
    """Every file a recording's reader reads, and the folder they lie in together.

    Most formats are one file. Titta's messages lie beside its gaze (``<stem>_msg<suffix>``); a
    Pupil Player export's gaze is read from its ``surfaces/`` folder, with ``annotations.csv``; a
    Neon recording is its folder's streams (``info.json`` first).
    A copy of a recording (the participants stage's ``raw/``) keeps these files' places under
    the folder.

    Parameters
    ----------
    path : str or Path
        The recording, as the protocol names it.
    fmt : str, optional
        Its format; default :func:`detect_format`.

    Returns
    -------
    folder : Path
        The folder the files are placed under.
    files : list of Path
        ``path`` first, then the files beside it that exist.

    Examples
    --------
    >>> recording_files(Path("lab/p01.asc"))
    (PosixPath('lab'), [PosixPath('lab/p01.asc')])
    """
    path = Path(path)
    fmt = detect_format(path) if fmt is None else fmt
    if fmt == "titta":
        messages = path.with_name(f"{path.stem}_msg{path.suffix}")
        return path.parent, [path, *([messages] if messages.is_file() else [])]
    if fmt == "neon":
        return neon_files(path)
    if fmt == "pupil_core":
        from study.ingest.pupil import surface_file

        root = path.parent.parent if path.parent.name == "surfaces" else path.parent
        others = []
        try:
            others.append(surface_file(path))
        except DataError:  # (the reader says why, when the copy is read)
            pass
        others += [p for p in (root / "annotations.csv",) if p.is_file()]
        return root, [path, *(p for p in others if p != path)]
    return path.parent, [path]


def read_screen_recording(
    path: str | Path,
    fmt: str | None = None,
    *,
    frame_pattern: str | None = None,
    screen_px: tuple[float, float] = (1920, 1080),
) -> EyeLinkRecording:
    """Read a screen recording with the reader its format needs.

    Parameters
    ----------
    path : str or Path
    fmt : str, optional
        One of :data:`FORMATS`; default :func:`detect_format`.
    frame_pattern : str, optional
        The frame-sync pattern searched in the messages.
    screen_px : (float, float)
        The display in pixels (trackers that give gaze normalised to the display are scaled to it).

    Returns
    -------
    EyeLinkRecording
    """
    path = Path(path)
    fmt = detect_format(path) if fmt is None else fmt
    if fmt == "eyelink":
        from study.ingest.eyelink import read_eyelink

        return read_eyelink(path, frame_pattern=frame_pattern)
    if fmt == "gaze_csv":
        from study.ingest.gaze_csv import read_gaze_csv

        return read_gaze_csv(path, frame_pattern=frame_pattern)
    if fmt == "tobii_pro_lab":
        from study.ingest.tobii import read_tobii_pro_lab

        return read_tobii_pro_lab(path, frame_pattern=frame_pattern)
    if fmt == "titta":
        from study.ingest.tobii import read_titta

        return read_titta(path, frame_pattern=frame_pattern, screen_px=screen_px)
    if fmt == "titta_hdf5":
        from study.ingest.tobii import read_titta_hdf5

        return read_titta_hdf5(path, frame_pattern=frame_pattern, screen_px=screen_px)
    if fmt == "iohub":
        from study.ingest.iohub import read_iohub

        return read_iohub(path, frame_pattern=frame_pattern, screen_px=screen_px)
    if fmt == "pupil_core":
        from study.ingest.pupil import read_pupil_core

        return read_pupil_core(path, frame_pattern=frame_pattern, screen_px=screen_px)
    if fmt == "begaze":
        from study.ingest.smi import read_begaze

        return read_begaze(path, frame_pattern=frame_pattern)
    if fmt == "neon":
        from study.ingest.neon import read_neon

        return read_neon(path, frame_pattern=frame_pattern)
    raise ValueError(f"unknown recording format {fmt!r}; expected one of {', '.join(FORMATS)}")
