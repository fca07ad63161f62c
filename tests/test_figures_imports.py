"""Importing the package (every module of it) and drawing a figure leave matplotlib's global
state alone: no backend chosen, rcParams unchanged, pyplot never imported. Checked in a fresh
interpreter, since this test process may have imported pyplot already."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

_PROBE = r"""
import importlib, json, pkgutil, sys
from pathlib import Path
from types import SimpleNamespace

import matplotlib
import numpy as np

def raw():  # rcParams as stored, without resolving the backend (reading it may import pyplot)
    return {k: repr(dict.__getitem__(matplotlib.rcParams, k)) for k in dict.keys(matplotlib.rcParams)}

before = raw()
import balance_opt
names = [m.name.removeprefix("balance_opt.") for m in pkgutil.walk_packages(balance_opt.__path__, "balance_opt.")
         if not m.name.endswith("__main__")]
for name in names:
    importlib.import_module(f"balance_opt.{name}")
after_import = raw()
from balance_opt.report.plots import plot_trajectory
t = np.linspace(0.0, 1.0, 11)
tr = SimpleNamespace(t=t, tau=np.c_[np.sin(t), np.cos(t)], cop=0.01 * t, com=np.c_[0.02 * t, 0.8 + 0 * t],
                     strategy="atr", outcome=SimpleNamespace(survived=True, reason="survived", t_fail=None))
written = plot_trajectory([tr], Path(sys.argv[1]) / "f", rot=(-0.04, 0.1), foot=(-0.05, 0.2))
after_draw = raw()
print(json.dumps({
    "modules": names,
    "import_changed": sorted(k for k in before if before[k] != after_import[k]),
    "draw_changed": sorted(k for k in before if before[k] != after_draw[k]),
    "pyplot": "matplotlib.pyplot" in sys.modules,
    "written": [str(p) for p in written if p.stat().st_size > 0],
    "backend": matplotlib.get_backend(),
}))
"""


def _probe(tmp_path, backend: str | None) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    if backend is not None:
        env["MPLBACKEND"] = backend
    res = subprocess.run([sys.executable, "-c", _PROBE, str(tmp_path)], capture_output=True, text=True, env=env,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_importing_every_module_and_drawing_leaves_matplotlib_alone(tmp_path):
    out = _probe(tmp_path, None)
    assert {"report.figures", "report.plots", "report.mapplots", "report.animate", "report.comparison", "study.run",
            "cli.main"} <= set(out["modules"])
    assert out["import_changed"] == [], "importing balance_opt changed these rcParams"
    assert out["draw_changed"] == [], "drawing a figure left these rcParams changed"
    assert not out["pyplot"], "matplotlib.pyplot was imported"
    assert len(out["written"]) == 2  # the PDF and the PNG, drawn without any backend chosen


@pytest.mark.slow
def test_the_users_backend_stays_in_force(tmp_path):
    assert _probe(tmp_path, "svg")["backend"] == "svg"
