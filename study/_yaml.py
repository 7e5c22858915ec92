"""Reading the YAML files a researcher writes, with line numbers for every error.

Protocols, questionnaires, analysis plans and robot scenarios are all read by
:func:`load_yaml_model`: the file is parsed once for its data and once for the
line where each key starts, validated against a pydantic model, and any problem
becomes one :class:`~study.errors.ProtocolError` line
``file:line: key.path[index]: what was expected, got value``.
"""

from __future__ import annotations

import re
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails

from study._textio import read_text
from study.errors import ProtocolError

Model = TypeVar("Model", bound=BaseModel)

KeyPath = tuple[object, ...]
"""Keys and list indices from a file's top down to a value: ``("experiments", "screen", "window_sizes", 1)``."""


MAX_DEPTH = 64
"""Deepest nesting of mappings and lists a file may have (a protocol needs 6)."""

MAX_NODES = 200_000
"""Most values a file may stand for once its aliases are expanded (the paper's protocol has about 300).

A YAML alias repeats a whole subtree, so a few lines of aliases of aliases
(a "billion laughs") stand for more values than memory holds; they are
refused before anything walks the expansion.
"""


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
        key given twice, a yes/no value where a number is meant, a wrong type
        or an impossible value.
    """
    return load_yaml_model_with_lines(path, model, context=context)[0]


def load_yaml_model_with_lines(
    path: str | Path, model: type[Model], *, context: Mapping[str, Any] | None = None
) -> tuple[Model, dict[KeyPath, int]]:
    """:func:`load_yaml_model`, and the line of each key path (for checks made after validation)."""
    path = Path(path)
    data, lines = read_yaml_mapping(path)
    problem = find_bool_for_number(data, model)
    if problem is not None:
        loc, value = problem
        line = _line_for(loc, lines)
        where = f"{path}:{line}" if line else f"{path}"
        raise ProtocolError(f"{where}: {format_loc(loc)}: must be a number, got the yes/no value {value}")
    try:
        validated = model.model_validate(data, context=dict(context) if context is not None else None)
    except ValidationError as error:
        raise ProtocolError(format_validation_error(path, error, lines)) from None
    return validated, lines


def read_yaml_mapping(path: Path) -> tuple[dict[str, Any], dict[KeyPath, int]]:
    """Read a YAML file that must hold a mapping.

    Returns the data and a map from key path (a tuple of keys and list indices)
    to the 1-based line where that value starts, for error messages.

    Raises
    ------
    ProtocolError
        If the file is missing, is not text, is not valid YAML, is empty or
        is not a mapping, gives a key twice, nests deeper than
        :data:`MAX_DEPTH` or expands to more than :data:`MAX_NODES` values.
    """
    path = Path(path)
    text = read_text(path, error=ProtocolError)
    # One parse: compose the node tree (which has the lines), then construct the data from it.
    # PyYAML's own parser, not libyaml's: its messages are the ones users see and tests check.
    deep = _DEEP_FLOW.search(text)
    if deep is not None:
        # Before PyYAML's scanner, whose look-ahead over open brackets takes quadratic time.
        line = text.count("\n", 0, deep.start()) + 1
        raise ProtocolError(f"{path}:{line}: nested more than {MAX_DEPTH} levels deep")
    loader = _Loader(text, path)
    try:
        node = loader.get_single_node()
        if node is not None:
            _check_tree(node, path)
        data = loader.construct_document(node) if node is not None else None
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise ProtocolError(f"{path}{where}: malformed YAML: {problem}") from None
    except RecursionError:
        # PyYAML's composer recurses once per level; this deep is never a protocol.
        raise ProtocolError(f"{path}: nested more than {MAX_DEPTH} levels deep") from None
    finally:
        loader.dispose()
    if data is None and (node is None or not text.strip("\n\t \ufeff")):
        raise ProtocolError(f"{path}: the file is empty, expected a mapping of keys")
    if not isinstance(data, dict):
        what = "nothing (null)" if data is None else type(data).__name__
        raise ProtocolError(f"{path}: expected a mapping of keys at the top level, got {what}")
    lines: dict[KeyPath, int] = {}
    _collect_lines(node, (), lines, yaml.constructor.SafeConstructor(), set())
    return data, lines


_DEEP_FLOW = re.compile(r"[\[{](?:\s*[\[{]){" + str(MAX_DEPTH) + "}")


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing nesting deeper than MAX_DEPTH while it composes (its composer recurses)."""

    def __init__(self, text: str, path: Path) -> None:
        super().__init__(text)
        self.path = path
        self.depth = 0

    def compose_node(self, parent: yaml.Node | None, index: yaml.Node | int | None) -> yaml.Node:
        self.depth += 1
        try:
            if self.depth > MAX_DEPTH:
                line = self.peek_event().start_mark.line + 1  # type: ignore[no-untyped-call]  # types-PyYAML leaves Parser.peek_event unannotated
                raise ProtocolError(f"{self.path}:{line}: nested more than {MAX_DEPTH} levels deep")
            return super().compose_node(parent, index)
        finally:
            self.depth -= 1


def _check_tree(root: yaml.Node, path: Path) -> None:
    """Refuse keys given twice, nesting deeper than MAX_DEPTH and alias expansions beyond MAX_NODES.

    The node tree shares the node of an anchor wherever an alias names it, so
    each node is visited once and its expanded size is computed from its
    children's (a billion laughs costs a few dozen steps here, not 10^9).
    """
    constructor = yaml.constructor.SafeConstructor()
    sizes: dict[int, int] = {}
    # Iterative post-order walk: a deep file must not hit Python's recursion limit here.
    stack: list[tuple[yaml.Node, int, bool]] = [(root, 1, False)]
    while stack:
        node, depth, done = stack.pop()
        if id(node) in sizes and not done:
            continue
        if depth > MAX_DEPTH:
            raise ProtocolError(f"{path}:{node.start_mark.line + 1}: nested more than {MAX_DEPTH} levels deep")
        children = _children(node)
        if done:
            total = 1 + sum(sizes[id(child)] for child in children)
            if total > MAX_NODES:
                raise ProtocolError(
                    f"{path}:{node.start_mark.line + 1}: its aliases expand to more than {MAX_NODES:,} values; "
                    "write the values out or use fewer nested aliases"
                )
            sizes[id(node)] = total
            continue
        if isinstance(node, yaml.MappingNode):
            _refuse_duplicate_keys(node, path, constructor)
        stack.append((node, depth, True))
        stack.extend((child, depth + 1, False) for child in children if id(child) not in sizes)


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.MappingNode):
        return [part for pair in node.value for part in pair]
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    return []


def _refuse_duplicate_keys(node: yaml.MappingNode, path: Path, constructor: yaml.constructor.SafeConstructor) -> None:
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        if not isinstance(key_node, yaml.ScalarNode) or key_node.tag == "tag:yaml.org,2002:merge":
            continue
        try:
            key = constructor.construct_object(key_node)
            hash(key)
        except (yaml.YAMLError, TypeError):
            continue
        line = key_node.start_mark.line + 1
        if key in seen:
            raise ProtocolError(
                f"{path}:{line}: key {key_node.value!r} is given twice in one mapping (first on line {seen[key]}); "
                "YAML would keep only the last one"
            )
        seen[key] = line


def _collect_lines(
    node: yaml.Node | None,
    key: KeyPath,
    lines: dict[KeyPath, int],
    constructor: yaml.constructor.SafeConstructor,
    visited: set[int],
) -> None:
    if node is None:
        return
    lines[key] = node.start_mark.line + 1
    if id(node) in visited:
        # An alias of a subtree already walked: its keys have lines under the anchor's path.
        return
    visited.add(id(node))
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            # A key is a scalar whose tag the composer resolved (``2:`` is the int 2, as in the data).
            name = constructor.construct_object(key_node) if isinstance(key_node, yaml.ScalarNode) else key_node.value
            child = key + (name,)
            _collect_lines(value_node, child, lines, constructor, visited)
            lines[child] = key_node.start_mark.line + 1
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            _collect_lines(item, key + (index,), lines, constructor, visited)


def find_bool_for_number(data: Any, annotation: Any, loc: KeyPath = ()) -> tuple[KeyPath, bool] | None:
    """The key path and value of the first yes/no value where ``annotation`` expects a number, if any.

    YAML reads ``yes``, ``no``, ``on``, ``off``, ``true`` and ``false`` as
    booleans, and pydantic would take True for the integer 1: ``window_sizes:
    [yes]`` would silently be a one-frame window. A field that accepts a
    boolean (``bool``, ``bool | int``) keeps it.

    Examples
    --------
    >>> find_bool_for_number({"sizes": [12, True]}, dict[str, list[int]])
    (('sizes', 1), True)
    >>> find_bool_for_number({"flag": True}, dict[str, bool | int]) is None
    True
    """
    annotation = _unwrap(annotation)
    origin = typing.get_origin(annotation)
    if isinstance(data, bool):
        return (loc, data) if _expects_number(annotation) else None
    if isinstance(annotation, type) and issubclass(annotation, BaseModel) and isinstance(data, dict):
        fields = annotation.model_fields
        by_name = {(field.alias or name): field for name, field in fields.items()} | dict(fields)
        for key, value in data.items():
            field = by_name.get(key)
            if field is not None:
                found = find_bool_for_number(value, field.annotation, loc + (key,))
                if found is not None:
                    return found
        return None
    if origin in (typing.Union, types.UnionType):
        for member in typing.get_args(annotation):
            member = _unwrap(member)
            if isinstance(data, dict) and isinstance(member, type) and issubclass(member, BaseModel):
                return find_bool_for_number(data, member, loc)
            if isinstance(data, list) and typing.get_origin(member) in (list, tuple, set, frozenset):
                return find_bool_for_number(data, member, loc)
            if isinstance(data, dict) and typing.get_origin(member) in (dict, Mapping):
                return find_bool_for_number(data, member, loc)
        return None
    args = typing.get_args(annotation)
    if origin in (list, set, frozenset, Sequence) and isinstance(data, list) and args:
        for index, item in enumerate(data):
            found = find_bool_for_number(item, args[0], loc + (index,))
            if found is not None:
                return found
    elif origin is tuple and isinstance(data, list) and args:
        for index, item in enumerate(data):
            member = args[0] if len(args) == 2 and args[1] is Ellipsis else args[min(index, len(args) - 1)]
            found = find_bool_for_number(item, member, loc + (index,))
            if found is not None:
                return found
    elif origin in (dict, Mapping) and isinstance(data, dict) and len(args) == 2:
        for key, value in data.items():
            if isinstance(key, bool) and _expects_number(_unwrap(args[0])):
                return loc + (key,), key
            found = find_bool_for_number(value, args[1], loc + (key,))
            if found is not None:
                return found
    return None


def _unwrap(annotation: Any) -> Any:
    while typing.get_origin(annotation) is typing.Annotated:
        annotation = typing.get_args(annotation)[0]
    return annotation


def _expects_number(annotation: Any) -> bool:
    """Whether a value of ``annotation`` is a number and a boolean is not one of its forms."""
    if annotation in (int, float):
        return True
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        members = [_unwrap(m) for m in typing.get_args(annotation)]
        if any(m is bool or m is Any for m in members):
            return False
        return any(_expects_number(m) for m in members)
    if origin is typing.Literal:
        values = typing.get_args(annotation)
        return not any(isinstance(v, bool) for v in values) and any(isinstance(v, (int, float)) for v in values)
    return False


def format_validation_error(path: Path, error: ValidationError, lines: dict[KeyPath, int]) -> str:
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


def _user_loc(loc: KeyPath) -> KeyPath:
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


def format_loc(loc: KeyPath) -> str:
    """``('experiments', 'screen', 'window_sizes', 1)`` -> ``experiments.screen.window_sizes[1]``."""
    text = ""
    for part in loc:
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            text += f".{part}" if text else str(part)
    return text


def _line_for(loc: KeyPath, lines: dict[KeyPath, int]) -> int | None:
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
    "dataclass_type": "must be a mapping of keys",
    "missing": "required key is missing",
    "extra_forbidden": "unknown key",
    "path_type": "must be a path",
}


def _describe(error: ErrorDetails) -> str:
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
    got_text = f"got {_short(got)}"
    # A validator's own message often says what it got already; say it once.
    return message if got_text in message or f"got {got!r}" in message else f"{message}, {got_text}"


def _short(value: Any) -> str:
    text = repr(value) if isinstance(value, str) else str(value)
    return text if len(text) <= 60 else text[:57] + "..."
