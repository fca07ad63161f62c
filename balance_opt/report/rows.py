"""Queries on the result tables of a study (lists of row dicts, as
:func:`balance_opt.study.read_study` returns them), shared by the figures and the
paper comparison: the rows of one pose criterion, strategy or locking, in order of
target CoM height ``y_target`` [m], and the sampled trajectories as arrays. No drawing.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from balance_opt.report.columns import POSES, RECOVERIES, TRAJECTORIES

__all__ = ["pose_name", "strategy_order", "ok", "sorted_rows", "bounds", "strategies", "adapting", "poses", "labels",
           "rot", "foot", "trajectories", "viability", "viability_entries", "recoveries", "setpoint",
           "runs_at_bounds"]


def pose_name(label: str) -> str:
    """A legend name for a pose criterion label (``effort``, ``robust-atr``, ...)."""
    if label == "effort":
        return "least steady-state effort"
    crit, _, strategy = label.partition("-")
    return f"{strategy.upper()}-{'robust' if crit == 'robust' else crit}"


def strategy_order(names) -> list[str]:
    """Strategy names in drawing order: the built-ins in the registry's order, then the rest by name."""
    from balance_opt.sim.strategies import builtin_names

    first = builtin_names()
    names = set(names)
    return [s for s in first if s in names] + sorted(names - set(first))


def ok(rows: list[dict]) -> list[dict]:
    """The rows of the tasks that finished (``task_status`` ok)."""
    return [r for r in rows if r.get("task_status") == "ok"]


def sorted_rows(rows: list[dict], key: str = "y_target") -> list[dict]:
    """``rows`` sorted by ``key`` (default: the target CoM height [m])."""
    return sorted(rows, key=lambda r: r[key])


def bounds(tables: dict, pose: str, strategy: str, locked: bool = False) -> list[dict]:
    """The finished bounds of ``strategy`` at the poses of criterion ``pose`` (joint-locked or not), by height."""
    return sorted_rows([r for r in ok(tables["bounds"])
                        if r["pose"] == pose and r["strategy"] == strategy and bool(r["locked"]) == locked])


def strategies(tables: dict, locked: bool | None = None) -> list[str]:
    """The strategies with bounds in the tables (``locked``: only those with locked or unlocked bounds)."""
    return strategy_order({r["strategy"] for r in ok(tables["bounds"])
                           if locked is None or bool(r["locked"]) == locked})


def adapting(tables: dict) -> list[str]:
    """The strategies that adapt the torques (every one but the default law alone, lqr)."""
    return [s for s in strategies(tables, False) if s != "lqr"]


def viability(tables: dict, pose: str, entry: str, law: str = "viability") -> list[dict]:
    """The finished viability rows of entry ``entry`` at the poses of criterion ``pose`` for one ``law``
    (``viability``: the certified bound; ``optimum``: the NLP's; a strategy: its bound there), by height."""
    done = {(r["viability"], r["pose"], r["y_target"]) for r in ok(tables.get("viability", []))}
    return sorted_rows([r for r in tables.get("viability", []) if r["viability"] == entry and r["pose"] == pose
                        and r["law"] == law and (entry, pose, r["y_target"]) in done])


def viability_entries(tables: dict) -> list[str]:
    """The viability entries of the tables with at least one finished row, in the order they first appear."""
    seen: list[str] = []
    for r in ok(tables.get("viability", [])):
        if r["viability"] not in seen:
            seen.append(r["viability"])
    return seen


def poses(tables: dict, label: str) -> list[dict]:
    """The finished poses of criterion ``label``, by height."""
    return sorted_rows([r for r in ok(tables["poses"]) if r["pose"] == label])


def labels(tables: dict) -> list[str]:
    """The pose criteria of the poses table, in the order they first appear."""
    seen: list[str] = []
    for r in tables["poses"]:
        if r["pose"] not in seen:
            seen.append(r["pose"])
    return seen


def rot(manifest: dict) -> tuple[float, float]:
    """The robot's Region of Trust (heel side, toe side) [m from the ankle, +x towards the toes]."""
    return tuple(manifest["robot"]["rot"])


def foot(manifest: dict) -> tuple[float, float]:
    """The robot's foot (heel, toe) [m from the ankle, +x towards the toes]."""
    return tuple(manifest["robot"]["foot"])


def trajectories(tables: dict) -> dict[tuple, SimpleNamespace]:
    """Sampled trajectories by (pose, y, strategy, locked, push), as objects
    :func:`balance_opt.report.plots.plot_trajectory` and :func:`balance_opt.report.animate.animate` draw."""
    groups: dict[tuple, list[dict]] = {}
    for r in tables["trajectories"]:
        groups.setdefault((r["pose"], r["y_target"], r["strategy"], bool(r["locked"]), r["push"]), []).append(r)
    outcomes = {(o["pose"], o["y_target"], o["strategy"], bool(o["locked"]), o["push"]): o
                for o in ok(tables["outcomes"])}
    out = {}
    for key, rows in groups.items():
        rows = sorted(rows, key=lambda r: r["t"])
        n = TRAJECTORIES.links("tau{}", rows[0])
        tau_cols, q_cols = TRAJECTORIES.names("tau{}", n), TRAJECTORIES.names("q{}", n)
        o = outcomes.get(key, {})
        out[key] = SimpleNamespace(
            t=np.array([r["t"] for r in rows]),
            tau=np.array([[r[c] for c in tau_cols] for r in rows]),
            cop=np.array([r["cop"] for r in rows]),
            com=np.array([[r["x_com"], r["y_com"]] for r in rows]),
            q=np.array([[r.get(c, np.nan) for c in q_cols] for r in rows]),
            grf=np.array([[r.get("fx", np.nan), r.get("fy", np.nan)] for r in rows]),
            mode=np.array([r.get("mode", 0) for r in rows]),
            strategy=key[2], push=key[4],
            outcome=SimpleNamespace(survived=bool(o.get("survived")), reason=o.get("reason", "?"),
                                    t_fail=o.get("t_fail"), last_switch_s=o.get("last_switch_s")),
        )
    return out


def recoveries(tables: dict) -> dict[tuple, SimpleNamespace]:
    """The certified optimal recoveries of the viability bounds by (entry, pose, y, side), as arrays: ``t``
    [s], ``q`` [rad], ``tau`` [N m] (N, n), ``cop`` [m] and ``fy`` [N] (N,; NaN where the table leaves them
    empty), ``push`` [kg m/s] and ``side`` (``plus`` / ``minus``)."""
    groups: dict[tuple, list[dict]] = {}
    for r in tables["recoveries"] if "recoveries" in tables else []:  # a lazy table mapping reads it here
        groups.setdefault((r["viability"], r["pose"], r["y_target"], r["side"]), []).append(r)
    out = {}
    for key, rows in groups.items():
        rows = sorted(rows, key=lambda r: r["t"])
        n = RECOVERIES.links("tau{}", rows[0])
        q_cols, tau_cols = RECOVERIES.names("q{}", n), RECOVERIES.names("tau{}", n)
        out[key] = SimpleNamespace(
            t=np.array([r["t"] for r in rows]),
            q=np.array([[r[c] for c in q_cols] for r in rows]),
            tau=np.array([[r[c] for c in tau_cols] for r in rows]),
            cop=np.array([np.nan if r.get("cop") is None else r["cop"] for r in rows]),
            fy=np.array([np.nan if r.get("fy") is None else r["fy"] for r in rows]),
            push=rows[0]["push"], side=key[3])
    return out


def setpoint(tables: dict, label: str, y: float) -> np.ndarray | None:
    """The joint angles [rad] of the finished pose of criterion ``label`` at target height ``y`` [m] (None:
    not found)."""
    for r in poses(tables, label):
        if abs(r["y_target"] - y) < 1e-9:
            n = POSES.links("q{}", r)
            return np.array([r[c] for c in POSES.names("q{}", n)])
    return None


def runs_at_bounds(tables: dict, pose: str, y: float, side: str,
                   runs: dict[tuple, SimpleNamespace] | None = None) -> dict[str, SimpleNamespace]:
    """The sampled runs (:func:`trajectories`) at the pose of criterion ``pose`` at height ``y`` [m] whose push
    is their strategy's own unlocked bound on ``side`` (``plus`` / ``minus``), by strategy in drawing
    order; ``runs``: the tables' :func:`trajectories`, where a caller asks about several poses or sides."""
    bound = {r["strategy"]: r[f"p_{side}"] for r in ok(tables["bounds"])
             if r["pose"] == pose and abs(r["y_target"] - y) < 1e-9 and not r["locked"]}
    found = {}
    for (p, yy, strategy, locked, push), tr in (trajectories(tables) if runs is None else runs).items():
        b = bound.get(strategy)
        if (p == pose and abs(yy - y) < 1e-9 and not locked and b is not None
                and abs(push - b) <= 1e-9 * max(1.0, abs(b))):
            found[strategy] = tr
    return {k: found[k] for k in strategy_order(found)}
