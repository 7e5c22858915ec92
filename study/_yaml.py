"""Reading the YAML files a researcher writes, with line numbers for every error.

Protocols, questionnaires, analysis plans and robot scenarios are all read by
:func:`load_yaml_model`: the file is parsed once for its data and once for the
line where each key starts, validated against a pydantic model, and any problem
becomes one :class:`~study.errors.ProtocolError` line
``file:line: key.path[index]: what was expected, got value``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from study.errors import ProtocolError

Model = TypeVar("Model", bound=BaseModel)


def load_yaml_model(path: str | Path, model: type[Model], *, context: Mapping[str, Any] | None = None) -> Model:
    """Read a YAML mapping from ``path`` and validate it as ``model``.

    Parameters
    ----------
    path : str or Path
        The YAML file.
    model : type of pydantic.BaseModel
        The schema of the file.
    context : mapping, optional
        Passed to pydantic's validation (the protocol passes ``{"base_dir": folder}``).

    Returns
    -------
    Model
        The validated model.

    Raises
    ------
    ProtocolError
        One line naming the file, the line and the key path, for a missing
        file, malformed YAML, a file that is not a mapping, an unknown key, a
        wrong type or an impossible value.
    """
    path = Path(path)
    data, lines = read_yaml_mapping(path)
    try:
        return model.model_validate(data, context=dict(context) if context is not None else None)
    except ValidationError as error:
        raise ProtocolError(format_validation_error(path, error, lines)) from None


def read_yaml_mapping(path: Path) -> tuple[dict[str, Any], dict[tuple, int]]:
    """Read a YAML file that must hold a mapping.

    Returns the data and a map from key path (a tuple of keys and list indices)
    to the 1-based line where that value starts, for error messages.

    Raises
    ------
    ProtocolError
        If the file is missing, is not valid YAML or is not a mapping.
    """
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ProtocolError(f"{path}: file not found") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as error:
        raise ProtocolError(f"{path}: cannot read: {error}") from None
    # One parse: compose the node tree (which has the lines), then construct the data from it.
    # PyYAML's own parser, not libyaml's: its messages are the ones users see and tests check.
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        data = loader.construct_document(node) if node is not None else None
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise ProtocolError(f"{path}{where}: malformed YAML: {problem}") from None
    finally:
        loader.dispose()
    if not isinstance(data, dict):
        raise ProtocolError(f"{path}: expected a mapping of keys at the top level, got {type(data).__name__}")
    lines: dict[tuple, int] = {}
    _collect_lines(node, (), lines, yaml.constructor.SafeConstructor())
    return data, lines


def _collect_lines(
    node: yaml.Node | None, key: tuple, lines: dict[tuple, int], constructor: yaml.constructor.SafeConstructor
) -> None:
    if node is None:
        return
    lines[key] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            # A key is a scalar whose tag the composer resolved (``2:`` is the int 2, as in the data).
            name = constructor.construct_object(key_node) if isinstance(key_node, yaml.ScalarNode) else key_node.value
            child = key + (name,)
            _collect_lines(value_node, child, lines, constructor)
            lines[child] = key_node.start_mark.line + 1
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            _collect_lines(item, key + (index,), lines, constructor)


def format_validation_error(path: Path, error: ValidationError, lines: dict[tuple, int]) -> str:
    """One line for the first error of a pydantic ValidationError.

    ``file:line: key.path[index]: what was expected, got value`` with a count of
    further errors, if any.
    """
    errors = error.errors(include_url=False)
    first = errors[0]
    loc = _user_loc(first["loc"])
    line = _line_for(loc, lines)
    where = f"{path}:{line}" if line else f"{path}"
    key = format_loc(loc)
    message = _describe(first)
    more = f" (and {len(errors) - 1} more problem{'s' if len(errors) > 2 else ''})" if len(errors) > 1 else ""
    return f"{where}: {key + ': ' if key else ''}{message}{more}"


def _user_loc(loc: tuple) -> tuple:
    # pydantic inserts the tag of a union member ("ScreenExperiment", "int") and
    # validator names into loc; the user only knows their own keys.
    return tuple(
        part
        for part in loc
        if not (
            isinstance(part, str)
            and (part[:1].isupper() or "[" in part or part in {"function-after", "function-plain", "constrained-str"})
        )
    )


def format_loc(loc: tuple) -> str:
    """``('experiments', 'screen', 'window_sizes', 1)`` -> ``experiments.screen.window_sizes[1]``."""
    text = ""
    for part in loc:
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            text += f".{part}" if text else str(part)
    return text


def _line_for(loc: tuple, lines: dict[tuple, int]) -> int | None:
    for end in range(len(loc), -1, -1):
        if loc[:end] in lines:
            return lines[loc[:end]]
    return None


_EXPECTED = {
    "int_type": "must be an integer",
    "int_parsing": "must be an integer",
    "int_from_float": "must be a whole number",
    "float_type": "must be a number",
    "float_parsing": "must be a number",
    "bool_type": "must be true or false",
    "bool_parsing": "must be true or false",
    "string_type": "must be a string",
    "list_type": "must be a list",
    "dict_type": "must be a mapping of keys",
    "model_type": "must be a mapping of keys",
    "model_attributes_type": "must be a mapping of keys",
    "missing": "required key is missing",
    "extra_forbidden": "unknown key",
    "path_type": "must be a path",
}


def _describe(error: dict[str, Any]) -> str:
    kind = error["type"]
    ctx = error.get("ctx") or {}
    got = error.get("input")
    if kind == "extra_forbidden":
        return "unknown key"
    if kind == "missing":
        return "required key is missing"
    if kind in {"greater_than", "greater_than_equal", "less_than", "less_than_equal"}:
        op = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}[kind]
        bound = ctx.get(
            {"greater_than": "gt", "greater_than_equal": "ge", "less_than": "lt", "less_than_equal": "le"}[kind]
        )
        # An integer bound comes from an integer field (PositiveInt); a float field has 0.0.
        if kind == "greater_than" and bound == 0:
            message = "must be a positive integer" if isinstance(bound, int) else "must be a positive number"
        else:
            message = f"must be {op} {bound}"
    elif kind == "literal_error":
        message = f"must be one of {ctx.get('expected')}"
    elif kind == "string_pattern_mismatch":
        message = f"must match the pattern {ctx.get('pattern')}"
    elif kind in {"too_short", "too_long"}:
        message = error["msg"].replace("List", "list").replace("Value", "value")
    elif kind == "value_error":
        message = str(ctx.get("error", error["msg"]))
    elif kind in _EXPECTED:
        message = _EXPECTED[kind]
    else:
        message = error["msg"][:1].lower() + error["msg"][1:]
    if isinstance(got, (dict, list)) or got is None:
        return message
    return f"{message}, got {_short(got)}"


def _short(value: Any) -> str:
    text = repr(value) if isinstance(value, str) else str(value)
    return text if len(text) <= 60 else text[:57] + "..."
