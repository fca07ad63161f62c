"""The layout of a robot YAML file (a pydantic schema) and its problems as one-line messages.

The schema checks the *structure* of a parsed robot file: which keys a robot, a link and a
constraint may have, which are required, and that ``links`` is a non-empty list and
``foot`` / ``rot`` pairs. The keys and defaults of a link are those of
:class:`balance_opt.robot.model.Link` itself. The *values* (a mass > 0 kg, a CoM on its link, a
RoT inside the foot, ...) are checked by :class:`~balance_opt.robot.model.Robot`, the same for
a file and for the Python API, with the file's name put in front of the message.
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache
from typing import Any, get_args

from pydantic import BaseModel, ConfigDict, Field, ValidationError, create_model
from pydantic_core import ErrorDetails

__all__ = ["parse", "problem"]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


def _link_entry(link_cls: type) -> type[BaseModel]:
    """A link mapping: the fields of ``link_cls`` (required where it has no default), values as given."""
    fields: dict[str, Any] = {}
    for f in dataclasses.fields(link_cls):
        required = f.default is dataclasses.MISSING
        fields[f.name] = (Any, ... if required else f.default)
    return create_model("LinkEntry", __base__=_Strict, **fields)


class ConstraintEntry(_Strict):
    """A linear pose constraint ``coeffs . q >= min``: coeffs a list, min a number [rad]."""

    coeffs: Any
    min: Any = 0.0


@lru_cache(maxsize=None)
def _robot_file(link_cls: type) -> type[BaseModel]:
    link: Any = _link_entry(link_cls)  # a class built at run time (Any: it parametrises list[...] below)
    return create_model(
        "RobotFile", __base__=_Strict,
        links=(list[link], Field(min_length=1)),
        foot=(list[Any] | None, Field(None, min_length=2, max_length=2)),
        rot=(list[Any] | None, Field(None, min_length=2, max_length=2)),
        gravity=(Any, None), constraints=(list[ConstraintEntry] | None, None), name=(Any, None), source=(Any, None),
    )


def robot_keys(schema: type[BaseModel]) -> list[str]:
    return sorted(schema.model_fields)


def link_keys(schema: type[BaseModel]) -> list[str]:
    return sorted(get_args(schema.model_fields["links"].annotation)[0].model_fields)


def parse(data: Any, link_cls: type) -> Any:
    """The validated layout of parsed YAML ``data`` (links of ``link_cls``); a :class:`ValueError`
    whose message is the first problem in words (see :func:`problem`). The result is an instance of
    a pydantic model built at run time (its attributes: the robot file's keys), hence ``Any``."""
    schema = _robot_file(link_cls)
    try:
        return schema.model_validate(data)
    except ValidationError as exc:
        raise ValueError(problem(exc, data, schema)) from None


def _rank(err: ErrorDetails) -> tuple:
    loc = tuple(err["loc"])
    order: dict[tuple, int] = {(): 0}
    if err["type"] == "extra_forbidden" and len(loc) == 1:
        return (1, loc)
    return (order.get(loc, 2 if loc[:1] == ("links",) else 3 if loc[:1] == ("constraints",) else 4),
            tuple(str(p) for p in loc))


def problem(exc: ValidationError, data: Any, schema: type[BaseModel]) -> str:
    """The first problem of a robot file's layout in words (key path, what is allowed)."""
    errors = sorted(exc.errors(include_url=False), key=_rank)
    err = errors[0]
    loc, kind = tuple(err["loc"]), err["type"]
    keys, lkeys = robot_keys(schema), link_keys(schema)
    if loc == ():
        return f"expected a mapping with keys {keys}, got {type(data).__name__}"
    if kind == "extra_forbidden" and len(loc) == 1:
        unknown = [str(e["loc"][0])[:40] for e in errors if e["type"] == "extra_forbidden" and len(e["loc"]) == 1]
        if "links" not in data:  # not a robot file at all: say so without echoing its content
            return f"not a robot description (no 'links' key); a robot file is a mapping with keys {keys}"
        return f"unknown key(s) {sorted(unknown)[:10]}; allowed keys are {keys}"
    head = loc[0]
    if head == "links":
        if len(loc) == 1:
            if kind == "missing":
                return "missing key 'links' (a list of links from the ankle upward)"
            return "'links' must be a non-empty list of link mappings"
        assert isinstance(loc[1], int)  # links[i]: a list index
        i = loc[1]  # 0-based, as the sweep keys (robot.links[0].mass)
        if len(loc) == 2:
            return f"links[{i}] must be a mapping with keys {lkeys}"
        same = [str(e["loc"][2]) for e in errors if e["type"] == kind and tuple(e["loc"][:2]) == loc[:2]]
        if kind == "extra_forbidden":
            return f"links[{i}]: unknown key(s) {sorted(same)}; allowed are {lkeys}"
        return f"links[{i}]: missing key(s) {sorted(same)}"
    if head == "constraints" and len(loc) >= 2:
        assert isinstance(loc[1], int)  # constraints[i]: a list index
        return f"constraints[{loc[1]}] must be a mapping {{coeffs: [...], min: value}}"
    if head in ("foot", "rot"):
        return f"{head!r} must be a list of two numbers [x_min, x_max] in metres"
    return f"{'.'.join(str(p) for p in loc)}: {err['msg']}"
