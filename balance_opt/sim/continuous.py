"""The compiled closed loop of the continuous-time model: error-controlled Dormand-Prince 5(4) steps
with every failure criterion checked on the dense output and located there.

One CasADi function runs a fixed number of *trial* steps (``fold``) of the embedded Runge-Kutta pair
of Dormand and Prince (order 5 with an order-4 error estimate and its order-4 continuous extension);
each trial is accepted or rejected and the next step size chosen inside the function
(``if_else``), so Python only calls it again, chunk after chunk, until every run is done. A run is done
at the horizon or at the first failure that counts; a done run is frozen, its remaining trials a
branch not taken (``Function.conditional``), in blocks of :data:`BLOCK` trials skipped whole (a frozen
trial still passes the state through its branch), so that they cost next to nothing. The failures'
location (:func:`locate_function`) is a second call, made where the times are asked for
(``Simulator.run``), not where only survival is (``Simulator.survives``).

The step
--------
* Error control: ``err = || (x5 - x4) / (atol + rtol max(|x|, |x5|)) ||_rms`` over the state x = (q, dq)
  [rad, rad/s]; accepted when ``err <= 1``; the next step ``h * clip(0.9 err^(-1/5), 0.2, 5)`` (no growth
  after a rejection), at most ``h_max`` [s].
* Instants a step never straddles: the horizon, the start of the settling window, the end of a force
  pulse (the force is on during ``[0, pulse_T)``: constant over every step before its end, off after)
  and every instant ``k T_c`` of a zero-order hold (the default torques are taken from the state at
  ``k T_c`` and held until the next instant; the switching law acts on them continuously). A step that
  would end within 10 % of its size before such an instant ends on it; one that would end within two
  steps of it halves the distance; a step that ends on an instant ends exactly there.
* The switching law's kinks (the default CoP crossing a RoT edge: the torques are continuous there, their
  derivative is not): a trial step whose samples change mode is rejected unless it is at most ``h_switch``
  [s] long, and retried ending at the first sample past the switch (at most half as long, at least
  ``h_switch``), so that the switch is bracketed to within ``h_switch`` and the criteria are sampled
  every ``h_switch / 4`` about it (a criterion's peak at a kink, a torque's at the start of an
  adaptation, is seen there); the error control rejects what the kink leaves of the error.
  A non-finite trial state is accepted so that the criteria see it (a fall); so is a step of ``h_min``
  [s] whatever its error (where the law jumps or slides along a switch no step meets the tolerance).
* Criteria: every failure criterion of :mod:`balance_opt.sim.rollout` (fall, CoP outside the RoT
  beyond ``cop_tol``, ``f_y <= 0``, an invalid adaptation, the limits) is evaluated as a margin (> 0:
  failed) at five points of each accepted step, ``theta = 0, 1/4, 1/2, 3/4, 1`` of the dense output,
  and once more at the peak of the parabola through the three samples about each continuous margin's
  largest sample (the first margin whose parabola, not its samples, exceeds 0): an excursion shorter
  than the sample spacing is caught where that parabola sees it. The running summaries (peak CoP and
  torques, f_y, alpha, switches, the settling window) are taken at the same samples.
* What is not evaluated twice. First same as last: a step's first stage and its samples at ``theta = 0``
  are the last accepted step's at ``theta = 1`` (the same state, law and inputs), kept in the augmented
  state (``k1``, ``m0``) rather than evaluated again; a run is *primed* (its derivative, its criteria's
  margins and its summaries evaluated, for the next trial step to take as its start) at its start and,
  with a hold or a pulse, after every step that lands on an instant (the held torques or the pulse may
  change there). The parabola's peak is evaluated only in the rare accepted step where a peak was chosen
  (a branch, ``Function.conditional``). Both leave every verdict, failure time, summary and state as they
  were (the same expressions at the same points): about 10 % less work per trial step.
* Events: a step at whose samples a failure that counts (``counts`` of :func:`control_fields`) holds
  ends the run; its start state, time, size and the first failing sample are kept, and
  :func:`locate_function` then bisects the dense output of that step (30 halvings) for the first
  instant where one holds: the reported time of each failure true there (a failure that does not
  count is only recorded at its first sample).
* Success at the horizon: the step before the horizon ends exactly on it, so the final-state test
  (``success="final"``) reads the state at the horizon; the settling window (``success="window"``)
  starts at a step end and its deviation and adaptation are taken at the samples inside it.

The augmented state is that of :class:`~balance_opt.sim.rollout.Layout` (so the simulator reads
outcomes alike) followed by the integrator's own fields (:meth:`ContinuousLayout.fields`).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import cached_property, lru_cache

import casadi as ca
import numpy as np

from balance_opt.dynamics.native import CasadiColumns, ColumnFunction, column_functions
from balance_opt.sim.controllers import DEFAULT, Controller
from balance_opt.sim.plant import PAPER, Physics, plant_action
from balance_opt.sim.rollout import NEVER, Fields, Layout, controller_tag, unpack_theta
from balance_opt.sim.strategies import Strategy
from balance_opt.sim.switching import default_torques, law

__all__ = ["Tolerances", "ContinuousLayout", "CRITERIA", "control_fields", "continuous_function",
           "locate_function", "TRIALS_PER_CALL", "BLOCK", "BISECTIONS"]

TRIALS_PER_CALL = 128  # trial steps (and primings) per call of the compiled function, a multiple of BLOCK
BLOCK = 16  # trial steps per block of a call, a block skipped as a whole by a done run
BISECTIONS = 30  # halvings of the failing step when an event is located (2^-30 of a step)
SAMPLES = (0.25, 0.5, 0.75)  # interior points of each step where the criteria are evaluated

# The failure criteria in the order of the ``counts`` mask: (summary field, whether its margin is continuous)
CRITERIA = (("t_fall", True), ("t_cop_exit", True), ("t_liftoff", True), ("t_invalid", False),
            ("t_torque", True), ("t_slip", True), ("t_joint", True))

# Dormand-Prince 5(4): nodes, stage coefficients, the order-5 weights, the error weights (order 5 minus
# order 4, seven stages) and the coefficients of the order-4 continuous extension (Hairer, Norsett, Wanner)
_C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0)
_A = ((), (1 / 5,), (3 / 40, 9 / 40), (44 / 45, -56 / 15, 32 / 9),
      (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
      (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656))
_B = (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)
_E = (-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40)
_P = ((1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432),
      (0.0, 0.0, 0.0, 0.0),
      (0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799),
      (0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072),
      (0.0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632),
      (0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844),
      (0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423))


@dataclass(frozen=True)
class Tolerances:
    """The error control of the continuous-time integration.

    Parameters
    ----------
    rtol : float
        Relative tolerance of the local error [-].
    atol : float
        Absolute tolerance of the local error [rad, rad/s].
    h_max : float
        The largest step [s].
    h0 : float
        The first trial step [s].
    h_switch : float
        The longest step across which the switching law changes its mode [s] (a longer one is rejected).
    h_min : float
        The shortest step [s]: a step this short is accepted whatever its error estimate (where the law
        jumps, e.g. between the toe and the heel edge while the default law's f_y <= 0, or slides along a
        switch, no step meets the tolerance).
    """

    rtol: float = 1e-8
    atol: float = 1e-8
    h_max: float = 0.2
    h0: float = 1e-3
    h_switch: float = 5e-4
    h_min: float = 1e-5


def control_fields() -> Fields:
    """The declaration of the integrator's call-time vector ``ctrl``: ``rtol``, ``atol`` (:class:`Tolerances`),
    ``h_max``, ``h0``, ``h_switch``, ``h_min`` [s], ``horizon`` [s], ``period`` [s] (of a zero-order hold; 0:
    none) and ``counts`` (one 0/1 per entry of :data:`CRITERIA`: whether that failure ends the run)."""
    return Fields((("rtol", 1), ("atol", 1), ("h_max", 1), ("h0", 1), ("h_switch", 1), ("h_min", 1), ("horizon", 1),
                   ("period", 1),
                   ("counts", len(CRITERIA))))


@dataclass(frozen=True)
class ContinuousLayout:
    """The augmented state of the continuous-time integration: the fields of :class:`Layout` (same
    order, same meaning), then ``h`` [s] (the next trial step), ``done`` (0/1), ``accepted`` and
    ``rejected`` (trial steps so far), and of the step where a failure was seen: ``x_ev`` (its start
    state), ``t_ev`` [s], ``h_ev`` [s] and ``theta_ev`` (its first failing sample, a fraction of the step);
    then what the next trial step reuses of the last one (first same as last): ``primed`` (0/1: the rest is
    that of the current state), ``k1`` (the derivative of x and of the two effort integrands there, 2n + 2)
    and ``m0`` (the active criteria's margins there, :attr:`criteria`)."""

    n: int
    hold: bool
    physics: Physics = PAPER

    @cached_property
    def base(self) -> Layout:
        """The layout of the fixed-step rollout that this one extends."""
        return Layout(self.n, self.hold, self.physics)

    @cached_property
    def criteria(self) -> tuple[tuple[int, str], ...]:
        """((position in :data:`CRITERIA`, summary field), ...) of the criteria this layout records."""
        names = {name for name, _ in self.base.fields.items}
        return tuple((i, field) for i, (field, _) in enumerate(CRITERIA) if field in names)

    @cached_property
    def fields(self) -> Fields:
        return Fields((*self.base.fields.items, ("h", 1), ("done", 1), ("accepted", 1), ("rejected", 1),
                       ("x_ev", 2 * self.n), ("t_ev", 1), ("h_ev", 1), ("theta_ev", 1),
                       ("primed", 1), ("k1", 2 * self.n + 2), ("m0", len(self.criteria))))

    @cached_property
    def size(self) -> int:
        return self.fields.size

    @cached_property
    def _starts(self) -> dict[str, int]:
        return {name: self.fields.slice(name).start for name, _ in self.fields.items}

    def index(self, name: str) -> int:
        """The row of ``name``'s (first) entry (a KeyError for an undeclared name)."""
        try:
            return self._starts[name]
        except KeyError:
            return self.fields.slice(name).start  # raises, naming the declared fields

    @cached_property
    def _initial_column(self) -> np.ndarray:
        """The augmented state's initial values but x, x_ev and h (zeros there), (size, 1)."""
        col = np.zeros((self.size, 1))
        col[: self.base.size] = self.base.initial_column
        col[self.index("theta_ev")] = 1.0
        col.setflags(write=False)  # kept: every batch's initial columns are copies of it
        return col

    def initial(self, x0: np.ndarray, h0: float, pulse_force=None) -> np.ndarray:
        """Augmented initial states (size, B) of a batch of x0 (B, 2n) with first trial step ``h0`` [s]."""
        aug = np.repeat(self._initial_column, x0.shape[0], axis=1)
        self.base.fill(aug, x0, pulse_force)
        aug[self.index("h")] = h0
        aug[self.fields.slice("x_ev")] = x0.T
        return aug


def _dense(x, h, ks, theta: float | ca.SX):
    """The order-4 continuous extension at fraction ``theta`` of the step of size h from x."""
    powers = [theta, theta ** 2, theta ** 3, theta ** 4]
    out = x
    for k, row in zip(ks, _P):
        w = sum(c * p for c, p in zip(row, powers))
        if not (isinstance(w, float) and w == 0.0):
            out = out + h * w * k
    return out


class _Builder:
    """The SX pieces shared by the trial step and the locator of one chain layout, strategy and physics."""

    def __init__(self, n: int, signs: tuple[int, ...], strategy: Strategy, hold: bool, ph: Physics,
                 controller: Controller = DEFAULT):
        if ph.delay:
            raise ValueError("the continuous-time integration has no delayed law")
        self.n, self.signs, self.strategy, self.hold, self.ph = n, signs, strategy, hold, ph
        self.controller = controller
        self.L = ContinuousLayout(n, hold, ph)
        self.aug = ca.SX.sym("aug", self.L.size)
        self.theta = ca.SX.sym("theta", self.L.base.theta_size)
        self.ctrl = ca.SX.sym("ctrl", control_fields().size)
        self.th = unpack_theta(self.theta, n, ph)
        self.c = control_fields().unpack(self.ctrl)
        self.get = {name: self.aug[self.L.index(name)] for name, size in self.L.fields.items if size == 1}
        self.active = list(self.L.criteria)

    def context(self, t, x, held):
        """The step's piecewise-constant inputs at its start t: the held default torques and the pulse."""
        th = self.th
        refresh = None
        if self.hold:
            period = self.c["period"]
            refresh = ca.fabs(t / period - ca.floor(t / period + 0.5)) < 1e-9
            tau_d = default_torques(self.controller, self.n, self.signs, x[: self.n], x[self.n :], th["q_ref"],
                                    th["K"], th["tau_ref"], th["lo"], th["hi"], th["P"])
            held = ca.if_else(refresh, tau_d, held)
        w = None
        if self.ph.pulse != "off":
            w = ca.if_else(t < th["pulse_T"], 1, 0)
        pulse_F = self.get["pulse_F"] if self.ph.pulse != "off" else None
        act = plant_action(self.n, self.signs, self.ph, th, w, pulse_F)
        return held, act

    def evaluate(self, xs, held, act):
        """(rhs of x and the two effort integrands, law outputs as the plant turns them) in state xs."""
        n, th = self.n, self.th
        out = law(self.strategy, n, self.signs, xs[:n], xs[n:], th["q_ref"], th["K"], th["tau_ref"], th["lo"],
                  th["hi"], th["P"], held if self.hold else None, self.controller)
        out = act(xs, out)
        rhs = ca.vertcat(xs[n:], out.ddq, ca.sumsqr(out.tau), ca.sumsqr(out.tau - th["tau_ref"]))
        return rhs, out

    def margins(self, xs, out) -> list:
        """Each active criterion's margin (> 0: failed), in the order of :data:`CRITERIA`."""
        n, th, ph = self.n, self.th, self.ph
        dev = ca.mmax(ca.fabs(xs[:n] - th["q_ref"]))
        upright = ca.logic_and(dev <= th["fall"], ca.sumsqr(xs) < ca.inf)  # a non-finite state has fallen
        values = {
            "t_fall": ca.if_else(upright, dev - th["fall"], ca.fmax(dev - th["fall"], 1e-300)),
            "t_cop_exit": ca.fmax(out.cop - th["hi"], th["lo"] - out.cop) - th["cop_tol"],
            "t_liftoff": ca.if_else(out.grf[1] <= 0, ca.fmax(-out.grf[1], 1e-300), -out.grf[1]),
            "t_invalid": ca.if_else(out.valid, -1, 1),
        }
        if ph.torque == "fail":
            values["t_torque"] = ca.mmax(ca.fabs(out.tau) - th["tau_max"])
        if ph.slip:
            values["t_slip"] = ca.fabs(out.grf[0]) - th["mu"] * out.grf[1]
        if ph.joints:
            values["t_joint"] = ca.mmax(ca.fmax(th["q_min"] - xs[:n], xs[:n] - th["q_max"]))
        return [values[field] for _, field in self.active]

    def stages(self, x, h, held, act, k1=None):
        """The seven stage derivatives of a step of size h from x, the order-5 state and the law at its ends
        (None at the start where its derivative ``k1`` is given: the last step's, first same as last)."""
        nz = 2 * self.n + 2
        z = ca.vertcat(x, 0, 0)
        ks: list = [] if k1 is None else [k1]
        outs: list = [] if k1 is None else [None]
        for i in range(len(ks), 6):
            zi = z
            for a, k in zip(_A[i], ks):
                zi = zi + h * a * k
            k, out = self.evaluate(zi[: 2 * self.n], held, act)
            ks.append(k)
            outs.append(out)
        z5 = z
        for b, k in zip(_B, ks):
            if b:
                z5 = z5 + h * b * k
        k7, out7 = self.evaluate(z5[: 2 * self.n], held, act)
        ks.append(k7)
        err = ca.SX.zeros(nz)
        for e, k in zip(_E, ks):
            if e:
                err = err + h * e * k
        return ks, z5, err, outs[0], out7


def _step_size(B: "_Builder", t, h):
    """(h_eff, lands, boundary): the trial step from t, clamped so that it never straddles an instant of
    the module docstring, whether it ends on that instant, and the instant."""
    th, c, ph = B.th, B.c, B.ph
    boundary = c["horizon"]
    ws = th["window_start"]
    boundary = ca.if_else(t < ws - 1e-12, ca.fmin(boundary, ws), boundary)
    if ph.pulse != "off":
        boundary = ca.if_else(t < th["pulse_T"], ca.fmin(boundary, th["pulse_T"]), boundary)
    if B.hold:
        period = c["period"]
        boundary = ca.fmin(boundary, (ca.floor(t / period + 1e-9) + 1) * period)
    dist = boundary - t
    lands = dist <= 1.1 * h
    return ca.if_else(lands, dist, ca.if_else(dist < 2 * h, 0.5 * dist, h)), lands, boundary


def _peak_theta(B: "_Builder", margins: list):
    """(theta, chosen): the peak of the parabola through the three samples about the largest sample of
    the first continuous margin whose parabola, not its samples, exceeds 0 (chosen = 1), else (0.5, 0)."""
    extra_theta, chosen = ca.SX(0.5), ca.SX(0)
    for j, (i, _) in enumerate(B.active):
        if not CRITERIA[i][1]:
            continue
        vals = [m[j] for m in margins]
        best_v, best_th = ca.SX(-ca.inf), ca.SX(0.5)
        for centre in (1, 2, 3):
            a, b, d = vals[centre - 1], vals[centre], vals[centre + 1]
            curv = a - 2 * b + d
            off = ca.if_else(curv < 0, ca.fmin(1, ca.fmax(-1, (a - d) / (2 * ca.fmin(curv, -1e-300)))), 0)
            peak = ca.if_else(curv < 0, b - 0.25 * (a - d) * off, b)
            better = peak > best_v
            best_v, best_th = ca.if_else(better, peak, best_v), ca.if_else(better, 0.25 * (centre + off), best_th)
        seen = vals[0]
        for v in vals[1:]:
            seen = ca.fmax(seen, v)
        pick = ca.logic_and(ca.logic_and(best_v > 0, seen <= 0), chosen < 0.5)
        extra_theta = ca.if_else(pick, best_th, extra_theta)
        chosen = ca.if_else(pick, 1, chosen)
    return extra_theta, chosen


def _summaries(B: "_Builder", new: dict, samples: list, t, h_eff):
    """Update the running summaries in ``new`` from the samples ``(theta, x, law outputs)`` of a step of
    size h_eff from t; returns the new peak torques."""
    n, th = B.n, B.th
    ws = th["window_start"]
    mode_prev, last_switch = new["mode_prev"], new["t_last_switch"]
    wmax, wadapt = new["window_dev_max"], new["window_adapted"]
    peak_tau = B.aug[B.L.base.peak_tau]
    inside = t >= ws - 1e-12  # a step never straddles the window's start
    for s, xs, out in samples:
        new["fy_min"] = ca.fmin(new["fy_min"], out.grf[1])
        new["alpha_min"] = ca.fmin(new["alpha_min"], out.alpha)
        new["alpha_max"] = ca.fmax(new["alpha_max"], out.alpha)
        new["cop_max"] = ca.fmax(new["cop_max"], out.cop)
        new["cop_min"] = ca.fmin(new["cop_min"], out.cop)
        last_switch = ca.if_else(out.mode != mode_prev, t + s * h_eff, last_switch)
        mode_prev = out.mode
        dev = ca.mmax(ca.fabs(xs[:n] - th["q_ref"]))
        wmax = ca.if_else(inside, ca.fmax(wmax, dev), wmax)
        wadapt = ca.if_else(ca.logic_and(inside, out.mode != 0), 1, wadapt)
        peak_tau = ca.fmax(peak_tau, ca.fabs(out.tau))
    new["t_last_switch"], new["mode_prev"] = last_switch, mode_prev
    new["window_dev_max"], new["window_adapted"] = wmax, wadapt
    return peak_tau


def _first_times(B: "_Builder", new: dict, thetas: list, margins: list, t, h_eff):
    """Each active criterion's first failing sample (``thetas``, fractions of the step, with their
    ``margins``) recorded as its time in ``new``; returns the first fraction where a failure that counts
    holds (inf: none)."""
    counts, get = B.c["counts"], B.get
    counted_theta = ca.SX(ca.inf)
    for j, (i, field) in enumerate(B.active):
        first = ca.SX(ca.inf)
        for s, m in zip(reversed(thetas), reversed(margins)):
            first = ca.if_else(m[j] > 0, s, first)
        new[field] = ca.fmin(get[field], ca.if_else(first < ca.inf, t + first * h_eff, NEVER))
        counted_theta = ca.if_else(counts[i] > 0.5, ca.fmin(counted_theta, first), counted_theta)
    return counted_theta


def _moved(B: "_Builder", new: dict, vectors: dict) -> ca.SX:
    """The augmented state of ``new`` (scalars by name) and ``vectors`` (the other fields)."""
    return ca.vertcat(*[vectors[name] if name in vectors else new[name] for name, _ in B.L.fields.items])


def _context_changes(B: "_Builder") -> bool:
    """Whether a step that lands on an instant can start the next in another context (a held torque
    refreshed, a pulse ended), so that the last step's derivative and margins are not the next one's."""
    return B.hold or B.ph.pulse != "off"


def _prime_expressions(n, signs, strategy, hold, ph, controller=DEFAULT):
    """(Builder, next aug) of the priming of a run at its current state (at its start, and, with a hold or a
    pulse, after every step that landed on an instant): the derivative and the criteria's margins there, which
    the next trial step takes as its first stage and its first sample (a failure there is that step's, at
    theta = 0), and the running summaries there."""
    B = _Builder(n, signs, strategy, hold, ph, controller)
    L, get, aug = B.L, B.get, B.aug
    x, t = aug[: 2 * n], get["t"]
    held, act = B.context(t, x, aug[L.base.held_tau] if hold else None)
    k1, out0 = B.evaluate(x, held, act)
    new = dict(get)
    peak_tau = _summaries(B, new, [(0.0, x, out0)], t, get["h"])
    new["primed"] = ca.SX(1)
    vectors = {"x": x, "peak_tau": peak_tau, "held_tau": held if hold else ca.SX(0, 1),
               "x_ev": aug[L.fields.slice("x_ev")], "k1": k1, "m0": ca.vertcat(ca.SX(0, 1), *B.margins(x, out0))}
    return B, ca.cse(_moved(B, new, vectors))


def _trial_expressions(n, signs, strategy, hold, ph, controller=DEFAULT):
    """(Builder, next aug) of one trial step from a primed state (its first stage and first sample are the
    last step's last, first same as last: ``k1``, ``m0``, ``mode_prev``)."""
    B = _Builder(n, signs, strategy, hold, ph, controller)
    L, c, get = B.L, B.c, B.get
    aug = B.aug
    x = aug[: 2 * n]
    t, h, done = get["t"], get["h"], get["done"]
    held, act = B.context(t, x, aug[L.base.held_tau] if hold else None)
    h_eff, lands, boundary = _step_size(B, t, h)

    ks, z5, err, _, out1 = B.stages(x, h_eff, held, act, k1=aug[L.fields.slice("k1")])
    kx = [k[: 2 * n] for k in ks]
    x5 = z5[: 2 * n]
    # the criteria and summaries at the samples of the step, and at the peak of a parabola; those at its
    # start (theta = 0) are the last step's at its end (or the priming's)
    m0 = ca.vertsplit(aug[L.fields.slice("m0")], 1) if B.active else []
    samples = []
    for s in SAMPLES:
        xs = _dense(x, h_eff, kx, s)
        samples.append((s, xs, B.evaluate(xs, held, act)[1]))
    samples.append((1.0, x5, out1))
    margins = [B.margins(xs, out) for _, xs, out in samples]

    # error control, and a step across a switch of the law longer than h_switch retried shorter
    scale = c["atol"] + c["rtol"] * ca.fmax(ca.fabs(x), ca.fabs(x5))
    norm = ca.sqrt(ca.sumsqr(err[: 2 * n] / scale) / (2 * n))
    finite = ca.logic_and(norm == norm, norm < ca.inf)
    mode0 = get["mode_prev"]  # the law's mode at the step's start
    switch_theta = ca.SX(ca.inf)  # the first sample in another mode than the step's start
    for s, _, out in reversed(samples):
        switch_theta = ca.if_else(out.mode != mode0, s, switch_theta)
    # (both the step and its proposal: a step stretched onto an instant by 10 % is not retried for it)
    too_long = ca.logic_and(switch_theta < ca.inf,
                            ca.logic_and(h_eff > c["h_switch"], h > c["h_switch"] * (1 + 1e-9)))
    forced = h <= c["h_min"] * (1 + 1e-9)  # a step from the shortest proposal goes on whatever its error
    accept = ca.logic_or(ca.logic_and(norm <= 1, ca.logic_not(too_long)),
                         ca.logic_or(ca.logic_not(finite), forced))
    factor = ca.fmin(5, ca.fmax(0.2, 0.9 * ca.power(ca.fmax(norm, 1e-10), -0.2)))
    factor = ca.if_else(finite, factor, 0.2)
    h_acc = ca.if_else(lands, ca.fmax(h, h_eff * factor), h_eff * factor)
    h_rej = ca.if_else(too_long, ca.fmin(h_eff * ca.fmin(1, factor),
                                         ca.fmax(c["h_switch"], ca.fmin(switch_theta, 0.5) * h_eff)),
                       h_eff * ca.fmin(1, factor))
    h_next = ca.fmax(ca.fmin(ca.if_else(accept, h_acc, h_rej), c["h_max"]), c["h_min"])
    t_new = ca.if_else(lands, boundary, t + h_eff)

    extra_theta, chosen = _peak_theta(B, [m0, *margins])  # the parabola's peak: see _peak_expressions
    new = dict(get)
    counted_theta = _first_times(B, new, [0.0, *(s for s, _, _ in samples)], [m0, *margins], t, h_eff)
    event = counted_theta < ca.inf

    # the settling window's summaries at the step's start: a step never straddles the window's start, so
    # the first step inside it starts there, and the last step's end was outside it
    inside = t >= B.th["window_start"] - 1e-12
    dev0 = ca.mmax(ca.fabs(x[:n] - B.th["q_ref"]))
    new["window_dev_max"] = ca.if_else(inside, ca.fmax(new["window_dev_max"], dev0), new["window_dev_max"])
    new["window_adapted"] = ca.if_else(ca.logic_and(inside, mode0 != 0), 1, new["window_adapted"])
    peak_tau = _summaries(B, new, samples, t, h_eff)
    new["t"] = t_new
    new["effort"] = get["effort"] + z5[2 * n]
    new["effort_rel"] = get["effort_rel"] + z5[2 * n + 1]
    new["h"] = h_next
    new["accepted"] = get["accepted"] + 1
    new["done"] = ca.if_else(ca.logic_or(event, t_new >= c["horizon"] - 1e-12), 1, 0)
    new["t_ev"] = ca.if_else(event, t, get["t_ev"])
    new["h_ev"] = ca.if_else(event, h_eff, get["h_ev"])
    new["theta_ev"] = ca.if_else(event, counted_theta, get["theta_ev"])
    new["primed"] = ca.if_else(lands, 0, 1) if _context_changes(B) else ca.SX(1)
    vectors = {"x": x5, "peak_tau": peak_tau, "held_tau": held if hold else ca.SX(0, 1),
               "x_ev": ca.if_else(event, x, aug[L.fields.slice("x_ev")]), "k1": ks[6],
               "m0": ca.vertcat(ca.SX(0, 1), *margins[-1])}
    moved = _moved(B, new, vectors)
    rejected = ca.SX(aug)
    rejected[L.index("h")] = h_next
    rejected[L.index("rejected")] = get["rejected"] + 1
    if hold:
        rejected[L.base.held_tau] = held
    nxt = ca.if_else(accept, moved, rejected)
    nxt = ca.if_else(done > 0.5, aug, nxt)
    peak = ca.vertcat(ca.logic_and(chosen > 0.5, accept), h_eff, extra_theta, counted_theta, *kx)
    return B, ca.cse(ca.vertcat(nxt, peak))


def _peak_expressions(n, signs, strategy, hold, ph, controller=DEFAULT):
    """(Builder, symbols (nxt, peak), next aug) of the criteria at the peak of a trial step's parabola
    (:func:`_peak_theta`), evaluated only where one was chosen and the step accepted (rare: a margin whose
    samples stay below 0 and whose parabola does not): ``nxt`` the trial's next augmented state without
    them, ``peak`` = (chosen, h_eff, theta, the first fraction where a failure that counts holds, the
    step's stage derivatives of x)."""
    B = _Builder(n, signs, strategy, hold, ph, controller)
    L, get, aug, counts = B.L, B.get, B.aug, B.c["counts"]
    nxt = ca.SX.sym("nxt", L.size)
    peak = ca.SX.sym("peak", 4 + 7 * 2 * n)
    h_eff, theta, counted = peak[1], peak[2], peak[3]
    kx = ca.vertsplit(peak[4:], 2 * n)
    x, t = aug[: 2 * n], get["t"]
    held, act = B.context(t, x, aug[L.base.held_tau] if hold else None)
    xs = _dense(x, h_eff, kx, theta)
    m = B.margins(xs, B.evaluate(xs, held, act)[1])
    rows = [nxt[k] for k in range(L.size)]
    for j, (i, field) in enumerate(B.active):
        k = L.index(field)
        rows[k] = ca.if_else(m[j] > 0, ca.fmin(nxt[k], t + theta * h_eff), nxt[k])
        counted = ca.if_else(ca.logic_and(counts[i] > 0.5, m[j] > 0), ca.fmin(counted, theta), counted)
    event = counted < ca.inf
    for name, value in (("done", 1), ("t_ev", t), ("h_ev", h_eff), ("theta_ev", counted)):
        k = L.index(name)
        rows[k] = ca.if_else(event, value, nxt[k])
    for k, xk in zip(range(L.fields.slice("x_ev").start, L.fields.slice("x_ev").stop), ca.vertsplit(x, 1)):
        rows[k] = ca.if_else(event, xk, nxt[k])
    return B, (nxt, peak), ca.cse(ca.vertcat(*rows))


def _locate_parts(n, signs, strategy, hold, ph, controller=DEFAULT):
    """(Builder, stages, failing) of the locator: ``stages(aug, theta, ctrl)`` the seven stage derivatives of
    the failing step (flat), ``failing(theta_s, ks, aug, theta, ctrl)`` whether a failure that counts holds at
    fraction theta_s of it on the dense output, and the margins there. One evaluation of the law each, so
    that the bisection calls them instead of unrolling 30 copies of the law (built in a fraction of the time)."""
    B = _Builder(n, signs, strategy, hold, ph, controller)
    L, c, get = B.L, B.c, B.get
    aug = B.aug
    x = aug[L.fields.slice("x_ev")]
    t, h = get["t_ev"], get["h_ev"]
    # the held torques of the failing step are those it started with (kept in the state)
    held, act = B.context(t, x, aug[L.base.held_tau] if hold else None)
    if hold:
        held = aug[L.base.held_tau]
    ks, _, _, _, _ = B.stages(x, h, held, act)
    stages = ca.Function("locate_stages", [aug, B.theta, B.ctrl], [ca.cse(ca.vertcat(*[k[: 2 * n] for k in ks]))])
    theta_s, flat = ca.SX.sym("theta_s"), ca.SX.sym("ks", len(ks) * 2 * n)
    ks_sym = ca.vertsplit(flat, 2 * n)
    xs = _dense(x, h, ks_sym, theta_s)
    m = B.margins(xs, B.evaluate(xs, held, act)[1])
    counts = c["counts"]
    any_fail = ca.SX(0)
    for j, (i, _) in enumerate(B.active):
        any_fail = ca.logic_or(any_fail, ca.logic_and(counts[i] > 0.5, m[j] > 0))
    failing = ca.Function("locate_failing", [theta_s, flat, aug, B.theta, B.ctrl],
                          [any_fail, ca.cse(ca.vertcat(*m))])
    return B, stages, failing


def _tag(kind: str, n: int, signs, strategy: Strategy, hold: bool, ph: Physics, trials: int = 0,
         controller: Controller = DEFAULT) -> str:
    params = hashlib.sha256(repr(strategy).encode()).hexdigest()[:8] + controller_tag(controller)
    tag = f"{kind}_{strategy.name}_{params}_n{n}_{''.join('p' if s > 0 else 'm' for s in signs)}_h{int(hold)}"
    if trials:
        tag += f"_{trials}"
    return tag + (f"_{ph.tag}" if ph.tag else "")


@lru_cache(maxsize=None)
def continuous_function(n: int, signs: tuple[int, ...], strategy: Strategy, hold: bool = False,
                        physics: Physics = PAPER, trials: int = TRIALS_PER_CALL, controller: Controller = DEFAULT):
    """(ContinuousLayout, compiled ``(aug, theta, ctrl) -> aug``) running ``trials`` trial steps.

    Parameters
    ----------
    n : int
        Links of the chain.
    signs : tuple of int
        Its joint signs.
    strategy : Strategy
        The law.
    hold : bool
        Whether the default torques are held (a zero-order hold of period ``ctrl["period"]`` [s]).
    physics : Physics
        Limits and pulse (no delay).
    trials : int
        Trial steps per call.
    controller : Controller
        The default law (default ``lqr``).

    Returns
    -------
    (ContinuousLayout, ColumnFunction or CasadiColumns)
        Called as ``fn(aug, theta, ctrl)`` with numpy arrays, returning the next ``aug``: ``aug`` (size, B),
        ``theta`` (:func:`~balance_opt.sim.rollout.theta_fields`), ``ctrl`` (:func:`control_fields`).
    """
    if trials % min(BLOCK, trials):
        raise ValueError(f"trials must be at most {BLOCK} or a multiple of it, got {trials}")
    B, out = _trial_expressions(n, signs, strategy, hold, physics, controller)
    size = B.L.size
    lite = ca.Function("trial_lite", [B.aug, B.theta, B.ctrl], [out[:size], out[size:]])
    E, (nxt_e, peak_e), patched = _peak_expressions(n, signs, strategy, hold, physics, controller)
    at_peak = ca.Function("trial_peak", [nxt_e, peak_e, E.aug, E.theta, E.ctrl], [patched])
    as_is = ca.Function("trial_as_is", [nxt_e, peak_e, E.aug, E.theta, E.ctrl], [nxt_e])
    with_peak = ca.Function.conditional("trial_peak_or_not", [as_is], at_peak)
    P, primed = _prime_expressions(n, signs, strategy, hold, physics, controller)
    prime = ca.Function("prime", [P.aug, P.theta, P.ctrl], [primed])
    aug0 = ca.MX.sym("aug0", B.L.size)
    theta0 = ca.MX.sym("theta", B.theta.numel())
    ctrl0 = ca.MX.sym("ctrl", B.ctrl.numel())
    nxt0, peak0 = lite(aug0, theta0, ctrl0)
    step = ca.Function("trial_step", [aug0, theta0, ctrl0],
                       [with_peak(peak0[0] > 0.5, nxt0, peak0, aug0, theta0, ctrl0)])
    # a trial step from a primed state, the priming of one that is not, and a done run skips both (a
    # branch is evaluated only when taken)
    frozen = ca.Function("frozen", [aug0, theta0, ctrl0], [aug0])
    branch = ca.Function.conditional("trial_prime_or_frozen", [step, prime], frozen)
    done, ready = aug0[B.L.index("done")], aug0[B.L.index("primed")]
    which = ca.if_else(done > 0.5, 2, ca.if_else(ready > 0.5, 0, 1))
    guarded = ca.Function("guarded_trial", [aug0, theta0, ctrl0], [branch(which, aug0, theta0, ctrl0)])
    name = _tag("dp54", n, signs, strategy, hold, physics, trials, controller)
    # blocks of BLOCK trials, each skipped as a whole once the run is done: a run that ends early in a call
    # passes through at most BLOCK - 1 frozen trials and the blocks' checks, not every remaining trial
    # (a frozen trial still copies the state through the branch: about 0.4 us)
    inner = ca.Function("trial_block", [aug0, theta0, ctrl0], [guarded.fold(min(BLOCK, trials))(aug0, theta0, ctrl0)])
    block = ca.Function.conditional("block_or_frozen", [inner], frozen)
    blocked = ca.Function("guarded_block", [aug0, theta0, ctrl0], [block(done > 0.5, aug0, theta0, ctrl0)])
    blocks = trials // min(BLOCK, trials)
    fn = ca.Function(name, [aug0, theta0, ctrl0], [blocked.fold(blocks)(aug0, theta0, ctrl0)],
                     ["aug", "theta", "ctrl"], ["aug_next"])
    return B.L, column_functions(name, [fn])[name]


@lru_cache(maxsize=None)
def locate_function(n: int, signs: tuple[int, ...], strategy: Strategy, hold: bool = False,
                    physics: Physics = PAPER, controller: Controller = DEFAULT) -> "ColumnFunction | CasadiColumns":
    """The compiled ``(aug, theta, ctrl) -> aug`` that locates the failure of a run that ended with one:
    each counted failure true at the first failing instant of its step (bisection of the dense output)
    gets that instant as its time [s].

    Parameters
    ----------
    n : int
        Links of the chain.
    signs : tuple of int
        Its joint signs.
    strategy : Strategy
        The law.
    hold : bool
        Whether the default torques are held.
    physics : Physics
        Limits and pulse (no delay).
    controller : Controller
        The default law (default ``lqr``).

    Returns
    -------
    ColumnFunction or CasadiColumns
        Columns of :class:`ContinuousLayout` states in, the same with located event times out
        (:func:`~balance_opt.dynamics.native.column_functions`).
    """
    B, stages, failing = _locate_parts(n, signs, strategy, hold, physics, controller)
    L, counts = B.L, control_fields().slice("counts")
    aug = ca.MX.sym("aug", L.size)
    theta = ca.MX.sym("theta", B.theta.numel())
    ctrl = ca.MX.sym("ctrl", B.ctrl.numel())
    ks = stages(aug, theta, ctrl)
    lo, hi = ca.MX(0), aug[L.index("theta_ev")]
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        f, _ = failing(mid, ks, aug, theta, ctrl)
        lo, hi = ca.if_else(f, lo, mid), ca.if_else(f, mid, hi)
    _, m_hi = failing(hi, ks, aug, theta, ctrl)
    t_hit = aug[L.index("t_ev")] + hi * aug[L.index("h_ev")]
    rows = [aug[k] for k in range(L.size)]
    for j, (i, field) in enumerate(B.active):
        k = L.index(field)
        located = ca.logic_and(ctrl[counts.start + i] > 0.5, m_hi[j] > 0)
        rows[k] = ca.if_else(located, ca.fmin(t_hit, aug[k]), aug[k])
    # a failure that counts but is not seen at the located instant (the bisection crossed a second,
    # earlier excursion of another criterion) keeps its sampled time
    name = _tag("dp54locate", n, signs, strategy, hold, physics, controller=controller)
    fn = ca.Function(name, [aug, theta, ctrl], [ca.vertcat(*rows)], ["aug", "theta", "ctrl"], ["aug_located"])
    return column_functions(name, [fn])[name]

