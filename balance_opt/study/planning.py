"""The task plan of a study: one :class:`balance_opt.batch.runner.Spec` per pose, bound, push and map row.

A spec's id names what it computes (``pose:effort@0.7600``, ``bound:effort@0.7600:atr:unlocked``,
``trajectory:...``, ``map:...``, ``viability:...``); its ``meta`` is what the result tables say about it. The tasks
take the study's robot and option sets as they are, and the study's default law (``controller``); each
task names its strategies and its controller by reference so that a worker process can find them (a user
file's path, with a digest of the file so that editing it invalidates stored results). A least-effort pose
takes no controller (it is static).
"""

from __future__ import annotations

from typing import Any

from balance_opt.study.load import LoadedStudy


def height_key(y: float) -> str:
    """A height in a task id: 4 decimals where they are exact, else every digit (ids never merge heights)."""
    short = f"{y:.4f}"
    return short if float(short) == y else repr(float(y))


def push_key(p: float) -> str:
    """An impulse in a task id: %g where it is exact, else every digit (ids never merge pushes)."""
    short = f"{p:g}"
    return short if float(short) == p else repr(float(p))


class _Planner:
    """Builds the specs of one study (ids prefixed by ``prefix``; ``meta`` added to every spec's meta)."""

    def __init__(self, study: LoadedStudy, prefix: str, meta: dict):
        from balance_opt.sim import strategies

        self.strategies = strategies
        self.cfg = cfg = study.config
        self.prefix, self.meta = prefix, meta
        self.robot = study.robot
        self.plant = study.plant
        self.poses_by = {p.label: p for p in cfg.poses}
        self.specs: dict[str, Any] = {}

    def at_pose(self, q, strategy: str) -> dict[str, Any]:
        """The inputs every task at a pose shares."""
        cfg = self.cfg
        return {"robot": self.robot, "q": tuple(q), "strategy": strategy, "settings": cfg.simulation,
                "criteria": cfg.criteria, "perturbation": cfg.perturbation, "lqr": cfg.lqr, "plant": self.plant,
                "noise": cfg.noise, "controller": cfg.controller}

    def add(self, sid: str, kind: str, build, deps: tuple, cost: str, meta: dict) -> str:
        from balance_opt.batch.runner import Spec

        self.specs[sid] = Spec(sid, kind, build, deps, cost, {**self.meta, **meta})
        return sid

    # -- specs
    def pose(self, label: str, y: float) -> str:
        from balance_opt.batch.tasks import PoseTask

        sid = f"{self.prefix}pose:{label}@{height_key(y)}"
        if sid in self.specs:
            return sid
        p, cfg = self.poses_by[label], self.cfg
        task = PoseTask(self.robot, y, p.criterion, p.strategy, cfg.optimiser, settings=cfg.simulation,
                        criteria=cfg.criteria, x_com=p.x_com, perturbation=cfg.perturbation, lqr=cfg.lqr,
                        controller=None if p.criterion == "effort" else cfg.controller)
        return self.add(sid, "pose", lambda deps: task, (), "pose:effort" if p.criterion == "effort"
                        else f"pose:{p.criterion}",
                        {"pose": label, "criterion": p.criterion, "pose_strategy": p.strategy, "y_target": y})

    def bound(self, label: str, y: float, strategy: str, locked: bool) -> str:
        from balance_opt.batch.tasks import BoundTask

        pid = self.pose(label, y)
        sid = f"{self.prefix}bound:{label}@{height_key(y)}:{strategy}:{'locked' if locked else 'unlocked'}"
        if sid in self.specs:
            return sid
        b = self.cfg.bounds

        def build(deps):
            return BoundTask(**self.at_pose(deps[pid]["q"], strategy), locked=locked, search=b.search)

        return self.add(sid, "bound", build, (pid,), "bound",
                        {"pose": label, "y_target": y, "strategy": strategy, "locked": locked, "pose_id": pid})

    def trajectories(self, t: int, tr, y: float) -> None:
        """The pushes of trajectories entry ``t`` at height ``y``, per strategy."""
        pid = self.pose(tr.pose, y)
        pf = tr.push_from
        pushes: list[tuple[str, float | None, str | None]]  # (tag, push or None, bound spec or None)
        push_from: str | None
        if pf is None:
            pushes = [(push_key(p), p, None) for p in tr.pushes]
            push_from = None
        else:
            bound_id = self.bound(tr.pose, y, pf.strategy, pf.locked)
            pushes = [(f"{pf.fraction:g}x{pf.strategy}{'-locked' if pf.locked else ''}-p{pf.side}", None, bound_id)]
            push_from = (("" if pf.fraction == 1 else f"{pf.fraction:g} x ")
                         + f"{'locked' if pf.locked else 'unlocked'} {self.strategies.get(pf.strategy).label} bound "
                         + ("p+" if pf.side == "plus" else "p-"))
        for s in tr.strategies:
            for tag, push, bid in pushes:
                sid = (f"{self.prefix}trajectory:{tr.pose}@{height_key(y)}:{s}:"
                       f"{'locked' if tr.locked else 'unlocked'}:{tag}")
                if sid not in self.specs:
                    self.add(sid, "trajectory", self.trajectory_build(tr, pid, s, push, bid),
                             (pid,) if bid is None else (pid, bid), "trajectory",
                             {"pose": tr.pose, "y_target": y, "strategy": s, "locked": tr.locked,
                              "push_from": push_from, "pose_id": pid, "entry": t, "samples": tr.samples})

    def trajectory_build(self, tr, pid: str, strategy: str, push: float | None, bid: str | None):
        from balance_opt.batch.tasks import TrajectoryTask

        def build(deps):
            impulse = push
            if bid is not None:  # a fraction of the bound of the side push_from names
                b = deps[bid]
                impulse = tr.push_from.fraction * (b["p_plus"] if tr.push_from.side == "plus" else b["p_minus"])
            assert impulse is not None  # a push of the entry's pushes, or a fraction of a bound (bid)
            return TrajectoryTask(**self.at_pose(deps[pid]["q"], strategy), locked=tr.locked, push=float(impulse),
                                  samples=tr.samples, sample_every=tr.sample_every)

        return build

    def map_rows(self, mp, y: float) -> None:
        from balance_opt.batch.tasks import MapRowTask

        pid = self.pose(mp.pose, y)
        pushes = tuple(float(p) for p in mp.pushes)
        method = "continuous" if self.cfg.bounds.search.method == "continuous" else "fixed"  # as the bounds
        for s in mp.strategies:
            for v in mp.values:
                sid = f"{self.prefix}map:{mp.name}:{mp.pose}@{height_key(y)}:{s}:{mp.axis}={v!r}"

                def build(deps, s=s, v=v):
                    return MapRowTask(**self.at_pose(deps[pid]["q"], s), axis=mp.axis, value=float(v), pushes=pushes,
                                      method=method)

                self.add(sid, "map_row", build, (pid,), "map_row",
                         {"map": mp.name, "pose": mp.pose, "y_target": y, "strategy": s, "axis": mp.axis,
                          "value": float(v), "pose_id": pid})

    def viability(self, entry, label: str, y: float) -> None:
        """The viability bounds of entry ``entry`` at the pose of ``label`` at height ``y``."""
        from balance_opt.batch.tasks import ViabilityTask
        from balance_opt.options import build

        pid = self.pose(label, y)
        sid = f"{self.prefix}viability:{entry.name}:{label}@{height_key(y)}"
        cfg = self.cfg
        criteria = build(type(cfg.criteria), cfg.criteria, **entry.criteria)
        search = entry.options()

        def build_task(deps):
            return ViabilityTask(self.robot, tuple(deps[pid]["q"]), cfg.simulation, criteria, cfg.perturbation,
                                 cfg.lqr, search, controller=cfg.controller, bound_search=cfg.bounds.search)

        self.add(sid, "viability", build_task, (pid,), "viability",
                 {"viability": entry.name, "pose": label, "y_target": y, "pose_id": pid,
                  "push_kind": cfg.perturbation.kind})

    def all(self) -> list:
        cfg = self.cfg
        for y in cfg.heights:
            for label in cfg.pose_labels:
                self.pose(label, y)
        for y in cfg.heights:
            for label in cfg.pose_labels:
                for s in cfg.bounds.strategies:
                    self.bound(label, y, s, False)
                for s in cfg.bounds.locked:
                    self.bound(label, y, s, True)
        # animations are drawn from sampled trajectories, planned like trajectories entries
        for t, tr in enumerate(list(cfg.trajectories) + [a.trajectory() for a in cfg.animations]):
            for y in tr.heights or cfg.heights:
                self.trajectories(t, tr, y)
        for mp in cfg.maps:
            for y in mp.heights or cfg.heights:
                self.map_rows(mp, y)
        for entry in cfg.viability:
            for y in entry.heights or cfg.heights:
                for label in entry.poses or cfg.pose_labels:
                    self.viability(entry, label, y)
        return list(self.specs.values())


def plan(study: LoadedStudy, prefix: str = "", meta: dict | None = None) -> list:
    """The study's task specs (see :class:`balance_opt.batch.runner.Spec`), ids prefixed by ``prefix``,
    ``meta`` (for example the swept values of a point) added to the meta of every spec."""
    return _Planner(study, prefix, meta or {}).all()
