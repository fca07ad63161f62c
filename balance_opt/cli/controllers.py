"""The ``balance-opt controllers`` command: the default laws a ``--controller`` flag accepts."""

from __future__ import annotations

import argparse
import shutil
import textwrap

from balance_opt.cli.common import emit, parse_controller
from balance_opt.cli.strategies import plain_text

__all__ = ["add_commands", "cmd_controllers"]


def cmd_controllers(args: argparse.Namespace) -> None:
    """Print every registered controller (built-in and loaded) with what it does.

    Parameters
    ----------
    args : argparse.Namespace
        The flags of :func:`add_commands`' ``controllers``: ``load`` (user controllers
        ``path/to/file.py:Name`` to load first, or None) and ``json``.

    Raises
    ------
    balance_opt.errors.UsageError
        Where a ``--load`` value names no controller.
    """
    from balance_opt.sim import controllers

    for spec in args.load or []:
        parse_controller(spec)
    payload = {}
    names = controllers.names()
    width = max(len(n) for n in names) + 2
    wrap = textwrap.TextWrapper(width=max(shutil.get_terminal_size().columns, 60), initial_indent="  ",
                                subsequent_indent=" " * (2 + width), break_on_hyphens=False)
    lines = ["controllers (name: the default law, applied while its CoP is inside the Region of Trust)"]
    for name in names:
        c = controllers.get(name)
        doc = plain_text((type(c).__doc__ or "").strip().split("\n\n")[0])
        payload[name] = {"linear": c.linear, "source": c.source, "description": doc, "parameters": repr(c)}
        lines.append(wrap.fill(f"{name:{width}s}{doc}" + (f" [{c.source}]" if c.source else "")))
    lines.append("a user controller: --controller path/to/file.py:Name "
                 "(see the user guide, 'Default laws: controllers')")
    emit(args, payload, "\n".join(lines))


def add_commands(sub) -> None:
    """Add ``controllers`` to the subcommands of ``balance-opt``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers`` returned.
    """
    p = sub.add_parser("controllers", help="list the default-law controllers (built-in and loaded)",
                       description="List the controllers a --controller option accepts, with what each does.")
    p.add_argument("--load", action="append", metavar="FILE.py:NAME",
                   help="also load this user controller (repeatable)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.set_defaults(func=cmd_controllers)
