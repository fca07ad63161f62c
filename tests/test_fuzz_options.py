"""Hostile values for every option, generated from the definitions: nothing here names a field or a flag.

* The Python API: every field of every option set of :mod:`balance_opt.options` (each pydantic dataclass
  there, its fields by :func:`~balance_opt.options.option_fields`) is given NaN, +-inf, 1e308, 0, negative,
  huge, a string, a list, a bool, None and a mapping. Each either builds a valid option set (whose values
  are finite JSON) or raises a ``ValueError`` naming the field (and :func:`~balance_opt.options.build` one
  line); NaN, infinities, text and mappings must always be refused, a bool wherever the field is no
  switch, a list wherever it takes no list.
* The command line: every numeric flag of every ``balance-opt`` command (the parsers' actions whose type
  turns "1" into numbers) is given the same kinds of values as text, on a small valid command line of that
  command (``--horizon 0.05``), in this process through :func:`balance_opt.cli.main.main`. Each ends in a
  one-line error (exit 2, no traceback) or a valid run (exit 0), within a bounded time and memory.

A new option set, field, flag or command is covered without anyone writing its cases; a command with
numeric flags and no small command line below fails until it gets one. The default run takes a few values
per field, and per flag on the first command that has it; the full product is marked slow.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import json
import math
import os
import re
import resource
import time
import typing

import pytest
from pydantic.dataclasses import is_pydantic_dataclass

from balance_opt import options
from balance_opt.cli.main import build_parser, main
from balance_opt.errors import OptionError

POSE = "0.3546,1.2473,1.6096"  # the least-effort pose of Atlas at y_CoM = 0.76 m
FAST = ["--horizon", "0.05", "--strategy", "lqr"]
CASE_SECONDS = 60.0  # the most CPU time a command-line case may take (its runs take well under 1 s)
CASE_MEMORY_MB = 1024  # the most a case may add to this process's peak memory

# ---------------------------------------------------------------------------------------------- values
NAN, INF = math.nan, math.inf
API_VALUES: dict[str, object] = {
    "nan": NAN, "inf": INF, "-inf": -INF, "1e308": 1e308, "-1e308": -1e308, "zero": 0, "zero_float": 0.0,
    "negative": -1, "negative_float": -1.5, "huge_int": 10**12, "huge_float": 1e12, "text": "abc",
    "number_text": "1", "list": [1, 2], "empty_list": [], "bool": True, "none": None, "mapping": {"x": 1},
}
API_FAST = ("nan", "inf", "1e308", "negative", "huge_int", "text", "list", "bool")
CLI_VALUES = {"nan": "nan", "inf": "inf", "-inf": "-inf", "1e308": "1e308", "-1e308": "-1e308", "zero": "0",
              "negative": "-1", "huge_float": "1e12", "huge_int": "1000000000000", "text": "abc", "list": "1,2",
              "bool": "true", "empty": ""}
CLI_FAST = ("nan", "1e308", "negative", "huge_int")  # the default run: these, each flag on one command

# A small valid command line of every command with numeric flags (a fuzzed flag given after it wins).
BASES: dict[tuple[str, ...], list[str]] = {
    ("simulate",): ["simulate", "--pose", POSE, "--push", "10", *FAST],
    ("bounds",): ["bounds", "--pose", POSE, "--tol", "0.5", *FAST],
    ("pose",): ["pose", "--y-com", "0.76", "--starts", "2", "--tol", "0.5", "--horizon", "0.05"],
    ("map",): ["map", "--pose", POSE, "--values", "0.5,0.6", "--pushes=-1,1", "--workers", "0", "--out", "m.png",
               *FAST],
    ("basin",): ["basin", "--pose", POSE, "--angles=-0.01,0.01", "--rates=-0.1,0.1", "--out", "b.png", *FAST],
    ("animate",): ["animate", "--pose", POSE, "--push", "10", "--fps", "20", "--out", "a.gif", *FAST],
    ("study",): ["study", "s.yaml", "--out", "out", "--no-figures", "--no-progress"],
    ("viability",): ["viability", "--pose", POSE, "--side", "plus", "--strategy", "lqr", "--horizon", "0.05",
                     "--viability-recovery", "0.04"],
}
STUDY = "study: s\nheights: [0.76]\nposes: [effort]\nbounds: {strategies: []}\noptimiser: {starts: 2}\n"
# Commands whose valid runs this test cannot bound (a benchmark, a URDF conversion with Pinocchio): their command
# line, and why; only the values their flags' own types refuse are run, the others are skipped with the reason.
UNBOUNDED: dict[tuple[str, ...], tuple[list[str], str]] = {
    ("bench",): (["bench", "--no-numpy-bound", "--no-poses"],
                 "a benchmark: its valid runs take minutes (--repeats and --pose-scan are bounded)"),
    ("robot", "from-urdf"): (["robot", "from-urdf", "x.urdf", "--joint", "j", "-o", "o.yaml"],
                             "needs a URDF and Pinocchio (--samples is bounded)"),
}


# ---------------------------------------------------------------------------------------------- the API
def option_sets() -> list[type]:
    """Every option set the module defines (a pydantic dataclass), in definition order."""
    return [cls for _, cls in inspect.getmembers(options, inspect.isclass)
            if is_pydantic_dataclass(cls) and cls.__module__ == options.__name__]


def _accepts(annotation, kind: type) -> bool:
    """Whether a field's annotation has ``kind`` (bool, tuple) among its types."""
    args = [annotation, *typing.get_args(annotation)]
    for a in list(args):
        args += typing.get_args(a)
    return any(a is kind or typing.get_origin(a) is kind for a in args)


def api_cases(names) -> list:
    return [pytest.param(cls, field, value, id=f"{cls.__name__}.{field}={value}")
            for cls in option_sets() for field in options.option_fields(cls) for value in names]


def _must_refuse(info, value: object) -> bool:
    if isinstance(value, float) and not math.isfinite(value):
        return True
    if isinstance(value, (str, dict)):
        return True
    if isinstance(value, bool) and not _accepts(info.annotation, bool):
        return True
    return isinstance(value, list) and not _accepts(info.annotation, tuple)


def check_api_case(cls: type, field: str, name: str) -> None:
    value = API_VALUES[name]
    info = options.option_fields(cls)[field]
    try:
        made = cls(**{field: value})
    except ValueError as exc:
        assert field in str(exc), f"{cls.__name__}({field}={value!r}): the error does not name the field: {exc}"
        with pytest.raises(OptionError) as one:
            options.build(cls, **{field: value})
        assert field in str(one.value) and "\n" not in str(one.value), str(one.value)
        return
    assert not _must_refuse(info, value), f"{cls.__name__}({field}={value!r}) was accepted: {made!r}"
    json.dumps(dataclasses.asdict(made), allow_nan=False)  # a valid option set holds finite JSON values


def test_every_option_set_of_the_module_is_fuzzed():
    assert {c.__name__ for c in option_sets()} >= {"Settings", "Criteria", "Push", "LQRDesign", "BoundSearch",
                                                   "PoseSearch"}


@pytest.mark.parametrize("cls, field, name", api_cases(API_FAST))
def test_an_option_field_refuses_a_hostile_value_by_name_or_builds_a_valid_set(cls, field, name):
    check_api_case(cls, field, name)


@pytest.mark.slow
@pytest.mark.parametrize("cls, field, name", api_cases([n for n in API_VALUES if n not in API_FAST]))
def test_every_option_field_and_every_hostile_value(cls, field, name):
    check_api_case(cls, field, name)


def test_a_new_unchecked_field_would_be_caught():
    """The check itself: a plain ``float`` field (pydantic's own parsing) accepts NaN and a bool."""
    from pydantic import Field
    from pydantic.dataclasses import dataclass

    @dataclass(frozen=True)
    class Loose:
        gain: float = Field(default=1.0, description="an unchecked number")

    for name in ("nan", "inf", "bool"):
        with pytest.raises(AssertionError, match="was accepted"):
            check_api_case(Loose, "gain", name)


# ------------------------------------------------------------------------------------------ the command line
def _commands(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    """(command path, its parser) of every command and sub-command."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield path, parser
        return
    for name, sub in subs[0].choices.items():
        yield from _commands(sub, (*path, name))


def _numeric(action: argparse.Action) -> bool:
    """Whether a flag takes numbers: its type turns "1" into a number (or numbers) and refuses "abc"."""
    if not action.option_strings or not callable(action.type):
        return False
    try:
        one = action.type("1")
    except (argparse.ArgumentTypeError, ValueError, TypeError):
        return False
    try:
        action.type("abc")
    except (argparse.ArgumentTypeError, ValueError, TypeError):
        pass
    else:
        return False
    items = one if isinstance(one, tuple) else (one,)
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in items)


def numeric_flags() -> list[tuple[tuple[str, ...], str, argparse.Action]]:
    found = []
    for path, parser in _commands(build_parser()):
        for action in parser._actions:
            if _numeric(action):
                found.append((path, max(action.option_strings, key=len), action))
    return found


def cli_cases(names, fast: bool) -> list:
    """The cases of ``names`` for each flag: ``fast``, on the first command that has it; else on every other
    command, and with every value not in ``names`` on the first."""
    first: dict[str, tuple[str, ...]] = {}
    for path, flag, _ in numeric_flags():
        first.setdefault(flag, path)
    return [pytest.param(path, flag, action, name, id=f"{' '.join(path)} {flag}={name}")
            for path, flag, action in numeric_flags() for name in CLI_VALUES
            if fast == (first[flag] == path and name in names)]


def test_every_command_with_numeric_flags_has_a_small_command_line():
    missing = sorted({path for path, _, _ in numeric_flags()} - set(BASES) - set(UNBOUNDED))
    assert missing == [], f"give these commands a small valid command line in BASES: {missing}"
    assert len(numeric_flags()) > 100  # every option set's flags on every command that takes them


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: kilobytes


def check_cli_case(path, flag, action, name, capsys, tmp_path, monkeypatch) -> None:
    text = CLI_VALUES[name]
    if path in UNBOUNDED:
        try:
            action.type(text)
        except (argparse.ArgumentTypeError, ValueError, TypeError):
            pass  # refused by its type: a quick exit 2, run below
        else:
            pytest.skip(UNBOUNDED[path][1])
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.yaml").write_text(STUDY)
    base = BASES[path] if path in BASES else UNBOUNDED[path][0]
    argv = [*base, f"{flag}={text}"]  # '=': a value that starts with '-' is the flag's
    before, t0 = _peak_mb(), time.process_time()
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own usage errors
        code = exc.code
    seconds, grown = time.process_time() - t0, _peak_mb() - before
    out, err = capsys.readouterr()
    shown = f"balance-opt {' '.join(argv)}: exit {code}\n{err[-2000:]}"
    assert "Traceback" not in err, shown
    assert code in (0, 2), shown
    if code == 2:
        errors = [line for line in err.splitlines() if "error:" in line]
        assert len(errors) == 1, shown
    else:
        assert not re.search(r"\bnan\b", out, re.IGNORECASE), f"{shown}\n{out[-2000:]}"  # a valid run: no nan
    assert seconds < CASE_SECONDS, f"{shown}\ntook {seconds:.1f} s of CPU"
    assert grown < CASE_MEMORY_MB, f"{shown}\nadded {grown:.0f} MB to the peak memory"


@pytest.mark.parametrize("path, flag, action, name", cli_cases(CLI_FAST, fast=True))
def test_a_numeric_flag_ends_in_a_one_line_error_or_a_valid_run(path, flag, action, name, capsys, tmp_path,
                                                                 monkeypatch):
    check_cli_case(path, flag, action, name, capsys, tmp_path, monkeypatch)


def _sampled(cases: list) -> list:
    """Every third case of the full product, in its order (BALANCE_OPT_FUZZ=full: every case)."""
    return cases if os.environ.get("BALANCE_OPT_FUZZ") == "full" else cases[::3]


@pytest.mark.slow
@pytest.mark.parametrize("path, flag, action, name", _sampled(cli_cases(CLI_FAST, fast=False)))
def test_every_numeric_flag_and_every_hostile_value(path, flag, action, name, capsys, tmp_path, monkeypatch):
    check_cli_case(path, flag, action, name, capsys, tmp_path, monkeypatch)
