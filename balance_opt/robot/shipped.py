"""The robots that ship with the package: the YAML files ``balance_opt/robots/*.yaml``, each known by its
file's stem (``atlas``, ``talos``, ``g1``, ``romeo``, ``human_75kg_178cm``).

They are read as package resources (:mod:`importlib.resources`), so a name works wherever the package is
installed, not only in a source checkout. :meth:`balance_opt.robot.model.Robot.load` (what ``--robot``
and a study's ``robot:`` key take) resolves a name here; ``balance-opt robots`` lists them.

Examples
--------
>>> from balance_opt.robot import shipped
>>> "talos" in shipped.names(), shipped.name_of("talos.yaml"), shipped.name_of("my/talos.yaml")
(True, 'talos', None)
"""

from __future__ import annotations

import re
from importlib import resources
from importlib.resources.abc import Traversable

__all__ = ["FOLDER", "names", "name_of", "text", "location", "header"]

FOLDER = "robots"  # the folder of the shipped robot files inside the package
_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")


def _folder() -> Traversable:
    return resources.files("balance_opt").joinpath(FOLDER)


def names() -> tuple[str, ...]:
    """The names of the shipped robots, sorted.

    Returns
    -------
    tuple of str
        The stems of ``balance_opt/robots/*.yaml`` (``("atlas", "g1", ...)``).
    """
    folder = _folder()
    if not folder.is_dir():
        return ()
    return tuple(sorted(entry.name[: -len(".yaml")] for entry in folder.iterdir()
                        if entry.name.endswith(".yaml") and entry.is_file()))


def name_of(spec: str) -> str | None:
    """The shipped robot that ``spec`` names, or None.

    Parameters
    ----------
    spec : str
        A name (``talos``) or a bare file name (``talos.yaml``); anything with a folder in it
        (``./talos.yaml``, ``robots/talos.yaml``) is a path, never a name.

    Returns
    -------
    str or None
        The shipped robot's name, or None where ``spec`` names none.
    """
    stem = spec[: -len(".yaml")] if spec.endswith(".yaml") else spec
    if not _NAME.fullmatch(stem) or stem not in names():
        return None
    return stem


def text(name: str) -> str:
    """The YAML text of the shipped robot ``name`` (one of :func:`names`).

    Parameters
    ----------
    name : str
        The robot's name.

    Returns
    -------
    str
        The file's text.

    Raises
    ------
    KeyError
        ``name`` is not a shipped robot.
    """
    if name not in names():
        raise KeyError(name)
    return _folder().joinpath(f"{name}.yaml").read_text(encoding="utf-8")


def location(name: str) -> str:
    """Where the shipped robot ``name`` lives, in words for messages: ``balance_opt/robots/NAME.yaml``.

    Parameters
    ----------
    name : str
        The robot's name.

    Returns
    -------
    str
        The file's path inside the package.
    """
    return f"balance_opt/{FOLDER}/{name}.yaml"


def header(name: str) -> str:
    """The leading comment of the shipped robot ``name``: what its first ``#`` lines say, joined.

    Parameters
    ----------
    name : str
        The robot's name.

    Returns
    -------
    str
        The comment's lines without the ``#`` marks, joined by newlines ("" where the file starts with data).
    """
    lines = []
    for line in text(name).splitlines():
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("#").strip())
    return "\n".join(line for line in lines if line)
