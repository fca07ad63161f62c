"""The compiled closed-loop rollout: fixed-step RK4 of the robot under a strategy.

One CasADi function integrates the whole horizon (``mapaccum`` over an RK4 step
whose right-hand side evaluates the strategy's law at every stage, so the
switching law acts continuously), and carries running summaries in an augmented
state: failure times, peak CoP and torques, recovery effort. It is compiled once
per chain layout (n, joint signs), strategy, step count and hold setting, and
takes the setpoint, gain, Region of Trust, robot parameters, step size and fall
angle at call time, so one library serves every pose, robot and locked model.

The call-time parameter vector ``theta`` and the augmented state are each declared once,
by name and size (:func:`theta_fields`, :meth:`Layout.fields`): :func:`pack_theta` packs
``theta`` from keywords (a missing or unknown name is an error) and the step unpacks it by
name from the same declaration. ``theta`` holds, in order: ``q_ref`` [rad] (n), ``K`` (n x 2n,
column-major), ``tau_ref`` [N m] (n), ``lo``, ``hi`` [m] (the RoT edges), ``P`` (the robot's
5n+1 parameters), ``dt`` [s], ``fall`` [rad], ``window_start`` [s], ``cop_tol`` [m], and, only where
the :class:`Physics` of the rollout asks for them: ``tau_max`` [N m] (n, torque limits), ``mu`` [-]
(friction), ``q_min``, ``q_max`` [rad] (n each, joint limits), ``pulse_T`` [s] (the pulse's duration),
``pulse_u`` (2, its unit direction) and, for a pulse at a point of the chain, ``pulse_k`` (the link,
0-based) and ``pulse_d`` [m] (the distance along it), and with a plant that differs from the law's model
(``Physics.plant``) ``P_plant`` (5n+1, the plant robot's parameters: the dynamics, ground reaction and
CoP the criteria see; the law keeps ``P``), ``rot_plant`` [m] (2, the plant's RoT, which the CoP
failure test uses; the law enforces ``lo``, ``hi``) and ``q_rest`` [rad] (n, the pose the settling window
measures from: the plant's rest pose under the law, :func:`rest_function`).

With ``Physics.noise`` the compiled function takes a third input ``noise`` (2n x steps): column k is added
to the state the law sees during step k (at its start and its RK4 stages; to the delayed state with a
delay); a single block of columns serves every run of a batch.

:class:`Physics` (compile-time, part of the compiled function's name) switches on the limits and
the pulse; with its defaults the step is exactly the one of the paper's model. The limits act at
a step's start, as the other criteria: ``t_torque`` records the first step whose torques (those the
strategy asks for) exceed a limit (``torque="fail"``; with ``"saturate"`` the plant clips them and
nothing is recorded), ``t_slip`` the first with ``|f_x| > mu f_y``, ``t_joint`` the first with a
joint outside ``[q_min, q_max]``. With a delay of ``delay`` steps the law acts on the state of
``delay`` steps before (a buffer ``x_past`` in the augmented state, oldest first, filled with the rest
state before the push) and its torques are held over each step. A pulse applies the force
``pulse_F u`` [N] (``pulse_F`` per run, in the augmented state) during ``[0, pulse_T)``, the step
from t weighted by the fraction ``clip((pulse_T - t) / dt, 0, 1)`` of it inside the pulse, so the
integrated impulse is ``pulse_F pulse_T`` at any dt (:mod:`balance_opt.sim.plant`).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace
from functools import cached_property, lru_cache

import casadi as ca
import numpy as np

from balance_opt.dynamics.compiled import compile_functions
from balance_opt.dynamics.model import parameter_count
from balance_opt.dynamics.native import column_functions
from balance_opt.sim.controllers import DEFAULT, Controller
from balance_opt.sim.plant import EVENTS, PAPER, Physics, event_active, limit_events, plant_action, pulse_force
from balance_opt.sim.strategies import Strategy
from balance_opt.sim.switching import law

__all__ = ["SUMMARY", "DIAGNOSTICS", "Fields", "Layout", "Physics", "EVENTS", "rollout_function", "theta_fields",
           "pack_theta", "unpack_theta", "NEVER", "controller_tag", "summaries_after", "rest_function"]

NEVER = 1e30  # "time" of an event that did not happen

# Summary fields of the augmented state, after x = (q, dq).
SUMMARY = (
    "t", "effort", "effort_rel", "fy_min", "alpha_min", "alpha_max",
    "t_last_switch", "mode_prev", "window_dev_max", "window_adapted", "cop_max", "cop_min",
    "t_cop_exit", "t_liftoff", "t_invalid", "t_fall",
)
_INIT = {
    "t": 0.0, "effort": 0.0, "effort_rel": 0.0, "fy_min": NEVER,
    "alpha_min": 1.0, "alpha_max": 1.0, "t_last_switch": -1.0, "mode_prev": 0.0,
    "window_dev_max": 0.0, "window_adapted": 0.0, "cop_max": -NEVER, "cop_min": NEVER, "t_cop_exit": NEVER,
    "t_liftoff": NEVER, "t_invalid": NEVER, "t_fall": NEVER,
}
# Rows of the trajectory's per-step diagnostics; then tau (n) and tau_default (n).
DIAGNOSTICS = ("t", "cop", "cop_default", "fx", "fy", "mode", "alpha")


@dataclass(frozen=True)
class Fields:
    """An ordered declaration of named segments ``((name, size), ...)`` of a flat vector."""

    items: tuple[tuple[str, int], ...]

    @cached_property
    def size(self) -> int:
        return sum(k for _, k in self.items)

    @cached_property
    def _segments(self) -> dict[str, slice]:
        segments: dict[str, slice] = {}
        start = 0
        for field, k in self.items:
            segments.setdefault(field, slice(start, start + k))
            start += k
        return segments

    def slice(self, name: str) -> slice:
        """The segment of ``name`` (a KeyError for an undeclared name)."""
        try:
            return self._segments[name]  # looked up on every call of the hot loops: kept, not searched
        except KeyError:
            raise KeyError(f"no field {name!r}; declared: {', '.join(f for f, _ in self.items)}") from None

    def pack(self, values: dict) -> np.ndarray:
        """The flat vector of ``values`` (one entry per declared name, each of its declared size)."""
        names = [f for f, _ in self.items]
        missing, unknown = set(names) - set(values), set(values) - set(names)
        if missing or unknown:
            raise TypeError(f"pack needs exactly the fields {', '.join(names)}; missing: "
                            f"{', '.join(sorted(missing)) or '-'}, unknown: {', '.join(sorted(unknown)) or '-'}")
        parts = []
        for name, k in self.items:
            v = np.ravel(np.asarray(values[name], dtype=float))
            if v.size != k:
                raise ValueError(f"field {name!r} has {v.size} values, declared {k}")
            parts.append(v)
        return np.concatenate(parts) if parts else np.zeros(0)

    def unpack(self, vector) -> dict:
        """``{name: segment}`` of a flat vector (numpy or CasADi) of this declaration's size."""
        return {name: vector[self.slice(name)] for name, _ in self.items}


def theta_fields(n: int, physics: Physics = PAPER) -> Fields:
    """The declaration of the call-time parameter vector of an n-link chain (module docstring)."""
    extra = []
    if physics.torque != "off":
        extra.append(("tau_max", n))
    if physics.slip:
        extra.append(("mu", 1))
    if physics.joints:
        extra += [("q_min", n), ("q_max", n)]
    if physics.pulse != "off":
        extra += [("pulse_T", 1), ("pulse_u", 2)]
    if physics.pulse == "point":
        extra += [("pulse_k", 1), ("pulse_d", 1)]
    if physics.plant:
        extra += [("P_plant", parameter_count(n)), ("rot_plant", 2), ("q_rest", n)]
    return Fields((("q_ref", n), ("K", 2 * n * n), ("tau_ref", n), ("lo", 1), ("hi", 1),
                   ("P", parameter_count(n)), ("dt", 1), ("fall", 1), ("window_start", 1), ("cop_tol", 1),
                   *extra))


@dataclass(frozen=True)
class Layout:
    """The augmented state of an n-link chain, declared by name: x = (q, dq) (2n), the
    :data:`SUMMARY` scalars, ``peak_tau`` (n), with a hold ``held_tau`` (n), and what the
    :class:`Physics` adds: the event times of :data:`EVENTS`, ``x_past`` (2n per step of delay)
    and ``pulse_F`` [N] (the pulse's force)."""

    n: int
    hold: bool
    physics: Physics = PAPER

    @cached_property
    def fields(self) -> Fields:
        n, ph = self.n, self.physics
        extra = [(field, 1) for attr, field, _ in EVENTS if event_active(ph, attr)]
        if ph.delay:
            extra.append(("x_past", 2 * n * ph.delay))
        if ph.pulse != "off":
            extra.append(("pulse_F", 1))
        return Fields((("x", 2 * n), *((name, 1) for name in SUMMARY), ("peak_tau", n),
                       ("held_tau", n if self.hold else 0), *extra))

    @property
    def events(self) -> tuple[tuple[str, str], ...]:
        """((summary field, failure reason), ...) of the limits this layout records."""
        return tuple((field, reason) for attr, field, reason in EVENTS if event_active(self.physics, attr))

    @property
    def nx(self) -> int:
        return 2 * self.n

    @cached_property
    def _starts(self) -> dict[str, int]:
        starts, at = {}, 0
        for name, k in self.fields.items:
            starts[name] = at
            at += k
        return starts

    def index(self, name: str) -> int:
        """The row of ``name``'s (first) entry (a KeyError for an undeclared name)."""
        try:
            return self._starts[name]
        except KeyError:
            return self.fields.slice(name).start  # raises, naming the declared fields

    @cached_property
    def peak_tau(self) -> slice:
        return self.fields.slice("peak_tau")

    @cached_property
    def held_tau(self) -> slice:
        return self.fields.slice("held_tau")

    @cached_property
    def size(self) -> int:
        return self.fields.size

    @property
    def theta_size(self) -> int:
        return theta_fields(self.n, self.physics).size

    @cached_property
    def initial_column(self) -> np.ndarray:
        """The augmented state's initial values but x (zeros there), (size, 1)."""
        col = np.zeros((self.size, 1))
        for name, value in _INIT.items():
            col[self.index(name)] = value
        for field, _ in self.events:
            col[self.index(field)] = NEVER
        col.setflags(write=False)  # kept: every batch's initial columns are copies of it
        return col

    def initial(self, x0: np.ndarray, pulse_force=None) -> np.ndarray:
        """Augmented initial states for a batch of x0 of shape (B, 2n): (size, B); with a pulse,
        ``pulse_force`` [N] (B) is each run's force. A delay's buffer holds the rest state (q0, 0)."""
        aug = np.repeat(self.initial_column, x0.shape[0], axis=1)
        self.fill(aug, x0, pulse_force)
        return aug

    def fill(self, aug: np.ndarray, x0: np.ndarray, pulse_force=None) -> None:
        """Write a batch's x0 (B, 2n), its delay buffer and its pulse forces into the initial columns ``aug``
        (at least this layout's rows, B columns), in place (see :meth:`initial`)."""
        B = x0.shape[0]
        aug[: self.nx] = x0.T
        if self.physics.delay:
            rest = np.hstack([x0[:, : self.n], np.zeros((B, self.n))])
            aug[self.fields.slice("x_past")] = np.tile(rest, (1, self.physics.delay)).T
        if self.physics.pulse != "off":
            if pulse_force is None:
                raise TypeError("a layout with a pulse needs each run's pulse_force [N]")
            aug[self.index("pulse_F")] = np.broadcast_to(np.asarray(pulse_force, dtype=float), (B,))


def pack_theta(*, q_ref, K, rot, physics: Physics = PAPER, **rest) -> np.ndarray:
    """The call-time parameter vector from its fields by name (:func:`theta_fields` of ``physics``):
    ``K`` as an (n, 2n) gain matrix, ``rot`` = (lo, hi) [m]; every other field under its own name."""
    K = np.asarray(K, dtype=float)
    lo, hi = np.ravel(np.asarray(rot, dtype=float))  # the two RoT edges
    values = {"q_ref": q_ref, "K": K.ravel(order="F"), "lo": lo, "hi": hi, **rest}
    return theta_fields(np.size(q_ref), physics).pack(values)


def unpack_theta(theta, n: int, physics: Physics = PAPER) -> dict:
    """``{name: segment}`` of a (symbolic or numeric) parameter vector, ``K`` reshaped to (n, 2n)."""
    out = theta_fields(n, physics).unpack(theta)
    out["K"] = ca.reshape(out["K"], n, 2 * n) if isinstance(theta, (ca.SX, ca.MX, ca.DM)) \
        else np.reshape(out["K"], (n, 2 * n), order="F")
    return out


def _step_expressions(n: int, signs: tuple[int, ...], strategy: Strategy, hold_every: int,
                      ph: Physics = PAPER, controller: Controller = DEFAULT):
    """SX step function aug -> (aug_next, diagnostics at the step's start); with noise also its input."""
    L = Layout(n, hold_every > 0, ph)
    aug = ca.SX.sym("aug", L.size)
    theta = ca.SX.sym("theta", L.theta_size)
    noise = ca.SX.sym("noise", 2 * n) if ph.noise else None
    th = unpack_theta(theta, n, ph)
    q_ref, K, tau_ref, lo, hi, P = (th[k] for k in ("q_ref", "K", "tau_ref", "lo", "hi", "P"))
    dt, fall, window_start, cop_tol = (th[k] for k in ("dt", "fall", "window_start", "cop_tol"))
    x = aug[: 2 * n]
    get = {name: aug[L.index(name)] for name in SUMMARY} | {f: aug[L.index(f)] for f, _ in L.events}
    t = get["t"]
    past = aug[L.fields.slice("x_past")] if ph.delay else None
    sensed = past[: 2 * n] if past is not None else x  # the state the law acts on
    w_pulse = ca.fmin(ca.fmax((th["pulse_T"] - t) / dt, 0), 1) if ph.pulse != "off" else None
    pulse_F = aug[L.index("pulse_F")] if ph.pulse != "off" else None
    act = plant_action(n, signs, ph, th, w_pulse, pulse_F)

    def evaluate(xs, tau_default=None):
        if noise is not None:
            xs = xs + noise
        # the pulse's force in the law's model (Push.law_sees_force), with the law's parameters P
        external = pulse_force(n, signs, ph, th, xs[:n], P, w_pulse, pulse_F) if ph.seen else None
        return law(strategy, n, signs, xs[:n], xs[n:], q_ref, K, tau_ref, lo, hi, P, tau_default, controller,
                   external)

    ordered = evaluate(sensed)
    if L.hold:
        # zero-order hold of the default torques: refresh every ``hold_every`` steps
        step_index = ca.floor(t / dt + 0.5)
        refresh = ca.fmod(step_index, hold_every) < 0.5
        held_default = ca.if_else(refresh, ordered.tau_default, aug[L.held_tau])
        ordered = evaluate(sensed, held_default)
    now = act(x, ordered)

    def rhs(xs, out):
        tau = out.tau
        return ca.vertcat(xs[n:], out.ddq, ca.sumsqr(tau), ca.sumsqr(tau - tau_ref))

    def stage(xs):
        if ph.delay:  # the law's torques of the delayed state, held over the step
            return rhs(xs, act(xs, ordered))
        return rhs(xs, act(xs, evaluate(xs, held_default if L.hold else None)))

    z0 = ca.vertcat(x, 0, 0)
    k1 = rhs(x, now)
    k2 = stage((z0 + dt / 2 * k1)[: 2 * n])
    k3 = stage((z0 + dt / 2 * k2)[: 2 * n])
    k4 = stage((z0 + dt * k3)[: 2 * n])
    dz = dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    dev = ca.mmax(ca.fabs(x[:n] - q_ref))
    # a NaN dev counts as fallen; a NaN angle need not make dev NaN (mmax skips it), so the Simulator
    # refuses non-finite states itself
    fallen = ca.logic_not(dev <= fall)
    adapting = now.mode != 0
    # the CoP failure test: the plant's own RoT with a plant (the law enforces the nominal [lo, hi])
    lo_true, hi_true = (th["rot_plant"][0], th["rot_plant"][1]) if ph.plant else (lo, hi)
    cop_excess = ca.fmax(now.cop - hi_true, lo_true - now.cop)
    in_window = t >= window_start - 1e-12
    # the settling test's deviation: from the plant's rest pose, which differs from q_ref only with a plant
    settle_dev = ca.mmax(ca.fabs(x[:n] - th["q_rest"])) if ph.plant else dev

    new = summaries_after(get, now, t, dt, dz, settle_dev, adapting, in_window, cop_excess, cop_tol, ph, th, x)

    extra = [new[f] for f, _ in L.events]
    if past is not None:  # ph.delay
        extra.append(ca.vertcat(past[2 * n :], x))  # drop the oldest sample, append x_k
    if ph.pulse != "off":
        extra.append(aug[L.index("pulse_F")])
    moved = ca.vertcat(
        x + dz[: 2 * n],
        *[new[name] for name in SUMMARY],
        ca.fmax(aug[L.peak_tau], ca.fabs(now.tau)),
        *( [held_default] if L.hold else [] ),
        *extra,
    )
    # A fallen (or non-finite) robot is frozen where it fell; only the clock runs on.
    frozen = ca.SX(aug)
    frozen[L.index("t")] = t + dt
    frozen[L.index("t_fall")] = ca.fmin(get["t_fall"], t)
    aug_next = ca.if_else(fallen, frozen, moved)

    rows = {"t": t, "cop": now.cop, "cop_default": now.cop_default, "fx": now.grf[0], "fy": now.grf[1],
            "mode": now.mode, "alpha": now.alpha}
    diag = ca.vertcat(*[rows[name] for name in DIAGNOSTICS], now.tau, now.tau_default)
    both = ca.cse(ca.vertcat(aug_next, diag))
    return aug, theta, both[: L.size], both[L.size :], noise


def controller_tag(controller: Controller) -> str:
    """The part of a compiled function's name that tells its controller: '' for the default (LQR), so that
    the default's functions keep their names; else ``_c<name>_<hash of its parameters>``."""
    if controller == DEFAULT:
        return ""
    return f"_c{controller.name}_{hashlib.sha256(repr(controller).encode()).hexdigest()[:8]}"


@lru_cache(maxsize=None)
def rollout_function(n: int, signs: tuple[int, ...], strategy: Strategy, steps: int, hold_every: int = 0,
                     trajectory: bool = False, physics: Physics = PAPER, controller: Controller = DEFAULT):
    """(Layout, compiled function) integrating ``steps`` steps: ``summary(aug0, theta) -> aug_N``,
    or with ``trajectory`` ``(aug0, theta) -> (aug_1..N, diag_0..N-1)``; with ``physics.noise`` each takes a
    third input ``noise`` (2n x steps). Each is generated
    and compiled only when first asked for; ``physics`` adds limits, a delay, a pulse or model error;
    ``controller`` gives the default torques (one function per strategy and controller). The summary is
    called column by column on numpy arrays (:func:`~balance_opt.dynamics.native.column_functions`), the
    trajectory is a ``casadi.Function``."""
    L = Layout(n, hold_every > 0, physics)
    aug, theta, step_out, diag, noise = _step_expressions(n, signs, strategy, hold_every, physics, controller)
    params = hashlib.sha256(repr(strategy).encode()).hexdigest()[:8]
    tag = f"{strategy.name}_{params}{controller_tag(controller)}_n{n}_{''.join('p' if s > 0 else 'm' for s in signs)}"
    tag += f"_{steps}_h{hold_every}"
    if physics.tag:
        tag += f"_{physics.tag}"
    aug0 = ca.MX.sym("aug0", L.size)
    theta0 = ca.MX.sym("theta", L.theta_size)
    ins, outs, names = [aug, theta], [aug0, theta0], ["aug0", "theta"]
    if noise is not None:
        ins.append(noise)
        outs.append(ca.MX.sym("noise", 2 * n, steps))
        names.append("noise")
    if trajectory:
        step = ca.Function("traj_step", ins, [step_out, diag])
        a_all, d_all = step.mapaccum("traj_acc", steps)(*outs)
        fn = ca.Function(f"trajectory_{tag}", outs, [a_all, d_all], names, ["aug", "diag"])
    else:
        step = ca.Function("summary_step", ins, [step_out])
        fn = ca.Function(f"summary_{tag}", outs, [step.fold(steps)(*outs)], names, ["augN"])
    if trajectory:
        return L, compile_functions(fn.name(), [fn])[fn.name()]
    return L, column_functions(fn.name(), [fn])[fn.name()]


@lru_cache(maxsize=None)
def rest_function(n: int, signs: tuple[int, ...], strategy: Strategy, physics: Physics = PAPER,
                  controller: Controller = DEFAULT) -> ca.Function:
    """``(q, theta) -> (ddq, d ddq / dq)``: the plant's joint accelerations [rad/s^2] at rest (dq = 0), under the
    switching law of ``strategy`` on ``controller`` with the call-time parameters ``theta`` (of ``physics``),
    after any pulse, and their Jacobian. A zero is the closed loop's *rest pose*: where the law's torques
    hold the plant still (at the setpoint without model error; elsewhere when the plant's masses or lengths
    differ from the model the law was designed on)."""
    q = ca.SX.sym("q", n)
    theta = ca.SX.sym("theta", theta_fields(n, physics).size)
    th = unpack_theta(theta, n, physics)
    zero = ca.SX.zeros(n)
    out = law(strategy, n, signs, q, zero, th["q_ref"], th["K"], th["tau_ref"], th["lo"], th["hi"], th["P"],
              None, controller)
    # at rest the delayed and held states equal the state, the pulse has ended and the law sees no noise
    still = replace(physics, delay=0, pulse="off", seen=False, noise=False)
    ddq = plant_action(n, signs, still, th, None, None)(ca.vertcat(q, zero), out).ddq
    return ca.Function("rest", [q, theta], [ddq, ca.jacobian(ddq, q)], ["q", "theta"], ["ddq", "jacobian"])


def summaries_after(get: dict, now, t, dt, dz, dev, adapting, in_window, cop_excess, cop_tol, ph, th, x) -> dict:
    """The running summaries after one RK4 step (symbolic): the augmented state's fields by name.

    Parameters
    ----------
    get : dict
        The fields before the step (name -> CasADi expression: ``t`` [s], ``effort`` [N^2 m^2 s], ...).
    now
        The law's outputs at the step's start (``tau``, ``grf`` [N], ``cop`` [m], ``mode``, ``alpha``, ``valid``).
    t, dt
        The step's start and length [s].
    dz
        The step's increment of (x, int |tau|^2, int |tau - tau_ref|^2): its entries 2n and 2n + 1 the efforts.
    dev
        The settling test's deviation at the step's start [rad]: max |q - q_ref| (max |q - q_rest| with a
        plant that rests elsewhere).
    adapting, in_window
        Whether the law adapts (or otherwise counts as not the default law) and whether t lies in the
        settling window.
    cop_excess, cop_tol
        How far the CoP lies outside the RoT [m] (> 0 outside) and the tolerance of that event [m].
    ph, th, x
        The physics, the parameters and the state, for the limit events (:func:`limit_events`).

    Returns
    -------
    dict
        Every field after the step; ``t_fall`` is left as it was (the caller freezes a fall).
    """
    n = x.shape[0] // 2
    new = dict(get)
    new["t"] = t + dt
    new["effort"] = get["effort"] + dz[2 * n]
    new["effort_rel"] = get["effort_rel"] + dz[2 * n + 1]
    new["fy_min"] = ca.fmin(get["fy_min"], now.grf[1])
    new["alpha_min"] = ca.fmin(get["alpha_min"], now.alpha)
    new["alpha_max"] = ca.fmax(get["alpha_max"], now.alpha)
    new["t_last_switch"] = ca.if_else(now.mode != get["mode_prev"], t, get["t_last_switch"])
    new["mode_prev"] = now.mode
    new["window_dev_max"] = ca.if_else(in_window, ca.fmax(get["window_dev_max"], dev), get["window_dev_max"])
    new["window_adapted"] = ca.if_else(ca.logic_and(in_window, adapting), 1, get["window_adapted"])
    new["cop_max"] = ca.fmax(get["cop_max"], now.cop)
    new["cop_min"] = ca.fmin(get["cop_min"], now.cop)
    new["t_cop_exit"] = ca.fmin(get["t_cop_exit"], ca.if_else(cop_excess > cop_tol, t, NEVER))
    new["t_liftoff"] = ca.fmin(get["t_liftoff"], ca.if_else(now.grf[1] <= 0, t, NEVER))
    new["t_invalid"] = ca.fmin(get["t_invalid"], ca.if_else(now.valid, NEVER, t))
    new["t_fall"] = get["t_fall"]
    new |= limit_events(ph, th, x, now, t, get, NEVER)
    return new
