"""The ``balance-opt report`` command: a results folder's REPORT.md generated from its tables."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["add_commands", "cmd_report"]


def add_commands(sub) -> None:
    """Add ``report`` to the subcommands of ``balance-opt``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers`` returned.
    """
    p = sub.add_parser("report", help="generate a results folder's REPORT.md from its tables",
                       description="Render DIR/REPORT.md.j2 (hand-written prose, every number an expression over "
                                   "the tables and manifests under DIR) into DIR/REPORT.md; with --check, write "
                                   "nothing and exit 1 where the committed REPORT.md differs from what the tables "
                                   "give, or where the template types a number into its prose.")
    p.add_argument("results", nargs="?", default="results", help="the results folder [default: results]")
    p.add_argument("--check", action="store_true",
                   help="write nothing; exit 1 if REPORT.md is not what the tables give (printing the difference)")
    p.add_argument("--json", action="store_true", help="print the outcome as one JSON object (file, lines, "
                                                      "differences, numbers typed into the template)")
    p.set_defaults(func=cmd_report)


def cmd_report(args: argparse.Namespace) -> int:
    """Write (or, with ``--check``, compare) ``REPORT.md`` of the folder ``args.results``.

    Returns
    -------
    int
        0 where written, or where the check finds REPORT.md as the tables give it and no number typed
        into the template; 1 otherwise.

    Raises
    ------
    balance_opt.study.document.ReportError
        Where the template names a folder, table or row the results do not hold (exit 2).
    """
    from balance_opt._util.atomic import atomic_write
    from balance_opt.cli.common import emit
    from balance_opt.study.document import OUTPUT, bare_numbers, differences, render, template_text

    root = Path(args.results)
    bare = [(name, line, number) for name, text in template_text(root).items() for line, number in
            bare_numbers(text)]
    typed = [{"template": name, "line": line, "number": number} for name, line, number in bare]
    if not args.check:
        text = render(root)
        with atomic_write(root / OUTPUT) as fh:
            fh.write(text)
        emit(args, {"report": str(root / OUTPUT), "written": True, "lines": len(text.splitlines()), "typed": typed},
             f"{root / OUTPUT}: written from the tables ({len(text.splitlines())} lines)")
        if bare:
            print(f"note: the template types {len(bare)} numbers into its prose (first: {bare[0][0]} line "
                  f"{bare[0][1]}: {bare[0][2]}); they are not checked against the tables", file=sys.stderr)
        return 0
    diff = differences(root)
    if args.json:
        emit(args, {"report": str(root / OUTPUT), "written": False, "as_the_tables_give": not diff,
                    "differences": diff, "typed": typed}, "")
        return 1 if diff or bare else 0
    for text_line in diff[:200]:
        print(text_line)
    for name, line_no, number in bare[:50]:
        print(f"{name}:{line_no}: the number {number} is typed into the prose, not taken from the tables")
    if diff or bare:
        print(f"{root / OUTPUT}: {'differs from what the tables give' if diff else 'as the tables give it'}; "
              f"{len(bare)} numbers typed into the template", file=sys.stderr)
        return 1
    print(f"{root / OUTPUT}: every number as the tables give it")
    return 0
