"""Dotted paths into a scenario file: read a field, make a variant with fields set.

A path names one field of the scenario file as a user writes it:
``trigger.threshold``, ``control_horizon``, ``parameters.wheelbase``, ``dt``,
``lqr.R``, ``agents[0].goal``, ``obstacles.ellipsoids[1].matrix``. Study
axes (``sweep --vary``) are such paths; a variant is the base scenario with
some of them set, written back to text, so its hash and what a worker
rebuilds follow from its values alone.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import re
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from tlqr_drake.core.errors import ScenarioError

if TYPE_CHECKING:
    from tlqr_drake.core.scenario import Scenario, ScenarioSpec
    from tlqr_drake.core.size_limits import SizeLimits

_PART = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")


def parse_path(path: str) -> list[str | int]:
    """``obstacles.ellipsoids[1].matrix`` -> ["obstacles", "ellipsoids", 1, "matrix"].

    Raises:
        ScenarioError: the path is not dotted names with optional [index]es.
    """
    steps: list[str | int] = []
    for part in path.split("."):
        match = _PART.match(part)
        if not match:
            raise ScenarioError(
                f"{path}: not a field path (names joined by '.', list entries as "
                f"name[index], e.g. agents[0].goal)")
        steps.append(match.group(1))
        steps.extend(int(i) for i in re.findall(r"\[(\d+)\]", match.group(2)))
    return steps


def _child(node: Any, step: str | int, path: str, where: str) -> Any:
    """The child ``step`` of a schema node; ScenarioError naming the path if absent."""
    if isinstance(step, int):
        if not isinstance(node, list):
            raise ScenarioError(f"{path}: {where} is not a list")
        if step >= len(node):
            raise ScenarioError(f"{path}: {where} has {len(node)} entries (index "
                                f"0..{len(node) - 1})")
        return node[step]
    if isinstance(node, dict):
        if step not in node:
            raise ScenarioError(f"{path}: {where or 'the file'} has no {step!r}; "
                                f"it has {sorted(node)}")
        return node[step]
    if dataclasses.is_dataclass(node):
        names = [f.name for f in dataclasses.fields(node)]
        if step not in names:
            raise ScenarioError(f"{path}: not a scenario field; fields of "
                                f"{where or 'the file'}: {names}")
        return getattr(node, step)
    raise ScenarioError(f"{path}: {where} has no sub-fields")


def _where(steps: list[str | int]) -> str:
    text = ""
    for step in steps:
        text += f"[{step}]" if isinstance(step, int) else (f".{step}" if text else step)
    return text


def field_value(scenario: Scenario, path: str) -> Any:
    """The field's value in ``scenario`` as plain data (lists, not arrays).

    Raises:
        ScenarioError: no such field, naming the path.
    """
    return plain(_value_at(scenario.spec, path))


def _value_at(spec: Any, path: str) -> Any:
    """The schema node at ``path`` in ``spec``; ScenarioError naming the path if absent."""
    steps = parse_path(path)
    node = spec
    for k, step in enumerate(steps):
        node = _child(node, step, path, _where(steps[:k]))
    return node


def plain(value: Any) -> Any:
    """Arrays and numpy scalars as lists and Python numbers (JSON-able, comparable)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if dataclasses.is_dataclass(value):
        return {k: plain(v) for k, v in dataclasses.asdict(value).items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def coerce(path: str, current: Any, value: Any) -> Any:
    """``value`` as the type of the field's ``current`` value; ScenarioError naming the path."""
    if isinstance(current, np.ndarray) or isinstance(current, list) and not (
            current and dataclasses.is_dataclass(current[0])):
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ScenarioError(f"{path}: expected a list of numbers, got {value!r}") from None
        if array.ndim == 0:
            raise ScenarioError(f"{path}: expected a list of numbers (a JSON list such as "
                                f"[1,2]), got {value!r}")
        return array
    if isinstance(current, bool):
        if not isinstance(value, bool):
            raise ScenarioError(f"{path}: expected true or false, got {value!r}")
        return value
    if isinstance(current, int):
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not float(value).is_integer():
            raise ScenarioError(f"{path}: expected an integer, got {value!r}")
        return int(value)
    if isinstance(current, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{path}: expected a number, got {value!r}")
        if math.isnan(value):
            raise ScenarioError(f"{path}: expected a number, got NaN")
        return float(value)
    if isinstance(current, str):
        if not isinstance(value, str):
            raise ScenarioError(f"{path}: expected a name (text), got {value!r}")
        return value
    raise ScenarioError(f"{path}: a section, not a value; vary one of its fields "
                        f"(e.g. {path}.<field>)")


def with_fields(scenario: Scenario, assignments: Mapping[str, Any], *,
                limits: SizeLimits | None = None) -> Scenario:
    """The variant of ``scenario`` with each path set to its value, validated.

    Fields set to the value they already have are left alone, and a variant
    that changes nothing is ``scenario`` itself, so a study that includes the
    scenario's own values shares its runs with a plain sweep. The variant is
    checked by the scenario's validation (which includes the trigger
    registry's) and ``limits``; every error names the field's path.

    Raises:
        ScenarioError: an unknown path, a value of the wrong type, or a
            variant the validation refuses.
    """
    spec = copy.deepcopy(scenario.spec)
    changes = {}
    for path, value in assignments.items():
        steps = parse_path(path)
        parent: Any = spec
        for k, step in enumerate(steps[:-1]):
            parent = _child(parent, step, path, _where(steps[:k]))
        last = steps[-1]
        current = _child(parent, last, path, _where(steps[:-1]))
        new = coerce(path, current, value)
        if _same(plain(current), plain(new)):
            continue
        changes[path] = new
        if isinstance(last, int) or isinstance(parent, dict):
            parent[last] = new
        else:
            setattr(parent, last, new)
    if not changes:
        return scenario
    from pydrake.common.yaml import yaml_dump_typed   # Drake only where a variant is made

    from tlqr_drake.core.scenario import parse_scenario
    try:
        variant = parse_scenario(yaml_dump_typed(spec), name=scenario.name, limits=limits)
    except ScenarioError as error:
        raise ScenarioError(_named(error, changes)) from None
    return variant


def _named(error: ScenarioError, changes: Mapping[str, Any]) -> str:
    """The validation's message, prefixed with the varied values when it names another field."""
    message = str(error)
    if any(message.startswith(path) for path in changes):
        return message
    shown = ", ".join(f"{path}={plain(value)!r}" for path, value in changes.items())
    return f"{shown}: {message}"


def _same(current: Any, value: Any) -> bool:
    try:
        return bool(np.array_equal(np.asarray(current, dtype=float),
                                   np.asarray(value, dtype=float)))
    except (TypeError, ValueError):
        return current == value


def text_field_value(text: str, path: str) -> Any:
    """The field's value in scenario ``text`` (schema defaults for what it omits), as plain data.

    Reads the YAML against the schema only: no validation and no robot
    code, so a stored variant's values can be read back from its text.
    """
    if path == "trigger.rule":
        trigger = _spec_of(text).trigger
        return trigger.reference or trigger.rule  # the older spelling sets the rule
    return plain(_value_at(_spec_of(text), path))


@functools.lru_cache(maxsize=256)
def _spec_of(text: str) -> ScenarioSpec:
    from pydrake.common.yaml import yaml_load_typed   # Drake only where a text is read

    from tlqr_drake.core.scenario import ScenarioSpec
    return yaml_load_typed(schema=ScenarioSpec, data=text, retain_map_defaults=False)
