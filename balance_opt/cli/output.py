"""What ``balance-opt`` writes to stderr: the ``balance_opt`` log, warnings as one line, ``--quiet``/``--verbose``.

Library code logs on loggers under ``balance_opt`` (:mod:`logging`) and reports through
:func:`warnings.warn`; a program that imports the package decides itself what to show. The command
line shows, on stderr, one line per message, ``balance-opt: <message>``, and every warning as
``balance-opt: warning: <message>`` (no Python source line). Results go to stdout alone.

======================  =========================================================================
verbosity               shows
======================  =========================================================================
``--quiet`` (``-q``)    warnings and errors only; no progress bars
default                 what is happening (a compile, a study's plan, figures written) and progress
``--verbose`` (``-v``)  also every compiled library, every task's timing and other detail
======================  =========================================================================
"""

from __future__ import annotations

import argparse
import logging
import sys
import warnings

from balance_opt._util import progress

__all__ = ["LEVELS", "add_verbosity", "configure", "verbosity_of"]

LEVELS = {-1: logging.WARNING, 0: logging.INFO, 1: logging.DEBUG}  # --quiet, default, --verbose
LOGGER = "balance_opt"


class _StderrHandler(logging.Handler):
    """Writes each record to the ``sys.stderr`` of the moment (a test's capture, a redirected stream)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            sys.stderr.write(self.format(record) + "\n")
            sys.stderr.flush()
        except Exception:  # noqa: BLE001 - logging never breaks the command (a closed stderr)
            self.handleError(record)


class _OneLine(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        text = record.getMessage().rstrip()
        if record.levelno >= logging.WARNING:
            return f"balance-opt: warning: {text}"
        return f"balance-opt: {text}"


_HANDLER = _StderrHandler()
_HANDLER.setFormatter(_OneLine())


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """``warnings.showwarning`` of the command line: the message as one line on the log, no source line."""
    text = " ".join(str(message).split())
    if category not in (UserWarning, RuntimeWarning):
        text = f"{text} ({category.__name__})"
    logging.getLogger(f"{LOGGER}.warnings").warning(text)


def configure(verbosity: int = 0) -> None:
    """Show the ``balance_opt`` log and every warning on stderr, one line each, at ``verbosity``.

    Parameters
    ----------
    verbosity : int
        -1 (``--quiet``: warnings and errors, no progress bars), 0 (the default) or 1 (``--verbose``).
        Calling it again replaces the earlier setting (no message is shown twice).
    """
    logger = logging.getLogger(LOGGER)
    if _HANDLER not in logger.handlers:
        logger.addHandler(_HANDLER)
    logger.setLevel(LEVELS[max(-1, min(1, verbosity))])
    logger.propagate = False  # shown once, here, not again by a root handler of the host program
    warnings.showwarning = _show_warning
    progress.set_quiet(verbosity < 0)


def add_verbosity(parser: argparse.ArgumentParser, top: bool = False) -> None:
    """Add ``-q/--quiet`` and ``-v/--verbose`` to ``parser``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The program's parser or a command's.
    top : bool
        True for the program's own parser (whose defaults hold); a command's flags, placed after the
        command (``balance-opt study FILE --quiet``), keep the program's value unless given.
    """
    g = parser.add_mutually_exclusive_group()
    default = 0 if top else argparse.SUPPRESS
    g.add_argument("-q", "--quiet", dest="verbosity", action="store_const", const=-1, default=default,
                   help="show only warnings and errors on stderr, no progress bars")
    g.add_argument("-v", "--verbose", dest="verbosity", action="store_const", const=1, default=default,
                   help="also show detail on stderr: each compiled library, each task's time")


def verbosity_of(args: argparse.Namespace) -> int:
    """The verbosity the flags ask for: -1 (``--quiet``), 0 or 1 (``--verbose``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed flags.

    Returns
    -------
    int
    """
    return int(getattr(args, "verbosity", 0))
