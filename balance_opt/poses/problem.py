"""The pose problem kernel: the pieces every pose optimisation of :mod:`balance_opt.poses` shares.

Every pose problem at a CoM height ``y_des`` [m] has the constraints of the paper's Eq. (15):
``y_com(q) = y_des``, the robot's joint limits ``lower <= q <= upper`` and linear constraints
``coeffs . q >= min``, and the steady-state condition that the CoM x lies inside the Region of
Trust (at rest the CoP is the CoM's x).

* the results: :class:`LocalOptimum`, :class:`PoseResult` (failures raise :class:`~balance_opt.errors.PoseError`);
* the symbolic problem (:class:`Problem`, :func:`pose_problem`), its constraints
  (:func:`pose_constraints`) and a pose's largest violation of them (:func:`violation`);
* the one way the package builds an NLP solver (:func:`ipopt_solver`: every call of it ends with
  KeyboardInterrupt where a Ctrl-C or SIGTERM arrived during it, so no interrupted solve is returned,
  recorded or stored), the seeded space-filling starts (:func:`sobol_starts`) and the one IPOPT
  multistart loop every solver of the package runs (:func:`multistart`, one :class:`Solve` per start;
  :func:`solver_status`, ``SOLVED``, ``IPOPT_QUIET``), and the distinct local optima of a multistart
  (:func:`distinct_optima`);
* the reachable CoM heights (:func:`reachable_heights`, cached per robot) and the check of a height
  against them (:func:`check_height`);
* a pose moved onto the height (:func:`to_height`) and the optima with the returned pose first
  (:func:`returned_first`).
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Iterator

import casadi as ca
import numpy as np
from scipy.stats import qmc

from balance_opt._util.interrupts import uninterrupted
from balance_opt.bounds.result import Bounds
from balance_opt.dynamics.compiled import compile_nlp
from balance_opt.dynamics.model import Model
from balance_opt.errors import PoseError
from balance_opt.options import finite_number

__all__ = ["LocalOptimum", "PoseResult", "Problem", "pose_problem", "pose_constraints", "violation",
           "IpoptSolver", "ipopt_solver", "sobol_starts", "solver_status", "SOLVED", "IPOPT_QUIET", "Solve",
           "multistart", "distinct_optima", "reachable_heights", "check_height", "to_height", "returned_first"]

# the CasADi options of a silent IPOPT
IPOPT_QUIET: dict[str, Any] = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"}
SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")  # the IPOPT return statuses of a solution


@dataclass(frozen=True)
class LocalOptimum:
    """One IPOPT solution: pose q [rad], CoM (x, y) [m], effort [N^2 m^2], solver status, iterations."""

    q: tuple[float, ...]
    com: tuple[float, float]
    effort: float
    status: str
    iterations: int
    objective: float


@dataclass(frozen=True)
class PoseResult:
    """The chosen pose and how it was found.

    ``bounds`` holds, for robust criteria, the bounds under ``strategy`` at the pose
    (bisected to ``opt_tol`` on the reference bounds); ``optima`` every distinct local optimum
    (best first; for the robust criteria the returned ``q`` is always ``optima[0]``, a local
    search's end point or the best pose evaluated; ``objective`` there is the search's merit);
    ``failed_starts`` the starts whose solve failed (effort: IPOPT's status; robust: the local
    searches that did not converge, and why); ``certificate`` (robust criteria with a scan) the
    dense scan's size, its best pose, bounds and score (min(p+, -p-) [kg m/s] for maximin;
    ``|p+ + p-|`` counted 0 within sym_tol and min(p+, -p-) for robust), the returned pose's score
    and the search's before the scan, the gaps in min(p+, -p-) (``gap`` of the returned pose,
    ``search_gap`` of the search alone; < 0: the scan found the better pose), whether the result
    matches or beats the scan (always, by construction) and whether the search itself beat it."""

    criterion: str
    strategy: str | None
    y_com: float
    q: np.ndarray
    com: tuple[float, float]
    effort: float
    status: str
    iterations: int
    optima: tuple[LocalOptimum, ...]
    failed_starts: tuple[str, ...]
    seconds: float
    bounds: Bounds | None = None
    evaluations: int = 0
    certificate: dict | None = None

    def __repr__(self) -> str:
        """One readable line: the criterion, the height [m], q [rad], the effort and how it was found."""
        what = self.criterion if self.strategy is None else f"{self.criterion}, {self.strategy}"
        q = ", ".join(f"{float(v):.4f}" for v in self.q)
        bounds = ("" if self.bounds is None else
                  f", p+ = {float(self.bounds.p_plus):.3f}, p- = {float(self.bounds.p_minus):.3f} kg m/s")
        return (f"PoseResult({what}, y_com = {float(self.y_com):.4f} m, q = [{q}] rad, "
                f"effort = {float(self.effort):.2f} N^2 m^2{bounds}; {self.status}, {len(self.optima)} optima, "
                f"{float(self.seconds):.2f} s)")

    def to_dict(self) -> dict:
        return {
            "criterion": self.criterion, "strategy": self.strategy, "y_com": self.y_com, "q": list(map(float, self.q)),
            "com": list(self.com), "effort": self.effort, "status": self.status, "iterations": self.iterations,
            "optima": [o.__dict__ | {"q": list(o.q), "com": list(o.com)} for o in self.optima],
            "failed_starts": list(self.failed_starts), "seconds": self.seconds,
            "bounds": None if self.bounds is None else self.bounds.to_dict(), "evaluations": self.evaluations,
            "certificate": self.certificate,
        }


# ------------------------------------------------------------------ constraints
@dataclass(frozen=True)
class Problem:
    """Symbolic pieces shared by every pose NLP of one model.

    Attributes
    ----------
    q : casadi.SX (n,)
        The pose [rad], the NLP's variable.
    com : casadi.SX (2,)
        The CoM (x, y) [m] in q.
    effort : casadi.SX
        ``Phi(q)^T Phi(q)`` [N^2 m^2], the steady-state torques' squared norm (Eq. 15).
    lin_A, lin_b : arrays (k, n), (k,)
        The robot's linear constraints ``lin_A q >= lin_b`` [rad].
    lower, upper : arrays (n,)
        The joint limits [rad] (infinite where none).
    rot : (float, float)
        The Region of Trust [m]: the CoM x at rest lies in it.
    """

    q: ca.SX
    com: ca.SX
    effort: ca.SX
    lin_A: np.ndarray
    lin_b: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    rot: tuple[float, float]


def pose_problem(model: Model) -> Problem:
    """The symbolic pose problem of ``model``.

    Parameters
    ----------
    model : Model

    Returns
    -------
    Problem

    Raises
    ------
    PoseError
        Where a joint's lower limit exceeds its upper one.
    """
    robot = model.robot
    s = model.sym
    P = ca.DM(model.P)
    com = ca.substitute(s.com, s.P, P)
    phi = ca.substitute(s.Phi, s.P, P)
    A = np.array([c.coeffs for c in robot.constraints], dtype=float).reshape(-1, model.n)
    b = np.array([c.min for c in robot.constraints], dtype=float)
    lower, upper = np.array(robot.lower), np.array(robot.upper)
    if np.any(lower > upper):
        raise PoseError(f"joint limits contradict: lower {lower.tolist()} > upper {upper.tolist()}")
    return Problem(s.q, com, ca.sumsqr(phi), A, b, lower, upper, robot.rot)


def pose_constraints(pb: Problem, y_des, with_height: bool = True):
    """The constraints g(q) of a pose NLP in ``pb.q`` and their bounds.

    Parameters
    ----------
    pb : Problem
    y_des : float or casadi.SX
        The CoM height [m].
    with_height : bool
        Whether g holds the height row.

    Returns
    -------
    g : casadi.SX
        ``[y_com - y_des]`` (with_height), ``[A q - b]``, ``[x_com]``: [m, rad, m].
    lbg, ubg : lists of float
        Their bounds: ``= 0``, ``>= 0``, the Region of Trust.
    """
    q, com = pb.q, pb.com
    g, lbg, ubg = [], [], []
    if with_height:
        g.append(com[1] - y_des)
        lbg.append(0.0)
        ubg.append(0.0)
    if pb.lin_A.size:
        g.append(ca.mtimes(ca.DM(pb.lin_A), q) - ca.DM(pb.lin_b))
        lbg += [0.0] * len(pb.lin_b)
        ubg += [math.inf] * len(pb.lin_b)
    g.append(com[0])
    lbg.append(pb.rot[0])
    ubg.append(pb.rot[1])
    return ca.vertcat(*g), lbg, ubg


def violation(model: Model, pb: Problem, q: np.ndarray, y_des: float) -> float:
    """The largest constraint violation of pose ``q`` [rad] at height ``y_des`` [m].

    Returns
    -------
    float
        [m or rad]: of the height, the joint limits, the Region of Trust and the linear
        constraints; 0 for a feasible pose.
    """
    x, y = model.com(q)
    v = [abs(y - y_des), *(pb.lower - q), *(q - pb.upper), pb.rot[0] - x, x - pb.rot[1]]
    if pb.lin_A.size:
        v += list(pb.lin_b - pb.lin_A @ q)
    return float(max(0.0, max(v)))


# ------------------------------------------------------------------ solvers
class IpoptSolver:
    """A CasADi IPOPT ``nlpsol`` whose every call is guarded against interrupts (:func:`ipopt_solver`).

    CasADi checks for signals during a solve; a Ctrl-C or SIGTERM there raises KeyboardInterrupt
    inside IPOPT, which CasADi catches, logs (``KeyboardInterruptException``) and reports as the
    status ``NonIpopt_Exception_Thrown``: a multistart would record a failed start and go on. A call
    of this solver raises KeyboardInterrupt instead (:func:`balance_opt._util.interrupts.uninterrupted`).

    Parameters
    ----------
    solver : casadi.Function
        The ``nlpsol``.
    library : Path, optional
        The compiled library of the NLP's functions it was built from (:func:`ipopt_solver`), None for none.
    """

    def __init__(self, solver: ca.Function, library=None):
        self.function = solver
        self.library = library  # the compiled library its functions come from (a Path), None: CasADi's VM

    def __call__(self, **inputs) -> dict:
        """One solve (``x0``, ``lbx``, ``ubx``, ``lbg``, ``ubg``, ``p``, as for the ``nlpsol``).

        Returns
        -------
        dict
            The solution (``x``, ``f``, ``g``, ...) as CasADi returns it.

        Raises
        ------
        KeyboardInterrupt
            Where a Ctrl-C or SIGTERM arrived during the solve.
        """
        return uninterrupted(self.function, **inputs)

    def stats(self) -> dict:
        """The statistics of the last solve (``return_status``, ``iter_count``, ...)."""
        return self.function.stats()


def ipopt_solver(name: str, nlp: dict, options: dict[str, Any] | None = None, compiled: bool = False) -> IpoptSolver:
    """The IPOPT solver of an NLP, silent, guarded against interrupts: the one place the package
    calls ``casadi.nlpsol``.

    Parameters
    ----------
    name : str
        The solver's name.
    nlp : dict
        ``{"x": ..., "f": ..., "g": ..., "p": ...}`` as for ``casadi.nlpsol``.
    options : dict, optional
        CasADi and IPOPT options, added to ``IPOPT_QUIET``.
    compiled : bool
        Evaluate the NLP's functions from a compiled library (:func:`balance_opt.dynamics.compiled.compile_nlp`,
        cached; the same iterates, several times faster where the derivatives dominate), or where it cannot be
        built, by CasADi's virtual machine as without it.

    Returns
    -------
    IpoptSolver
    """
    opts = IPOPT_QUIET | (options or {})
    library = compile_nlp(name, nlp, lambda: ca.nlpsol(name, "ipopt", nlp, opts)) if compiled else None
    if library is not None:
        try:
            # a compiled problem has no expressions left to expand
            return IpoptSolver(ca.nlpsol(name, "ipopt", str(library), {k: v for k, v in opts.items()
                                                                       if k != "expand"}), library)
        except RuntimeError as exc:  # a library that does not load: the expressions, as without one
            warnings.warn(f"the compiled {name} problem {library} did not load ({exc}); solving it without",
                          RuntimeWarning, stacklevel=2)
    return IpoptSolver(ca.nlpsol(name, "ipopt", nlp, opts))


# ------------------------------------------------------------------ multistart
def sobol_starts(lower: np.ndarray, upper: np.ndarray, count: int, seed: int) -> np.ndarray:
    """A seeded, space-filling (scrambled Sobol) set of points in a box.

    Parameters
    ----------
    lower, upper : arrays (d,)
        The box [rad, or m for a CoM coordinate]; an infinite bound is taken as -pi or pi, and a
        coordinate with ``lower == upper`` stays fixed.
    count : int
        The number of points, >= 1.
    seed : int
        The scrambling's seed.

    Returns
    -------
    array (count, d)
    """
    if count < 1:
        raise PoseError(f"the number of starts must be >= 1, got {count}")
    lower = np.where(np.isfinite(lower), lower, -math.pi)
    upper = np.where(np.isfinite(upper), upper, math.pi)
    sampler = qmc.Sobol(d=len(lower), scramble=True, seed=seed)
    m = max(1, math.ceil(math.log2(count)))
    pts = sampler.random_base2(m)[:count]
    return lower + pts * (upper - lower)  # a coordinate with lower == upper stays fixed


def solver_status(solver) -> tuple[str, int]:
    """(IPOPT's return status, iterations) of the last solve of an :class:`IpoptSolver` (or a CasADi ``nlpsol``)."""
    st = solver.stats()
    return str(st.get("return_status", "unknown")), int(st.get("iter_count", -1))


@dataclass(frozen=True)
class Solve:
    """One start of a :func:`multistart`.

    Attributes
    ----------
    index : int
        The start's place in the starts.
    x0 : array (n,)
        The start [rad].
    q : array (n,)
        The solution [rad].
    objective : float
        The NLP's objective there (e.g. the effort [N^2 m^2]).
    status : str
        IPOPT's return status.
    iterations : int
    ok : bool
        Whether IPOPT solved it (status in ``SOLVED``) and the solution is feasible.
    """

    index: int
    x0: np.ndarray
    q: np.ndarray
    objective: float
    status: str
    iterations: int
    ok: bool


def multistart(solver, x0s: Iterable[np.ndarray], feasible: Callable[[np.ndarray], bool], *, lbx, ubx, lbg, ubg,
               params: Iterable[np.ndarray] | None = None) -> Iterator[Solve]:
    """The solves of an NLP from each start, one at a time.

    Parameters
    ----------
    solver : IpoptSolver
        The NLP's solver (:func:`ipopt_solver`): an interrupt during a solve ends the loop with
        KeyboardInterrupt, never as a failed start.
    x0s : iterable of arrays (n,)
        The starts [rad] (e.g. :func:`sobol_starts`).
    feasible : callable
        ``feasible(q)``: whether a solution IPOPT reports solved satisfies the constraints (e.g.
        ``violation(...) < tol``); not called where IPOPT failed.
    lbx, ubx, lbg, ubg :
        The bounds of the variables and constraints, the same for every start.
    params : iterable of arrays, optional
        The NLP's parameter ``p`` for each start.

    Yields
    ------
    Solve
        One per start, in order (so a caller can report progress between solves).
    """
    params = iter(params) if params is not None else None
    for i, x0 in enumerate(x0s):
        extra = {} if params is None else {"p": next(params)}
        sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **extra)
        status, iters = solver_status(solver)
        q = np.asarray(sol["x"]).ravel()
        yield Solve(i, np.asarray(x0), q, float(sol["f"]), status, iters, status in SOLVED and feasible(q))


def distinct_optima(optima: list[LocalOptimum], tol: float = 1e-5) -> list[LocalOptimum]:
    """The optima sorted by objective (smallest first), each kept where it lies farther than ``tol``
    [rad] (in every joint's largest difference) from every one kept before it."""
    optima = sorted(optima, key=lambda o: o.objective)
    kept: list[LocalOptimum] = []
    for o in optima:
        if all(np.max(np.abs(np.subtract(o.q, k.q))) > tol for k in kept):
            kept.append(o)
    return kept


# ------------------------------------------------------------------ reachability
def reachable_heights(model: Model, starts: int = 8, seed: int = 0) -> tuple[float, float]:
    """The lowest and highest CoM height [m] a pose within the limits (CoM x in the RoT) reaches.

    Parameters
    ----------
    model : Model
    starts, seed : int
        The multistart of each of the two NLPs (min and max y_com).

    Returns
    -------
    (float, float)
        [m]; cached per robot.

    Raises
    ------
    PoseError
        Where no pose satisfies the limits with its CoM x in the Region of Trust.
    """
    return _reachable_of(model.robot, starts, seed)


@functools.lru_cache(maxsize=None)
def _reachable_of(robot, starts: int, seed: int) -> tuple[float, float]:
    """:func:`reachable_heights` of a robot (a frozen, hashable :class:`balance_opt.Robot`): a pure function, cached."""
    return _reachable(Model(robot), starts, seed)


def _reachable(model: Model, starts: int, seed: int) -> tuple[float, float]:
    pb = pose_problem(model)
    g, lbg, ubg = pose_constraints(pb, 0.0, with_height=False)
    out = []
    for sign in (+1, -1):
        solver = ipopt_solver("reach", {"x": pb.q, "f": sign * pb.com[1], "g": g})
        best = None
        for s in multistart(solver, sobol_starts(pb.lower, pb.upper, starts, seed),
                            lambda q: violation(model, pb, q, model.com(q)[1]) < 1e-7,
                            lbx=pb.lower, ubx=pb.upper, lbg=lbg, ubg=ubg):
            if s.ok:
                y = float(model.com(s.q)[1])
                best = y if best is None else (min(best, y) if sign > 0 else max(best, y))
        if best is None:
            raise PoseError("no pose satisfies the joint limits with the CoM x inside the Region of Trust; "
                            "check the robot's limits, constraints and rot")
        out.append(best)
    return out[0], out[1]


def check_height(model: Model, y_des: float) -> None:
    """Raise a :class:`PoseError` unless ``y_des`` is a finite number of metres within
    :func:`reachable_heights` (to 1e-9 m); the message names the reachable range."""
    try:
        finite_number(y_des)
    except ValueError:
        raise PoseError(f"the CoM height must be a finite number of metres, got {y_des!r}") from None
    lo, hi = reachable_heights(model)
    if not lo - 1e-9 <= y_des <= hi + 1e-9:
        raise PoseError(f"no pose of {model.robot.name!r} has its CoM at y = {y_des:g} m within the limits; "
                        f"the reachable range is [{lo:.4f}, {hi:.4f}] m")


# ------------------------------------------------------------------ poses on the height
def to_height(model: Model, q: np.ndarray, y_des: float, iterations: int = 4) -> np.ndarray:
    """Pose ``q`` [rad] moved onto the height manifold ``y_com(q) = y_des`` [m] by Gauss-Newton
    steps along grad y_com (at most ``iterations``; done where within 1e-13 m); a new array."""
    q = np.array(q, dtype=float)
    for _ in range(iterations):
        err = model.com(q)[1] - y_des
        if abs(err) < 1e-13:
            break
        grad = model.com_jacobian(q)[1]
        q -= err * grad / grad.dot(grad)
    return q


def returned_first(model: Model, optima: list[LocalOptimum], q: np.ndarray, objective: float
                   ) -> tuple[LocalOptimum, ...]:
    """The optima with the returned pose ``q`` [rad] first.

    The end point at q (within 1e-12 rad) if there is one, else q as the best pose evaluated (a
    pose a search or the scan evaluated that beat every end point), with ``objective``; the other
    optima follow in their order."""
    same = [o for o in optima if np.max(np.abs(np.subtract(o.q, q))) <= 1e-12]
    first = same[0] if same else LocalOptimum(tuple(float(v) for v in q), tuple(model.com(q)), float(model.effort(q)),
                                              "best pose evaluated (not a search end point)", 0, float(objective))
    return (first, *[o for o in optima if o is not first])
