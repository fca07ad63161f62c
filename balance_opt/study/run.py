"""Running a validated study or suite: plan, run the tasks (:mod:`balance_opt.batch.runner`), then write
per study ``tables/*.csv``, ``numbers.json``, ``manifest.json`` and the figures; stop cleanly and
say how to resume when interrupted, when the disk is full or when a Dask scheduler is lost."""

from __future__ import annotations

import logging
import os
import shlex
import time
from pathlib import Path

from balance_opt._util.textfiles import read_json
from balance_opt.errors import ConfigError, ModelError, SchedulerLost, StoreBusy, StoreError, UsageError
from balance_opt.report.columns import TABLES
from balance_opt.study import manifest as mf
from balance_opt.study.checks import check_plan, map_cells
from balance_opt.study.draw import figures_of, study_numbers
from balance_opt.study.load import LoadedConfig, LoadedStudy
from balance_opt.study.planning import plan
from balance_opt.study.tables import table_file, write_tables

logger = logging.getLogger(__name__)

KINDS = ("pose", "bound", "trajectory", "map_row", "viability")


def input_error(reason: str | None) -> bool:
    """Whether a failed task's reason is a deliberate error about its input (a bad value, a limit below
    the setpoint's torque, ...): the same input fails again, so the study file must change."""
    names = {cls.__name__ for base in (ConfigError, ModelError, UsageError) for cls in (base, *_subclasses(base))}
    if not reason:
        return False
    return reason.split(":", 1)[0].strip() in names


def _subclasses(cls) -> list:
    out = []
    for sub in cls.__subclasses__():
        out += [sub, *_subclasses(sub)]
    return out


def plan_study(st: LoadedStudy, prefix: str = "") -> list:
    """The specs of one study (of every swept point of a swept study), ids prefixed by ``prefix``."""
    if not st.points:
        return plan(st, prefix)
    specs = []
    for point in st.points:
        specs += plan(point.study, f"{prefix}{point.tag}/", {"sweep": point.values})
    return specs


def plan_config(config: LoadedConfig) -> tuple[list, dict[str, list]]:
    """Every spec of a study or suite, and the specs of each study by name."""
    specs, per_study = [], {}
    for st in config.studies:
        per_study[st.name] = plan_study(st, f"{st.name}/" if config.kind == "suite" else "")
        specs += per_study[st.name]
    check_plan(config, specs)
    return specs, per_study


def task_counts(specs: list) -> dict[str, int]:
    return {k: sum(s.kind == k for s in specs) for k in KINDS}


def resume_command(path, out, workers: int | None = None, scheduler: str | None = None,
                   figures: bool = True) -> str:
    """The command that resumes a run: the same file, output folder and backend (``--workers N``,
    ``--scheduler ADDRESS``; ``--workers 0`` included) and ``--no-figures`` where it was given."""
    cmd = f"balance-opt study {shlex.quote(str(path))} --out {shlex.quote(str(out))}"
    if scheduler:
        cmd += f" --scheduler {shlex.quote(scheduler)}"
    elif workers is not None:
        cmd += f" --workers {workers}"
    return cmd + ("" if figures else " --no-figures")


def _written_file(exc: OSError) -> str | None:
    """The file an OS error arose on: its ``filename``, else the path being written where it was raised (a
    write on an open file, e.g. ``File too large`` past the file-size limit, names none)."""
    if exc.filename is not None:
        return str(exc.filename)
    tb, found = exc.__traceback__, None
    while tb is not None:  # the innermost frame that holds a path wins
        local = tb.tb_frame.f_locals
        for name in ("path", "fname", "filename", "file", "target"):
            if isinstance(local.get(name), (str, Path)):
                found = str(local[name])
                break
        tb = tb.tb_next
    return found


def run_config(config: LoadedConfig, out: str | Path | None = None, workers: int | None = None,
               scheduler: str | None = None, progress: bool | None = None, figures: bool = True,
               log=None) -> dict:
    """Run a validated study or suite; write tables, manifests and figures. Returns the top manifest."""
    from balance_opt.batch import runner
    from balance_opt.batch.store import TaskStore
    from balance_opt.batch.tasks import result_problem

    log = log or logger.info
    out = Path(out or config.out or Path("out") / config.name)
    store = TaskStore(out / "tasks", check=result_problem)
    specs, per_study = plan_config(config)
    if not scheduler:  # a number of workers this machine cannot use: refused before the store is touched
        from balance_opt._util.executors import check_workers

        check_workers(workers)
    started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    t0 = time.perf_counter()
    machine_before = mf.machine()
    count = task_counts(specs)
    cells = sum(sum(map_cells(st).values()) for st in config.studies)
    log(f"{config.kind} {config.name}: {len(specs)} tasks ({count['pose']} poses, {count['bound']} bounds, "
        f"{count['trajectory']} trajectories" + (f", {count['map_row']} map rows of {cells:,} cells in all"
                                                 if count["map_row"] else "")
        + (f", {count['viability']} viability bounds" if count.get("viability") else "") + f") -> {out}")
    cmd = resume_command(config.path, out, workers, scheduler, figures)
    try:
        with store.lock():
            summary = runner.run(specs, store, workers=workers, scheduler=scheduler, progress=progress, log=log)
            top = _write_results(config, out, store, per_study, summary, mf.common(config.path, machine_before,
                                 started, time.strftime("%Y-%m-%dT%H:%M:%S%z")), figures, log,
                                 workers if scheduler in (None, "local") else None)
            _print_summary(config, summary, out, log, time.perf_counter() - t0)
            return top
    except KeyboardInterrupt:
        log(f"interrupted; {store.count()} finished task(s) are stored in {store.root}. Run the same command again "
            f"to resume:\n  {cmd}")
        raise
    except StoreBusy:
        raise
    except SchedulerLost as exc:
        log(f"{exc}; {store.count()} finished task(s) are stored in {store.root}. Start the scheduler (and its "
            f"workers) again and run the same command to resume:\n  {cmd}")
        raise
    except OSError as exc:  # a full disk, no permission: what is stored stays, nothing half-written
        where = None if isinstance(exc, StoreError) else _written_file(exc)
        why = (exc.strerror if isinstance(exc, StoreError)
               else f"{exc.strerror or exc} ({where or f'a file in {out}'})")
        log(f"cannot write the results: {why}; {store.count()} finished task(s) are kept in {store.root}. Free "
            f"space (or fix the permissions) and run the same command again to resume:\n  {cmd}")
        raise StoreError(exc.errno, why) from None


def _write_study(folder: Path, st: LoadedStudy, records: list, store, summary, common: dict,
                 log) -> tuple[dict, dict]:
    """A study's tables and numbers.json; returns its manifest (without the figures) and its tables."""
    tables = write_tables(folder, st.robot.n, records, st.sweep, st.config.tables.parquet_rows, robot=st.robot)
    manifest = {
        "format": 1, "kind": "study", "name": st.name, "config_file": str(st.path),
        "config": st.config.model_dump(mode="json"), "robot": st.robot.to_dict(),
        "reachable_heights": list(st.reach), "tasks_folder": os.path.relpath(store.root, folder),
        "tables": [f"tables/{path.name}" for path in filter(None, (table_file(folder, n) for n in TABLES))],
        **common, "timings": mf.timings(summary, records),
        "failures": mf.failures(records),
    }
    if st.points:
        manifest["sweep"] = st.sweep
        manifest["points"] = [{"tag": p.tag, "values": p.values, "config": p.study.config.model_dump(mode="json"),
                               "robot": p.study.robot.to_dict()} for p in st.points]
    mf.write_json(folder / "numbers.json", study_numbers(manifest, tables))
    return manifest, tables


def _figures_job(folder: Path, manifest: dict, tables: dict) -> tuple[list[str], list[str], str | None]:
    """One study's figures in a worker process: (files, messages, digest) (the log stays in the parent)."""
    messages: list[str] = []
    files = figures_of(folder, manifest, tables, messages.append)
    return files, messages, manifest.get("figures_digest")


def _draw_studies(views: list[tuple[Path, dict, dict]], workers: int | None, log) -> list[list[str]]:
    """The figures of every study, drawn side by side in ``workers`` processes (default: all cores)
    where there are several studies; each study's files, relative to its folder."""
    from balance_opt._util.executors import default_workers

    workers = default_workers() if workers is None else workers
    if workers <= 1 or len(views) <= 1:
        return [figures_of(folder, m, t, log) for folder, m, t in views]
    from balance_opt._util.lifeline import tied_pool

    with tied_pool(min(workers, len(views))) as pool:  # its workers end with this process
        done = list(pool.map(_figures_job, *zip(*views)))
    out = []
    for (_, manifest, _), (files, messages, digest) in zip(views, done):
        for msg in messages:
            log(msg)
        manifest["figures_digest"] = digest
        out.append(files)
    return out


def _write_results(config: LoadedConfig, out: Path, store, per_study: dict, summary, common: dict, figures: bool,
                   log, workers: int | None = None) -> dict:
    from balance_opt.report.comparison import write_comparison

    log(f"writing tables{' and drawing figures' if figures else ''} of {len(config.studies)} stud"
        f"{'y' if len(config.studies) == 1 else 'ies'} ...")
    manifests, views = {}, []
    for st in config.studies:
        folder = out / st.name if config.kind == "suite" else out
        records = [summary.records[s.id] for s in per_study[st.name]]
        manifests[st.name], tables = _write_study(folder, st, records, store, summary, common, log)
        views.append((folder, manifests[st.name], tables))
    drawn = _draw_studies(views, workers, log) if figures else [[] for _ in views]
    for (folder, manifest, _), files in zip(views, drawn):
        manifest["figures"] = files
        mf.write_json(folder / "manifest.json", manifest)
    if config.kind != "suite":
        write_comparison(out, {config.name: read_json(out / "numbers.json", "numbers.json", ConfigError)})
        return manifests[config.name]
    top = {"format": 1, "kind": "suite", "name": config.name, "config_file": str(config.path),
           "config": config.raw, "studies": [st.name for st in config.studies], **common,
           "timings": mf.timings(summary, list(summary.records.values())),
           "failures": mf.failures(summary.failures())}
    write_comparison(out, {n: read_json(out / n / "numbers.json", "numbers.json", ConfigError) for n in top["studies"]})
    mf.write_json(out / "manifest.json", top)
    return top


def _print_summary(config: LoadedConfig, summary, out: Path, log, wall: float | None = None) -> None:
    """The run's summary; ``wall`` [s] is the whole command's time (tasks, tables, figures)."""
    took = (f"done in {wall:.1f} s (tasks {summary.wall_s:.1f} s, tables and figures the rest)" if wall is not None
            else f"done in {summary.wall_s:.1f} s")
    lines = [f"{config.kind} {config.name} {took} on {summary.scheduler}; results in {out}"]
    for kind, d in summary.by_kind().items():
        shared = f" ({d['distinct']} distinct)" if d["distinct"] != d["tasks"] else ""
        lines.append(f"  {kind:10s} {d['tasks']:4d} tasks{shared}: {d['computed']} computed, {d['cached']} reused, "
                     f"{d['failed']} failed, {d['blocked']} blocked; {d['task_seconds']:.1f} s of task time")
    fails = summary.failures()
    if fails:
        bad_input = sum(1 for r in fails if input_error(r.reason))
        why = (f"; {bad_input} of them failed on their input, which a rerun repeats until the study file changes"
               if bad_input else "")
        lines.append(f"  {len(fails)} task(s) did not finish (they are retried on the next run{why}):")
        for r in fails[:20]:
            lines.append(f"    {r.spec.id}: {r.status}: {r.reason}")
        if len(fails) > 20:
            lines.append(f"    ... and {len(fails) - 20} more (see tables/tasks.csv)")
    log("\n".join(lines))
