"""The command line: ``balance-opt <command> ...``; ``balance-opt <command> --help`` documents each.

This module assembles the parser from each command module's ``add_commands`` and runs a command;
every deliberate error (:class:`balance_opt.errors.BalanceOptError`) becomes one line on stderr and
the error's exit code (the table in :mod:`balance_opt.errors`), any other exception keeps its traceback.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from typing import Sequence

from balance_opt._util.interrupts import sigterm_as_interrupt
from balance_opt.cli import (
    bench,
    bounds,
    controllers,
    maps,
    pose,
    report,
    robot,
    simulate,
    strategies,
    study,
    viability,
)
from balance_opt.cli.flags import join_negative_values
from balance_opt.cli.output import add_verbosity, configure, verbosity_of
from balance_opt.errors import BalanceOptError
from balance_opt.version import __version__

__all__ = ["EXIT_INTERRUPTED", "build_parser", "main"]

EXIT_INTERRUPTED = 130  # Ctrl-C or SIGTERM (128 + SIGINT); nothing unfinished is stored

# the command modules, in the order of `balance-opt --help`
COMMANDS = (simulate, bounds, strategies, controllers, bench, pose, robot, maps, study, report, viability)


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``balance-opt`` with every command's subparser.

    Returns
    -------
    argparse.ArgumentParser
        The parser; a parsed command's ``func`` runs it.
    """
    parser = argparse.ArgumentParser(
        prog="balance-opt",
        description="Humanoid standing balance in the sagittal plane: ATR/UTR torque reduction, "
                    "perturbation bounds, pose optimisation, studies and figures.",
    )
    parser.add_argument("--version", action="version", version=f"balance-opt {__version__}")
    add_verbosity(parser, top=True)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for command in COMMANDS:
        command.add_commands(sub)
    for leaf in _commands(sub):  # --quiet / --verbose after the command too: balance-opt study FILE -q
        add_verbosity(leaf)
    return parser


def _commands(sub) -> list[argparse.ArgumentParser]:
    """The parsers that run a command: each of ``sub``'s, or those of its own sub-commands (``robot from-urdf``)."""
    leaves = []
    for parser in dict.fromkeys(sub.choices.values()):  # an alias names the same parser twice
        nested = [a for a in parser._actions if isinstance(a, type(sub))]
        leaves += [leaf for a in nested for leaf in _commands(a)] if nested else [parser]
    return leaves


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``balance-opt`` (the ``balance-opt`` script and ``python -m balance_opt``).

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program name [default: ``sys.argv[1:]``].

    Returns
    -------
    int
        The exit status: 0 when done, the command's own status (a study with failed tasks: 3), a
        deliberate error's :attr:`~balance_opt.errors.BalanceOptError.exit_code` (bad input 2, results
        not written 4, Dask scheduler lost 5) or 130 when interrupted (Ctrl-C or SIGTERM).
    """
    parser = build_parser()
    argv = join_negative_values(list(sys.argv[1:] if argv is None else argv))
    args = parser.parse_args(argv)
    at = argv.index(args.command) if args.command in argv else 0
    args.argv = argv[at + 2:]  # the arguments after "robot from-urdf" (flags before the command skipped)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    configure(verbosity_of(args))
    from balance_opt.dynamics.compiled import compile_summary, compiles  # casadi, once a command runs

    mark = len(compiles())
    try:
        with sigterm_as_interrupt():  # SIGTERM ends a command as Ctrl-C does (nothing half-done is stored)
            code = args.func(args)
        if (line := compile_summary(compiles(mark))) is not None:
            logging.getLogger("balance_opt.cli").info(line)
    except BalanceOptError as exc:  # a deliberate error: one line; anything else is a bug (traceback)
        print(f"balance-opt {args.command}: error: {exc.summary()}", file=sys.stderr)
        return exc.exit_code
    except BrokenPipeError:  # stdout closed early (balance-opt ... --json | head): not an error of the command
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - so that the interpreter's final flush stays quiet
        return 0
    except KeyboardInterrupt:
        print(f"balance-opt {args.command}: interrupted; nothing unfinished was stored (exit code {EXIT_INTERRUPTED})",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    return int(code or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
