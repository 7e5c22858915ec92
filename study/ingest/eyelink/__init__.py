"""Read SR Research EyeLink ASC files (the text export of an EDF, ``edf2asc``).

The format (EyeLink 1000 Plus User Manual, section 4 "Data files"): a ``**``
preamble, then lines of these kinds, in time order within each recording block:

* sample lines, which start with the timestamp (a digit): ``<time> <x> <y>
  <pupil>`` per recorded eye, optional velocity, resolution and input columns,
  and a status field of 3 (monocular) or 5 (binocular) characters; fields are
  separated by tabs, missing values are ``.``; in remote mode (``SAMPLES ...
  HTARGET``) the head target's x, y, distance and 13 flags after the status;
  at 2000 Hz converted without fractional times each millisecond twice (the
  second read as t + 0.5 ms, its true time);
* ``MSG <time> [<offset>] <text>``, ``INPUT <time> <value>``, ``BUTTON <time>
  <button> <state>``;
* ``START <time> <eyes> SAMPLES EVENTS`` ... ``END <time> SAMPLES EVENTS RES
  <xr> <yr>`` around each recording block, with the data-description lines
  ``PRESCALER``, ``VPRESCALER``, ``PUPIL``, ``EVENTS`` and ``SAMPLES`` after
  ``START``;
* event lines ``SFIX``/``EFIX``, ``SSACC``/``ESACC``, ``SBLINK``/``EBLINK``;
* calibration reports: ``>>>>>>> CALIBRATION ...`` headers (alone or as a
  message's text) and indented continuation lines of the preceding message;
  the ``!CAL VALIDATION``, ``VALIDATE`` and ``DRIFTCORRECT`` results and the
  ``RECCFG``/``ELCLCFG`` set-up are messages, read into their tables after;
  empty lines; ``;`` or ``#`` comments; a UTF-8 byte-order mark.

Speed (24 to 32 times MNE-Python's reader on a 10-minute 1000 Hz file, read and framed, see
benchmarks/ingest_eyelink.py): the file is mapped, not copied, and scanned as
bytes with numpy (line starts, first characters), never a Python loop per
line. The sample lines, nearly all of the file, come in a few fixed layouts
(edf2asc pads its columns): those of the commonest layouts are decoded eight
bytes at a time straight from the file (:mod:`._fixed_width`), and
pandas' C reader takes only the odd ones; the status field is read from the
bytes too. MSG lines, VFRAME messages and event lines written the usual way are
read in bulk from byte matrices and the positions of their blanks
(:mod:`._bulk_messages`, :mod:`._fast`), the others by regular expression; the rare
lines (block boundaries, descriptions, inputs, calibration headers) are handled
one by one. The bulk readers' fixed cost (a few milliseconds of numpy calls) is
most of a small file's time, so a file with fewer than 2,000 MSG lines (1,000
event lines) has those read by the general readers, as fast there. A line the
bulk readers doubt is always left to the general one, which also finds and
reports a malformed line, so that both give the same result:
``_read_eyelink(..., fast=False)`` reads with the general readers only, and
tests/ingest/test_ingest_eyelink_paths.py compares the two on generated files
of every layout.

The modules, in the order a file is read (:mod:`.reader` sequences them):

=====================  =====================================================================
``_grammar``           the bytes, the lines, and each line's kind (its first bytes)
``_other_lines``       the rare lines, one by one: blocks, inputs, calibration headers, preamble
``_layouts``           what START, the data-description lines and END say: the block and
                       sample layouts, and the blocks table
``_samples``           sample lines (general path, 2000 Hz pairs, the errors of malformed ones)
``_remote``            remote-mode sample lines (the head target after the status)
``_fast``              the fast paths: fixed-width samples, events and VFRAME messages in bulk
``_fixed_width``       the layouts of sample lines, and their columns decoded for all lines at once
``_swar``              the word-at-a-time decoder of a column of numbers
``_bulk_messages``     MSG lines and VFRAME fields read from byte matrices
``_messages``          the messages table, the set-up messages and the frame sync
``_events``            the events table (blinks left open at END closed there)
``_calibration``       the calibrations, validation points and drift corrections
=====================  =====================================================================
"""

from study.ingest.eyelink.reader import _read_eyelink as _read_eyelink  # (fast=False: the differential tests)
from study.ingest.eyelink.reader import read_eyelink
from study.ingest.recording import EyeLinkRecording

__all__ = ["EyeLinkRecording", "read_eyelink"]
