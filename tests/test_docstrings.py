"""Every public name of balance_opt has a numpydoc docstring with units.

For every name of ``balance_opt.__all__`` (but ``__version__``) and every public method of the classes
among them (the methods and class/static methods a class defines itself, and ``__call__``), the
docstring

* exists and parses as numpydoc: a one-line summary, then sections each underlined with dashes, each a
  section numpydoc knows, none twice;
* of a function, method or class (its constructor) has a ``Parameters`` section naming exactly the
  parameters of the signature (``*args`` and ``**options`` with their stars or without), each with a
  description, and a number parameter (its type names ``float``, ``array`` or a tuple of floats) gives
  its unit in brackets (``[m]``, ``[kg m/s]``; ``[-]`` for a dimensionless number);
* of a function or method that returns a value has a ``Returns`` (or ``Yields``) section;
* of a name of the package face has an ``Examples`` section with doctests (``>>>``), which the docs
  build runs (``sphinx-build -b doctest``, see docs/conf.py and .ci/run).

Properties need a one-line summary. The section check is this file's own (numpydoc's rules, without
its import), so that the test runs with the test extras alone.
"""

from __future__ import annotations

import ast
import inspect
import re
import textwrap

import pytest

import balance_opt

# numpydoc's sections (numpydoc.docscrape.NumpyDocString)
SECTIONS = ("Parameters", "Returns", "Yields", "Receives", "Raises", "Warns", "Other Parameters", "Attributes",
            "Methods", "See Also", "Notes", "Warnings", "References", "Examples")
NUMBER_TYPE = re.compile(r"\b(float|floats|array|ndarray|array_like|array-like|number|numbers)\b", re.I)
UNIT = re.compile(r"\[[^\[\]]+\]")

FACE = [name for name in balance_opt.__all__ if name != "__version__"]


def _members(cls: type) -> list[tuple[str, object]]:
    """The public methods and properties a class defines itself (``__call__`` counts as public)."""
    out = []
    for name, value in vars(cls).items():
        if name.startswith("_") and name != "__call__":
            continue
        if isinstance(value, (classmethod, staticmethod)):
            out.append((name, value.__func__))
        elif isinstance(value, property) or inspect.isfunction(value):
            out.append((name, value))
    return out


def _targets() -> list[tuple[str, object, bool]]:
    """(qualified name, object, whether it is a name of the face) of everything checked."""
    out = []
    for name in FACE:
        obj = getattr(balance_opt, name)
        out.append((name, obj, True))
        if inspect.isclass(obj):
            out += [(f"{name}.{member}", value, False) for member, value in _members(obj)]
    return out


TARGETS = _targets()


def parse(doc: str) -> dict[str, list[str]]:
    """The docstring's sections by name (``Summary``: the lines before the first section).

    Raises AssertionError where it does not parse as numpydoc."""
    lines = inspect.cleandoc(doc).splitlines()
    out: dict[str, list[str]] = {"Summary": []}
    current, i = "Summary", 0
    while i < len(lines):
        line, nxt = lines[i].strip(), lines[i + 1].strip() if i + 1 < len(lines) else ""
        if line and not lines[i].startswith(" ") and nxt.startswith("-" * len(line)) and set(nxt) == {"-"}:
            assert line in SECTIONS, f"unknown section {line!r}; numpydoc knows {', '.join(SECTIONS)}"
            assert line not in out, f"section {line!r} given twice"
            current, i = line, i + 2
            out[current] = []
            continue
        out[current].append(lines[i])
        i += 1
    return out


def entries(lines: list[str]) -> list[tuple[list[str], str, list[str]]]:
    """The entries of a Parameters-like section: (names, type, description lines)."""
    items: list[tuple[list[str], str, list[str]]] = []
    for line in textwrap.dedent("\n".join(lines)).splitlines():
        if not line.strip():
            continue
        if not line.startswith(" "):
            head, _, kind = line.partition(" : ")
            items.append(([n.strip() for n in head.split(",") if n.strip()], kind.strip(), []))
        else:
            assert items, f"a description before any name: {line.strip()!r}"
            items[-1][2].append(line.strip())
    return items


def _function(obj) -> object:
    return obj.fget if isinstance(obj, property) else obj


def _signature(obj) -> inspect.Signature | None:
    try:
        return inspect.signature(obj)
    except (TypeError, ValueError):  # an exception class: its constructor is BaseException's
        return None


def _returns_value(fn) -> bool:
    """Whether a function returns something: an annotation other than None, or a ``return value``."""
    ann = inspect.signature(fn).return_annotation
    if ann is not inspect.Signature.empty:
        return ann not in (None, "None")
    tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    body = tree.body[0]

    def walk(node):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
                continue
            if isinstance(child, ast.Return) and child.value is not None:
                return True
            if isinstance(child, (ast.Yield, ast.YieldFrom)) or walk(child):
                return True
        return False

    return walk(body)


def test_every_face_name_is_checked():
    assert FACE and set(FACE) == set(balance_opt._EXPORTS)
    assert len(TARGETS) > len(FACE)  # the methods too


@pytest.mark.parametrize("name,obj,face", TARGETS, ids=[t[0] for t in TARGETS])
def test_the_docstring_is_numpydoc_with_units(name, obj, face):
    doc = obj.__doc__  # its own docstring, not an inherited one
    assert doc and doc.strip(), f"{name} has no docstring"
    doc = inspect.cleandoc(doc)
    first = doc.splitlines()[0]
    assert first.strip() and not first.startswith(" "), f"{name}: the docstring must open with its summary line"
    sections = parse(doc)
    summary = "\n".join(sections["Summary"]).strip().split("\n\n")[0]
    assert "\n" not in summary, f"{name}: the summary must be one line, got {summary!r}"
    if isinstance(obj, property):
        return

    fn = obj
    sig = _signature(fn)
    if inspect.isclass(obj) and sig is None:
        assert issubclass(obj, BaseException), f"{name}: no signature"
    if sig is not None:
        wanted = [p.name for p in sig.parameters.values() if p.name not in ("self", "cls")]
        if wanted:
            assert "Parameters" in sections, f"{name}: no Parameters section (it takes {', '.join(wanted)})"
        items = entries(sections.get("Parameters", []))
        documented = [n.lstrip("*") for names, _, _ in items for n in names]
        assert sorted(documented) == sorted(wanted), (
            f"{name}: Parameters documents {documented}, the signature has {wanted}")
        for names, kind, text in items:
            assert text, f"{name}: parameter {', '.join(names)} has no description"
            if NUMBER_TYPE.search(kind):
                assert UNIT.search(" ".join(text)) or UNIT.search(kind), (
                    f"{name}: the number parameter {', '.join(names)} ({kind}) states no unit in brackets "
                    f"([m], [rad], ...; [-] if dimensionless)")
    if not inspect.isclass(obj) and _returns_value(fn):
        assert "Returns" in sections or "Yields" in sections, f"{name} returns a value: no Returns section"
        for names, kind, text in entries(sections.get("Returns", [])):
            assert names or kind, f"{name}: a Returns entry without a type"
    if face:
        assert "Examples" in sections, f"{name}: a name of the package face needs an Examples section"
        assert any(line.lstrip().startswith(">>>") for line in sections["Examples"]), (
            f"{name}: its Examples section has no doctest (>>>)")


@pytest.mark.parametrize("doc,problem", [
    ("Summary.\n\nParameters\n----------\nx : float\n    A length.\n", None),
    ("Summary.\n\nArguments\n---------\nx : float\n    A length [m].\n", "unknown section"),
    ("Summary.\n\nNotes\n-----\nOne.\n\nNotes\n-----\nTwo.\n", "given twice"),
])
def test_the_section_parser_knows_numpydoc(doc, problem):
    if problem is None:
        items = entries(parse(doc)["Parameters"])
        assert items == [(["x"], "float", ["A length."])]
        assert not UNIT.search(" ".join(items[0][2]))  # the test above would refuse it: no unit
    else:
        with pytest.raises(AssertionError, match=problem):
            parse(doc)
