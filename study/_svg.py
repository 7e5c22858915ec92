"""Writing matplotlib figures as SVG files that are the same bytes for the same data.

A rebuilt report or a rerun train stage then changes only where its data did,
and the runner's content hashes see no change where there is none.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

if TYPE_CHECKING:
    import numpy as np
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.typing import RcKeyType


@contextmanager
def svg_style(**rc: Any) -> Iterator[None]:
    """Matplotlib settings under which a figure is drawn for :func:`save_svg`.

    The hash salt fixes the ids matplotlib writes into an SVG; ``svg.fonttype:
    none`` keeps text as text (smaller files, searchable, no font paths).
    """
    import matplotlib  # deferred: matplotlib (about 0.5 s) loads only where a figure is drawn

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt  # after the backend is chosen

    # matplotlib checks each key as it applies the settings; its stubs want the keys as literals.
    settings = cast("dict[RcKeyType, Any]", {"svg.hashsalt": "study", "svg.fonttype": "none", **rc})
    with plt.rc_context(settings):
        yield


def save_svg(figure: Figure, path: Path, **savefig: Any) -> Path:
    """Save ``figure`` to ``path`` as a deterministic SVG, close it and return ``path``.

    Examples
    --------
    >>> import matplotlib.pyplot as plt, tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> def draw():
    ...     with svg_style():
    ...         figure, axes = plt.subplots()
    ...         axes.plot([1, 2, 3])
    ...         return save_svg(figure, folder / "a.svg").read_bytes()
    >>> draw() == draw()
    True
    """
    import matplotlib.pyplot as plt  # deferred: matplotlib loads only where a figure is drawn

    path.parent.mkdir(parents=True, exist_ok=True)
    with svg_style():
        figure.savefig(path, format="svg", metadata={"Date": None, "Creator": None}, **savefig)
    plt.close(figure)
    return path


def label_panels(figure: Figure, axes: np.ndarray, titles: list[str], xlabel: str, ylabel: str) -> None:
    """A row of small panels labelled in the report's sizes (titles 9 pt, axis labels 8, ticks 7, legends 6).

    ``axes`` is ``plt.subplots(..., squeeze=False)``'s array; panels beyond ``titles`` are left as they are,
    the legends go to the lower right (where power curves and shrinking differences leave room), the y label
    on the first panel only, and the figure is laid out tight.
    """
    panels: list[Axes] = list(axes.flat)
    for ax, title in zip(panels, titles, strict=False):
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(xlabel, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6, loc="lower right")
    panels[0].set_ylabel(ylabel, fontsize=8)
    figure.tight_layout()
