"""Command-line flags of the option sets, generated from their definitions in :mod:`balance_opt.options`.

Every field of :class:`~balance_opt.options.Settings` and :class:`~balance_opt.options.Criteria`
becomes one flag ``--field-name`` (dest ``field_name``) with the field's description (and
unit) and default as its help: a real number takes a finite value, an optional one also
``none``; a boolean is ``--name`` / ``--no-name``; a choice lists its values; a tuple of names is
comma-separated, and so is a list of numbers (``300,inf,250``); a matrix is rows separated by ``;``.
:func:`options_from_args` builds the option sets back from the parsed flags. The perturbation
(:class:`~balance_opt.options.Push`) and LQR weights (:class:`~balance_opt.options.LQRDesign`) are
groups of their own with prefixed flags (``--push-duration``, ``--lqr-Q``; :func:`add_option_group`,
:func:`option_set_from_args`).
"""

from __future__ import annotations

import argparse
import re
import types
import typing
from typing import Any, Sequence

from balance_opt.errors import StrategyError, UsageError
from balance_opt.options import (
    BoundSearch,
    Criteria,
    LQRDesign,
    PoseSearch,
    Push,
    Settings,
    build,
    finite_number,
    option_fields,
)

__all__ = ["OPTION_SETS", "flag", "add_option_arguments", "options_from_args", "add_option_group",
           "option_set_from_args", "add_push_and_lqr", "push_and_lqr", "push_text", "add_bound_search",
           "bound_search", "add_pose_search", "pose_search"]

OPTION_SETS = (Settings, Criteria)
_TITLES = {Settings: "integration settings", Criteria: "failure criteria"}


def flag(name: str) -> str:
    """The command-line flag of option field ``name``."""
    return "--" + name.replace("_", "-")


def _number(optional: bool):
    def parse(text: str) -> float | None:
        if optional and text.strip().lower() in ("none", "null"):
            return None
        try:
            return finite_number(text, text=True)
        except ValueError:
            what = "a finite number or none" if optional else "a finite number"
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None

    return parse


def _names(text: str) -> tuple[str, ...]:
    """A comma-separated list of names ('' or 'none': the empty list)."""
    if text.strip().lower() in ("", "none"):
        return ()
    return tuple(s.strip() for s in text.split(",") if s.strip())


def _numbers(text: str) -> tuple | None:
    """A comma-separated list of numbers (``inf`` allowed), rows of a matrix separated by ';' ('none': None)."""
    if text.strip().lower() in ("none", "null"):
        return None
    def value(v: str) -> float | None:
        return None if v.strip().lower() in ("none", "null") else float(v)

    try:
        rows = [tuple(value(v) for v in row.split(",") if v.strip()) for row in text.split(";") if row.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be numbers separated by ',' (matrix rows by ';'), got {text!r}") from None
    return rows[0] if len(rows) == 1 else tuple(rows)


def _integer(text: str) -> int | None:
    if text.strip().lower() in ("none", "null"):
        return None
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number or none, got {text!r}") from None


def _shown(value: Any) -> str:
    if isinstance(value, tuple):
        return ",".join(_shown(v) for v in value) or "none"
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, float):
        return f"{value:g}"
    return "none" if value is None else str(value)


def _kind(ann) -> dict:
    """argparse keywords (type/choices/action) of a field from its annotation."""
    if ann is bool:
        return {"action": argparse.BooleanOptionalAction}
    if typing.get_origin(ann) is typing.Literal:
        return {"choices": typing.get_args(ann)}
    args = typing.get_args(ann)
    optional = type(None) in args
    core = [a for a in args if a is not type(None)] if typing.get_origin(ann) in (typing.Union, types.UnionType) \
        else [ann]
    tuples = [a for a in core if a is tuple or typing.get_origin(a) is tuple]
    if tuples:  # a tuple, or a number or a tuple (one value or several)
        if typing.get_args(tuples[0])[:1] == (str,):
            return {"type": _names, "metavar": "NAME,..."}
        return {"type": _numbers, "metavar": "X,..."}
    core = core[0] if len(core) == 1 else ann
    if core is int:
        return {"type": _integer, "metavar": "N"}
    return {"type": _number(optional), "metavar": "X"}


def _dest(prefix: str, name: str) -> str:
    """The argparse destination (and, with dashes, the flag) of field ``name`` of a set under ``prefix``."""
    return f"{prefix}_{name}" if prefix else name


def add_option_arguments(p: argparse.ArgumentParser) -> None:
    """One flag per field of every option set (Settings, Criteria), in an argument group per set."""
    for cls in OPTION_SETS:
        add_option_group(p, cls, _TITLES[cls])


def add_option_group(p: argparse.ArgumentParser, cls: type, title: str, prefix: str = "") -> None:
    """One flag ``--<prefix>-<field>`` (dest ``<prefix>_<field>``; no prefix: ``--<field>``) per field of
    option set ``cls``."""
    group = p.add_argument_group(title)
    for name, info in option_fields(cls).items():
        group.add_argument(flag(_dest(prefix, name)), dest=_dest(prefix, name), default=info.default,
                           help=f"{info.description} [default: {_shown(info.default)}]".replace("%", "%%"),
                           **_kind(info.annotation))


def option_set_from_args(args: argparse.Namespace, cls: type, prefix: str = ""):
    """Option set ``cls`` from the flags of :func:`add_option_group`; a bad value is a :class:`UsageError`
    naming its flag (``dt: must be ...`` -> ``--dt: must be ...``)."""
    values = {name: getattr(args, _dest(prefix, name)) for name in option_fields(cls)}
    try:
        return build(cls, **values)
    except ValueError as exc:
        parts = []
        for part in str(exc).split("; "):
            head, sep, rest = part.partition(": ")
            parts.append(f"{flag(_dest(prefix, head))}: {rest}" if sep and head in values else part)
        raise UsageError("; ".join(parts)) from None


def options_from_args(args: argparse.Namespace) -> tuple[Settings, Criteria]:
    """(Settings, Criteria) from the parsed flags; a bad value is a :class:`UsageError` naming its flag."""
    from balance_opt.sim.strategies import resolve_criteria  # loads CasADi: not at `--help`

    settings, criteria = (option_set_from_args(args, cls) for cls in OPTION_SETS)
    try:
        criteria = resolve_criteria(criteria, "--cop-in-rot")  # refused before any work
    except StrategyError as exc:
        raise UsageError(str(exc)) from None
    return settings, criteria


def add_push_and_lqr(p: argparse.ArgumentParser) -> None:
    """The perturbation (--push-kind, --push-height, ...) and LQR weight flags (--lqr-Q, --lqr-R, ...)."""
    add_option_group(p, Push, "perturbation (what a push p is)", "push")
    add_option_group(p, LQRDesign, "LQR design (the default law's weights)", "lqr")


def push_and_lqr(args) -> tuple[Push, LQRDesign]:
    """The perturbation and the LQR weights from the flags of :func:`add_push_and_lqr`."""
    return option_set_from_args(args, Push, "push"), option_set_from_args(args, LQRDesign, "lqr")


def add_bound_search(p: argparse.ArgumentParser, title: str = "bound search (the bisection of p+ and p-)") -> None:
    """The flags of :class:`~balance_opt.options.BoundSearch` (``--tol``, ``--method``, ``--guess``, ...)."""
    add_option_group(p, BoundSearch, title)


def bound_search(args: argparse.Namespace) -> BoundSearch:
    """The :class:`~balance_opt.options.BoundSearch` of the flags of :func:`add_bound_search`."""
    return option_set_from_args(args, BoundSearch)


def add_pose_search(p: argparse.ArgumentParser) -> None:
    """The flags of :class:`~balance_opt.options.PoseSearch` (``--starts``, ``--seed``, ``--opt-tol``, ...)."""
    add_option_group(p, PoseSearch, "pose search (multistart; robust criteria: local searches)")


def pose_search(args: argparse.Namespace) -> PoseSearch:
    """The :class:`~balance_opt.options.PoseSearch` of the flags of :func:`add_pose_search`."""
    return option_set_from_args(args, PoseSearch)


def push_text(push) -> str:
    """How a push p is meant, for the output."""
    where = ("the CoM" if push.at_com else f"height {push.height:g} m" if push.height is not None
             else f"{push.offset:g} m along link {push.link}")
    what = (f"a pulse of {push.duration:g} s (p: its impulse F * duration [kg m/s])" if push.kind == "pulse"
            else "an impulse [kg m/s]")
    seen = "; the law sees its force" if push.law_sees_force else ""
    return f"{what} at {where}, direction {push.direction:g} rad from +x{seen}"


_NUMBERS = re.compile(r"^-(\d|\.\d)[\d.eE+-]*([,:;]\s*-?(\d|\.\d)[\d.eE+-]*)*,?$")  # -0.3,0.4  -60:60:1  -1,0;0,1


def join_negative_values(argv: Sequence[str]) -> list[str]:
    """``--opt -0.3,0.4`` -> ``--opt=-0.3,0.4``: a value that starts with a minus sign and is a
    number, a list of numbers (``-0.3,0.4``), a range (``-60:60:1``) or matrix rows (``-1,0;0,1``)
    belongs to the option before it (argparse would take it for an option itself)."""
    out: list[str] = []
    for tok in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and _NUMBERS.match(tok):
            out[-1] = f"{out[-1]}={tok}"
        else:
            out.append(tok)
    return out
