"""The ``balance-opt strategies`` command: the control strategies a ``--strategy`` flag accepts."""

from __future__ import annotations

import argparse
import re
import shutil
import textwrap

from balance_opt.cli.common import emit, parse_strategy

__all__ = ["add_commands", "cmd_strategies", "plain_text"]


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
    names = strategies.names()
    width = max(len(n) for n in names) + 2  # the names' column fits the longest (a user strategy's)
    wrap = textwrap.TextWrapper(width=max(shutil.get_terminal_size().columns, 60), initial_indent="  ",
                                subsequent_indent=" " * (2 + width), break_on_hyphens=False)
    lines = ["strategies (name: what it does when the default CoP leaves the Region of Trust)"]
    for name in names:
        s = strategies.get(name)
        doc = plain_text((type(s).__doc__ or "").strip().split("\n\n")[0])
        payload[name] = {"adapts": s.adapts, "source": s.source, "description": doc, "parameters": repr(s)}
        lines.append(wrap.fill(f"{name:{width}s}{doc}" + (f" [{s.source}]" if s.source else "")))
    lines.append("a user strategy: --strategy path/to/file.py:Name (see the user guide, 'Your own strategy')")
    emit(args, payload, "\n".join(lines))


_ROLE = re.compile(r":(?:[a-z]+:)?[a-z]+:`~?([^`<]*?)(?:\s*<[^>]*>)?`")  # :class:`~a.b.C`, :math:`x`


def plain_text(doc: str) -> str:
    """A docstring paragraph as plain text: reStructuredText roles and literals unwrapped, one line.

    Parameters
    ----------
    doc : str
        The paragraph (``alpha * tau_d``, :class:`~balance_opt.sim.strategies.ATR`, ...).

    Returns
    -------
    str
        ``alpha * tau_d``, ``ATR``, ...: roles keep their last dotted name, literals their text.

    Examples
    --------
    >>> plain_text("``alpha * tau_d`` as :class:`~balance_opt.sim.strategies.ATR` does, at :math:`t = 0`")
    'alpha * tau_d as ATR does, at t = 0'
    """
    def role(m: re.Match) -> str:
        target = m.group(1).strip()
        return target.rsplit(".", 1)[-1] if m.group(0).startswith((":class:", ":func:", ":meth:", ":mod:",
                                                                 ":attr:", ":data:", ":py:")) else target

    text = _ROLE.sub(role, doc)
    text = re.sub(r"``([^`]*)``", r"\1", text)
    text = re.sub(r"(?<![`\w])`([^`]+)`(?![`\w])", r"\1", text)  # `default role`
    return " ".join(text.split())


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
