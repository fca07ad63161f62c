"""The ``balance-opt strategies`` command: the control strategies a ``--strategy`` flag accepts."""

from __future__ import annotations

import argparse

from balance_opt.cli.common import emit, parse_strategy

__all__ = ["add_commands", "cmd_strategies"]


def cmd_strategies(args: argparse.Namespace) -> None:
    """Print every registered strategy (built-in and loaded) with what it does.

    Parameters
    ----------
    args : argparse.Namespace
        The flags of :func:`add_commands`' ``strategies``: ``load`` (user strategies
        ``path/to/file.py:Name`` to load first, or None) and ``json``.

    Raises
    ------
    balance_opt.errors.UsageError
        Where a ``--load`` value names no strategy.
    """
    from balance_opt.sim import strategies

    for spec in args.load or []:
        parse_strategy(spec)
    payload = {}
    lines = ["strategies (name: what it does when the default CoP leaves the Region of Trust)"]
    for name in strategies.names():
        s = strategies.get(name)
        doc = " ".join((type(s).__doc__ or "").strip().split("\n\n")[0].split())
        payload[name] = {"adapts": s.adapts, "source": s.source, "description": doc, "parameters": repr(s)}
        lines.append(f"  {name:10s} {doc}" + (f"  [{s.source}]" if s.source else ""))
    lines.append("a user strategy: --strategy path/to/file.py:Name (see README, 'Strategies')")
    emit(args, payload, "\n".join(lines))


def add_commands(sub) -> None:
    """Add ``strategies`` to the subcommands of ``balance-opt``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers`` returned.
    """
    p = sub.add_parser("strategies", help="list the control strategies (built-in and loaded)",
                       description="List the strategies a --strategy option accepts, with what each does.")
    p.add_argument("--load", action="append", metavar="FILE.py:NAME", help="also load this user strategy (repeatable)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.set_defaults(func=cmd_strategies)
