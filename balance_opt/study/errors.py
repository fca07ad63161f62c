"""Study-file errors: pydantic's validation errors as one line per problem, each with its key path
(``bounds.tol: must be > 0 kg m/s``), and the file named first."""

from __future__ import annotations

import typing
from pathlib import Path

from pydantic import ValidationError

from balance_opt.errors import ConfigError
from balance_opt.options import Criteria, LQRDesign, Push, Settings, option_fields
from balance_opt.study.base import Section

__all__ = ["messages", "raise_problems"]

OPTION_SETS = (Settings, Criteria, Push, LQRDesign)  # sections that are option sets (pydantic dataclasses)


_TYPE_WORDS = {
    "float_type": "must be a number", "int_type": "must be a whole number", "bool_type": "must be true or false",
    "string_type": "must be a string", "list_type": "must be a list", "dict_type": "must be a mapping",
    "model_type": "must be a mapping", "missing": "is required but missing",
    "int_from_float": "must be a whole number", "float_parsing": "must be a number",
}


def _inner_section(annotation) -> type | None:
    """The Section class inside an annotation such as ``list[PoseSpec] | None``."""

    if isinstance(annotation, type) and (issubclass(annotation, Section) or annotation in OPTION_SETS):
        return annotation
    for arg in typing.get_args(annotation):
        if (found := _inner_section(arg)) is not None:
            return found
    return None


def _fields(cls: type) -> dict:
    """The fields of a section (a pydantic model or an option set's pydantic dataclass)."""
    return cls.model_fields if hasattr(cls, "model_fields") else option_fields(cls)


def _section_at(root: type, loc: tuple) -> type | None:
    cls: type | None = root
    for part in loc:
        if isinstance(part, int) or cls is None:
            continue
        field = _fields(cls).get(part)
        if field is not None:
            cls = _inner_section(field.annotation)
    return cls


def _where(root: type, loc: tuple) -> str:
    """``bounds.tol``, ``poses[1]``: the key path of a pydantic error location (validator tags dropped)."""
    out = ""
    cls: type | None = root
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
            continue
        fields = _fields(cls) if cls is not None else {}
        if cls is not None and part not in fields and loc.index(part) < len(loc) - 1:
            continue  # a union or validator tag
        out += f".{part}" if out else str(part)
        if part in fields:
            cls = _inner_section(fields[part].annotation)
    return out


def messages(exc: ValidationError, root: type) -> list[str]:
    lines, seen = [], set()
    for err in exc.errors(include_url=False):
        loc = tuple(err["loc"])
        where = _where(root, loc)
        kind = err["type"]
        if kind in ("extra_forbidden", "unexpected_keyword_argument"):
            kind = "extra_forbidden"
            parent = _section_at(root, loc[:-1])
            allowed = ", ".join(_fields(parent)) if parent is not None else "?"
            msg = f"unknown key; allowed keys here: {allowed}"
        elif kind in ("value_error", "assertion_error"):
            msg = str(err["msg"]).removeprefix("Value error, ").removeprefix("Assertion failed, ")
        elif kind == "literal_error":
            msg = "must be one of " + str(err.get("ctx", {}).get("expected", err["msg"]))
        elif kind in ("model_type", "dict_type", "model_attributes_type", "dataclass_type"):
            parent = _section_at(root, loc)
            keys = f" with the keys {', '.join(_fields(parent))}" if parent is not None else ""
            msg = f"must be a mapping{keys}"
        elif kind in _TYPE_WORDS:
            msg = _TYPE_WORDS[kind]
        else:
            msg = err["msg"]
        if kind not in ("missing", "value_error", "extra_forbidden") and "input" in err \
                and not isinstance(err["input"], dict):
            msg += f" (got {err['input']!r})"
        line = f"{where or '(top level)'}: {msg}"
        if line not in seen:
            seen.add(line)
            lines.append(line)
    return lines


def raise_problems(path: Path, problems: list[str]) -> None:
    if len(problems) == 1:
        raise ConfigError(f"{path}: {problems[0]}")
    raise ConfigError(f"{path}: {len(problems)} problems:\n  " + "\n  ".join(problems))

