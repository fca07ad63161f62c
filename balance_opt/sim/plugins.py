"""Registries of plug-ins by name: the control strategies and the default-law controllers.

A :class:`Registry` maps names (lower-case letters, digits, ``_``, starting with a letter) to instances
of one base class (a frozen dataclass with a class attribute ``name`` and a keyword-only field
``source``), holds the built-ins first and loads a user's plug-in from a Python file named as
``path/to/file.py:Name`` (a subclass, made without arguments, or an instance defined in that file). The
same file may define plug-ins of several registries: it is imported once per process.

:mod:`balance_opt.sim.strategies` keeps the strategies in one registry,
:mod:`balance_opt.sim.controllers` the controllers in another; every message names the kind of plug-in.
"""

from __future__ import annotations

import copy
import hashlib
import importlib.util
import re
import sys
from pathlib import Path
from typing import Any, Callable, Generic, TypeVar

from balance_opt._util.textfiles import MAX_YAML_BYTES, regular_file_problem

__all__ = ["Registry", "NAME", "load_file", "file_digest"]

NAME = re.compile(r"^[a-z][a-z0-9_]*$")  # what a plug-in's name may be

T = TypeVar("T")


def load_file(path: Path, error: type[Exception], what: str) -> object:
    """The module of a user's Python file, imported once per process under a name of its own.

    Parameters
    ----------
    path : pathlib.Path
        The absolute path of the file.
    error : type
        The exception class to raise (``StrategyError``, ``ControllerError``).
    what : str
        What the file is, for messages ("user strategy file (Python)").

    Returns
    -------
    module
        The imported module.

    Raises
    ------
    Exception
        Of class ``error``: a file that is not a regular file of a sensible size, not Python, or whose
        code raises.
    """
    key = "balance_opt_user_" + hashlib.sha256(str(path).encode()).hexdigest()[:12]
    if key in sys.modules:
        return sys.modules[key]
    problem = regular_file_problem(Path(path), MAX_YAML_BYTES, what)
    if problem is not None:  # a device or a huge file never reaches the importer
        raise error(f"{path}: {problem}")
    spec = importlib.util.spec_from_file_location(key, path)
    if spec is None or spec.loader is None:
        raise error(f"cannot load {path} as Python; name a .py file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[key] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[key]
        raise error(f"loading {path} failed: {type(exc).__name__}: {exc}") from exc
    return module


def file_digest(source: str | None) -> str:
    """A fingerprint of a user plug-in's source file ('' for a built-in), for result keys.

    Parameters
    ----------
    source : str or None
        The plug-in's ``source`` (``"/abs/path.py:Name"``), None for a built-in.

    Returns
    -------
    str
        16 hex digits of the file's SHA-256, or ''.
    """
    if not source:
        return ""
    file = source.rpartition(":")[0]
    return hashlib.sha256(Path(file).read_bytes()).hexdigest()[:16]


class Registry(Generic[T]):
    """Plug-ins of one base class by name: the built-ins, then those registered or loaded from files.

    Parameters
    ----------
    kind : str
        The plug-in's kind in messages ("strategy", "controller").
    plural : str
        Its plural ("strategies", "controllers").
    base : type
        The base class every plug-in subclasses (with a ``name`` and a keyword-only ``source``).
    base_path : str
        Where users find the base class ("balance_opt.sim.strategies.Strategy").
    error : type
        The exception class of every refusal.
    builtins : tuple of str
        The names of the built-in plug-ins (registered by the caller).
    check : callable, optional
        ``check(plugin)`` raises ``error`` for a plug-in the kind refuses (beyond its name).
    """

    def __init__(self, kind: str, plural: str, base: type, base_path: str, error: type[Exception],
                 builtins: tuple[str, ...], check: Callable[[T], None] | None = None):
        self.kind, self.plural, self.base, self.base_path = kind, plural, base, base_path
        self.error, self.builtins, self.check = error, builtins, check
        self.entries: dict[str, T] = {}

    def register(self, plugin: T) -> T:
        """Add a plug-in (an instance) under its name and return it (or the equal one already there).

        Parameters
        ----------
        plugin : object
            An instance of the base class.

        Returns
        -------
        object
            The registered plug-in.

        Raises
        ------
        Exception
            Of class ``error``: not an instance of the base, a bad name, or a different plug-in of that name.
        """
        base = self.base.__name__
        if not isinstance(plugin, self.base):
            raise self.error(f"{plugin!r} is not a {base}; subclass {self.base_path}")
        name = getattr(plugin, "name", None)
        if not isinstance(name, str) or not NAME.match(name):
            raise self.error(f"{self.kind} name {name!r} must be lower-case letters, digits and '_', "
                             "starting with a letter")
        if self.check is not None:
            self.check(plugin)
        old = self.entries.get(name)
        if old is not None and old != plugin:
            where = "built in" if name in self.builtins else f"from {getattr(old, 'source', None) or 'Python'}"
            raise self.error(f"a different {self.kind} named {name!r} is already registered ({where}); "
                             f"give {type(plugin).__name__} another name")
        if old is not None and getattr(old, "source", None) and not getattr(plugin, "source", None):
            return old
        self.entries[name] = plugin
        return plugin

    def names(self) -> tuple[str, ...]:
        """Every registered name: the built-ins, then user plug-ins in registration order.

        Returns
        -------
        tuple of str
            The names.
        """
        return tuple(self.entries)

    def get(self, spec: Any) -> T:
        """The plug-in a name, a file reference (``"path/to/file.py:Name"``) or an instance stands for.

        Loading a file runs its code (as an import does) and registers its plug-in; nothing else is
        imported from the path.

        Parameters
        ----------
        spec : str or object
            A registered name, ``path/to/file.py:Name`` (a subclass or instance defined there) or an instance.

        Returns
        -------
        object
            The registered plug-in.

        Raises
        ------
        Exception
            Of class ``error``: a name or file that names no plug-in of this kind, in one line.
        """
        kind, base = self.kind, self.base.__name__
        if isinstance(spec, self.base):
            plugin: Any = spec
            existing = self.entries.get(plugin.name)
            return existing if existing is not None and existing == plugin else self.register(plugin)
        if not isinstance(spec, str):
            raise self.error(f"a {kind} is a name or 'file.py:Name', got {spec!r}")
        if spec in self.entries:
            return self.entries[spec]
        file, sep, attr = spec.rpartition(":")
        if not sep or not file.endswith(".py"):
            raise self.error(f"unknown {kind} {spec!r}; choose one of {', '.join(self.names())} "
                             f"or name a user {kind} as path/to/file.py:Name")
        path = Path(file).expanduser().resolve()
        if not path.exists():
            raise self.error(f"{kind} file {file} does not exist (from {spec!r})")
        module = load_file(path, self.error, f"user {kind} file (Python)")
        obj: Any = getattr(module, attr, None)
        if obj is None:
            raise self.error(f"{file} defines no {attr!r}; {self.plural} there: "
                             f"{', '.join(self.defined_in(module)) or 'none'}")
        if isinstance(obj, type) and issubclass(obj, self.base):
            try:
                obj = obj()
            except TypeError as exc:
                raise self.error(f"{attr} in {file} cannot be made without arguments ({exc}); "
                                 f"define an instance, e.g. My = {attr}(...), and name that") from exc
        if not isinstance(obj, self.base):
            raise self.error(f"{attr} in {file} is not a {base} (it is {type(obj).__name__}); "
                             f"subclass {self.base_path}")
        obj = copy.copy(obj)
        object.__setattr__(obj, "source", f"{path}:{attr}")
        existing = self.entries.get(obj.name)
        if existing is not None and getattr(existing, "source", None) == obj.source:
            return existing
        return self.register(obj)

    def defined_in(self, module) -> list[str]:
        """The plug-ins (instances and subclasses of the base) a module defines itself.

        Parameters
        ----------
        module : module
            A loaded user file.

        Returns
        -------
        list of str
            Their names in the module.
        """
        return [k for k, v in vars(module).items()
                if (isinstance(v, self.base) or (isinstance(v, type) and issubclass(v, self.base)
                                                 and v is not self.base))
                and getattr(v, "__module__", module.__name__) == module.__name__]
