"""Checks on scenario YAML made on its node graph, before anything is constructed.

PyYAML's ``compose`` builds the graph without constructing values, so an
alias that repeats a 10000-entry row 10000 times costs one node, not 10^8
floats, and a ``!!python/object`` tag is seen before anything could build
it. Errors are one line naming the line and column.
"""

from __future__ import annotations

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
            stack.extend(item for pair in node.value for item in pair)
