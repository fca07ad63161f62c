"""Survival maps and basin-of-attraction slices: where, and why, a push is survived.

A **survival map** simulates every cell of a grid over two axes: the push magnitude p
[kg m/s] (x axis) and one of

* ``height``: the height [m] above the ankle of the point of the chain where the impulse
  acts (:mod:`balance_opt.sim.perturbations`); the CoM height is the paper's push;
* ``y_com``: the CoM height [m] of the setpoint, at the least-effort pose of each height;
* any number field of :class:`~balance_opt.sim.simulator.Criteria` (e.g. ``fall_angle``, ``q_tol``).

Each cell's outcome reason (survived or how it failed) is recorded. Every row is one
batch of compiled rollouts (failed runs drop out early); rows run on all cores. The
bisected bounds of each row are computed beside it (``bounds_of``, starting from the
bracket the row's own outcomes give) so that the map's boundary can be checked against them: along a row
the last survived cell before the first failure lies within one grid step of the bound
wherever survival is monotone. Cells and bounds are those of one ``method``: by default the
continuous-time model (:mod:`balance_opt.sim.continuous`; a delayed law takes the fixed step, which
it acts on), or ``fixed``, RK4 at the simulation step.

A **basin slice** simulates initial states on a 2-D grid of (theta_1 - theta_1,ref,
dtheta_1) with every other state at the setpoint, and draws the push line
p -> (q_ref, M^-1 J_com,x^T p) projected onto the slice, and the capture-point (LIPM)
estimate x_com + v_com / omega inside the RoT, omega = sqrt(g / y_com), as a reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from balance_opt._util.blas import single_threaded
from balance_opt._util.executors import check_workers, one_core_process
from balance_opt._util.limits import MAX_MAP_CELLS, refusal
from balance_opt.bounds.search import bounds_of
from balance_opt.dynamics.model import Model
from balance_opt.errors import MapError
from balance_opt.options import MAP_METHODS, MAX_ANGLE, MAX_PUSH, Criteria, LQRDesign, Push, Settings, number_fields
from balance_opt.reasons import REASONS
from balance_opt.reasons import index as reason_index
from balance_opt.robot.model import Robot
from balance_opt.sim.simulator import Simulator

__all__ = ["SurvivalMap", "survival_map", "BasinSlice", "basin_slice", "check_map_size", "map_cells"]


@dataclass(frozen=True)
class SurvivalMap:
    """Outcomes on a grid: ``reasons[i, j]`` indexes :data:`balance_opt.reasons.REASONS` (0: survived;
    a reason the table does not hold: ``other``) for ``axis`` value
    ``values[i]`` and push ``pushes[j]`` [kg m/s]; ``bounds[i] = (p+, p-)`` bisected for row i; ``controller``
    the name of the default law the strategy adapts (``lqr``: the paper's)."""

    strategy: str
    axis: str
    values: np.ndarray
    pushes: np.ndarray
    reasons: np.ndarray
    bounds: np.ndarray
    tol: float
    seconds: float = 0.0
    meta: dict = field(default_factory=dict)
    controller: str = "lqr"

    @property
    def survived(self) -> np.ndarray:
        return self.reasons == 0

    def boundary(self) -> np.ndarray:
        """Per row, (largest survived push before the first failure going +, same going -) [kg m/s];
        nan where the row has no such cell."""
        out = np.full((len(self.values), 2), np.nan)
        pos, neg = self.pushes >= 0, self.pushes <= 0
        for i, row in enumerate(self.survived):
            for side, mask, order in ((0, pos, 1), (1, neg, -1)):
                idx = np.flatnonzero(mask)[np.argsort(order * self.pushes[mask])]
                last = np.nan
                for j in idx:
                    if not row[j]:
                        break
                    last = self.pushes[j]
                out[i, side] = last
        return out

    def to_dict(self) -> dict:
        return {"strategy": self.strategy, "controller": self.controller, "axis": self.axis,
                "values": self.values.tolist(),
                "pushes": self.pushes.tolist(), "reasons": [[REASONS[k].name for k in row] for row in self.reasons],
                "bounds": self.bounds.tolist(), "tol": self.tol, "seconds": self.seconds, "meta": self.meta}


def _criteria_fields() -> list[str]:
    return number_fields(Criteria)


def _simulator(robot_dict: dict, q_ref, strategy: str, settings: Settings, criteria: Criteria,
               height: float | None, push: Push | None = None, lqr: LQRDesign | None = None, controller=None):
    """The row's simulator: ``push`` (default the paper's) at the push point ``height`` where given
    (a height off the chain: the simulator's impulse names the reachable ones), under the default law
    ``controller`` (None: lqr)."""
    model = Model(Robot.from_dict(robot_dict, source="map"))
    push = push or Push()
    if height is not None:
        push = replace(push, height=float(height), link=None, offset=0.0)
    return Simulator(model, q_ref, strategy, settings, criteria, controller, push=push, lqr=lqr)


def _default_tol(pushes: np.ndarray) -> float:
    """The bisection tolerance of a map's row bounds: a tenth of the push spacing [kg m/s]."""
    return float(np.min(np.diff(np.unique(pushes)))) / 10


def _check_method(method: str) -> None:
    if method not in MAP_METHODS:
        raise MapError(f"a map's method must be one of {', '.join(MAP_METHODS)}, got {method!r}")


def map_cells(sim: Simulator, method: str = "continuous") -> Simulator:
    """The simulator that runs a map's cells by ``method`` (one of :data:`~balance_opt.options.MAP_METHODS`):
    the continuous integrator's variant of ``sim``, or ``sim`` at its fixed step where the method is
    ``fixed`` or the continuous integrator does not model ``sim`` (:attr:`Simulator.fixed_step_only`)."""
    _check_method(method)
    integrator = "fixed" if method == "fixed" or sim.fixed_step_only else "continuous"
    return sim if sim.integrator == integrator else sim.variant(integrator=integrator)


def map_row(robot_dict: dict, q_ref, strategy: str, settings: Settings, criteria: Criteria, axis: str,
            value: float, pushes, tol: float | None = None, push: Push | None = None,
            lqr: LQRDesign | None = None, controller=None,
            method: str = "continuous") -> tuple[list[str], tuple[float, float]]:
    """One row of a map: the outcome reason of every push [kg m/s] at ``value`` of ``axis`` (the
    push point height [m], a criteria field, or ``y_com``, whose row is simply the pose q_ref), and
    the row's bisected bounds (p+, p-) to ``tol`` (default: a tenth of the push spacing). ``push``
    and ``lqr``: what a push is (on a height axis, at that height) and the LQR weights (default: the paper's);
    ``controller``: the default law the strategy adapts (a name, ``path/to/file.py:Name`` or a Controller;
    default: lqr); ``method``: how cells and bounds are integrated (:data:`~balance_opt.options.MAP_METHODS`,
    see :func:`map_cells`)."""
    pushes = np.asarray(pushes, float)
    tol = _default_tol(pushes) if tol is None else tol
    height = float(value) if axis == "height" else None
    if axis in _criteria_fields():
        changed: dict[str, Any] = {axis: float(value)}  # axis: one of the criteria's number fields
        criteria = replace(criteria, **changed)
    sim = _simulator(robot_dict, q_ref, strategy, settings, criteria, height, push, lqr, controller)
    outcomes = map_cells(sim, method).outcomes(pushes)
    guess, spread = _row_start(pushes, np.array([o.survived for o in outcomes]))
    b = bounds_of(sim, tol=tol, guess=guess, spread=spread, check=False, p_max=max(abs(pushes).max() * 4, 1.0),
                  method=method)
    return [o.reason for o in outcomes], (b.p_plus, b.p_minus)


def _row_start(pushes: np.ndarray, survived: np.ndarray) -> tuple[tuple[float, float], float]:
    """Where a row's bisection starts, from the row's own outcomes: each side's first failed cell
    outward from 0 and the survived one before it bracket that side's bound (where survival is
    monotone), so the guess is the bracket's middle and the step at most half its width (one
    spread serves both sides: the smaller of their relative half-widths); a side that fails nowhere
    on the row starts at its largest cell. Returns (guess (p+, |p-|), spread)."""
    guesses, widths = [], []
    for sign in (+1, -1):
        side = sign * pushes > 0
        mags, ok = np.abs(pushes[side]), survived[side]
        order = np.argsort(mags)
        mags, ok = mags[order], ok[order]
        if mags.size == 0:
            guesses.append(40.0)
            widths.append(40.0)
            continue
        if ok.all():
            guesses.append(float(mags[-1]))
            widths.append(float(mags[-1]))
            continue
        first = int(np.argmin(ok))
        lo = float(mags[first - 1]) if first > 0 else 0.0
        guesses.append(0.5 * (lo + float(mags[first])))
        widths.append(float(mags[first]) - lo)
    spread = max(min(0.5 * w / max(g, 1e-9) for w, g in zip(widths, guesses)), 1e-6)
    return (guesses[0], guesses[1]), spread


def _row_setpoints(model: Model, q_ref, axis: str, values: np.ndarray) -> tuple[list[np.ndarray], dict]:
    """Each row's setpoint [rad] (q_ref, or on the ``y_com`` axis the least-effort pose of each
    height) and the map's metadata; a clear error for an axis or a value the map cannot take."""
    meta: dict = {"robot": model.robot.name}
    if axis == "y_com":
        from balance_opt.poses.optimise import optimise_pose

        poses = [optimise_pose(model, float(y)).q for y in values]
        meta["poses"] = [q.tolist() for q in poses]
        return poses, meta
    if axis != "height" and axis not in _criteria_fields():
        raise MapError(f"unknown map axis {axis!r}; choose height, y_com or a criteria field "
                       f"({', '.join(_criteria_fields())})")
    if q_ref is None:
        raise MapError("a push-height map needs a setpoint q_ref" if axis == "height"
                       else f"a map over criteria.{axis} needs a setpoint q_ref")
    q_ref = np.asarray(q_ref, float)
    meta["q_ref"] = q_ref.tolist()
    if axis == "height":
        from balance_opt.sim.pushes import push_point

        for h in values:
            push_point(model, q_ref, h)  # every height is on the chain, or a clear error now
        meta["com_height"] = float(model.com(q_ref)[1])
    return [q_ref] * len(values), meta


def _row(args) -> tuple[list[str], tuple[float, float]]:
    return map_row(*args)


def survival_map(model: Model, q_ref=None, strategy: str = "lqr", *, axis: str = "height", values=None,
                 pushes=None, settings: Settings | None = None, criteria: Criteria | None = None,
                 tol: float | None = None, workers: int | None = None, progress=None,
                 push: Push | None = None, lqr: LQRDesign | None = None, controller=None,
                 method: str = "continuous") -> SurvivalMap:
    """The outcome of every (axis value, push) cell; see the module docstring for ``axis``.

    ``q_ref`` is the setpoint [rad] (not used for ``axis="y_com"``, whose rows are least-effort
    poses at each height); ``values`` the axis values; ``pushes`` the impulses [kg m/s]
    (default: 81 from -60 to 60); ``tol`` the bisection tolerance of the row bounds (default:
    a tenth of the push spacing); ``workers`` processes (default: all cores, 0: in this process);
    ``push`` what a push is (:class:`~balance_opt.options.Push`; on the ``height`` axis its point is
    the axis, so it may not name one), ``lqr`` the LQR weights (default: the paper's) and ``controller``
    the default law the strategy adapts (a name, ``path/to/file.py:Name`` or a Controller; default: lqr; the
    rows' processes find it by its reference, as they find the strategy); ``method`` how cells and row bounds
    are integrated (:data:`~balance_opt.options.MAP_METHODS`: ``continuous``, the default, or ``fixed``; see
    :func:`map_cells`)."""
    import time

    from balance_opt.sim import controllers, strategies

    strategy = strategies.get(strategy).ref
    law = controllers.get(controller)
    ref = None if controller is None else law.ref  # None: exactly the default path
    settings = settings or Settings()
    criteria = criteria or Criteria()
    pushes = np.linspace(-60.0, 60.0, 81) if pushes is None else np.asarray(pushes, float)
    if pushes.ndim != 1 or pushes.size < 2 or not np.all(np.isfinite(pushes)):
        raise MapError("pushes must be at least two finite impulses [kg m/s]")
    if values is None:
        raise MapError(f"give the values of the map's axis {axis!r}")
    values = np.asarray(values, float)
    if values.ndim != 1 or values.size < 1 or not np.all(np.isfinite(values)):
        raise MapError(f"values of {axis!r} must be a list of finite numbers")
    check_map_size(values.size, pushes, "values")
    check_workers(workers, "workers")
    _check_method(method)  # before any row runs
    tol = _default_tol(pushes) if tol is None else float(tol)
    if axis == "height" and push is not None and not push.at_com:
        raise MapError("the map's axis is the push point's height; give a push without a point "
                       "(no height, link or offset), or map another axis")
    robot_dict = model.robot.to_dict()
    setpoints, meta = _row_setpoints(model, q_ref, axis, values)
    meta["method"] = "fixed" if method == "fixed" or settings.delay_steps else method
    jobs = [(robot_dict, q, strategy, settings, criteria, axis, v, pushes, tol, push, lqr, ref, method)
            for q, v in zip(setpoints, values)]
    t0 = time.perf_counter()
    from balance_opt._util.executors import default_workers
    from balance_opt._util.lifeline import tied_pool

    workers = default_workers() if workers is None else workers
    if workers == 0 or len(jobs) == 1:
        rows = []
        with single_threaded():  # the LQR designs' small solves: BLAS threads cost more than they save
            for i, j in enumerate(jobs):
                rows.append(_row(j))
                if progress:
                    progress(i + 1, len(jobs))
    else:
        with tied_pool(min(workers, len(jobs)), initializer=one_core_process) as pool:  # tied to this process
            rows = []
            for i, r in enumerate(pool.map(_row, jobs)):
                rows.append(r)
                if progress:
                    progress(i + 1, len(jobs))
    reasons = np.array([[reason_index(k) for k in r[0]] for r in rows], dtype=int)
    bounds = np.array([r[1] for r in rows], dtype=float)
    return SurvivalMap(strategies.get(strategy).name, axis, values, pushes, reasons, bounds, tol,
                       time.perf_counter() - t0, meta, law.name)


# ---------------------------------------------------------------------------------- basins
@dataclass(frozen=True)
class BasinSlice:
    """Outcomes of initial states (q_ref + e_1 dtheta, e_1 rate) on a grid: ``reasons[i, j]``
    for ``angles[j]`` [rad] (theta_1 - theta_1,ref) and ``rates[i]`` [rad/s] (dtheta_1);
    ``push_line`` the states right after the pushes (of the slice's ``push``) projected on it (pushes, 2) and
    ``capture`` the LIPM estimate: True where x_com + v_com / omega lies in the RoT; ``controller`` the name of
    the default law the strategy adapts (``lqr``: the paper's)."""

    strategy: str
    angles: np.ndarray
    rates: np.ndarray
    reasons: np.ndarray
    push_line: np.ndarray
    capture: np.ndarray
    controller: str = "lqr"


def basin_slice(model: Model, q_ref, strategy: str = "lqr", *, angles=None, rates=None,
                settings: Settings | None = None, criteria: Criteria | None = None,
                push: Push | None = None, lqr: LQRDesign | None = None, progress=None,
                controller=None) -> BasinSlice:
    """Survive/fail of initial states on the (theta_1, dtheta_1) slice through the setpoint, under
    the default law ``controller`` (a name, ``path/to/file.py:Name`` or a Controller; default: lqr) with the
    LQR weights ``lqr`` (default: the paper's); the push line is that of the impulse ``push``
    (default: at the CoM). ``progress(k, total)``, where given, is called after each batch of k
    states is simulated (total: the slice's states)."""
    if push is not None and push.kind != "impulse":
        raise MapError("a basin slice draws the states right after an impulse; a pulse has none (give an impulse)")
    from balance_opt.sim import strategies

    q_ref = np.asarray(q_ref, float).reshape(model.n)
    angles = np.linspace(-0.15, 0.15, 41) if angles is None else np.asarray(angles, float)
    rates = np.linspace(-1.0, 1.0, 41) if rates is None else np.asarray(rates, float)
    problem = refusal(angles.size * rates.size, MAX_MAP_CELLS, f"states in the basin slice ({angles.size} angles x "
                      f"{rates.size} rates)", "fewer angles or rates")
    if problem:
        raise MapError(problem)
    if not (np.all(np.isfinite(angles)) and np.all(np.abs(angles) <= MAX_ANGLE) and np.all(np.isfinite(rates))):
        raise MapError(f"angles must be finite offsets within [-4 pi, 4 pi] rad (|angle| <= {MAX_ANGLE:.4f}) and rates "
                       "finite numbers [rad/s]")
    sim = Simulator(model, q_ref, strategies.get(strategy), settings or Settings(), criteria or Criteria(),
                    controller, push=push, lqr=lqr)
    A, R = np.meshgrid(angles, rates)
    n = model.n
    x0 = np.zeros((A.size, 2 * n))
    x0[:, :n] = q_ref
    x0[:, 0] += A.ravel()
    x0[:, n] = R.ravel()
    # batches of states, so that progress can be shown; each column is simulated on its own either way
    batches = np.array_split(np.arange(A.size), max(1, min(50, A.size // 200)))
    parts = []
    for idx in batches:
        parts.append(sim.run_states(x0[idx]))
        if progress:
            progress(idx.size, A.size)
    aug = np.concatenate(parts, axis=1)
    reasons = np.array([reason_index(sim._outcome(math.nan, aug[:, j]).reason) for j in range(A.size)])
    ps = np.linspace(-80, 80, 161)
    dq = sim.initial_states(ps)[:, n:]
    line = np.column_stack([np.zeros(ps.size), dq[:, 0]])
    # LIPM capture point of each grid state: x + v / omega, omega = sqrt(g / y_com)
    q = x0[:, :n]
    com = model.com(q)
    J = model.com_jacobian(q)
    v = np.einsum("bj,bj->b", J[:, 0, :], x0[:, n:])
    omega = np.sqrt(model.robot.gravity / com[:, 1])
    cp = com[:, 0] + v / omega
    lo, hi = model.robot.rot
    capture = ((cp >= lo) & (cp <= hi)).reshape(A.shape)
    return BasinSlice(sim.strategy, angles, rates, reasons.reshape(A.shape), line, capture, sim.control_law.name)


def check_map_size(rows: int, pushes, what: str = "values", strategies: int = 1, pushes_key: str = "pushes") -> None:
    """Refuse a map of more than ``MAX_MAP_CELLS`` cells (:mod:`balance_opt._util.limits`) or with a push
    beyond the plausible ``|p| <= MAX_PUSH`` (:data:`balance_opt.options.MAX_PUSH`), before any simulation.

    Parameters
    ----------
    rows : int
        The axis values (the map's rows).
    pushes : array
        The pushes [kg m/s] of each row.
    what, pushes_key : str
        The options (or keys) that hold the axis values and the pushes, named in the message.
    strategies : int
        The strategies mapped (each its own map of rows x pushes).

    Raises
    ------
    MapError
        Naming the cells and what to change.
    """
    pushes = np.asarray(pushes, float)
    problem = refusal(strategies * rows * pushes.size, MAX_MAP_CELLS,
                      f"map cells ({strategies} strateg{'y' if strategies == 1 else 'ies'} x {rows} {what} x "
                      f"{pushes.size} {pushes_key})", f"fewer {what} or {pushes_key}, or a larger step")
    if problem:
        raise MapError(problem)
    if pushes.size and not np.max(np.abs(pushes)) <= MAX_PUSH:
        raise MapError(f"{pushes_key}: {np.max(np.abs(pushes)):g} kg m/s is beyond any plausible push; each must lie "
                       f"within [-{MAX_PUSH:g}, {MAX_PUSH:g}] kg m/s")


def map_axes(study: bool = False) -> tuple[str, ...]:
    """The axes a map can have (``y_com`` only outside studies, whose heights are their own axis)."""
    return ("height",) + (() if study else ("y_com",)) + tuple(_criteria_fields())
