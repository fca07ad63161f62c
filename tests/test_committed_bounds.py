"""The committed bounds of the continuous-time model against the fixed-step bounds committed before them.

``results/`` holds the bounds by the default method, the continuous-time model's; ``tests/data/
fixed_step_bounds.csv.gz`` the bounds the same studies committed at the fixed 1 ms RK4 step
(``tests/data/make_fixed_step_bounds.py``). Wherever a row's conditions and pose are the same in both (a
robust pose found again elsewhere is a new pose, not compared), each side's bound is within the row's tol of
the fixed-step one, except where the fixed step cannot resolve the run (``_allowed``: pulses, failing torque
limits, the stiff DCM and hip/CMP laws at 0.96 m).
"""

from __future__ import annotations

import csv
import gzip
import json
import sys
from collections import Counter
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data"
sys.path.insert(0, str(DATA))
from make_fixed_step_bounds import bound_rows, row_key  # noqa: E402

SNAPSHOT = DATA / "fixed_step_bounds.csv.gz"


def _fixed() -> dict[tuple[str, str], dict]:
    with gzip.open(SNAPSHOT, "rt", newline="") as f:
        return {(r["study"], r["key"]): r for r in csv.DictReader(f)}


def _committed() -> dict[tuple[str, str], dict]:
    return {(study, row_key(row)): row for study, row in bound_rows(ROOT / "results")}


@pytest.fixture(scope="module")
def pairs():
    fixed, now = _fixed(), _committed()
    return fixed, now, [(key, fixed[key], now[key]) for key in fixed.keys() & now.keys()]


def test_the_snapshot_and_the_tables_share_most_rows(pairs):
    fixed, now, both = pairs
    studies = Counter(study for study, _ in fixed)
    assert set(studies) <= {study for study, _ in now}, "a study of the snapshot is no longer committed"
    assert len(both) >= 0.8 * len(fixed), (len(both), len(fixed))


def _conditions(key: str) -> dict[str, str]:
    return dict(item.split("=", 1) for item in key.split(";"))


def _pulse_duration(conditions: dict[str, str]) -> float | None:
    """The duration [s] of a row's force pulse, None for an impulse."""
    if "perturbation.duration" in conditions:
        return float(conditions["perturbation.duration"])
    perturbation = json.loads(conditions.get("perturbation") or "{}")
    return float(perturbation["duration"]) if perturbation.get("kind") == "pulse" else None


def _kind(key: str) -> str:
    """What the fixed 1 ms step cannot resolve in a row's conditions: ``pulse`` (a force pulse: the CoP's peak
    at its end falls between steps), ``torque`` (a torque limit that fails a run: a torque's peak between
    steps), ``stiff`` (the DCM and hip/CMP default laws, whose fast poles 1 ms RK4 integrates inaccurately
    after a large push), else ``resolved``."""
    conditions = _conditions(key)
    if _pulse_duration(conditions) is not None:
        return "pulse"
    if conditions.get("criteria.torque_limit_action") == "fail":
        return "torque"
    if conditions.get("controller") in ("dcm", "hip"):
        return "stiff"
    return "resolved"


STEP = 0.001  # [s] the fixed step of the snapshot's bounds
# Where the 1 ms step does not resolve the run, the difference allowed beyond tol [kg m/s]: for a pulse the
# push one step of it delivers (|p| dt / duration: the step may misplace the pulse's end; measured up to 0.98
# of that), for a failing torque limit 0.5 % of the bound (measured 0.22 %), and for the stiff laws only at
# the height where they differ (measured up to 79 % of the bound; the slow test below shows 1 ms RK4 is what
# is off there). Elsewhere, tol alone.
STIFF_HEIGHTS = ("0.96",)


def _allowed(key: str, bound: float) -> float:
    conditions, kind = _conditions(key), _kind(key)
    if kind == "pulse":
        return abs(bound) * STEP / _pulse_duration(conditions)
    if kind == "torque":
        return 0.005 * abs(bound)
    if kind == "stiff" and conditions.get("y_target") in STIFF_HEIGHTS:
        return abs(bound)
    return 0.0


def test_every_shared_bound_is_within_tol_of_the_fixed_step_one_where_that_step_resolves_the_run(pairs):
    _, _, both = pairs
    off, seen = [], Counter()
    for (study, key), old, new in both:
        tol = max(float(old["tol"]), float(new["tol"]))
        for side in ("p_plus", "p_minus"):
            d = abs(float(new[side]) - float(old[side]))
            seen[_kind(key), d > tol * (1 + 1e-9)] += 1
            if d > tol * (1 + 1e-9) + _allowed(key, float(new[side])):
                off.append((study, key, side, d))
    assert not off, f"{len(off)} of {2 * len(both)} sides differ by more than allowed: {off[:5]}"
    assert seen["resolved", True] == 0 and seen["resolved", False] > 1000, seen


# (study, what its row's conditions say, height [m], strategy, the options that make them, side) where the 1 ms
# bound is off: a 5 ms pulse, a 250 N m ankle limit that fails a run, ATR on the hip/CMP law at 0.96 m
CASES = {
    "pulse": ("results/beyond/pushes/duration", ("perturbation.duration=0.005;",), 0.76, "lqr",
              {"push": {"kind": "pulse", "duration": 0.005}}, "p_plus"),
    "torque": ("results/beyond/limits/ankle_torque", ("torque_limit_action=fail;", "torque_limit=[250,null,null];"),
               0.66, "utr", {"criteria": {"torque_limit": [250, None, None], "torque_limit_action": "fail"}}, "p_plus"),
    "stiff": ("results/beyond/controllers/controllers-atlas",
              ("controller=hip;", '{"kind":"impulse"}', "plant=;", "simulation.delay=0.0;"), 0.96, "atr",
              {"controller": "hip", "criteria": {"cop_in_rot": ["lqr", "atr", "utr", "mnp"], "cop_tol": 1e-6,
                                                 "fall_angle": 1.5707963267948966, "q_tol": 0.01, "dq_tol": 0.05,
                                                 "settle_at": "rest"}}, "p_plus"),
}


@pytest.mark.slow
@pytest.mark.parametrize("kind", sorted(CASES))
def test_where_they_differ_the_fixed_step_converges_to_the_continuous_bound(kind, pairs):
    """Where a committed bound differs from the 1 ms one by more than tol, the bound at a 0.25 ms RK4 step lies
    at least twice as close to the continuous-time bound as the 1 ms one: the fixed step is what was off.
    Both committed bounds are reproduced first (the same pose, the same conditions)."""
    from balance_opt import Criteria, Model, Push, Robot, Settings
    from balance_opt.bounds.search import bounds_of
    from balance_opt.poses.optimise import optimise_pose
    from balance_opt.sim.simulator import Simulator

    _, _, both = pairs
    study, says, height, strategy, options, side = CASES[kind]
    rows = [(old, new) for (s, key), old, new in both if s == study and f";y_target={height};" in f";{key}"
            and f";strategy={strategy};" in key and all(text in key for text in says)]
    assert len(rows) == 1, rows
    old, new = rows[0]
    model = Model(Robot.atlas())
    q = optimise_pose(model, height, "effort").q
    kw = {"controller": options.get("controller"), "push": Push(**options["push"]) if "push" in options else None,
          "criteria": Criteria(**options.get("criteria", {}))}
    b = {dt: bounds_of(Simulator(model, q, strategy, Settings(dt=dt), **kw), tol=0.01, check=False, method="fixed")
         for dt in (0.001, 0.00025)}
    cont = bounds_of(Simulator(model, q, strategy, Settings(), **kw), tol=0.01, check=False)
    f, g, c = abs(getattr(b[0.001], side)), abs(getattr(b[0.00025], side)), abs(getattr(cont, side))
    assert abs(f - abs(float(old[side]))) < 0.011 and abs(c - abs(float(new[side]))) < 0.011, (f, c, old, new)
    assert abs(f - c) > 0.01 and abs(g - c) < 0.5 * abs(f - c), (kind, f, g, c)
