"""The ``balance-opt study`` and ``balance-opt plot`` commands (argparse and their actions)."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from balance_opt._util.textfiles import read_json
from balance_opt.cli.common import emit, jsonable
from balance_opt.errors import ConfigError, StoreError, TaskFailure

logger = logging.getLogger("balance_opt.cli")


def add_commands(sub) -> None:
    """Add the ``study`` and ``plot`` subcommands to an argparse subparsers object."""
    p = sub.add_parser("study", help="run a study from a YAML file (poses, bounds, trajectories, figures)",
                       description="Run every task of a YAML study in parallel, resumably, and draw its figures.")
    add_study_arguments(p)
    p = sub.add_parser("plot", help="redraw every figure of a study from its stored results",
                       description="Redraw the figures of a finished (or partial) study without recomputing.")
    add_plot_arguments(p)


def add_study_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="study or suite YAML file (every key: docs/guide/studies.md)")
    p.add_argument("--out", help="output folder [default: the file's 'out' key, else out/<name>]")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None,
                   help="local worker processes [default: all cores]; 0 runs the tasks in this process")
    g.add_argument("--scheduler", help="run the tasks on a Dask distributed cluster, e.g. tcp://HOST:8786 "
                                       "(pip install 'balance-opt[dask]'; workers must have balance_opt installed)")
    p.add_argument("--no-figures", action="store_true", help="write the tables but draw no figures")
    p.add_argument("--check", action="store_true", help="only validate the file and print the task counts "
                                                        "(runs no user_strategies or user_controllers code)")
    p.add_argument("--allow-outside-code", action="store_true",
                   help="let user_strategies and user_controllers load Python files outside the study file's "
                        "folder")
    bar = p.add_mutually_exclusive_group()
    bar.add_argument("--progress", dest="progress", action="store_true", default=None,
                     help="always show the progress bar [default: only on a terminal]")
    bar.add_argument("--no-progress", dest="progress", action="store_false", help="never show the progress bar")
    p.add_argument("--json", action="store_true",
                   help="print the outcome as one JSON object on stdout (folder, task counts, timings, failures)")
    p.set_defaults(func=cmd_study)


def add_plot_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("results", help="output folder of a study or suite (holding manifest.json)")
    p.add_argument("--json", action="store_true", help="print the figure files written as one JSON object")
    p.set_defaults(func=cmd_plot)


def cmd_study(args) -> int:
    from balance_opt._util.executors import check_workers
    from balance_opt.study.load import load_config
    from balance_opt.study.run import plan_config, run_config, task_counts

    check_workers(args.workers)  # --check refuses what a run would
    config = load_config(args.config, run_code=not args.check,
                         allow_outside_code=getattr(args, "allow_outside_code", False))
    if args.check:
        names = [f"the user strategy names {', '.join(sorted(config.unchecked))}"] if config.unchecked else []
        if config.unchecked_controllers:
            names.append(f"the user controller names {', '.join(sorted(config.unchecked_controllers))}")
        unchecked = (f"; not checked: {' and '.join(names)} (--check runs no user_strategies or user_controllers "
                     f"code; not loaded: {', '.join(map(str, config.unloaded))})" if names else "")
        try:
            specs, _ = plan_config(config)
        except ConfigError:
            if not names:
                raise
            emit(args, {"config": str(args.config), "valid": True, "kind": config.kind, "name": config.name,
                        "tasks": None, "unchecked": sorted(config.unchecked),
                        "unchecked_controllers": sorted(config.unchecked_controllers)},
                 f"{args.config}: valid {config.kind} {config.name!r} as far as --check can tell{unchecked}; "
                 f"counting its tasks needs that code (run it without --check)")
            return 0
        count = task_counts(specs)
        points = sum(len(st.points) for st in config.studies)
        swept = f" with {points} swept points" if points else ""
        emit(args, {"config": str(args.config), "valid": True, "kind": config.kind, "name": config.name,
                    "points": points, "tasks": len(specs), "by_kind": count, "unchecked": sorted(config.unchecked),
                    "unchecked_controllers": sorted(config.unchecked_controllers)},
             f"{args.config}: valid {config.kind} {config.name!r}{swept}; {len(specs)} tasks ({count['pose']} poses, "
             f"{count['bound']} bounds, {count['trajectory']} trajectories, {count['map_row']} map rows"
             f"{', ' + str(count['viability']) + ' viability bounds' if count.get('viability') else ''}){unchecked}")
        return 0
    top = run_config(config, out=args.out, workers=args.workers, scheduler=args.scheduler, progress=args.progress,
                     figures=not args.no_figures)
    if args.json:
        out = Path(args.out or config.out or Path("out") / config.name)
        print(json.dumps({"kind": top.get("kind"), "name": top.get("name"), "out": str(out),
                          "studies": top.get("studies", [top.get("name")]), "timings": top.get("timings"),
                          "failures": top.get("failures", []), "figures": top.get("figures", [])},
                         indent=2, default=jsonable))
    if top.get("failures"):
        print(f"balance-opt study: {len(top['failures'])} task(s) failed or were blocked; everything else is "
              f"written. Run the same command again to retry them; a task that failed on its input (listed above) "
              f"needs the study file changed first (exit code {TaskFailure.exit_code})", file=sys.stderr)
        return TaskFailure.exit_code  # a study that finished with failed or blocked tasks (everything else written)
    return 0


def _study_folders(folder: Path) -> list[Path]:
    """The study folders of a results folder (itself, or a suite's members), refusing a damaged manifest."""
    from balance_opt.report.columns import TABLES
    from balance_opt.study.base import NAME

    folder = Path(folder)
    path = folder / "manifest.json"
    if not path.exists():
        raise ConfigError(f"{folder}: no manifest.json here; give the output folder of a finished study "
                         f"(balance-opt study FILE --out {folder})")
    try:
        manifest = read_json(path, "manifest", ConfigError)
    except ConfigError as exc:
        raise ConfigError(f"{exc}; run the study again (balance-opt study FILE --out {folder})") from None
    folders = [folder]
    if isinstance(manifest, dict) and manifest.get("kind") == "suite":
        names = manifest.get("studies")
        if not isinstance(names, list) or not all(isinstance(n, str) and NAME.match(n) for n in names):
            raise ConfigError(f"{path}: 'studies' must list the suite's study folders by name (letters, digits, "
                             f"'_', '-', '.'; no paths): the manifest is damaged")
        folders = [folder / n for n in names]
    root = folder.resolve()
    for f in folders:
        if f.resolve() != root and root not in f.resolve().parents:
            raise ConfigError(f"{path}: study folder {f.name!r} lies outside {folder}; the manifest is damaged")
    missing = [f / "manifest.json" for f in folders if not (f / "manifest.json").is_file()]
    missing += [f / "tables" / f"{n}.csv" for f in folders for n in TABLES
                if not any((f / "tables" / f"{n}.{kind}").is_file() for kind in ("csv", "parquet"))]
    if missing:
        config = manifest.get("config_file") if isinstance(manifest, dict) else None
        raise ConfigError(f"{folder}: missing {', '.join(str(m) for m in missing)}; run the study again to write "
                         f"them (balance-opt study {config or 'FILE'} --out {folder}: finished tasks are reused)")
    return folders


def cmd_plot(args) -> int:
    from balance_opt._util.confined import check_path
    from balance_opt.report.comparison import write_comparison
    from balance_opt.study.draw import draw_figures, study_numbers
    from balance_opt.study.manifest import write_json
    from balance_opt.study.tables import read_study

    folder = Path(args.results)
    folders = _study_folders(folder)
    numbers, drawn, lines = {}, {}, []
    try:  # every write stays inside the folder (no link followed) and fails in one line (StoreError, exit 4)
        for f in folders:
            m, tables = read_study(f)
            written = draw_figures(f, m, tables, logger.info)
            numbers[m["name"]] = study_numbers(m, tables)
            write_json(f / "numbers.json", numbers[m["name"]], root=folder)
            drawn[m["name"]] = [str(w) for w in written]
            lines.append(f"{m['name']}: {len(written)} figure files in {f / 'figures'}")
        check_path(folder / "comparison.md", folder)
        write_comparison(folder, numbers)
        emit(args, {"figures": drawn, "comparison": str(folder / "comparison.md")}, "\n".join(lines))
    except StoreError:
        raise
    except OSError as exc:
        raise StoreError(exc.errno or 0, f"cannot plot {folder}: {exc.strerror or exc}"
                         + (f" ({exc.filename})" if exc.filename else "")) from None
    return 0
