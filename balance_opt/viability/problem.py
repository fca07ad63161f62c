"""The transcription of a viability bound: direct multiple shooting with RK4 on the symbolic model.

For a robot at rest at its setpoint ``q_ref`` [rad], a push of signed magnitude p [kg m/s] (any
:class:`~balance_opt.options.Push`: an impulse gives the initial rates ``dq(0) = p * e``, e the rates of a
unit impulse; a pulse applies the force ``(p / duration) u`` [N] during ``[0, duration)``), the problem is

    maximise ``side * p`` over p and the torques tau(t) [N m], piecewise linear on the mesh
    ``t_k = k * mesh`` (k = 0..N, ``N = recovery / mesh``): a first-order hold between the node torques
    ``tau_k``, ``tau(t) = tau_k + (t - t_k) / mesh (tau_{k+1} - tau_k)`` on ``[t_k, t_{k+1}]``, subject to

    * the dynamics of Eq. (1) (with the pulse's generalised force ``J_r^T F``), integrated over each
      interval by ``substeps`` RK4 steps, the torques interpolated at every RK4 stage time; the state at
      each node is a variable (multiple shooting) and continuity an equality constraint;
    * at every node and at every interval's midpoint (after ``substeps // 2`` substeps; none with one
      substep): ``f_y >= f_min`` and the CoP in the Region of Trust narrowed by ``cop_margin``, written
      without division as ``(lo + margin) f_y <= -s_1 tau_1 <= (hi - margin) f_y`` (Eq. 3); with a
      friction coefficient ``mu`` of the criteria ``|f_x| <= mu f_y`` (the last node, at rest at the
      setpoint, meets them as the setpoint does);
    * ``|tau_k,i| <= torque_limit_i`` at every node where the criteria set a limit (so everywhere between);
    * at every node: ``|q_i - q_ref,i| <= fall_angle - angle_margin``, ``|dq_i| <= max_rate`` and, with
      ``robot_limits`` (or the criteria's ``joint_limits``), the robot's joint limits and linear
      constraints (Eq. 15);
    * rest at the setpoint at T: ``x(T) = (q_ref, 0)`` and ``tau_N = Phi(q_ref)``, the steady torque.

``side = +1`` gives p+, ``side = -1`` p- (then ``side * p`` is ``|p|``). A small penalty on the torque
increments (``smoothing``, per :data:`SMOOTHING_MESH` of time, so that the problem does not change with the
mesh) keeps the optimal torques trackable. The same NLP with p fixed (its bounds
equal) and the objective the torque increments and the deviation from the steady torque gives a
recovery at a chosen push (:meth:`Transcription.recover`), what the certificate's bisection tracks.

Variables are scaled: the push by ``m v`` (v = 0.5 m/s), the torques by ``m g y_com`` (the robot's weight
times its CoM height); the ground-reaction constraints are divided by the weight and the foot length.
Every solve goes through :func:`balance_opt.poses.problem.ipopt_solver` (silent, interruptible).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from balance_opt.dynamics.compiled import compiled_nlp
from balance_opt.dynamics.model import Model, parameter_count
from balance_opt.errors import ConfigError
from balance_opt.options import Criteria, Push, Settings
from balance_opt.poses.problem import SOLVED, IpoptSolver, ipopt_solver, solver_status
from balance_opt.sim.limits import check_torque_limits
from balance_opt.sim.plant import com_jacobian_function, plant_function, point_function
from balance_opt.sim.pushes import point_of, unit_impulse
from balance_opt.sim.rollout import Fields
from balance_opt.viability.options import ViabilitySearch

__all__ = ["Recovery", "Transcription", "UNLIMITED_TORQUE", "PUSH_SPEED", "SMOOTHING_MESH", "WARM_MU", "WARM_OPTIONS"]

UNLIMITED_TORQUE = 10.0  # [-] the torque box where no limit is set, in units of weight x CoM height
PUSH_SPEED = 0.5  # [m/s] the push's scale is the robot's mass times this
SMOOTHING_MESH = 0.02  # [s] the smoothing weight is per torque increment over this time (scaled to the mesh)
# [-] IPOPT's initial barrier parameter in a solve started from a neighbour's multipliers: at the Fig. 5 pose,
# warm-started from the 0.75 m pose, 36 iterations (1e-6: 62, 1e-4: 44, 1e-9: 50; from the primal start alone 60)
WARM_MU = 1e-8
# IPOPT's warm start: the given point and multipliers, pushed only slightly off the bounds
WARM_OPTIONS = {"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": WARM_MU,
                "ipopt.warm_start_bound_push": 1e-9, "ipopt.warm_start_slack_bound_push": 1e-9,
                "ipopt.warm_start_mult_bound_push": 1e-9}


@dataclass(frozen=True)
class Recovery:
    """One solve of the transcription: a push and the torque history that recovers from it.

    Attributes
    ----------
    side : int
        +1 for a push toward the toes (p+), -1 toward the heel (p-).
    push : float
        The push p [kg m/s] (signed).
    t : ndarray
        The mesh nodes [s], shape (N+1,), from 0 to the recovery horizon.
    x : ndarray
        The state at each node, q [rad] then dq [rad/s], shape (N+1, 2n); ``x[0]`` is the state right after
        an impulse (at rest for a pulse), ``x[-1]`` the setpoint at rest.
    tau : ndarray
        The torques at each node [N m], shape (N+1, n) (generalised forces conjugate to q), linear in t
        between the nodes; ``tau[-1]`` is the setpoint's steady torque.
    status : str
        IPOPT's return status.
    iterations : int
        IPOPT's iterations.
    seconds : float
        The solve's wall time [s].
    start : str
        What the solve started from (a strategy's rollout, ``perturbed-<k>``, ``warm``, ...).
    ok : bool
        Whether IPOPT solved it (a status of :data:`balance_opt.poses.problem.SOLVED`) and the
        continuity defect is below 1e-6.
    multipliers : (ndarray, ndarray) or None
        IPOPT's multipliers of the bounds and of the constraints at the solution (``lam_x``, ``lam_g``), to
        warm-start a solve of another problem of the same shape (:meth:`Transcription.maximise`).
    """

    side: int
    push: float
    t: np.ndarray
    x: np.ndarray
    tau: np.ndarray
    status: str
    iterations: int
    seconds: float
    start: str
    ok: bool
    multipliers: tuple[np.ndarray, np.ndarray] | None = None

    def summary(self) -> dict:
        """The solve without its trajectory, as plain data.

        Returns
        -------
        dict
            ``push`` [kg m/s], ``status``, ``iterations``, ``seconds`` [s], ``start`` and ``ok``.
        """
        return {"push": self.push, "status": self.status, "iterations": self.iterations,
                "seconds": self.seconds, "start": self.start, "ok": self.ok}


class Transcription:
    """The multiple-shooting NLP of the viability bounds of one robot, setpoint, push and criteria.

    Built once (symbolically, then IPOPT's solver); each :meth:`maximise` or :meth:`recover` is one
    solve from a guess (module docstring).

    Parameters
    ----------
    model : Model
        The robot's dynamics.
    q_ref : array_like
        The setpoint [rad], shape (n,).
    push : Push, optional
        What a push p is (default: an impulse along +x at the CoM).
    criteria : Criteria, optional
        The limits in force: ``torque_limit``, ``mu``, ``joint_limits`` and ``fall_angle`` (default:
        ``Criteria()``).
    settings : Settings, optional
        The simulation whose step the mesh must be a multiple of, and whose horizon the recovery must
        fit in (default: ``Settings()``).
    options : ViabilitySearch, optional
        The transcription's options (default: ``ViabilitySearch()``).
    start : (array_like, array_like), optional
        Instead of a push, an initial state off the push line: ``(offset, direction)``, each shape (n,), so
        that the state at t = 0 is ``q = q_ref + offset`` [rad], ``dq = p * direction`` [rad/s] with p a
        rate [rad/s per unit of direction], of either sign on either side (what a basin slice asks:
        :func:`balance_opt.viability.region.viability_slice`). ``push`` must then be an impulse (its kind
        is not used).

    Attributes
    ----------
    n : int
        Links.
    N : int
        Mesh intervals.
    t : ndarray
        The mesh nodes [s], shape (N+1,).
    unit : ndarray or None
        The rates right after a unit impulse [rad/s per kg m/s], shape (n,); None for a pulse.
    tau_ref : ndarray
        The setpoint's steady torque Phi(q_ref) [N m], shape (n,).
    tau_max : ndarray
        The torque limits [N m], shape (n,) (inf where none).
    duration : float
        The pulse's duration [s] (0 for an impulse).

    Raises
    ------
    ConfigError
        A recovery horizon longer than the simulation's, a mesh that is not a whole multiple of its
        step, a torque limit below the setpoint's steady torque, a pulse longer than the recovery.
    """

    def __init__(self, model: Model, q_ref, *, push: Push | None = None, criteria: Criteria | None = None,
                 settings: Settings | None = None, options: ViabilitySearch | None = None,
                 start: tuple | None = None):
        self.model = model
        self.q_ref = np.asarray(q_ref, dtype=float).reshape(model.n)
        self.push = push or Push()
        self.criteria = criteria or Criteria()
        self.settings = settings or Settings()
        self.options = options or ViabilitySearch()
        o, s, c = self.options, self.settings, self.criteria
        n = self.n = model.n
        if o.recovery > s.horizon + 1e-12:
            raise ConfigError(f"the recovery horizon {o.recovery:g} s is longer than the simulation horizon "
                              f"{s.horizon:g} s; shorten the recovery or lengthen the horizon")
        ratio = o.mesh / s.dt
        if abs(ratio - round(ratio)) > 1e-6 * ratio or round(ratio) < 1:
            raise ConfigError(f"the mesh interval {o.mesh:g} s must be a whole multiple of the step dt = {s.dt:g} s")
        if self.push.kind == "pulse" and (self.push.duration or 0.0) > o.recovery:
            raise ConfigError(f"the pulse lasts {self.push.duration:g} s, longer than the recovery horizon "
                              f"{o.recovery:g} s; lengthen the recovery")
        self.N = o.intervals
        self.t = np.arange(self.N + 1) * o.mesh
        self.tau_ref = np.asarray(model.Phi(self.q_ref), dtype=float).reshape(n)
        self.tau_max = (np.full(n, np.inf) if c.torque_limit is None
                        else check_torque_limits(c.torque_limit, self.tau_ref, [k.name for k in model.robot.links]))
        robot = model.robot
        self.weight = robot.total_mass * robot.gravity  # [N]
        height = float(model.com(self.q_ref)[1])
        self.tau_scale = self.weight * max(height, 0.05)  # [N m]
        self.p_scale = robot.total_mass * PUSH_SPEED  # [kg m/s]
        self.unit = None if self.push.kind == "pulse" else unit_impulse(model, self.q_ref, self.push)
        self.offset = np.zeros(n)  # [rad] the angles at t = 0 minus the setpoint's
        self.signed = start is None  # a push's side fixes its sign; a rate off the push line has either sign
        if start is not None:
            if self.push.kind == "pulse":
                raise ConfigError("an initial state off the push line (start) needs an impulse, not a pulse")
            self.offset = np.asarray(start[0], dtype=float).reshape(n)
            self.unit = np.asarray(start[1], dtype=float).reshape(n)
            self.p_scale = 1.0  # [rad/s]
        self.duration = float(self.push.duration or 0.0)  # [s] the pulse's (0 for an impulse)
        # a pulse's point (link index, distance along it [m]; None at the CoM) and the joint constraints in force
        self._where = point_of(model, self.q_ref, self.push) if self.push.kind == "pulse" else None
        self._A, self._b = self._constraints()
        self._build(fold=not compiled_nlp())
        if self.solver.library is None and not self._folded:  # the compile failed: the faster VM problem
            self._build(fold=True)

    # ------------------------------------------------------------------ the NLP
    def force_weights(self, t0: float, h: float, steps: int) -> np.ndarray:
        """The fraction of each of ``steps`` RK4 steps of ``h`` [s] from ``t0`` [s] inside the pulse.

        Parameters
        ----------
        t0 : float
            The first step's start [s].
        h : float
            The step [s].
        steps : int
            Steps.

        Returns
        -------
        ndarray
            ``clip((duration - t) / h, 0, 1)`` at each step's start t, shape (steps,) (zeros for an impulse):
            the pulse's force is ``(p / duration) u`` times it, so the integrated impulse is p at any step.
        """
        if self.push.kind != "pulse":
            return np.zeros(steps)
        t = t0 + h * np.arange(steps)
        assert self.push.duration is not None
        return np.clip((self.push.duration - t) / h, 0.0, 1.0)

    def external(self, q, force, P, where=None):
        """The pulse's generalised force ``J_r(q)^T F`` [N m] (n) of the force ``F`` [N] (2), symbolic: ``P`` the
        robot's parameters, ``where`` the push point's (link index, distance along it [m]) or None for the CoM."""
        n, signs = self.n, self.model.signs
        if where is None:
            J = com_jacobian_function(n, signs)(q, P)
        else:
            J = point_function(n, signs)(q, P, where[0], where[1])[1]
        return ca.mtimes(J.T, force)

    def _fields(self) -> tuple[Fields, Fields]:
        """The NLP's parameter vector and the interval's data vector, declared by name: what one robot,
        setpoint and push put in (so that one NLP, and its compiled library, serves every robot of a chain
        layout, every setpoint and every push of one kind)."""
        o, n = self.options, self.n
        point = self._where is not None
        data = [("P", parameter_count(n)), ("rot", 2), ("weight", 1), ("foot", 1), ("direction", 2)]
        data += [("mu", 1)] * (self.criteria.mu is not None) + [("where", 2)] * point
        par = [("objective", 3), ("f_least", 1), ("margin", 1), ("data", Fields(tuple(data)).size),
               ("tau_scale", 1), ("p_scale", 1), ("x0", n), ("unit", n), ("u_ss", n)]
        if self.push.kind == "pulse":
            par += [("inv_duration", 1), ("W", o.substeps * self.N)]
        k = self._b.size
        if k:
            par += [("A", k * n), ("b", k)]
        return Fields(tuple(par)), Fields(tuple(data))

    def _constraints(self) -> tuple[np.ndarray, np.ndarray]:
        """The robot's linear joint constraints in force, ``A q >= b`` (Eq. 15): (k, n) and (k,), k = 0 without."""
        robot, n = self.model.robot, self.n
        if (self.options.robot_limits or self.criteria.joint_limits) and robot.constraints:
            A = np.array([con.coeffs for con in robot.constraints], dtype=float).reshape(-1, n)
            return A, np.array([con.min for con in robot.constraints], dtype=float)
        return np.zeros((0, n)), np.zeros(0)

    def _data(self) -> dict:
        """The numeric values of the parameter vector's fields but the objective's and the margins'."""
        o, c, n, model = self.options, self.criteria, self.n, self.model
        lo, hi = model.robot.rot
        foot = float(np.ptp(model.robot.foot)) if np.ptp(model.robot.foot) > 0 else 0.25
        data = {"P": model.P, "rot": [lo, hi], "weight": self.weight, "foot": foot,
                "direction": [math.cos(self.push.direction), math.sin(self.push.direction)]}
        if c.mu is not None:
            data["mu"] = c.mu
        if self._where is not None:
            data["where"] = list(self._where)
        values = {"data": self._data_fields.pack(data), "tau_scale": self.tau_scale, "p_scale": self.p_scale,
                  "x0": self.q_ref + self.offset, "unit": np.zeros(n) if self.unit is None else self.unit,
                  "u_ss": self.tau_ref / self.tau_scale}
        if self.push.kind == "pulse":
            h = o.mesh / o.substeps
            W = np.column_stack([self.force_weights(k * o.mesh, h, o.substeps) for k in range(self.N)])
            values |= {"inv_duration": 1.0 / self.duration, "W": W.ravel(order="F")}
        if self._b.size:
            values |= {"A": self._A.ravel(order="F"), "b": self._b}
        return values

    def _build(self, fold: bool) -> None:
        """The NLP and its solver; ``fold``: the robot's numbers put into the interval's expressions (for
        CasADi's virtual machine), else kept as parameters (for a compiled library that serves every robot)."""
        o, c, n = self.options, self.criteria, self.n
        model = self.model
        plant = plant_function(n, model.signs)
        h = o.mesh / o.substeps
        lo, hi = model.robot.rot
        if not o.cop_margin < (hi - lo) / 2:
            raise ConfigError(f"cop_margin {o.cop_margin:g} m leaves no Region of Trust of [{lo:g}, {hi:g}] m")
        self._par_fields, self._data_fields = self._fields()
        self._values = self._data()
        x = ca.SX.sym("x", 2 * n)
        tau_a = ca.SX.sym("tau_a", n)  # [N m] the torques at the interval's start node
        tau_b = ca.SX.sym("tau_b", n)  # [N m] ... and at its end node
        fmag = ca.SX.sym("F")  # [N] the pulse's force magnitude
        w = ca.SX.sym("w", o.substeps)  # the pulse's fraction of each substep
        d = ca.SX.sym("d", self._data_fields.size)  # the robot's data (_fields)
        dv = self._data_fields.unpack(d)
        P, weight, foot, direction = dv["P"], dv["weight"], dv["foot"], dv["direction"]
        rot_lo, rot_hi = dv["rot"][0], dv["rot"][1]
        where = (dv["where"][0], dv["where"][1]) if "where" in dv else None

        def torque(s):
            """The first-order hold at the fraction ``s`` of the interval [N m]."""
            return tau_a + s * (tau_b - tau_a)

        def flow(xs, tau, share):
            force = fmag * share * direction
            q, dq = xs[:n], xs[n:]
            q_ext = self.external(q, force, P, where) if self.push.kind == "pulse" else ca.SX.zeros(n)
            ddq, grf, _ = plant(q, dq, tau, P, q_ext, force)
            return ca.vertcat(dq, ddq), grf

        f_least = ca.SX.sym("f_least")  # [N] the least f_y
        margin = ca.SX.sym("margin")  # [m] the CoP's distance from the RoT edges

        def ground(xs, tau, share):
            """The ground-reaction constraints, each >= 0, scaled by the weight (and the foot)."""
            _, grf = flow(xs, tau, share)
            moment = -model.signs[0] * tau[0]  # xi f_y = -s1 tau_1 (Eq. 3)
            rows = [(grf[1] - f_least) / weight, (moment - (rot_lo + margin) * grf[1]) / (weight * foot),
                    ((rot_hi - margin) * grf[1] - moment) / (weight * foot)]
            if c.mu is not None:
                mu = dv["mu"]
                rows += [(mu * grf[1] - grf[0]) / weight, (mu * grf[1] + grf[0]) / weight]
            return ca.vertcat(*rows)

        xe = x
        checks = [ground(x, tau_a, w[0])]
        half = o.substeps // 2  # the interior check: after this many substeps (none with one substep)
        for k in range(o.substeps):
            if k == half and k > 0:
                checks.append(ground(xe, torque(k / o.substeps), w[k]))
            s0, s1, s2 = k / o.substeps, (k + 0.5) / o.substeps, (k + 1) / o.substeps
            k1 = flow(xe, torque(s0), w[k])[0]
            k2 = flow(xe + h / 2 * k1, torque(s1), w[k])[0]
            k3 = flow(xe + h / 2 * k2, torque(s1), w[k])[0]
            k4 = flow(xe + h * k3, torque(s2), w[k])[0]
            xe = xe + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        path = ca.vertcat(*checks)
        self._folded = fold
        self.compiled = not fold
        if fold:
            # CasADi's virtual machine evaluates what it is given: the robot's numbers put in fold into the
            # expressions (about half the operations), where a compiled library keeps them as inputs
            xe, path = ca.substitute([xe, path], [d], [ca.DM(self._values["data"])])
        # the weights, margins and robot data are parameters of the NLP: no derivative with respect to them is
        # ever needed, and leaving them out of the AD makes the Hessian of the Lagrangian far cheaper
        interval = ca.Function("interval", [x, tau_a, tau_b, fmag, w, f_least, margin, d], [xe, path],
                               ["x", "tau_a", "tau_b", "F", "w", "f_least", "margin", "d"], ["x_end", "path"],
                               {"is_diff_in": [True, True, True, True, False, False, False, False]})
        self.interval = interval
        self.rows = int(path.shape[0])

        N = self.N
        zp = ca.MX.sym("zp")
        Z = ca.MX.sym("Z", 2 * n, N)  # nodes 1..N
        U = ca.MX.sym("U", n, N + 1)  # scaled torques at nodes 0..N
        par = ca.MX.sym("par", self._par_fields.size)
        pv = self._par_fields.unpack(par)
        p = zp * pv["p_scale"]
        tau_scale = pv["tau_scale"]
        if self.unit is None:  # a pulse: at rest at t = 0, the force p / duration
            x0 = ca.vertcat(pv["x0"], ca.MX.zeros(n))
            F = p * pv["inv_duration"]
            W = ca.reshape(pv["W"], o.substeps, N)
        else:
            x0 = ca.vertcat(pv["x0"], pv["unit"] * p)
            F = ca.MX(0)
            W = ca.MX.zeros(o.substeps, N)
        starts = ca.horzcat(x0, Z[:, : N - 1])
        ends, paths = interval.map(N)(starts, U[:, :N] * tau_scale, U[:, 1:] * tau_scale,
                                      ca.repmat(F, 1, N), W, pv["f_least"], pv["margin"], pv["data"])
        g = [ca.vec(ends - Z), ca.vec(paths)]
        lbg = [np.zeros(2 * n * N), np.zeros(self.rows * N)]
        ubg = [np.zeros(2 * n * N), np.full(self.rows * N, np.inf)]
        robot = model.robot
        k = self._b.size
        if k:
            g.append(ca.vec(ca.mtimes(ca.reshape(pv["A"], k, n), Z[:n, :]) - ca.repmat(pv["b"], 1, N)))
            lbg.append(np.zeros(k * N))
            ubg.append(np.full(k * N, np.inf))
        u_ss = pv["u_ss"]
        increments = ca.sumsqr(U[:, 1:] - U[:, :N]) * (SMOOTHING_MESH / o.mesh)
        deviation = ca.sumsqr(U - ca.repmat(u_ss, 1, N + 1)) / (N + 1)
        objective = pv["objective"]
        f = objective[0] * zp + objective[1] * increments + objective[2] * deviation
        self._w = ca.vertcat(zp, ca.vec(Z), ca.vec(U))
        self._nlp = {"x": self._w, "f": f, "g": ca.vertcat(*g), "p": par}
        self._solver_options = {"ipopt.max_iter": o.max_iter, "ipopt.tol": o.tol, "ipopt.acceptable_tol": 1e-6,
                                "ipopt.acceptable_iter": 10, "expand": o.expand}
        self.solver = ipopt_solver("viability", self._nlp, self._solver_options, compiled=self.compiled)
        self.compiled = self.solver.library is not None
        self._warm: IpoptSolver | None = None
        self.lbg = np.concatenate(lbg)
        self.ubg = np.concatenate(ubg)
        # the boxes of the nodes (the last one: the setpoint at rest) and of the torques
        reach = o.reach(c.fall_angle)
        q_lo, q_hi = self.q_ref - reach, self.q_ref + reach
        if o.robot_limits or c.joint_limits:
            inset = o.angle_margin if c.joint_limits else 0.0  # counted limits: kept clear of them
            q_lo = np.maximum(q_lo, np.minimum(np.asarray(robot.lower, dtype=float) + inset, self.q_ref))
            q_hi = np.minimum(q_hi, np.maximum(np.asarray(robot.upper, dtype=float) - inset, self.q_ref))
        z_lo = np.tile(np.r_[q_lo, -np.full(n, o.max_rate)], (N, 1))
        z_hi = np.tile(np.r_[q_hi, np.full(n, o.max_rate)], (N, 1))
        z_lo[-1] = z_hi[-1] = np.r_[self.q_ref, np.zeros(n)]
        u_box = np.where(np.isfinite(self.tau_max), self.tau_max / self.tau_scale, UNLIMITED_TORQUE)
        u_lo, u_hi = np.tile(-u_box, (N + 1, 1)), np.tile(u_box, (N + 1, 1))
        u_lo[-1] = u_hi[-1] = self.tau_ref / self.tau_scale  # at rest at T: the steady torque
        self._z_box = (z_lo.ravel(), z_hi.ravel())  # column-major vec of Z: node after node
        self._u_box = (u_lo.ravel(), u_hi.ravel())  # node after node

    def parameters(self, objective, f_least: float, margin: float) -> np.ndarray:
        """The NLP's parameter vector: the objective's weights (of p, of the torque increments, of the
        deviation from the steady torque), the least f_y [N] and the CoP's margin [m], with this robot's,
        setpoint's and push's data."""
        return self._par_fields.pack(self._values | {"objective": objective, "f_least": f_least, "margin": margin})

    # ------------------------------------------------------------------ guesses
    def guess_from_samples(self, push: float, t, x, tau) -> np.ndarray:
        """The NLP's variables from a sampled trajectory (a strategy's rollout, or another solve).

        Parameters
        ----------
        push : float
            The push p [kg m/s] of the trajectory.
        t : array_like
            Sample times [s], shape (K,), increasing from 0.
        x : array_like
            States (q [rad], dq [rad/s]) at the samples, shape (K, 2n).
        tau : array_like
            Torques [N m] at the samples, shape (K, n).

        Returns
        -------
        ndarray
            The scaled variables (push, nodes 1..N, torques at nodes 0..N), the last node put at the
            setpoint at rest with its steady torque.
        """
        t, x, tau = np.asarray(t, float), np.asarray(x, float), np.asarray(tau, float)
        nodes = np.column_stack([np.interp(self.t[1:], t, x[:, i]) for i in range(2 * self.n)])
        torques = np.column_stack([np.interp(self.t, t, tau[:, i]) for i in range(self.n)])
        return self.pack(push, nodes, torques)

    def pack(self, push: float, nodes, torques) -> np.ndarray:
        """The scaled NLP variables of a push [kg m/s], nodes 1..N (N, 2n) and the torques at nodes 0..N
        [N m] (N+1, n), clipped into their boxes (the last node: the setpoint at rest, its steady torque)."""
        nodes = np.array(nodes, dtype=float).reshape(self.N, 2 * self.n)
        nodes[-1] = np.r_[self.q_ref, np.zeros(self.n)]
        z = np.clip(nodes.ravel(), *self._z_box)
        u = np.clip(np.asarray(torques, float).reshape(self.N + 1, self.n).ravel() / self.tau_scale, *self._u_box)
        return np.r_[push / self.p_scale, z, u]

    def unpack(self, w) -> tuple[float, np.ndarray, np.ndarray]:
        """(push [kg m/s], states at the nodes 0..N (N+1, 2n), torques at the nodes 0..N [N m] (N+1, n)) of the
        NLP's variables."""
        w = np.asarray(w, float).ravel()
        n, N = self.n, self.N
        p = float(w[0] * self.p_scale)
        nodes = w[1 : 1 + 2 * n * N].reshape(N, 2 * n)
        tau = w[1 + 2 * n * N :].reshape(N + 1, n) * self.tau_scale
        x0 = np.r_[self.q_ref + self.offset, np.zeros(n) if self.unit is None else self.unit * p]
        return p, np.vstack([x0, nodes]), tau

    def initial_state(self, push: float) -> np.ndarray:
        """The state right after an impulse p [kg m/s] (at rest before a pulse): q [rad], dq [rad/s], (2n,)."""
        return np.r_[self.q_ref + self.offset, np.zeros(self.n) if self.unit is None else self.unit * push]

    def defect(self, push: float, x, tau) -> float:
        """The largest continuity defect of a recovery [rad or rad/s]: each interval integrated from its
        node under the first-order hold of its end torques, versus the next node.

        Parameters
        ----------
        push : float
            The push p [kg m/s].
        x : array_like
            The states at the nodes 0..N, shape (N+1, 2n).
        tau : array_like
            The torques at the nodes 0..N [N m], shape (N+1, n).

        Returns
        -------
        float
            The largest defect [rad or rad/s].
        """
        F = push / self.duration if self.push.kind == "pulse" else 0.0
        o = self.options
        h = o.mesh / o.substeps
        W = np.column_stack([self.force_weights(k * o.mesh, h, o.substeps) for k in range(self.N)])
        tau = np.asarray(tau, dtype=float)
        ends, _ = self.interval.map(self.N)(np.asarray(x[:-1]).T, tau[:-1].T, tau[1:].T, np.full((1, self.N), F), W,
                                            0, 0, self._values["data"])
        return float(np.max(np.abs(np.asarray(ends) - np.asarray(x[1:]).T)))

    # ------------------------------------------------------------------ solves
    def _fits(self, multipliers) -> bool:
        """Whether multipliers (``lam_x``, ``lam_g``) are of this problem's shape."""
        return (np.size(multipliers[0]) == self._w.shape[0] and np.size(multipliers[1]) == self.lbg.size)

    def _warm_solver(self):
        """The solver that starts from given multipliers too: IPOPT's warm start, its barrier parameter at
        :data:`WARM_MU` (built at first use, from the same compiled library where there is one)."""
        if self._warm is None:
            self._warm = ipopt_solver("viability", self._nlp, self._solver_options | WARM_OPTIONS,
                                      compiled=self.compiled)
        return self._warm

    def _solve(self, side: int, w0, fixed: float | None, start: str, margins: tuple[float, float] | None,
               multipliers=None) -> Recovery:
        p_lo, p_hi = ((0.0, 1e6) if side > 0 else (-1e6, 0.0)) if self.signed else (-1e6, 1e6)
        o = self.options
        f_least, margin = (o.f_min, o.cop_margin) if margins is None else margins
        if fixed is not None:
            p_lo = p_hi = fixed
            par = self.parameters([0.0, 1.0, 1e-2], f_least, margin)
        else:
            par = self.parameters([-float(side), o.smoothing, 0.0], f_least, margin)
        lbx = np.r_[p_lo / self.p_scale, self._z_box[0], self._u_box[0]]
        ubx = np.r_[p_hi / self.p_scale, self._z_box[1], self._u_box[1]]
        w0 = np.clip(np.asarray(w0, float), lbx, ubx)
        t0 = time.perf_counter()
        if multipliers is not None and self._fits(multipliers):
            solver = self._warm_solver()
            sol = solver(x0=w0, lbx=lbx, ubx=ubx, lbg=self.lbg, ubg=self.ubg, p=par, lam_x0=multipliers[0],
                         lam_g0=multipliers[1])
        else:
            solver = self.solver
            sol = solver(x0=w0, lbx=lbx, ubx=ubx, lbg=self.lbg, ubg=self.ubg, p=par)
        seconds = time.perf_counter() - t0
        status, iterations = solver_status(solver)
        p, x, tau = self.unpack(sol["x"])
        ok = status in SOLVED and np.all(np.isfinite(x)) and self.defect(p, x, tau) < 1e-6
        multipliers = (np.ravel(sol["lam_x"].full()), np.ravel(sol["lam_g"].full()))
        return Recovery(side, p, self.t, x, tau, status, iterations, seconds, start, bool(ok), multipliers)

    def maximise(self, side: int, w0, start: str = "guess", margins: tuple[float, float] | None = None,
                 multipliers=None) -> Recovery:
        """The largest push of one side (``side * p`` maximised) from the guess ``w0``.

        Parameters
        ----------
        side : {+1, -1}
            +1: p+ (toward the toes); -1: p- (toward the heel).
        w0 : array_like
            The scaled variables to start from (:meth:`guess_from_samples`, :meth:`pack`).
        start : str
            A label of the start, kept in the result.
        margins : (float, float), optional
            The least f_y [N] and the CoP's distance from the RoT edges [m] (default: the options'
            ``f_min`` and ``cop_margin``).
        multipliers : (ndarray, ndarray), optional
            The multipliers of a solve of a problem of this shape (:attr:`Recovery.multipliers`, a
            neighbouring pose's): IPOPT then starts from them and ``w0`` with a small barrier parameter
            (:data:`WARM_OPTIONS`), which took 36 iterations instead of 60 at the Fig. 5 pose from the 0.75 m
            pose's solve.
            Multipliers of another shape are ignored.

        Returns
        -------
        Recovery
            The solve (``ok`` says whether it succeeded).
        """
        return self._solve(side, w0, None, start, margins, multipliers)

    def recover(self, push: float, w0, start: str = "fixed", margins: tuple[float, float] | None = None) -> Recovery:
        """A smooth recovery from the push ``push`` [kg m/s] (fixed), from the guess ``w0``.

        Parameters
        ----------
        push : float
            The push p [kg m/s] (signed).
        w0 : array_like
            The scaled variables to start from.
        start : str
            A label of the start.
        margins : (float, float), optional
            The least f_y [N] and the CoP's distance from the RoT edges [m] (default: the options').

        Returns
        -------
        Recovery
            The solve: the least torque increments (and deviation from the steady torque) among the
            admissible recoveries from that push; ``ok`` False where IPOPT found none.
        """
        return self._solve(1 if push >= 0 else -1, w0, float(push), start, margins)

    def warm(self, recovery: Recovery, push: float | None = None) -> np.ndarray:
        """The scaled variables of a solve (optionally at another push [kg m/s]), to start another from."""
        return self.pack(recovery.push if push is None else push, recovery.x[1:], recovery.tau)
