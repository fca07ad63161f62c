"""`balance-opt bench`: timings of the compiled path beside the plain numpy + scipy path.

Figures (median of repeats, wall time on this machine):

* ``sim_ms``: one 4 s three-link simulation (a survived push, so the full horizon runs);
* ``bounds``: per strategy, one bound pair (p+ and p-, tol 0.01 kg m/s, with the monotonicity
  check) by each method of :data:`BENCH_METHODS`: the continuous-time model (``continuous``), the
  fixed-step fast path (``fixed``) and the fixed-step bisection (``reference``); for each its wall time
  ``ms``, the bounds, simulations per bound pair and steps per simulation (RK4 steps, or the
  continuous integrator's trial steps), and ``ratio`` (reference over continuous) and ``fixed_ratio``
  (fixed over continuous); ``bound_ms`` is the continuous pair of the timed strategy;
* ``bounds_effort``: the same at the least-effort pose at y_CoM = ``POSE_HEIGHT`` (the Fig. 5 pose, each law
  designed there) and its ``pose`` [rad];
* ``controllers``: one bound pair (the default method) of each built-in default law alone (strategy
  ``lqr``: LQR, PD, DCM, the QP, hip/CMP) and of ATR on the LQR law, and each one's time over ATR's
  (``atr_ratio``; :func:`controller_costs`);
* ``scaling`` (with ``scaling=True``): the same three figures of LQR and ATR for a chain of n = 1..6
  equal links (:func:`chain_robot`) at rest with its CoM over the middle of the RoT;
* ``setup_ms``: making a :class:`Simulator` for a new pose (LQR design included);
* ``numpy_sim_ms``, ``numpy_bound_ms``: the same by :mod:`balance_opt.analysis.numpy_reference`;
* ``batch_sims_per_s``: simulations per second with a batch per worker process on all cores;
* ``poses`` (with ``poses=True``, seconds each): per strategy, one robust pose of Atlas at
  y_CoM = 0.76 m with the paper's settings (16 starts, 2 local searches, opt_tol 1e-3): seconds
  of the search, bound evaluations, whether it converged (the status), the bounds at the pose,
  and its certificate (a second search with a dense scan of ``pose_scan`` poses, timed whole):
  the scan's best min(p+, -p-), ``search_gap`` (the search's merit before the scan minus the
  scan's best; < 0: the scan found a better pose) and ``gap`` (the returned pose's, >= 0);
* ``map`` (with ``map_size=N``): one N x N survival map of LQR over the push height at the least-effort pose at
  y_CoM = ``POSE_HEIGHT`` (pushes -60..60 kg m/s, heights 0.2..1.2 m, each row's bounds beside it) on
  ``workers`` processes, by each of :data:`~balance_opt.options.MAP_METHODS`: its wall time ``seconds``
  (process start and the first compile included) and the share of survived cells;
* ``api_us``: microseconds per call of each model function (M, H, Phi, ddq, grf, cop, atr, ...).
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import numpy as np

from balance_opt._util.blas import single_threaded
from balance_opt._util.executors import default_workers, one_core_process
from balance_opt._util.lifeline import tied_pool
from balance_opt.analysis.numpy_reference import NumpyChain, numpy_bounds, numpy_outcome
from balance_opt.bounds.search import bounds_of
from balance_opt.dynamics.model import NATIVE_AFTER, Model
from balance_opt.options import Settings
from balance_opt.poses.optimise import optimise_pose
from balance_opt.robot.model import Link, Robot
from balance_opt.sim.simulator import Simulator
from balance_opt.sim.strategies import builtin_names

__all__ = ["run_bench", "BENCH_POSE", "BENCH_METHODS", "bound_pair_costs", "chain_robot", "map_costs", "pose_line",
           "robust_pose_cost", "scaling_costs"]

# An upright-ish Atlas pose with the CoM over the middle of the RoT (x_com = 0.07 m).
BENCH_POSE = (0.25, 0.30, 0.20)


def _median_ms(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def api_call_costs(model: Model, q: np.ndarray, repeats: int = 2000) -> dict[str, float]:
    """Microseconds per call of each compiled model function through its numpy wrapper (one state; the best
    of five batches of ``repeats`` calls)."""
    dq = model.push(q, 20.0)
    tau = model.Phi(q)
    calls = {
        "M": lambda: model.M(q), "H": lambda: model.H(q, dq), "Phi": lambda: model.Phi(q),
        "ddq": lambda: model.ddq(q, dq, tau), "com": lambda: model.com(q), "grf": lambda: model.grf(q, dq, tau),
        "cop": lambda: model.cop(q, dq, tau), "atr": lambda: model.atr(q, dq, tau, 0.18),
        "utr": lambda: model.utr(q, dq, tau, 0.18), "push": lambda: model.push(q, 20.0),
        "linearised": lambda: model.linearised(q, dq, tau),
    }
    out = {}
    for name, fn in calls.items():
        for _ in range(NATIVE_AFTER + 1):  # past the calls after which the model's functions are compiled
            fn()
        batches = []
        for _ in range(5):  # the best of five batches: what a call costs, not what else the machine did
            t0 = time.perf_counter()
            for _ in range(repeats):
                fn()
            batches.append(1e6 * (time.perf_counter() - t0) / repeats)
        out[name] = min(batches)
    return out


def _batch_worker(args) -> int:
    strategy, pushes = args
    model = Model(Robot.atlas())
    sim = Simulator(model, np.array(BENCH_POSE), strategy)
    sim.run(np.asarray(pushes))
    return len(pushes)


BENCH_METHODS = ("continuous", "fixed", "reference")  # the bound methods timed side by side


def bound_pair_costs(sim: Simulator, repeats: int) -> dict:
    """Median wall time [ms] of one bound pair by each method of :data:`BENCH_METHODS`, its bounds and
    what it integrated (``steps_per_simulation``: RK4 steps, or the continuous integrator's trial steps)."""
    out: dict[str, Any] = {}
    for method in BENCH_METHODS:
        b = bounds_of(sim, tol=0.01, method=method)
        ms = _median_ms(lambda: bounds_of(sim, tol=0.01, method=method), repeats)
        out[method] = {"ms": ms, "p_plus": b.p_plus, "p_minus": b.p_minus, "simulations": b.simulations,
                       "steps": b.steps, "steps_per_simulation": b.steps / max(b.simulations, 1)}
    out["ratio"] = out["reference"]["ms"] / out["continuous"]["ms"]
    out["fixed_ratio"] = out["fixed"]["ms"] / out["continuous"]["ms"]
    return out


def controller_costs(model: Model, q, settings: Settings, repeats: int) -> dict:
    """Median wall time [ms] of one bound pair (the default method, tol 0.01) of each built-in default law
    (:mod:`balance_opt.sim.controllers`) alone (strategy ``lqr``), and of ATR on the LQR law, in one run: per
    controller ``ms``, ``p_plus`` and ``p_minus`` [kg m/s] and ``atr_ratio`` (its time over ATR's)."""
    from balance_opt.sim import controllers

    def pair(strategy: str, controller: str) -> dict:
        sim = Simulator(model, q, strategy, settings, controller=controller)
        b = bounds_of(sim, tol=0.01)  # compiles or loads its library first
        return {"ms": _median_ms(lambda: bounds_of(sim, tol=0.01), repeats), "p_plus": b.p_plus,
                "p_minus": b.p_minus}

    atr = pair("atr", "lqr")
    out = {"atr": atr}
    for name in controllers.builtin_names():
        row = pair("lqr", name)
        out[name] = row | {"atr_ratio": row["ms"] / atr["ms"]}
    return out


def chain_robot(n: int) -> tuple[Robot, np.ndarray]:
    """A chain of n equal links (80 kg and 1.6 m in all, joint signs +1) and its pose leaning every link
    by the same angle so that the CoM is over x = 0.07 m (the middle of the RoT): (robot, q_ref [rad])."""
    mass, height = 80.0 / n, 1.6 / n
    links = tuple(Link(mass=mass, inertia=mass * height ** 2 / 12, length=height, com=0.5 * height,
                       lower=-1.5, upper=1.5, name=f"link{i + 1}") for i in range(n))
    q = np.zeros(n)
    q[0] = float(np.arcsin(0.07 / 0.8))  # every link at phi = q_1; the CoM at half the chain's height
    return Robot(links=links, name=f"chain{n}"), q


def scaling_costs(repeats: int, sizes=range(1, 7), strategies=("lqr", "atr"), progress=print) -> dict:
    """Bound pair costs (:func:`bound_pair_costs`) per chain size n of :func:`chain_robot` and strategy."""
    out: dict = {}
    for n in sizes:
        robot, q = chain_robot(n)
        model = Model(robot)
        out[n] = {}
        for name in strategies:
            row = bound_pair_costs(Simulator(model, q, name, allow_infeasible=True), repeats)
            out[n][name] = row
            c, f, r = row["continuous"], row["fixed"], row["reference"]
            progress(f"  n = {n} {name}: continuous {c['ms']:.1f} ms, fixed {f['ms']:.1f} ms, reference "
                     f"{r['ms']:.1f} ms; steps/sim {c['steps_per_simulation']:.0f} / {f['steps_per_simulation']:.0f}"
                     f" / {r['steps_per_simulation']:.0f}")
    return out


def run_bench(strategy: str = "atr", repeats: int = 7, numpy_bound: bool = True, workers: int | None = None,
              batch: int = 64, progress=print, strategies: tuple[str, ...] | None = None,
              poses: bool = False, pose_scan: int = 100, scaling: bool = False, viability: bool = False,
              map_size: int = 0) -> dict:
    """Run the benchmark and return its figures (see the module docstring); ``strategies``
    (default: the built-ins) are those whose bound pairs are timed by every method."""
    strategies = tuple(builtin_names()) if strategies is None else tuple(strategies)
    robot = Robot.atlas()
    model = Model(robot)
    q = np.array(BENCH_POSE)
    settings = Settings()
    sim = Simulator(model, q, strategy, settings)
    lqr = sim.controller
    push = 5.0  # survived by every strategy: the full 4 s horizon is integrated
    sim.run([push])  # compile / load the library first
    with single_threaded():  # as the bounds and pose searches make it
        setup_ms = _median_ms(lambda: Simulator(model, q, strategy, settings), repeats)
    out: dict = {"strategy": strategy, "pose": list(BENCH_POSE), "horizon_s": settings.horizon, "dt_s": settings.dt}
    out["setup_ms"] = setup_ms
    out["api_us"] = api_call_costs(model, q)
    progress("model functions, one call each [us]: " + ", ".join(f"{k} {v:.1f}" for k, v in out["api_us"].items()))
    progress(f"compiled simulation ({strategy}) ...")
    out["sim_ms"] = _median_ms(lambda: sim.run([push]), repeats * 3)
    progress(f"  one 4 s simulation: {out['sim_ms']:.2f} ms")
    out["bounds"] = {}
    for name in strategies:
        row = bound_pair_costs(Simulator(model, q, name, settings, controller=lqr), repeats)
        out["bounds"][name] = row
        c, f, r = row["continuous"], row["fixed"], row["reference"]
        progress(f"  {name} bound pair (tol 0.01): continuous {c['ms']:.1f} ms, fixed {f['ms']:.1f} ms, reference "
                 f"{r['ms']:.1f} ms ({row['ratio']:.1f}x); p+ = {c['p_plus']:.3f} / {f['p_plus']:.3f} / "
                 f"{r['p_plus']:.3f}, p- = {c['p_minus']:.3f} / {f['p_minus']:.3f} / {r['p_minus']:.3f} kg m/s; "
                 f"steps/sim {c['steps_per_simulation']:.0f} / {f['steps_per_simulation']:.0f} / "
                 f"{r['steps_per_simulation']:.0f}")
    q_effort = optimise_pose(model, POSE_HEIGHT, "effort").q
    out["bounds_effort"] = {"pose": [float(v) for v in q_effort]}
    progress(f"bound pairs at the least-effort pose at y_CoM = {POSE_HEIGHT} m ...")
    for name in strategies:
        row = bound_pair_costs(Simulator(model, q_effort, name, settings), repeats)
        out["bounds_effort"][name] = row
        progress(f"  {name}: continuous {row['continuous']['ms']:.1f} ms, fixed {row['fixed']['ms']:.1f} ms, "
                 f"reference {row['reference']['ms']:.1f} ms ({row['ratio']:.1f}x)")
    progress("bound pairs of each default law (controller) alone, beside ATR's ...")
    out["controllers"] = controller_costs(model, q, settings, repeats)
    main = out["bounds"].get(strategy) or bound_pair_costs(sim, repeats)
    out["bound_ms"] = main["continuous"]["ms"]
    out["bound"] = {k: main["continuous"][k] for k in ("p_plus", "p_minus", "simulations")}
    if scaling:
        progress("bound pairs of chains of n = 1..6 links ...")
        out["scaling"] = scaling_costs(repeats, progress=progress)

    chain = NumpyChain(robot)
    progress("plain numpy + scipy path ...")
    args = (chain, q, lqr.K, lqr.tau_ref, robot.rot)
    out["numpy_sim_ms"] = _median_ms(lambda: numpy_outcome(*args, push, strategy), 1)
    progress(f"  one 4 s simulation: {out['numpy_sim_ms']:.0f} ms")
    if numpy_bound:
        t0 = time.perf_counter()
        nb = numpy_bounds(*args, strategy, tol=0.01)
        out["numpy_bound_ms"] = 1e3 * (time.perf_counter() - t0)
        out["numpy_bound"] = {"p_plus": nb[0], "p_minus": nb[1]}
        progress(f"  one bound: {out['numpy_bound_ms']:.0f} ms, p+ = {nb[0]:.3f}, p- = {nb[1]:.3f} kg m/s")
    else:
        out["numpy_bound_ms"] = None
    out["sim_ratio"] = out["numpy_sim_ms"] / out["sim_ms"]
    out["bound_ratio"] = out["numpy_bound_ms"] / out["bound_ms"] if out["numpy_bound_ms"] else None
    out["bound_reference_ratio"] = out["numpy_bound_ms"] / main["reference"]["ms"] if out["numpy_bound_ms"] else None

    workers = workers or default_workers()
    progress(f"batch throughput on {workers} worker process(es), {batch} simulations each ...")
    pushes = np.linspace(-2.0, 5.0, batch)
    with tied_pool(workers, initializer=one_core_process) as pool:  # its workers end with this process
        list(pool.map(_batch_worker, [(strategy, pushes[:2])] * workers))  # warm up: import, load library
        t0 = time.perf_counter()
        total = sum(pool.map(_batch_worker, [(strategy, pushes)] * (2 * workers)))
        wall = time.perf_counter() - t0
    out["workers"] = workers
    out["batch_sims_per_s"] = total / wall
    progress(f"  {out['batch_sims_per_s']:.0f} simulations/s")
    if poses:
        out["poses"] = {}
        for name in strategies:
            progress(f"robust pose ({name}) at y_CoM = {POSE_HEIGHT} m ...")
            out["poses"][name] = robust_pose_cost(model, name, pose_scan)
            r = out["poses"][name]
            progress(pose_line(r))
    if viability:
        out["viability"] = viability_costs(model, progress)
    if map_size:
        out["map"] = map_costs(model, map_size, workers, progress)
    return out


def map_costs(model: Model, size: int, workers: int | None = None, progress=print) -> dict:
    """One ``size`` x ``size`` survival map of LQR over the push height (0.2..1.2 m) and the push
    (-60..60 kg m/s) at the least-effort pose at ``POSE_HEIGHT``, by each method of
    :data:`~balance_opt.options.MAP_METHODS`, on ``workers`` processes (default: all cores).

    Returns
    -------
    dict
        By method: ``seconds`` (wall, the pool's start included), ``cells``, ``survived`` (share of the cells).
    """
    from balance_opt.analysis.maps import survival_map
    from balance_opt.options import MAP_METHODS

    q = optimise_pose(model, POSE_HEIGHT, "effort").q
    heights, pushes = np.linspace(0.2, 1.2, size), np.linspace(-60.0, 60.0, size)
    out: dict = {"size": size, "workers": workers or default_workers()}
    for method in MAP_METHODS:
        progress(f"a {size} x {size} survival map of LQR ({method}) ...")
        t0 = time.perf_counter()
        m = survival_map(model, q, "lqr", axis="height", values=heights, pushes=pushes, workers=workers,
                         method=method)
        out[method] = {"seconds": time.perf_counter() - t0, "cells": int(m.reasons.size),
                       "survived": float(m.survived.mean())}
        progress(f"  {out[method]['seconds']:.1f} s")
    return out


POSE_HEIGHT = 0.76  # [m] the CoM height of the timed robust poses
NEIGHBOUR_HEIGHT = 0.75  # [m] the neighbouring pose a warm-started viability side starts from


def viability_costs(model: Model, progress=print) -> dict:
    """One certified viability side (p+) at the least-effort pose at ``POSE_HEIGHT`` (the Fig. 5 pose):
    cold (from the best strategy's rollout) and warm-started from the certified side at the least-effort
    pose at ``NEIGHBOUR_HEIGHT`` (:func:`balance_opt.viability.search.viability_bounds`, default options).

    Returns
    -------
    dict
        ``cold`` and ``warm``: ``seconds`` (the side's wall time: solves, tracking and bisection, without the
        strategies' bounds), ``solve_s`` (the first solve), ``bound`` and ``nlp`` [kg m/s], ``attempts``;
        ``neighbour_s`` (the neighbour's side, cold).
    """
    from balance_opt.poses.effort import least_effort_pose
    from balance_opt.viability.search import viability_bounds

    out: dict = {}
    q = least_effort_pose(model, POSE_HEIGHT).q
    q_near = least_effort_pose(model, NEIGHBOUR_HEIGHT).q

    def side(b) -> dict:
        s = b.plus
        return {"seconds": s.seconds, "solve_s": s.optima[0]["seconds"], "bound": s.bound, "nlp": s.nlp,
                "attempts": len(s.attempts), "certified_by": s.certified_by}

    progress(f"viability p+ at the least-effort pose at {POSE_HEIGHT} m, cold ...")
    out["cold"] = side(viability_bounds(model, q, sides=(1,)))
    progress(f"  {out['cold']['seconds']:.1f} s, p+ {out['cold']['bound']:.3f} kg m/s")
    near = viability_bounds(model, q_near, sides=(1,))
    assert near.plus is not None  # the side asked for
    out["neighbour_s"] = near.plus.seconds
    progress(f"viability p+ warm-started from the pose at {NEIGHBOUR_HEIGHT} m ...")
    out["warm"] = side(viability_bounds(model, q, sides=(1,), warm=near))
    progress(f"  {out['warm']['seconds']:.1f} s, p+ {out['warm']['bound']:.3f} kg m/s")
    return out


def pose_line(r: dict) -> str:
    """The progress line of one :func:`robust_pose_cost` (its certificate's part only where it ran)."""
    line = f"  {r['seconds']:.1f} s, {r['evaluations']} bound evaluations, {r['status']}"
    if r["seconds_with_scan"] is not None:
        line += (f"; with a scan of {r['scan_poses']} poses {r['seconds_with_scan']:.1f} s, "
                 f"search gap {r['search_gap']:.3f} kg m/s")
    return line


def robust_pose_cost(model: Model, strategy: str, scan: int = 100) -> dict:
    """One robust pose search (the paper's settings) at POSE_HEIGHT: its wall time [s] without
    and with a dense-scan certificate of ``scan`` poses, what it found and the certificate."""
    t0 = time.perf_counter()
    res = optimise_pose(model, POSE_HEIGHT, "robust", strategy)
    seconds = time.perf_counter() - t0
    assert res.bounds is not None  # a robust pose carries the bounds it was chosen by
    t0 = time.perf_counter()
    cert = optimise_pose(model, POSE_HEIGHT, "robust", strategy, scan=scan).certificate if scan else None
    return {"seconds": seconds, "evaluations": res.evaluations, "status": res.status,
            "converged": res.status == "Converged", "q": [float(v) for v in res.q],
            "p_plus": res.bounds.p_plus, "p_minus": res.bounds.p_minus, "smaller": res.bounds.smaller,
            "seconds_with_scan": time.perf_counter() - t0 if scan else None,
            "scan_poses": cert["scan_poses"] if cert else 0,
            "scan_smaller": min(cert["scan_bounds"][0], -cert["scan_bounds"][1]) if cert else None,
            "gap": cert["gap"] if cert else None, "search_gap": cert["search_gap"] if cert else None,
            "search_beats_scan": cert["search_beats_scan"] if cert else None}
