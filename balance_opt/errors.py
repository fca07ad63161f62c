"""The errors balance_opt raises on purpose: bad input, impossible settings, failed solves.

Every deliberate, user-facing error is a :class:`BalanceOptError`; the command line
turns exactly these into one-line ``error: ...`` messages (exit status 2). Any other
exception is a bug and keeps its traceback. The subclasses that replace former
``ValueError`` raises also subclass :class:`ValueError`, so ``except ValueError``
keeps catching them.
"""

from __future__ import annotations

__all__ = ["BalanceOptError", "ModelError", "ConfigError", "SolverError", "UsageError", "OptionError"]


class BalanceOptError(Exception):
    """Base of every deliberate error of balance_opt; the message says what to change."""


class ModelError(BalanceOptError, ValueError):
    """A robot, model or setpoint that cannot be used (file, key, unit and what to change)."""


class ConfigError(BalanceOptError, ValueError):
    """A study file or option set that cannot be run; the message names the key and what is allowed."""


class OptionError(ConfigError):
    """An integration setting or failure criterion out of range (see :mod:`balance_opt.options`)."""


class SolverError(BalanceOptError, ValueError):
    """A computation that cannot be carried out as asked (a controller design, a pose optimisation)."""


class UsageError(BalanceOptError, ValueError):
    """A command line that cannot be run as typed; the message says which flag to change."""
