"""What a study's manifest records beside its results: the resolved config, versions, the git
revision, the machine and the timings of its tasks; and the atomic JSON writer of results."""

from __future__ import annotations

import json
import os
import platform
import subprocess
from pathlib import Path
from typing import Any

from balance_opt._util.atomic import atomic_write
from balance_opt.version import __version__


def versions() -> dict:
    import importlib.metadata as md

    out = {"python": platform.python_version(), "balance_opt": __version__}
    for pkg in ("casadi", "numpy", "scipy", "control", "matplotlib", "pydantic", "pyyaml", "tqdm", "dask",
                "distributed"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            pass
    return out


def git(folder: Path) -> dict:
    def call(*args):
        return subprocess.run(["git", "-C", str(folder), *args], capture_output=True, text=True, timeout=10)

    try:
        rev = call("rev-parse", "HEAD")
        if rev.returncode != 0:
            return {"revision": None}
        dirty = call("status", "--porcelain", "--untracked-files=no")
        return {"revision": rev.stdout.strip(), "dirty": bool(dirty.stdout.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"revision": None}


def machine() -> dict:
    from balance_opt._util.executors import default_workers

    out: dict[str, Any] = {"platform": platform.platform(),
                           "processor": platform.processor() or platform.machine(),
                           "cpus": os.cpu_count(), "usable_cpus": default_workers()}
    try:
        out["load_average_1_5_15min"] = [round(v, 2) for v in os.getloadavg()]
    except OSError:  # pragma: no cover - not available
        pass
    return out


def timings(summary, records) -> dict:
    from balance_opt.batch.runner import RunSummary

    part = RunSummary({r.spec.id: r for r in records}, summary.wall_s, summary.workers, summary.scheduler)
    by_kind = part.by_kind()
    by_class: dict[str, dict] = {}
    seen = set()
    for r in records:
        d = by_class.setdefault(r.spec.cost, {"tasks": 0, "task_seconds": 0.0})
        d["tasks"] += 1
        if r.key and r.key not in seen:
            seen.add(r.key)
            d["task_seconds"] += r.seconds
    return {"wall_s": summary.wall_s, "workers": summary.workers, "scheduler": summary.scheduler,
            "by_kind": by_kind, "by_class": by_class}



def write_json(path: Path, data: dict, root: Path | None = None) -> None:
    """Write ``data`` to ``path`` atomically (a temporary file, then ``os.replace``), following no
    symbolic link below ``root`` [default: the folder that holds ``path``]."""
    with atomic_write(path, root=root) as fh:
        fh.write(json.dumps(data, indent=2, default=str))


def common(config_path: Path, machine_before: dict, started: str, finished: str) -> dict:
    """The manifest keys shared by every study of a run (and by the suite)."""
    from balance_opt.batch.tasks import code_fingerprint

    return {"versions": versions(), "git": git(config_path.resolve().parent),
            "machine": machine_before | {"load_average_at_end": machine().get("load_average_1_5_15min")},
            "code_fingerprint": code_fingerprint(), "started": started, "finished": finished}


def failures(records) -> list[dict]:
    return [{"id": r.spec.id, "status": r.status, "reason": r.reason} for r in records if r.status != "ok"]
