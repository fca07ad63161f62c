"""The command line: ``balance-opt <command> ...``; ``balance-opt <command> --help`` documents each.

This module assembles the parser from each command module's ``add_commands`` and runs a command;
every deliberate error (:class:`balance_opt.errors.BalanceOptError`) becomes one line on stderr and
the error's exit code (the table in :mod:`balance_opt.errors`), any other exception keeps its traceback.
"""

from __future__ import annotations

import argparse
import sys
from typing import Sequence

from balance_opt._util.interrupts import sigterm_as_interrupt
from balance_opt.cli import bench, bounds, maps, pose, report, robot, simulate, strategies, study
from balance_opt.cli.flags import join_negative_values
from balance_opt.errors import BalanceOptError
from balance_opt.version import __version__

__all__ = ["EXIT_INTERRUPTED", "build_parser", "main"]

EXIT_INTERRUPTED = 130  # Ctrl-C or SIGTERM (128 + SIGINT); nothing unfinished is stored

# the command modules, in the order of `balance-opt --help`
COMMANDS = (simulate, bounds, strategies, bench, pose, robot, maps, study, report)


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
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for command in COMMANDS:
        command.add_commands(sub)
    return parser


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
    args.argv = argv[2:]  # the arguments after "robot from-urdf"
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        with sigterm_as_interrupt():  # SIGTERM ends a command as Ctrl-C does (nothing half-done is stored)
            code = args.func(args)
    except BalanceOptError as exc:  # a deliberate error: one line; anything else is a bug (traceback)
        print(f"balance-opt {args.command}: error: {exc.summary()}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"balance-opt {args.command}: interrupted; nothing unfinished was stored (exit code {EXIT_INTERRUPTED})",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    return int(code or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
