"""Sweeps: a study run at every value (several keys: every combination) of some of its own keys.

``sweep:`` maps dotted key paths into the study (``criteria.fall_angle``, ``simulation.dt``,
``robot.links[0].mass``, ``robot.rot[1]``, ``bounds.tol``, ...) to lists of values (or
``{start, stop, step}`` ranges); a key whose value is a mapping (``perturbation``, ``plant``) takes
whole mappings, each replacing it (null: none, where the key may be null). Keys under ``robot``
address the robot description the study resolves (a built-in, a file or a mapping). Each
combination is a *point*: the study with those values set, validated like any study (so a bad
value gets the same message, prefixed with the sweep key), planned as its own tasks (tasks shared
by several points run once) and written to the same tables, whose leading columns are the swept keys.
"""

from __future__ import annotations

import copy
import itertools
import math
import re
from dataclasses import dataclass
from typing import Any

from pydantic import ValidationError

from balance_opt.report.columns import cell
from balance_opt.study.base import HeightRange

# Keys a sweep may not vary: they name the study, its outputs or the sweep itself.
FIXED = ("study", "description", "out", "sweep", "figures", "user_strategies", "user_controllers", "tables")
MAX_POINTS = 1000
_PART = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")


@dataclass
class Point:
    """One swept point: its values (key -> value, in the order of ``sweep``), a tag naming it in
    task ids and figure folders, the study's config with those values set (``data``) and, once
    validated, the study at those values (a :class:`balance_opt.study.load.LoadedStudy`)."""

    values: dict[str, Any]  # as the tables hold them (a list as its JSON text, see columns.cell)
    tag: str
    data: dict
    study: Any = None


def parse_key(key: str) -> list[str | int]:
    """``robot.links[0].mass`` -> ``["robot", "links", 0, "mass"]``; ValueError for a malformed key."""
    path: list[str | int] = []
    for part in key.split("."):
        m = _PART.fullmatch(part)
        if not m:
            raise ValueError(f"{key!r} is not a key path; write keys joined by '.', list entries as [i], "
                             f"e.g. criteria.fall_angle or robot.links[0].mass")
        path.append(m.group(1))
        path += [int(i) for i in re.findall(r"\[(\d+)\]", m.group(2))]
    return path


def _lookup(data: Any, path: list[str | int], key: str) -> Any:
    """The value at ``path`` in nested mappings and lists; ValueError naming what exists there."""
    node = data
    where: list[str] = []  # the key path so far, as text
    for part in path:
        here = ".".join(str(p) for p in where) or "the study"
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                size = f"a list of {len(node)}" if isinstance(node, list) else "not a list"
                raise ValueError(f"no entry [{part}] in {here} ({size})")
        elif not isinstance(node, dict) or part not in node:
            keys = ", ".join(node) if isinstance(node, dict) else "none: it is not a mapping"
            raise ValueError(f"{here} has no key {part!r} (its keys: {keys})")
        node = node[part]
        where.append(part if isinstance(part, str) else f"[{part}]")
    return node


def _set(data: Any, path: list[str | int], value: Any) -> None:
    node = data
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value


def _scalar(v: Any) -> bool:
    return v is None or isinstance(v, (bool, int, float, str))


def _finite(v: Any) -> bool:
    """A value a sweep may set: a finite number, true/false, a string, null, or a list of finite numbers
    or nulls (nested lists for a matrix; a null entry, e.g. an unlimited joint of ``criteria.torque_limit``)."""
    if isinstance(v, list):
        return bool(v) and all(isinstance(e, list) and _finite(e) or _number(e) or e is None for e in v)
    return _scalar(v) and not (isinstance(v, float) and not math.isfinite(v))


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def sweep_values(key: str, values: Any, base: dict) -> list:
    """The checked values of one swept key (a list, or a {start, stop, step} range) against the
    study's resolved config ``base``; ValueError with what to change."""
    path = parse_key(key)
    if path[0] in FIXED:
        raise ValueError(f"{path[0]!r} cannot be swept (it names the study, its outputs or its figures)")
    current = _lookup(base, path, key)
    whole = isinstance(values, list) and bool(values) and all(isinstance(v, dict) or v is None for v in values) \
        and any(isinstance(v, dict) for v in values)
    if isinstance(current, dict) and not whole:
        raise ValueError(f"is a mapping, not a single value; sweep one of its keys "
                         f"({', '.join(f'{key}.{k}' for k in current)}) or give whole mappings as the values")
    if whole:  # whole mappings (a perturbation, a plant): each replaces the key's mapping, null removes it
        if not (isinstance(current, dict) or current is None):
            raise ValueError(f"is a single value ({current!r}), not a mapping; give single values")
        for i, v in enumerate(values):
            bad = [k for k, e in (v or {}).items() if not (isinstance(k, str) and _finite(e))]
            if bad:
                raise ValueError(f"[{i}] has the key(s) {', '.join(map(str, bad))} whose value is not a finite "
                                 f"number, true/false, a string, null or a list of those")
        import json

        if len({json.dumps(v, sort_keys=True) for v in values}) != len(values):  # the same mapping in another order
            raise ValueError(f"lists a value twice: {values}")
        return values
    if isinstance(values, dict):
        try:
            values = HeightRange.model_validate(values).values()
        except ValidationError:
            raise ValueError(f"a range is {{start: A, stop: B, step: C}} with numbers A <= B and C > 0, got "
                             f"{values!r}") from None
    if not isinstance(values, list) or not values:
        raise ValueError(f"must be a non-empty list of values (or {{start, stop, step}}), got {values!r}")
    if isinstance(current, list) and not all(isinstance(v, list) for v in values):
        raise ValueError(f"is a list, not a single value; sweep one entry at a time ({key}[0] ... "
                         f"{key}[{len(current) - 1}]) or give whole lists as the values")
    for i, v in enumerate(values):
        if not _finite(v):
            raise ValueError(f"[{i}] is {v!r}; each value must be a finite number, true/false, a string, null "
                             f"or a list of finite numbers (or nulls)")
    if len({repr(v) for v in values}) != len(values):
        raise ValueError(f"lists a value twice: {values}")
    return values


def _tag_value(v: Any) -> str:
    if isinstance(v, list):
        return cell(v)
    if isinstance(v, dict):  # a whole mapping: (key:value;...), without the quotes and commas of JSON
        return "(" + ";".join(f"{k}:{_tag_value(e)}" for k, e in v.items()) + ")"
    return repr(v) if isinstance(v, float) else str(v).lower() if isinstance(v, bool) else str(v)


def points(sweep: dict[str, list], base: dict) -> list[Point]:
    """Every combination of the swept values (the first key varies slowest), each with a copy of
    ``base`` (the study's resolved config, unchanged) with those values set (``Point.data``)."""
    keys = list(sweep)
    combos = list(itertools.product(*(sweep[k] for k in keys)))
    if len(combos) > MAX_POINTS:
        raise ValueError(f"{len(combos):,} combinations; at most {MAX_POINTS} are allowed (fewer values)")
    out = []
    for combo in combos:
        data = copy.deepcopy(base)
        for key, v in zip(keys, combo):
            _set(data, parse_key(key), v)
        values = dict(zip(keys, combo))
        tag = ",".join(f"{k}={_tag_value(v)}" for k, v in values.items())
        out.append(Point({k: cell(v) for k, v in values.items()}, tag, data))
    return out


def folder_name(tag: str) -> str:
    """A point's tag as a folder name (letters, digits and ``_.=-,``; anything else becomes ``_``)."""
    return re.sub(r"[^A-Za-z0-9_.=,-]", "_", tag)
