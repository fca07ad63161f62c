"""Every error balance_opt raises on purpose, with the exit status of the command line for each.

Every deliberate, user-facing error is a :class:`BalanceOptError`; the command line turns exactly
these into one-line ``balance-opt COMMAND: error: ...`` messages and exits with the error's
:attr:`~BalanceOptError.exit_code`. Any other exception is a bug and keeps its traceback. The
subclasses that replace former ``ValueError`` raises also subclass :class:`ValueError`, so
``except ValueError`` keeps catching them; for the same reason :class:`StoreError` is an
:class:`OSError` and the other run errors subclass :class:`RuntimeError`.

Exit codes of ``balance-opt`` (the user guide, docs/guide/studies.md, "Exit codes, bad input and damaged files"):

====  ==========================================================================================
code  meaning
====  ==========================================================================================
0     done
2     bad input, refused before any work starts (:class:`BalanceOptError` and its kinds
      :class:`ModelError`, :class:`ConfigError`, :class:`SolverError`, :class:`UsageError`;
      also argparse's own usage errors)
3     a study finished with failed or blocked tasks (:class:`TaskFailure`)
4     results could not be written; finished tasks are kept (:class:`StoreError`)
5     the Dask scheduler was lost during the run; finished tasks are kept (:class:`SchedulerLost`)
130   interrupted (Ctrl-C or SIGTERM; :class:`KeyboardInterrupt`, not an error of this module)
====  ==========================================================================================
"""

from __future__ import annotations

from typing import ClassVar

__all__ = [
    "BalanceOptError", "ModelError", "ConfigError", "OptionError", "SolverError", "UsageError",
    "PoseError", "RobotError", "UrdfError", "InfeasibleSetpoint", "PushPointError", "ControlError", "StrategyError",
    "ControllerError",
    "MapError", "AnimationError", "RunStopped", "StoreBusy", "StoreError", "SchedulerLost", "TaskFailure",
]


# ------------------------------------------------------------------ the kinds
class BalanceOptError(Exception):
    """Base of every deliberate error of balance_opt; the message says what to change.

    Attributes
    ----------
    exit_code : int
        Exit status of ``balance-opt`` when a command stops with this error (class attribute;
        2: bad input, refused before any work starts).
    """

    exit_code: ClassVar[int] = 2

    def summary(self) -> str:
        """The one line the command line prints after ``balance-opt COMMAND: error:``.

        Returns
        -------
        str
            The message (subclasses may add to it, e.g. the exit code).
        """
        return str(self)


class ModelError(BalanceOptError, ValueError):
    """A robot, model or setpoint that cannot be used (file, key, unit and what to change)."""


class ConfigError(BalanceOptError, ValueError):
    """A study file or option set that cannot be run; the message names the key and what is allowed."""


class OptionError(ConfigError):
    """An integration setting or failure criterion out of range (see :mod:`balance_opt.options`)."""


class SolverError(BalanceOptError, ValueError):
    """A computation that cannot be carried out as asked (a controller design, a pose optimisation)."""


class PoseError(SolverError):
    """A pose problem that cannot be posed or solved; the message says what to change."""


class UsageError(BalanceOptError, ValueError):
    """A command line that cannot be run as typed; the message says which flag to change."""


# ------------------------------------------------------- robots and setpoints
class RobotError(ModelError):
    """A robot description that cannot be used; the message says what to fix.

    Raised by :class:`~balance_opt.robot.model.Robot` and its readers for a value out of range, a
    malformed robot file or an unknown built-in name. It is a :class:`ValueError`; the command line
    prints its one line and exits with status 2.

    Parameters
    ----------
    message : str
        What is wrong and what to change: the robot, the link, the field, the unit and the rule.

    Examples
    --------
    >>> from balance_opt import Link, Robot, RobotError
    >>> try:
    ...     Robot(links=(Link(mass=-1.0, inertia=0.1, length=1.0, com=0.5),))
    ... except RobotError as exc:
    ...     print(exc)
    robot 'robot', links[0]: mass must be > 0 kg, got -1.0
    """


class UrdfError(RobotError):
    """A URDF or a joint selection that cannot be converted; the message says what to change."""


class InfeasibleSetpoint(ModelError):
    """A setpoint outside the joint limits, the linear constraints or with its CoM outside the RoT."""


class PushPointError(ModelError):
    """A push point that is not on the chain; the message gives the reachable heights."""


# ------------------------------------------------------------- control laws
class ControlError(SolverError):
    """A controller that cannot be designed; the message says why and what to change.

    Raised by :class:`~balance_opt.dynamics.lqr.LQR` for weights of the wrong size or not (semi-)definite,
    a linearisation that is not stabilisable, or a closed loop that is not stable. It is a
    :class:`ValueError`; the command line prints its one line and exits with status 2.

    Parameters
    ----------
    message : str
        What is wrong and what to change (the pose, the weights ``Q`` and ``R``).

    Examples
    --------
    >>> import numpy as np
    >>> from balance_opt import LQR, ControlError, Model, Robot
    >>> model = Model(Robot.atlas())
    >>> try:
    ...     LQR(model, [0.3546, 1.2473, 1.6096], R=np.eye(2))
    ... except ControlError as exc:
    ...     print(exc)
    Q must be 6x6 and R 3x3 for this 3-link model; got (6, 6) and (2, 2)
    """


class StrategyError(ConfigError):
    """A strategy name, file or object that cannot be used; the message says what to change."""


# ---------------------------------------------------------- maps and figures
class ControllerError(ConfigError):
    """A default-law controller name, file, object or parameter that cannot be used; the message says what
    to change (:mod:`balance_opt.sim.controllers`)."""


class MapError(ConfigError):
    """A map request that cannot be run; the message says what to change."""


class AnimationError(ConfigError):
    """An animation that cannot be written; the message says what to change."""


# -------------------------------------------------------------- batch runs
class StoreBusy(BalanceOptError, RuntimeError):
    """Another live process holds the task store (the same --out); refused before any work (exit 2)."""


class RunStopped(BalanceOptError):
    """A run that stopped part-way: finished tasks stay stored and the log gives the command that
    resumes it; the command line's line names the exit code."""

    def summary(self) -> str:
        """The one line the command line prints after ``balance-opt COMMAND: error:``.

        Returns
        -------
        str
            The message and ``(exit code N)``.
        """
        return f"{self} (exit code {self.exit_code})"


class StoreError(RunStopped, OSError):
    """The task store cannot be written (a full disk, no permission): the run stops, finished tasks stay.

    Raised as ``StoreError(errno, message)`` (an :class:`OSError`, so ``strerror`` is the message).
    """

    exit_code: ClassVar[int] = 4

    def summary(self) -> str:
        """The one line the command line prints after ``balance-opt COMMAND: error:``.

        Returns
        -------
        str
            The message without the ``[Errno N]`` prefix, and ``(exit code 4)``.
        """
        return f"{self.strerror or self} (exit code {self.exit_code})"


class SchedulerLost(RunStopped, RuntimeError):
    """The Dask scheduler went away during a run: the run stops; finished tasks stay stored."""

    exit_code: ClassVar[int] = 5


class TaskFailure(BalanceOptError, RuntimeError):
    """A task that ran but produced no usable result (for example non-finite numbers).

    A failed task is recorded, not raised out of a run; a study that finished with failed or
    blocked tasks exits with this class's ``exit_code`` (3) after writing everything else.
    """

    exit_code: ClassVar[int] = 3
