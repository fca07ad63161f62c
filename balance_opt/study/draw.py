"""The figures of a study, drawn from its tables and manifest alone; kept when nothing they are
drawn from changed."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from balance_opt._util.confined import check_path, make_dirs
from balance_opt._util.textfiles import read_json
from balance_opt.errors import ConfigError, StoreError

# The modules whose code draws a study's figures (their source enters the figures digest).
DRAWING_MODULES = ("report/figures", "report/plots", "report/mapplots", "report/animate", "report/rows",
                   "report/sweepplots")


def figures_digest(manifest: dict, tables: dict) -> str:
    """What the figures of a study are drawn from: its tables, config and robot, and the drawing code."""
    h = hashlib.sha256()
    drawn_from = {k: v for k, v in tables.items() if k != "tasks"}  # task timings change on every run
    h.update(json.dumps({"tables": drawn_from, "config": manifest["config"], "robot": manifest["robot"],
                         "name": manifest["name"]}, sort_keys=True, default=str).encode())
    package = Path(__file__).resolve().parents[1]
    for module in DRAWING_MODULES:
        h.update((package / f"{module}.py").read_bytes())
    return h.hexdigest()[:20]


def figures_of(folder: Path, manifest: dict, tables: dict, log) -> list[str]:
    """The study's figures: those of the previous run when nothing they are drawn from changed and
    every file is still there (a rerun with every task reused draws nothing), else drawn anew."""
    digest = figures_digest(manifest, tables)
    manifest["figures_digest"] = digest
    try:
        old = read_json(folder / "manifest.json", "manifest", ConfigError)
    except (OSError, ValueError):
        old = {}
    kept = old.get("figures") if isinstance(old, dict) and old.get("figures_digest") == digest else None
    if isinstance(kept, list) and kept and all(isinstance(f, str) and (folder / f).is_file() for f in kept):
        log(f"figures of {manifest['name']} unchanged ({len(kept)} files kept)")
        return kept
    return draw_figures(folder, manifest, tables, log)


def point_views(manifest: dict, tables: dict) -> list[tuple[str, dict, dict]]:
    """``(subfolder, manifest, tables)`` of every swept point of a study (its rows only, its config
    and robot), or the one view ``("", manifest, tables)`` of a study without a sweep."""
    from balance_opt.study.sweep import folder_name

    points = manifest.get("points")
    if not points:
        return [("", manifest, tables)]
    views = []
    for p in points:
        mine = {name: [r for r in rows if all(r.get(k) == v for k, v in p["values"].items())]
                for name, rows in tables.items()}
        views.append((folder_name(p["tag"]), manifest | {"config": p["config"], "robot": p["robot"]}, mine))
    return views


def study_numbers(manifest: dict, tables: dict) -> dict:
    """The headline numbers of a study (``numbers.json``); of a swept study, those of every point."""
    from balance_opt.report.comparison import headline_numbers

    if not manifest.get("points"):
        return headline_numbers(tables, manifest)
    return {"study": manifest.get("name"), "points": [
        {"sweep": p["values"], **headline_numbers(t, m)}
        for p, (_, m, t) in zip(manifest["points"], point_views(manifest, tables))]}


def _draw_view(folder: Path, sub: str, manifest: dict, tables: dict, log) -> list[Path]:
    """The paper figures, maps and animations of one view into ``folder/figures/sub``."""
    from balance_opt.report.animate import draw_animations
    from balance_opt.report.figures import draw
    from balance_opt.report.mapplots import draw_maps

    into = folder / "figures" / sub if sub else folder / "figures"
    if sub:
        make_dirs(into, folder)  # no link below the study's folder followed (StoreError naming it)
    else:
        check_path(into, folder)
    where = f"{manifest['name']}{f' at {sub}' if sub else ''}"
    written: list[Path] = []
    for name in manifest["config"].get("figures", []):
        try:
            written += draw(name, tables, manifest, into)
        except StoreError:  # a file that cannot be written (a link, no permission) stops the command (exit 4)
            raise
        except Exception as exc:  # noqa: BLE001 - one bad figure must not hide the others
            log(f"figure {name} of {where} could not be drawn: {type(exc).__name__}: {exc}")
    for drawer in (draw_maps, draw_animations):
        try:
            written += drawer(tables, manifest, into)
        except StoreError:
            raise
        except Exception as exc:  # noqa: BLE001
            log(f"{drawer.__name__.replace('draw_', '')} of {where} could not be drawn: {type(exc).__name__}: {exc}")
    if sub and not any(into.iterdir()):  # a point with nothing to draw leaves no empty folder
        into.rmdir()
    return written


def draw_figures(folder: Path, manifest: dict, tables: dict, log) -> list[str]:
    """Every figure of a study (per swept point, and the sweep figures); the files, relative to ``folder``."""
    from balance_opt.report.sweepplots import draw_sweeps

    written: list[Path] = []
    for sub, m, t in point_views(manifest, tables):
        written += _draw_view(folder, sub, m, t, log)
    check_path(folder / "figures", folder)
    try:
        written += draw_sweeps(tables, manifest, folder / "figures", log=log)
    except StoreError:
        raise
    except Exception as exc:  # noqa: BLE001
        log(f"the sweep figures of {manifest['name']} could not be drawn: {type(exc).__name__}: {exc}")
    return [os.path.relpath(p, folder) for p in written]
