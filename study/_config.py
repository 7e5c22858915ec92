"""Building blocks for the typed protocol schema.

Every section of a protocol is a :class:`StrictModel`: unknown keys are refused,
values are validated when the protocol is loaded (not halfway through
training), and the model is frozen so a stage cannot change its configuration.

Paths in a protocol are relative to the protocol file's folder. Fields typed
:data:`InputFile` or :data:`InputDir` must exist; :data:`RelativePath` is only
resolved. Both read the base folder from the validation context
(``{"base_dir": Path}``), which :func:`study.protocol.load_protocol` passes.
A nested section that holds paths must default to ``Field(default_factory=dict)``
rather than to an instance, so that its defaults are validated with that context.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from pydantic import AfterValidator, BaseModel, ConfigDict, ValidationInfo


class StrictModel(BaseModel):
    """A protocol section: unknown keys are errors and values are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


def _resolve(value: Path, info: ValidationInfo) -> Path:
    base = (info.context or {}).get("base_dir")
    value = Path(value).expanduser()
    if not value.is_absolute() and base is not None:
        value = Path(base) / value
    return value.resolve() if value.is_absolute() else value


def _existing_file(value: Path, info: ValidationInfo) -> Path:
    value = _resolve(value, info)
    if not value.is_file():
        raise ValueError(f"file not found: {value}")
    return value


def _existing_dir(value: Path, info: ValidationInfo) -> Path:
    value = _resolve(value, info)
    if not value.is_dir():
        raise ValueError(f"folder not found: {value}")
    return value


RelativePath = Annotated[Path, AfterValidator(_resolve)]
"""A path resolved against the protocol file's folder; it need not exist."""

InputFile = Annotated[Path, AfterValidator(_existing_file)]
"""A path resolved against the protocol file's folder that must be an existing file."""

InputDir = Annotated[Path, AfterValidator(_existing_dir)]
"""A path resolved against the protocol file's folder that must be an existing folder."""


class PerExperiment(StrictModel):
    """A stage's slice that holds one entry per configured experiment (``screen``, ``vr``).

    Subclasses declare ``screen`` and ``vr`` fields that default to None (the
    experiment is not in the protocol).
    """

    def items(self) -> list[tuple[str, object]]:
        """The configured experiments as (name, section) pairs, screen first."""
        return [(name, getattr(self, name)) for name in ("screen", "vr") if getattr(self, name, None) is not None]

    def names(self) -> list[str]:
        """The configured experiments' names, screen first."""
        return [name for name, _ in self.items()]
