"""Checks on scenario YAML made on its node graph, before anything is constructed.

PyYAML's ``compose`` builds the graph without constructing values, so an
alias that repeats a 10000-entry row 10000 times costs one node, not 10^8
floats, and a ``!!python/object`` tag is seen before anything could build
it. Errors are one line naming the line and column.
"""

from __future__ import annotations

import dataclasses
import typing

import yaml


class YamlProblem(ValueError):
    """The text is not a YAML mapping a scenario can be read from."""


def describe(error: yaml.YAMLError) -> str:
    """One line for a PyYAML error: where (line, column) and what."""
    if isinstance(error, yaml.MarkedYAMLError):
        mark = error.problem_mark or error.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        what = " ".join(f"{error.context or ''} {error.problem or ''}".split())
        return f"YAML error{where}: {what}"
    return f"YAML error: {' '.join(str(error).split())}"


def compose(text: str) -> yaml.Node | None:
    """The node graph of ``text`` (None for an empty document)."""
    try:
        return yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as error:
        raise YamlProblem(describe(error)) from None
    except RecursionError:
        raise YamlProblem("the YAML is nested too deeply") from None


def expanded_size(text: str) -> int:
    """How many scalars the YAML stands for, every alias expanded (counted, not built)."""
    root = compose(text)
    sizes: dict[int, int] = {}  # by node identity: an alias is the same node

    def size(node: yaml.Node) -> int:
        if id(node) not in sizes:
            sizes[id(node)] = 0  # a recursive alias counts once
            if isinstance(node, yaml.SequenceNode):
                sizes[id(node)] = sum(size(child) for child in node.value)
            elif isinstance(node, yaml.MappingNode):
                sizes[id(node)] = sum(size(k) + size(v) for k, v in node.value)
            else:
                sizes[id(node)] = 1
        return sizes[id(node)]

    try:
        return size(root) if root is not None else 0
    except RecursionError:
        raise YamlProblem("the YAML is nested too deeply") from None


def check_structure(text: str) -> None:
    """A non-empty mapping at the top, and only YAML's own tags (no ``!!python/...``)."""
    root = compose(text)
    if root is None:
        raise YamlProblem("the file is empty; expected a mapping with robot:, dt:, "
                          "horizon:, agents:, ...")
    if not isinstance(root, yaml.MappingNode):
        raise YamlProblem(f"the top level must be a mapping (robot:, dt:, ...), "
                          f"got a YAML {root.id}")
    seen: set[int] = set()
    stack = [root]
    while stack:
        node = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        if node.tag.startswith("tag:yaml.org,2002:python/") or not node.tag.startswith(
                "tag:yaml.org,2002:"):
            tag = node.tag.replace("tag:yaml.org,2002:", "!!")
            raise YamlProblem(f"YAML tag {tag} at line {node.start_mark.line + 1} is not "
                              "allowed in a scenario")
        if isinstance(node, yaml.SequenceNode):
            stack.extend(node.value)
        elif isinstance(node, yaml.MappingNode):
            _refuse_duplicate_keys(node)
            stack.extend(item for pair in node.value for item in pair)


def _refuse_duplicate_keys(node: yaml.MappingNode) -> None:
    """A key given twice in one mapping (YAML keeps the last, silently) is refused."""
    first: dict[str, int] = {}
    for key, _ in node.value:
        if not isinstance(key, yaml.ScalarNode) or key.value == "<<":
            continue
        line = key.start_mark.line + 1
        if key.value in first:
            raise YamlProblem(f"duplicate key {key.value!r} at line {line} (first given at "
                              f"line {first[key.value]}); give each key once")
        first[key.value] = line


_NUMBER_TAGS = {int: ("tag:yaml.org,2002:int",),
                float: ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float")}


def check_schema(text: str, schema: type) -> None:
    """Sections that must be mappings are mappings, and numbers are numbers, naming the
    field (``solvers.replan: expected a mapping``, ``dt: expected a number``).

    ``schema`` is the dataclass of the top level; fields it does not know, and
    values of other types (lists, matrices), are left to the typed loader.
    """
    root = compose(text)
    if isinstance(root, yaml.MappingNode):
        _check_mapping(root, schema, "")


def _check_mapping(node: yaml.MappingNode, schema: type, prefix: str) -> None:
    hints = typing.get_type_hints(schema)
    for key, value in node.value:
        kind = hints.get(getattr(key, "value", None))
        if kind is None:
            continue
        where = f"{prefix}{key.value}"
        if dataclasses.is_dataclass(kind):
            if not isinstance(value, yaml.MappingNode):
                fields = ", ".join(f.name for f in dataclasses.fields(kind))
                raise YamlProblem(f"{where}: expected a mapping ({fields}), got "
                                  f"{_shown(value)}")
            _check_mapping(value, kind, where + ".")
        elif kind in _NUMBER_TAGS and not _is_number(value, kind):
            what = "an integer" if kind is int else "a number"
            raise YamlProblem(f"{where}: expected {what}, got {_shown(value)}")


def _is_number(node: yaml.Node, kind: type) -> bool:
    if not isinstance(node, yaml.ScalarNode):
        return False
    if node.tag in _NUMBER_TAGS[kind]:
        return True
    try:   # e.g. 1e-1, which YAML 1.1 calls a string and the typed loader reads
        kind(node.value)
    except ValueError:
        return False
    return node.style is None


def _shown(node: yaml.Node) -> str:
    if isinstance(node, yaml.ScalarNode):
        return repr(node.value)
    return f"a YAML {node.id}"
