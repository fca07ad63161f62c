"""The figures of a study, drawn from its tables and manifest alone; kept when nothing they are
drawn from changed."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

# The modules whose code draws a study's figures (their source enters the figures digest).
DRAWING_MODULES = ("figures", "plots", "mapplots", "animate")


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
        old = json.loads((folder / "manifest.json").read_text())
    except (OSError, ValueError):
        old = {}
    kept = old.get("figures") if isinstance(old, dict) and old.get("figures_digest") == digest else None
    if isinstance(kept, list) and kept and all(isinstance(f, str) and (folder / f).is_file() for f in kept):
        log(f"figures of {manifest['name']} unchanged ({len(kept)} files kept)")
        return kept
    return draw_figures(folder, manifest, tables, log)


def draw_figures(folder: Path, manifest: dict, tables: dict, log) -> list[str]:
    from ..figures import draw

    written = []
    for name in manifest["config"].get("figures", []):
        try:
            paths = draw(name, tables, manifest, folder / "figures")
        except Exception as exc:  # noqa: BLE001 - one bad figure must not hide the others
            log(f"figure {name} of {manifest['name']} could not be drawn: {type(exc).__name__}: {exc}")
            continue
        written += [os.path.relpath(p, folder) for p in paths]
    from ..figures import draw_animations, draw_maps

    for drawer in (draw_maps, draw_animations):
        try:
            written += [os.path.relpath(p, folder) for p in drawer(tables, manifest, folder / "figures")]
        except Exception as exc:  # noqa: BLE001
            log(f"{drawer.__name__.replace('draw_', '')} of {manifest['name']} could not be drawn: "
                f"{type(exc).__name__}: {exc}")
    return written


