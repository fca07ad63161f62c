"""The one YAML loader of every file the toolkit reads (robot, study and suite files).

Safe loading (a tag never runs code) with these rules on top of PyYAML's ``SafeLoader``:

* a key given twice in one mapping is refused, naming the key and both lines (PyYAML keeps the last
  one silently); the keys merged in with ``<<: *anchor`` may be overridden, as YAML intends;
* ``1e6``, ``1.0e6`` and ``-2.5E-3`` are numbers, as in YAML 1.2 (PyYAML's YAML 1.1 rules read a float
  only with a dot and a signed exponent, and ``1e6`` as the string ``"1e6"``);
* mappings and lists nest at most :data:`MAX_DEPTH` levels (aliases expanded), so that no deeply
  nested file ends in a ``RecursionError``;
* the document holds at most :data:`MAX_NODES` values once its aliases are expanded (a
  "billion laughs" file is refused before it is expanded) and no alias is used inside its own anchor.

Every refusal is one line, ``SOURCE: what is wrong at line L``, raised as the caller's error class.
Where PyYAML has libyaml, its C scanner and parser read the text (a 10 MB file in well under a
second); the composing, with the limits above, and the constructing stay PyYAML's own Python code.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

import yaml
from yaml.composer import Composer
from yaml.constructor import SafeConstructor
from yaml.nodes import MappingNode, Node, SequenceNode
from yaml.resolver import Resolver

__all__ = ["MAX_DEPTH", "MAX_NODES", "parse_yaml"]

MAX_DEPTH = 64  # levels of nested mappings and lists
MAX_NODES = 100_000  # values of a document once its aliases are expanded

# YAML 1.1's floats (PyYAML's resolver) with the exponent's sign optional and a float without a dot when it
# has an exponent (1e6), as YAML 1.2's core schema reads them; a plain integer stays an integer.
_FLOAT = re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |[-+]?\.[0-9][0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+\.[0-9_]*
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""", re.X)
_FLOAT_TAG = "tag:yaml.org,2002:float"
_MERGE_TAG = "tag:yaml.org,2002:merge"


class _Refused(Exception):
    """A rule of this loader broken; ``str()`` is the problem, ``line`` its line (1-based) or None."""

    def __init__(self, problem: str, line: int | None = None):
        super().__init__(problem)
        self.line = line


class _Rules:
    """The rules of this module, mixed in before PyYAML's composer and safe constructor: YAML 1.2
    floats, a depth and size limit while composing, and no duplicate key."""

    yaml_implicit_resolvers = {
        first: [(tag, _FLOAT if tag == _FLOAT_TAG else regexp) for tag, regexp in resolvers]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }
    depth = 0
    nodes = 0
    construct_object: Callable[..., Any]  # of the constructor it is mixed into
    peek_event: Callable[[], Any]  # of the parser it is mixed into

    def compose_node(self, parent: Node | None, index: Any) -> Node | None:
        self.depth += 1
        self.nodes += 1
        if self.depth > MAX_DEPTH:
            raise _Refused(f"nested deeper than {MAX_DEPTH} levels", self.peek_event().start_mark.line + 1)
        if self.nodes > MAX_NODES:
            raise _Refused(f"holds more than {MAX_NODES} values; at most {MAX_NODES} are allowed",
                           self.peek_event().start_mark.line + 1)
        try:
            return super().compose_node(parent, index)  # type: ignore[misc]
        finally:
            self.depth -= 1

    def construct_mapping(self, node: Node, deep: bool = False) -> dict:
        if isinstance(node, MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == _MERGE_TAG:
                    continue
                key = self.construct_object(key_node, deep=True)
                line = key_node.start_mark.line + 1
                try:
                    first = seen.get(key)
                except TypeError:  # an unhashable key: the base class refuses it in its own words
                    continue
                if first is not None:
                    shown = f"'{key[:60]}'" if isinstance(key, str) else repr(key)[:60]
                    raise _Refused(f"key {shown} is given twice in one mapping, at line {first} and at line "
                                   f"{line}; keep one", line)
                seen[key] = line
        return super().construct_mapping(node, deep=deep)  # type: ignore[misc]


class _PyLoader(_Rules, yaml.SafeLoader):
    """PyYAML's safe loader (all Python) with the rules of this module."""


_Loader: Any = _PyLoader  # the C one below where libyaml is there
try:  # libyaml's scanner and parser, where PyYAML was built with it
    from yaml.cyaml import CParser  # type: ignore[attr-defined]

    class _CLoader(_Rules, Composer, CParser, SafeConstructor, Resolver):
        """libyaml's scanner and parser (``CParser``: the events), PyYAML's composer and safe
        constructor (Python), and the rules of this module."""

        def __init__(self, stream: str):
            CParser.__init__(self, stream)
            Composer.__init__(self)
            SafeConstructor.__init__(self)
            Resolver.__init__(self)

    _Loader = _CLoader
except ImportError:  # pragma: no cover - PyYAML without libyaml
    pass


def _expanded(root: Node) -> tuple[int, int]:
    """``(values, depth)`` of a node graph once every alias is expanded (a shared node counted each
    time it is used), computed without expanding it; raises :class:`_Refused` for an alias used inside
    its own anchor (a recursive document)."""
    memo: dict[int, tuple[int, int]] = {}
    busy: set[int] = set()

    def walk(node: Node) -> tuple[int, int]:
        if id(node) in memo:
            return memo[id(node)]
        if id(node) in busy:
            raise _Refused("an alias is used inside its own anchor (a recursive document)",
                           node.start_mark.line + 1)
        busy.add(id(node))
        children: list[Node] = []
        if isinstance(node, MappingNode):
            children = [n for pair in node.value for n in pair]
        elif isinstance(node, SequenceNode):
            children = list(node.value)
        count, depth = 1, 1
        for child in children:
            c, d = walk(child)
            count, depth = count + c, max(depth, d + 1)
        busy.discard(id(node))
        memo[id(node)] = (count, depth)
        return count, depth

    return walk(root)


def parse_yaml(text: str, source: str, error: type[Exception], echo_problem: bool = True) -> Any:
    """The data of one YAML document, read by the rules of this module.

    Parameters
    ----------
    text : str
        The document.
    source : str
        What the messages name (the file's path).
    error : type of Exception
        The error raised, with a one-line message starting with ``source``.
    echo_problem : bool
        Add PyYAML's words for a syntax error (False: the position only, for a file that may not be
        YAML at all, whose content is then never echoed).

    Returns
    -------
    Any
        The parsed data (None for an empty document).

    Raises
    ------
    error
        For a syntax error, a duplicate key, a document nested deeper than :data:`MAX_DEPTH` levels,
        one of more than :data:`MAX_NODES` values (aliases expanded), or a recursive alias.
    """
    try:
        loader = _Loader(text)
    except UnicodeError:  # text that is not Unicode scalars (a lone surrogate)
        raise error(f"{source}: not valid YAML: not UTF-8 text") from None
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        values, depth = _expanded(node)
        if values > MAX_NODES:
            raise _Refused(f"its aliases expand to {values:.3g} values; at most {MAX_NODES} are allowed "
                           f"(write the values out)")
        if depth > MAX_DEPTH:
            raise _Refused(f"its aliases nest {depth} levels deep; at most {MAX_DEPTH} are allowed")
        return loader.construct_document(node)
    except _Refused as exc:
        where = f" (line {exc.line})" if exc.line is not None and "line" not in str(exc) else ""
        raise error(f"{source}: {exc}{where}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or ""
        if "nesting depth" in problem:  # libyaml's own limit (1000 flow levels), met before this module's
            line = f" (line {mark.line + 1})" if mark is not None else ""
            raise error(f"{source}: nested deeper than {MAX_DEPTH} levels{line}") from None
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        said = f": {problem}" if problem and echo_problem else ""
        raise error(f"{source}: not valid YAML{where}{said}") from None
    finally:
        loader.dispose()
