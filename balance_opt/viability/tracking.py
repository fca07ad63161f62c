"""The certificate of a viability bound: an optimal recovery tracked by a feedback law in the 1 ms plant.

The law (:class:`Tracker`) has three parts, all evaluated at every RK4 stage as the simulator's
laws are:

* during the recovery horizon T, a time-varying LQR about the reference: ``tau = tau_ff(t) - K(t) (x -
  x_ff(t))`` [N m], the reference ``(x_ff, tau_ff)`` the optimal trajectory re-integrated at the
  simulation step from each mesh node (:func:`reference`) under the transcription's first-order hold
  of the torques, both linear in t within each step (``tau_ff`` exactly the transcription's torques at
  every RK4 stage time); ``K(t)`` from the backward Riccati recursion of the RK4 step's linearisation
  along it (weights ``track_q``, ``track_dq``, ``track_r``), ending in the stabilising solution at the
  setpoint;
* from T on, the default law ``tau = Phi(q_ref) - K (x - x_ref)`` (the reference is the setpoint);
* where torque limits are set, the law's torques clipped to them; then the CoP switching of the
  paper's Fig. 3 with a strategy's adaptation (default MNP) wherever those torques' CoP leaves the
  Region of Trust (:func:`balance_opt.sim.switching.law`, with the law above as its default torques).

The closed loop is integrated by a compiled RK4 rollout (:func:`tracking_function`) that
reproduces the simulator's step (:mod:`balance_opt.sim.rollout`) with the law above and the same
augmented state, call-time parameters and physics (limits, pulses; a delay and a hold period are
refused), and judged by the same failure criteria (:meth:`Tracker.outcome`), with one addition: the
tracking law always fails where its CoP leaves the Region of Trust by more than ``cop_tol``
(``cop_left_rot``), whatever ``cop_in_rot`` says. A test checks that with the setpoint as its
reference and the default gain throughout, the rollout gives the simulator's outcomes for LQR and ATR.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np
import scipy.linalg

from balance_opt.dynamics.compiled import compile_functions
from balance_opt.dynamics.model import Model
from balance_opt.errors import ConfigError
from balance_opt.options import Criteria, Push, Settings
from balance_opt.sim import strategies
from balance_opt.sim.outcome import Outcome, Trajectory
from balance_opt.sim.plant import (
    PAPER,
    Physics,
    com_jacobian_function,
    plant_action,
    plant_function,
    point_function,
    saturate,
)
from balance_opt.sim.pushes import point_of
from balance_opt.sim.rollout import DIAGNOSTICS, NEVER, SUMMARY, Layout, summaries_after, unpack_theta
from balance_opt.sim.simulator import Simulator
from balance_opt.sim.switching import law
from balance_opt.viability.problem import Recovery, Transcription

__all__ = ["Reference", "reference", "tracking_gains", "tracking_function", "reference_rows", "Tracker"]


def reference_rows(n: int) -> int:
    """Rows of one step's column of the reference input: ``x_a`` (2n), ``x_b`` (2n), ``tau_a`` (n),
    ``tau_b`` (n), ``K`` (n x 2n, column-major) and the tracking flag (1)."""
    return 4 * n + 2 * n + 2 * n * n + 1


@dataclass(frozen=True)
class Reference:
    """A reference sampled at the simulation step over the whole horizon.

    Attributes
    ----------
    x : ndarray
        The reference state at each step's start and end, shape (steps, 2, 2n): ``x[k, 0]`` at ``t_k``,
        ``x[k, 1]`` at ``t_k + dt`` (q [rad], dq [rad/s]); the law interpolates linearly between them.
    tau : ndarray
        The feedforward torques at each step's start and end [N m], shape (steps, 2, n); the law
        interpolates linearly between them.
    K : ndarray
        The gain of each step [N m/rad | N m s/rad], shape (steps, n, 2n).
    tracking : ndarray
        1.0 for the steps of the recovery horizon (the tracking law), 0.0 after (the default law), (steps,).
    """

    x: np.ndarray
    tau: np.ndarray
    K: np.ndarray
    tracking: np.ndarray

    def columns(self) -> np.ndarray:
        """The rollout's reference input, one column per step: shape (:func:`reference_rows`, steps)."""
        steps, _, n = self.tau.shape
        K = np.transpose(self.K, (0, 2, 1)).reshape(steps, 2 * n * n)  # column-major per step
        return np.hstack([self.x[:, 0], self.x[:, 1], self.tau[:, 0], self.tau[:, 1], K, self.tracking[:, None]]).T


@lru_cache(maxsize=None)
def _step_function(n: int, signs: tuple[int, ...], external: str) -> ca.Function:
    """One RK4 step of Eq. (1) under torques linear in t from ``tau_a`` to ``tau_b`` (evaluated at each stage
    time) and a constant external force, with its Jacobians in the state and in a constant torque offset:
    ``(x, tau_a, tau_b, F, kd, P, dt) -> (x_next, A, B)``; ``external`` is ``"none"``, ``"com"`` or
    ``"point"``."""
    x = ca.SX.sym("x", 2 * n)
    tau_a = ca.SX.sym("tau_a", n)
    tau_b = ca.SX.sym("tau_b", n)
    offset = ca.SX.sym("offset", n)  # a constant torque deviation: what the feedback adds (B is along it)
    F = ca.SX.sym("F", 2)
    kd = ca.SX.sym("kd", 2)  # the point's link (0-based) and distance [m] for "point"
    P = ca.SX.sym("P", 5 * n + 1)
    dt = ca.SX.sym("dt")
    plant = plant_function(n, signs)

    def f(xs, s):
        tau = tau_a + s * (tau_b - tau_a) + offset
        q, dq = xs[:n], xs[n:]
        if external == "none":
            q_ext = ca.SX.zeros(n)
        elif external == "com":
            q_ext = ca.mtimes(com_jacobian_function(n, signs)(q, P).T, F)
        else:
            q_ext = ca.mtimes(point_function(n, signs)(q, P, kd[0], kd[1])[1].T, F)
        return ca.vertcat(dq, plant(q, dq, tau, P, q_ext, F)[0])

    k1 = f(x, 0.0)
    k2 = f(x + dt / 2 * k1, 0.5)
    k3 = f(x + dt / 2 * k2, 0.5)
    k4 = f(x + dt * k3, 1.0)
    xn = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    zero = ca.SX.zeros(n)
    outs = [ca.substitute(e, offset, zero) for e in (xn, ca.jacobian(xn, x), ca.jacobian(xn, offset))]
    return ca.Function("tracking_step", [x, tau_a, tau_b, F, kd, P, dt], outs,
                       ["x", "tau_a", "tau_b", "F", "kd", "P", "dt"], ["x_next", "A", "B"])


def _external(transcription: Transcription) -> tuple[str, np.ndarray]:
    tr = transcription
    if tr.push.kind != "pulse":
        return "none", np.zeros(2)
    where = point_of(tr.model, tr.q_ref, tr.push)
    return ("com", np.zeros(2)) if where is None else ("point", np.array([where[0], where[1]], dtype=float))


def reference(transcription: Transcription, recovery: Recovery) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                          np.ndarray]:
    """The optimal recovery re-integrated at the simulation step, interval by interval from its nodes,
    under the transcription's first-order hold of the node torques.

    Parameters
    ----------
    transcription : Transcription
        The problem the recovery solves (its mesh, push and settings).
    recovery : Recovery
        The solve.

    Returns
    -------
    x_a, x_b : ndarray
        The reference state at the start and the end of each step of the recovery horizon, shape
        (steps_T, 2n) each (q [rad], dq [rad/s]); ``x_a`` of an interval's first step is its node.
    tau : ndarray
        The torques at each step's start and end [N m], shape (steps_T, 2, n): the first-order hold of the
        node torques, so ``tau[k, 1]`` is ``tau[k + 1, 0]`` and at a node the node's torque.
    F : ndarray
        The pulse's force during each step [N], shape (steps_T, 2) (zeros for an impulse).
    """
    tr = transcription
    n, dt = tr.n, tr.settings.dt
    m = int(round(tr.options.mesh / dt))
    kind, kd = _external(tr)
    step = _step_function(n, tr.model.signs, kind)
    N = tr.N
    steps = N * m
    w = tr.force_weights(0.0, dt, steps)
    direction = np.array([np.cos(tr.push.direction), np.sin(tr.push.direction)])
    F = (recovery.push / tr.duration if tr.push.kind == "pulse" else 0.0) * w[:, None] * direction
    node_tau = np.asarray(recovery.tau, dtype=float)
    frac = np.arange(m + 1) / m  # the fractions of an interval at the steps' ends
    ramp = node_tau[:-1, None, :] + frac[None, :, None] * (node_tau[1:] - node_tau[:-1])[:, None, :]  # (N, m+1, n)
    tau = np.stack([ramp[:, :-1].reshape(steps, n), ramp[:, 1:].reshape(steps, n)], axis=1)
    x_a = np.empty((steps, 2 * n))
    x_b = np.empty((steps, 2 * n))
    # the m steps of all intervals at once: step j of every interval, from its node
    cur = np.asarray(recovery.x[:-1], dtype=float).T  # (2n, N)
    batch = step.map(N)
    idx = np.arange(N) * m
    for j in range(m):
        nxt = np.asarray(batch(cur, tau[idx + j, 0].T, tau[idx + j, 1].T, F[idx + j].T, np.tile(kd[:, None], (1, N)),
                               np.tile(tr.model.P[:, None], (1, N)), dt)[0])
        x_a[idx + j] = cur.T
        x_b[idx + j] = nxt.T
        cur = nxt
    return x_a, x_b, tau, F


def tracking_gains(transcription: Transcription, x_a, tau, F, Q, R, S_final) -> np.ndarray:
    """The time-varying LQR gains along a reference: the backward Riccati recursion of the RK4 step.

    ``K_k = (R + B_k^T S_{k+1} B_k)^-1 B_k^T S_{k+1} A_k`` and
    ``S_k = Q + A_k^T S_{k+1} (A_k - B_k K_k)`` from ``S_final``, with ``A_k``, ``B_k`` the Jacobians of
    the RK4 step of ``dt`` at ``(x_a[k], tau[k])`` (torques linear within the step, and the pulse's force)
    in the state and in a torque deviation held over the step.

    Parameters
    ----------
    transcription : Transcription
        The problem (its model, push and settings).
    x_a : ndarray
        The reference states at each step's start, shape (steps, 2n).
    tau : ndarray
        The reference torques at each step's start and end [N m], shape (steps, 2, n).
    F : ndarray
        The pulse's force [N] during each step, shape (steps, 2).
    Q, R : ndarray
        The weights [SI], shapes (2n, 2n) and (n, n).
    S_final : ndarray
        The cost-to-go at the end of the reference, shape (2n, 2n).

    Returns
    -------
    ndarray
        The gains [N m/rad | N m s/rad], shape (steps, n, 2n).
    """
    tr = transcription
    n, steps = tr.n, x_a.shape[0]
    kind, kd = _external(tr)
    fn = _step_function(n, tr.model.signs, kind).map(steps)
    _, A, B = fn(x_a.T, tau[:, 0].T, tau[:, 1].T, F.T, np.tile(kd[:, None], (1, steps)),
                 np.tile(tr.model.P[:, None], (1, steps)), tr.settings.dt)
    A = np.asarray(A).reshape(2 * n, steps, 2 * n).transpose(1, 0, 2)
    B = np.asarray(B).reshape(2 * n, steps, n).transpose(1, 0, 2)
    K = np.empty((steps, n, 2 * n))
    S = np.asarray(S_final, dtype=float)
    for k in range(steps - 1, -1, -1):
        a, b = A[k], B[k]
        sb = S @ b
        K[k] = np.linalg.solve(R + b.T @ sb, sb.T @ a)
        S = Q + a.T @ S @ (a - b @ K[k])
        S = 0.5 * (S + S.T)
    return K


def _tracking_expressions(n: int, signs: tuple[int, ...], strategy: strategies.Strategy, ph: Physics, clip: bool):
    """SX step ``(aug, theta, ref) -> (aug_next, diagnostics)`` of the tracking law: the simulator's step
    (:mod:`balance_opt.sim.rollout`, no hold, no delay) with the law's default torques from ``ref``."""
    L = Layout(n, False, ph)
    aug = ca.SX.sym("aug", L.size)
    theta = ca.SX.sym("theta", L.theta_size)
    ref = ca.SX.sym("ref", reference_rows(n))
    th = unpack_theta(theta, n, ph)
    q_ref, K, tau_ref, lo, hi, P = (th[k] for k in ("q_ref", "K", "tau_ref", "lo", "hi", "P"))
    dt, fall, window_start, cop_tol = (th[k] for k in ("dt", "fall", "window_start", "cop_tol"))
    x_a, x_b = ref[: 2 * n], ref[2 * n : 4 * n]
    tau_a, tau_b = ref[4 * n : 5 * n], ref[5 * n : 6 * n]
    K_t = ca.reshape(ref[6 * n : 6 * n + 2 * n * n], n, 2 * n)
    tracking = ref[6 * n + 2 * n * n]
    x = aug[: 2 * n]
    get = {name: aug[L.index(name)] for name in SUMMARY} | {f: aug[L.index(f)] for f, _ in L.events}
    t = get["t"]
    w_pulse = ca.fmin(ca.fmax((th["pulse_T"] - t) / dt, 0), 1) if ph.pulse != "off" else None
    act = plant_action(n, signs, ph, th, w_pulse, aug[L.index("pulse_F")] if ph.pulse != "off" else None)

    def evaluate(xs, s):
        xr = x_a + s * (x_b - x_a)
        tau_d = tau_a + s * (tau_b - tau_a) - ca.mtimes(K_t, xs - xr)
        if clip:
            tau_d = saturate(tau_d, th["tau_max"])
        return act(xs, law(strategy, n, signs, xs[:n], xs[n:], q_ref, K, tau_ref, lo, hi, P, tau_d))

    def rhs(out, xs):
        tau = out.tau
        return ca.vertcat(xs[n:], out.ddq, ca.sumsqr(tau), ca.sumsqr(tau - tau_ref))

    now = evaluate(x, 0.0)
    z0 = ca.vertcat(x, 0, 0)
    k1 = rhs(now, x)
    x2 = (z0 + dt / 2 * k1)[: 2 * n]
    k2 = rhs(evaluate(x2, 0.5), x2)
    x3 = (z0 + dt / 2 * k2)[: 2 * n]
    k3 = rhs(evaluate(x3, 0.5), x3)
    x4 = (z0 + dt * k3)[: 2 * n]
    k4 = rhs(evaluate(x4, 1.0), x4)
    dz = dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    dev = ca.mmax(ca.fabs(x[:n] - q_ref))
    fallen = ca.logic_not(dev <= fall)
    adapting = ca.logic_or(now.mode != 0, tracking > 0.5)  # the default law alone acts neither adapted nor tracking
    cop_excess = ca.fmax(now.cop - hi, lo - now.cop)
    in_window = t >= window_start - 1e-12
    new = summaries_after(get, now, t, dt, dz, dev, adapting, in_window, cop_excess, cop_tol, ph, th, x)
    extra = [new[f] for f, _ in L.events]
    if ph.pulse != "off":
        extra.append(aug[L.index("pulse_F")])
    moved = ca.vertcat(x + dz[: 2 * n], *[new[name] for name in SUMMARY], ca.fmax(aug[L.peak_tau], ca.fabs(now.tau)),
                       *extra)
    frozen = ca.SX(aug)
    frozen[L.index("t")] = t + dt
    frozen[L.index("t_fall")] = ca.fmin(get["t_fall"], t)
    aug_next = ca.if_else(fallen, frozen, moved)
    rows = {"t": t, "cop": now.cop, "cop_default": now.cop_default, "fx": now.grf[0], "fy": now.grf[1],
            "mode": now.mode, "alpha": now.alpha}
    diag = ca.vertcat(*[rows[name] for name in DIAGNOSTICS], now.tau, now.tau_default)
    both = ca.cse(ca.vertcat(aug_next, diag))
    return aug, theta, ref, both[: L.size], both[L.size :]


@lru_cache(maxsize=None)
def tracking_function(n: int, signs: tuple[int, ...], strategy: strategies.Strategy, steps: int,
                      physics: Physics = PAPER, clip: bool = False) -> ca.Function:
    """The compiled closed loop of the tracking law over ``steps`` RK4 steps.

    Parameters
    ----------
    n : int
        Links.
    signs : tuple of int
        Joint signs.
    strategy : Strategy
        The adaptation applied where the law's CoP leaves the Region of Trust.
    steps : int
        RK4 steps.
    physics : Physics
        The limits and the pulse (:class:`~balance_opt.sim.plant.Physics`; no delay).
    clip : bool
        Clip the law's torques to the torque limits ``tau_max`` of ``theta`` before the switching.

    Returns
    -------
    casadi.Function
        ``(aug0, theta, ref) -> (aug, diag)``: the augmented states after steps 1..steps (size, steps)
        and the diagnostics at each step's start (:data:`balance_opt.sim.rollout.DIAGNOSTICS`, tau, tau_default);
        ``aug0`` and ``theta`` as the simulator's (:class:`~balance_opt.sim.rollout.Layout`,
        :func:`~balance_opt.sim.rollout.theta_fields`), ``ref`` one column per step (:meth:`Reference.columns`).
    """
    if physics.delay:
        raise ConfigError("the tracking law has no delayed version; set Settings.delay to 0")
    aug, theta, ref, out, diag = _tracking_expressions(n, signs, strategy, physics, clip)
    L = Layout(n, False, physics)
    step = ca.Function("track_step", [aug, theta, ref], [out, diag])
    aug0 = ca.MX.sym("aug0", L.size)
    theta0 = ca.MX.sym("theta", L.theta_size)
    refs = ca.MX.sym("ref", reference_rows(n), steps)
    a_all, d_all = step.mapaccum("track_acc", steps)(aug0, theta0, refs)
    tag = (f"tracking_{strategy.name}_n{n}_{''.join('p' if s > 0 else 'm' for s in signs)}_{steps}"
           f"{'_' + physics.tag if physics.tag else ''}{'_clip' if clip else ''}")
    fn = ca.Function(tag, [aug0, theta0, refs], [a_all, d_all], ["aug0", "theta", "ref"], ["aug", "diag"])
    return compile_functions(tag, [fn])[tag]


class Tracker:
    """The certificate's closed loop for one robot, setpoint, push and criteria (module docstring).

    Parameters
    ----------
    model : Model
        The robot's dynamics.
    q_ref : array_like
        The setpoint [rad], shape (n,).
    strategy : str
        The adaptation where the law's CoP leaves the RoT (default ``mnp``).
    settings, criteria, push : optional
        The simulation (default ``Settings()``, a 4 s horizon at 1 ms), the failure criteria and what a
        push is, as for :class:`~balance_opt.sim.simulator.Simulator`.
    count_cop : bool or None
        Fail where the CoP leaves the RoT (``cop_left_rot``); None: as ``criteria.cop_in_rot`` says for
        the strategy (the simulator's rule). The certificate counts it always.
    clip : bool
        Clip the law's torques to the torque limits before the switching.
    allow_infeasible : bool
        As for the simulator.

    Attributes
    ----------
    sim : Simulator
        The simulator of ``strategy`` whose parameters, physics and layout the rollout shares.
    default : LQR
        The default law.

    Raises
    ------
    ConfigError
        A delay or a control period (the tracking law acts continuously, on the current state).
    """

    def __init__(self, model: Model, q_ref, strategy: str = "mnp", *, settings: Settings | None = None,
                 criteria: Criteria | None = None, push: Push | None = None, count_cop: bool | None = True,
                 clip: bool = True, allow_infeasible: bool = False):
        settings = settings or Settings()
        if settings.delay_steps or settings.hold_every:
            raise ConfigError("the tracking law acts continuously on the current state: set Settings.delay to 0 "
                              "and control_period to none")
        self.sim = Simulator(model, q_ref, strategy, settings, criteria, push=push, allow_infeasible=allow_infeasible)
        self.model = model
        self.q_ref = self.sim.q_ref
        self.default = self.sim.controller
        self.count_cop = self.sim.strategy in self.sim.criteria.cop_in_rot if count_cop is None else bool(count_cop)
        self.clip = bool(clip) and self.sim.criteria.torque_limit is not None
        self.steps = self.sim.settings.steps
        self._fn = tracking_function(model.n, model.signs, self.sim.law, self.steps, self.sim.physics, self.clip)
        self.layout = Layout(model.n, False, self.sim.physics)

    # ------------------------------------------------------------ references
    def setpoint_reference(self) -> Reference:
        """The default law over the whole horizon: the setpoint as reference, the default gain.

        Returns
        -------
        Reference
        """
        n, steps = self.model.n, self.steps
        x_ref = np.r_[self.q_ref, np.zeros(n)]
        return Reference(x=np.broadcast_to(x_ref, (steps, 2, 2 * n)).copy(),
                         tau=np.broadcast_to(self.default.tau_ref, (steps, 2, n)).copy(),
                         K=np.broadcast_to(self.default.K, (steps, n, 2 * n)).copy(), tracking=np.zeros(steps))

    def weights(self, q: float, dq: float, r: float) -> tuple[np.ndarray, np.ndarray]:
        """The tracking LQR's weights ``Q = diag(q I, dq I)`` [SI] and ``R = r I``."""
        n = self.model.n
        return np.diag(np.r_[np.full(n, q), np.full(n, dq)]), r * np.eye(n)

    def recovery_reference(self, transcription: Transcription, recovery: Recovery,
                           weights: tuple[float, float, float]) -> Reference:
        """The reference of a recovery: tracked by a time-varying LQR for its horizon, then the setpoint.

        Parameters
        ----------
        transcription : Transcription
            The problem the recovery solves (its mesh must be a multiple of this tracker's step).
        recovery : Recovery
            The solve to track.
        weights : (float, float, float)
            The tracking LQR's weights on angle, rate and torque deviations (``track_q``, ``track_dq``,
            ``track_r`` of :class:`~balance_opt.viability.options.ViabilitySearch`).

        Returns
        -------
        Reference
        """
        x_a, x_b, tau, F = reference(transcription, recovery)
        Q, R = self.weights(*weights)
        A, B = self.default.A, self.default.B
        dt = self.sim.settings.dt
        # the cost-to-go at the setpoint: the discrete Riccati solution of the RK4 step there
        Ad, Bd = _discrete(A, B, dt)
        S = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
        K = tracking_gains(transcription, x_a, tau, F, Q, R, S)
        base = self.setpoint_reference()
        k = x_a.shape[0]
        x = base.x.copy()
        x[:k, 0], x[:k, 1] = x_a, x_b
        tau_all = base.tau.copy()
        tau_all[:k] = tau
        K_all = base.K.copy()
        K_all[:k] = K
        flag = np.zeros(self.steps)
        flag[:k] = 1.0
        return Reference(x=x, tau=tau_all, K=K_all, tracking=flag)

    # ------------------------------------------------------------ the closed loop
    def run(self, push: float, ref: Reference, x0=None) -> tuple[np.ndarray, np.ndarray]:
        """The closed loop from the push ``push`` [kg m/s] (or from the state ``x0``: q [rad], dq [rad/s],
        shape (2n,), at rest for a pulse) under the reference ``ref``.

        Returns
        -------
        aug : ndarray
            The augmented states at steps 0..steps, shape (size, steps + 1).
        diag : ndarray
            The diagnostics at each step's start, shape (rows, steps).
        """
        if x0 is None:
            x0 = self.sim.initial_states([push])
            forces = self.sim.pulse_forces([push])
        else:
            x0 = np.asarray(x0, dtype=float).reshape(1, -1)
            forces = self.sim.pulse_forces([0.0])
        aug0 = self.layout.initial(x0, forces)
        aug, diag = self._fn(aug0, self.sim.theta, ref.columns())
        return np.hstack([aug0, np.asarray(aug)]), np.asarray(diag)

    def outcome(self, push: float, ref: Reference, x0=None) -> Outcome:
        """The outcome of the push ``push`` [kg m/s] (or of the state ``x0``, :meth:`run`) under the law of
        ``ref``, by the simulator's criteria.

        Returns
        -------
        Outcome
            Survived, or the earliest failure that the criteria count (``cop_left_rot`` as ``count_cop``
            says), with the run's summaries.
        """
        aug, _ = self.run(push, ref, x0)
        return self.judge(float(push), aug[:, -1])

    def trajectory(self, push: float, ref: Reference) -> Trajectory:
        """The sampled closed loop of the push ``push`` [kg m/s] under the law of ``ref``.

        Returns
        -------
        Trajectory
            Every step from t = 0 to the horizon, as :meth:`Simulator.trajectory` gives it (``strategy``
            names the law: ``tracking+<adaptation>``).
        """
        aug, diag = self.run(push, ref)
        n = self.model.n
        diag = np.hstack([diag, diag[:, -1:]])
        x = aug[: 2 * n].T
        row = {name: diag[i] for i, name in enumerate(DIAGNOSTICS)}
        k = len(DIAGNOSTICS)
        q, dq = x[:, :n], x[:, n:]
        return Trajectory(
            t=np.arange(self.steps + 1) * self.sim.settings.dt, q=q, dq=dq, tau=diag[k : k + n].T,
            tau_default=diag[k + n : k + 2 * n].T, cop=row["cop"], cop_default=row["cop_default"],
            grf=np.stack([row["fx"], row["fy"]], axis=1), com=self.model.com(q), mode=np.rint(row["mode"]).astype(int),
            alpha=row["alpha"], outcome=self.judge(float(push), aug[:, -1]), strategy=f"tracking+{self.sim.strategy}",
            q_ref=self.q_ref)

    def judge(self, push: float, a: np.ndarray) -> Outcome:
        """The outcome of a final augmented state (:class:`~balance_opt.sim.rollout.Layout`), by the criteria.

        Parameters
        ----------
        push : float
            The push [kg m/s].
        a : ndarray
            The final augmented state, shape (size,).

        Returns
        -------
        Outcome
        """
        L, c, n = self.layout, self.sim.criteria, self.model.n
        def g(name: str) -> float:
            return float(a[L.index(name)])
        events = {"fall": g("t_fall")}
        events |= {reason: g(field) for field, reason in L.events}
        if c.lift_off:
            events["lift_off"] = g("t_liftoff")
        if self.count_cop:
            events["cop_left_rot"] = g("t_cop_exit")
        if c.alpha_range:
            events[self.sim.law.invalid_reason] = g("t_invalid")
        x = a[: 2 * n]
        if not np.all(np.isfinite(x)):
            events["fall"] = min(events["fall"], self.sim.settings.horizon)
        reason, t_fail = min(events.items(), key=lambda kv: kv[1])
        t_out: float | None = t_fail
        residual = None
        if t_fail >= NEVER:
            if c.success == "final":
                dev, rate = float(np.max(np.abs(x[:n] - self.q_ref))), float(np.max(np.abs(x[n:])))
                ok = dev < c.q_tol and rate < c.dq_tol
            else:
                dev, rate = g("window_dev_max"), float(g("window_adapted") >= 0.5)
                ok = dev < c.q_tol and rate < 0.5
            reason, t_out = ("survived", None) if ok else ("not_recovered", self.sim.settings.horizon)
            residual = None if ok else (dev, rate)
        cop_min, cop_max = g("cop_min"), g("cop_max")
        last = g("t_last_switch")
        return Outcome(push=push, survived=reason == "survived", reason=reason, t_fail=t_out,
                       peak_cop=cop_max if abs(cop_max) >= abs(cop_min) else cop_min, cop_range=(cop_min, cop_max),
                       last_switch_s=None if last < 0 else last, effort=g("effort"), effort_rel=g("effort_rel"),
                       peak_tau=tuple(float(v) for v in a[L.peak_tau]), alpha_range=(g("alpha_min"), g("alpha_max")),
                       min_fy=g("fy_min"), residual=residual)


def _discrete(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The zero-order-hold discretisation of ``d/dt x = A x + B u`` over ``dt`` [s] (matrix exponential)."""
    n2, m = B.shape
    block = np.zeros((n2 + m, n2 + m))
    block[:n2, :n2], block[:n2, n2:] = A * dt, B * dt
    e = scipy.linalg.expm(block)
    return e[:n2, :n2], e[:n2, n2:]
