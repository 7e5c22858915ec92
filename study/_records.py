"""Typed records read back from the JSON files that wrote them, strictly, with one-line errors.

A stage (or ``study power``) writes a record as JSON; :func:`load_json_record` reads it back as the
same record through a :class:`pydantic.TypeAdapter` in strict mode (no ``"3"`` for 3), and a file
that is not the record is one :class:`~study.errors.DataError` line naming the file, the first bad
key and what writes the file again.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any, TypeVar

from pydantic import TypeAdapter, ValidationError

from study._yaml import format_validation_error
from study.errors import DataError

Record = TypeVar("Record")


def record_json(record: Any) -> str:
    """A dataclass record as its file's text: an indented JSON mapping, the fields in order, a final newline.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Rate:
    ...     rate_hz: float
    ...     names: tuple[str, ...]
    >>> print(record_json(Rate(25.0, ("a",))), end="")
    {
      "rate_hz": 25.0,
      "names": [
        "a"
      ]
    }
    """
    return json.dumps(asdict(record), indent=2) + "\n"


def load_json_record(path: Path, adapter: TypeAdapter[Record], rewrite: str) -> Record:
    """The record a JSON file holds, validated strictly by ``adapter``.

    Parameters
    ----------
    path : Path
        The JSON file.
    adapter : TypeAdapter
        The record's adapter (a dataclass, nested records included).
    rewrite : str
        What writes the file and how to write it again, the error's last part.

    Raises
    ------
    DataError
        If the file is missing, is not JSON or does not hold the record:
        ``<file>: <first bad key>: <what was expected>; <rewrite>``.

    Examples
    --------
    >>> import tempfile
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Rate:
    ...     rate_hz: float
    >>> path = Path(tempfile.mkdtemp()) / "rate.json"
    >>> _ = path.write_text('{"rate_hz": 25.0}')
    >>> load_json_record(path, TypeAdapter(Rate), "rerun it")
    Rate(rate_hz=25.0)
    >>> _ = path.write_text('{"rate_hz": "25"}')
    >>> load_json_record(path, TypeAdapter(Rate), "rerun it")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    study.errors.DataError: .../rate.json: rate_hz: must be a number, got '25'; rerun it
    """
    try:
        return adapter.validate_json(path.read_bytes(), strict=True)
    except FileNotFoundError:
        raise DataError(f"{path}: missing; {rewrite}") from None
    except ValidationError as error:
        first = error.errors(include_url=False)[0]
        problem = (
            f"{path}: not valid JSON: {first.get('ctx', {}).get('error', first['msg'])}"
            if first["type"] == "json_invalid"
            else format_validation_error(path, error, {})
        )
        raise DataError(f"{problem}; {rewrite}") from None
