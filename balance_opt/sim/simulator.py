"""Closed-loop push recovery: settings, failure criteria, outcomes and trajectories.

A simulation starts with the robot at rest at its setpoint ``q_ref``, applies an
impulse ``p`` [kg m/s] along +x at its overall CoM (``dq+ = M^-1 J_com,x^T p``; or another
:class:`~balance_opt.options.Push`: at a point, in a direction, or a force pulse, :mod:`balance_opt.sim.pushes`) and
integrates the closed loop under a strategy (``lqr``, ``atr``, ``utr``, ``mnp`` or a user's, see
:mod:`balance_opt.sim.strategies`) on top of a default-law controller (``lqr``, the default, ``pd``, ``dcm``,
``qp``, ``hip`` or a user's, see :mod:`balance_opt.sim.controllers`) for the
horizon with the compiled RK4 rollout of :mod:`balance_opt.sim.rollout`.

Failure criteria (:class:`Criteria`), all explicit and configurable:

* ``cop_in_rot``: for the listed strategies (default only ``lqr``, the paper's
  definition) the run fails as soon as the CoP leaves the Region of Trust;
* ``fall_angle``: a fall when any ``|q_i - q_ref,i|`` exceeds it (default pi/2 rad);
  the rollout freezes there;
* ``lift_off``: failure when ``f_y <= 0`` (the foot would leave the ground);
* ``alpha_range``: failure where the strategy's adaptation is not meaningful
  (:attr:`Strategy.invalid_reason`; for UTR, ``alpha_out_of_range``: alpha outside [0, 1]);
* the physical limits, each off by default (:mod:`balance_opt.sim.limits`): ``torque_limit``
  (failure ``torque_limit``, or with ``torque_limit_action="saturate"`` clipped torques), ``mu``
  (failure ``slip``), ``joint_limits`` (failure ``joint_limit``) and ``Settings.delay``;
* success: ``"final"`` requires ``max |q - q_rest| < q_tol`` and ``max |dq| < dq_tol``
  at the horizon; ``"window"`` requires, over the last ``window`` seconds, the default
  law active throughout and ``max |q - q_rest| < q_tol``. ``q_rest`` is the setpoint ``q_ref``, except
  with a plant that differs from the law's model: there it is the plant's rest pose under the law
  (:attr:`Criteria.settle_at`, :attr:`Simulator.q_rest`).
"""

from __future__ import annotations

import copy
import warnings
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from balance_opt.dynamics.lqr import LQR
from balance_opt.dynamics.model import Model
from balance_opt.errors import ConfigError, ModelError
from balance_opt.options import Criteria, LQRDesign, Noise, Push, Settings
from balance_opt.robot.model import Robot
from balance_opt.sim import controllers, strategies
from balance_opt.sim.continuous import (
    CRITERIA,
    TRIALS_PER_CALL,
    ContinuousLayout,
    Tolerances,
    continuous_function,
    control_fields,
    locate_function,
)
from balance_opt.sim.feasibility import check_setpoint
from balance_opt.sim.limits import limit_parameters, physics_of
from balance_opt.sim.outcome import Outcome, Trajectory
from balance_opt.sim.pushes import pulse_parameters, unit_impulse
from balance_opt.sim.rollout import (
    DIAGNOSTICS,
    NEVER,
    Layout,
    pack_theta,
    rest_function,
    rollout_function,
    theta_fields,
)

__all__ = ["Settings", "Criteria", "Outcome", "Trajectory", "Simulator", "simulate", "setpoint", "consistency",
           "DT_ACCURACY_LIMIT", "INTEGRATORS"]

INTEGRATORS = ("fixed", "continuous")  # fixed-step RK4 (rollout), error-controlled Dormand-Prince 5(4) (continuous)

# [s] Above this RK4 step a warning is given. Measured: the bounds (reference path, tol 0.01 kg m/s) of
# LQR, ATR and UTR at Atlas's least-effort pose at y_CoM = 0.76 m are the same at dt = 0.5, 1, 2, 4 and
# 5 ms; at 10 ms UTR's p+ moves by 0.009 kg m/s, about the tolerance.
DT_ACCURACY_LIMIT = 5e-3
REST_TOL = 1e-10  # [rad/s^2] a rest pose's accelerations (max |ddq|)
REST_ITERATIONS = 50  # Newton steps toward a rest pose
# What Simulator.at changes: the attributes of the setpoint, and those its parameters (Simulator._parameters) set
_POSE = ("model", "q_ref", "_chain_q_ref", "controller", "plant_model")
_PARAMETERS = ("physics", "theta", "q_rest", "_unit", "_theta_args")

# A batched run is integrated in chunks so that failed runs drop out early: a few short
# chunks over the first second (where most failures happen), then the rest in one call.
HEAD_STEPS = 200
HEAD_CHUNKS = 5


def chunk_schedule(steps: int, chunk: int | None = None) -> list[int]:
    """Step counts of the successive calls that integrate ``steps`` steps: the default head
    chunks and one long rest, or with ``chunk`` equal chunks of that many steps (and a remainder)."""
    if chunk is not None:
        if chunk < 1:
            raise ConfigError(f"chunk must be >= 1 step, got {chunk}")
        k, rest = divmod(steps, chunk)
        return [chunk] * k + ([rest] if rest else [])
    k = min(HEAD_CHUNKS, steps // HEAD_STEPS)
    rest = steps - k * HEAD_STEPS
    return [HEAD_STEPS] * k + ([rest] if rest else [])


def consistency(settings: "Settings", criteria: "Criteria") -> tuple[list[str], list[str]]:
    """Checks across integration settings and failure criteria, the same for the CLI and a study's
    YAML: (errors, warnings). An error: a settling window (``success="window"``) not shorter than the
    horizon. A warning: dt above :data:`DT_ACCURACY_LIMIT`."""
    errors, warns = [], []
    if criteria.success == "window" and criteria.window >= settings.horizon:
        errors.append(f"the settling window ({criteria.window:g} s) must be shorter than the horizon "
                      f"({settings.horizon:g} s)")
    if settings.dt > DT_ACCURACY_LIMIT * (1 + 1e-9):
        warns.append(f"dt = {settings.dt:g} s exceeds {DT_ACCURACY_LIMIT:g} s, the largest RK4 step at which the "
                     f"bounds were measured to agree with dt = 0.5 ms to within 0.01 kg m/s; results may be inaccurate")
    return errors, warns


def setpoint(model: Model, q_ref, locked: bool = False) -> tuple[Model, np.ndarray]:
    """The model and setpoint to simulate: the chain itself, or its joint-locked lump."""
    q_ref = np.asarray(q_ref, dtype=float).reshape(model.n)
    if not np.all(np.isfinite(q_ref)):
        raise ModelError(f"the setpoint q_ref must be finite joint angles [rad], got {q_ref.tolist()}")
    if locked:
        return model.locked(q_ref), model.locked_pose(q_ref)
    return model, q_ref


class Simulator:
    """Pushes of a robot at rest at ``q_ref`` under one strategy and one default law, batched and compiled.

    The closed loop (the default law of the controller, the CoP switching of Fig. 3 and the strategy's
    adaptation, integrated by RK4) is generated as C and compiled once per chain layout, strategy,
    controller and chunk length
    (cached on disk; the first run says so on stderr), then run for whole batches of pushes.

    Parameters
    ----------
    model : Model
        The robot's dynamics.
    q_ref : array_like
        Setpoint [rad], shape (n,); refused (:class:`~balance_opt.errors.InfeasibleSetpoint`) outside the
        joint limits or the linear constraints, or with its CoM outside the RoT, unless ``allow_infeasible``.
    strategy : str or Strategy
        A registered name (``lqr``, ``atr``, ``utr``, ``mnp``), ``path/to/file.py:Name``,
        or a :class:`~balance_opt.sim.strategies.Strategy` instance.
    settings : Settings, optional
        Horizon, RK4 step, control period and delay (default: ``Settings()``, 4 s at 1 ms).
    criteria : Criteria, optional
        What counts as surviving (default: ``Criteria()``, the paper's).
    controller : str, Controller or LQR, optional
        The default law applied inside the RoT: a registered controller name (``lqr``, ``pd``, ``dcm``, ``qp``, ``hip``;
        :mod:`balance_opt.sim.controllers`), ``path/to/file.py:Name``, a
        :class:`~balance_opt.sim.controllers.Controller` instance, or a designed
        :class:`~balance_opt.dynamics.lqr.LQR` (any object with ``K`` and ``tau_ref``, used as the linear
        law ``tau_ref - K (x - x_ref)``); by default ``lqr``, ``LQR(model, q_ref)`` with the weights of ``lqr``.
    push : Push, optional
        What a push p is (:class:`~balance_opt.options.Push`); by default an impulse along +x at the CoM.
    lqr : LQRDesign, optional
        The weights of the LQR design of the ``lqr`` controller (default: the paper's).
    locked : bool
        Simulate the joint-locked one-link lump of the robot in pose q_ref instead.
    allow_infeasible : bool
        Simulate a setpoint outside the joint limits, the linear constraints or with its CoM
        outside the RoT (by default refused with
        :class:`~balance_opt.errors.InfeasibleSetpoint`; see :mod:`balance_opt.sim.feasibility`).
    chunk : int, optional
        Integrate in calls of ``chunk`` steps each, so that failed runs drop out within
        ``chunk`` steps of their failure (default: a few short head chunks, then the rest).
        The survival of a push does not depend on it; the summaries of *failed* runs
        (peak CoP, effort, ...) stop at the end of the chunk in which they failed.
    integrator : {"fixed", "continuous"}
        ``fixed``: RK4 at the step ``settings.dt`` (:mod:`balance_opt.sim.rollout`); ``continuous``: the
        continuous-time model, error-controlled Dormand-Prince 5(4) steps with every failure located on the
        dense output (:mod:`balance_opt.sim.continuous`; ``settings.dt`` only sets the hold period's and
        the pulse's grid; a delay is refused). :meth:`trajectory` is always sampled at the fixed step.
    tolerances : Tolerances, optional
        The continuous integrator's error control (default: ``Tolerances()``).
    plant : Robot, optional
        Model error: the robot whose dynamics are integrated, when it differs from ``model.robot``
        (e.g. :func:`balance_opt.robot.error.perturbed`). The law (the controller's design, the setpoint, the
        strategy's CoP test and adaptation, the RoT it enforces) uses ``model.robot``; the integrated
        dynamics, the push's effect, the ground reaction, the CoP and the failure tests (CoP in the plant's
        RoT, lift-off) use the plant. It must have the same number of links and joint signs (a
        :class:`~balance_opt.errors.ModelError` otherwise). None (the default): the plant is the model,
        and the rollout is exactly the one without model error. The plant's parameters are call-time
        inputs: another plant robot needs no new compiled function. Fixed-step integrator only.
    noise : Noise, optional
        Measurement noise on the state the law sees (:class:`~balance_opt.options.Noise`: sigma_q [rad],
        sigma_dq [rad/s], seed), the same seeded sequence for every push; None or zero sigmas: none.
        Fixed-step integrator only.

    Attributes
    ----------
    control_law : Controller
        The default-law controller (``lqr`` unless ``controller`` names another).
    controller : object
        Its design at the setpoint: ``K`` (n x 2n) and ``tau_ref`` (n) [N m] (an
        :class:`~balance_opt.dynamics.lqr.LQR` for ``lqr``, a :class:`~balance_opt.sim.controllers.Feedback`
        for ``pd``).
    q_rest : ndarray
        Where every run starts at rest and the success test measures from [rad], shape (n,): the setpoint,
        or with a plant that differs from the law's model (and ``Criteria.settle_at="rest"``, the default)
        the plant's rest pose under the law.
    runs : int
        The simulations this simulator has integrated so far.
    steps_integrated : int
        The steps it has integrated so far, summed over the runs of each batch (RK4 steps, or the
        continuous integrator's trial steps, accepted and rejected).

    Raises
    ------
    InfeasibleSetpoint
        An infeasible setpoint (see ``allow_infeasible``).
    StrategyError
        A strategy name or file that names no strategy.
    ControllerError
        A controller name or file that names no controller.
    ControlError
        No design of the controller at this setpoint (no LQR gain with these weights, an unstable PD law).
    ConfigError
        An unknown ``integrator``, or ``continuous`` with a delay.

    Examples
    --------
    >>> import numpy as np
    >>> from balance_opt import Model, Robot, Simulator
    >>> model = Model(Robot.atlas())
    >>> q = np.array([0.3546, 1.2473, 1.6096])  # the least-effort pose at y_CoM = 0.76 m [rad]
    >>> sim = Simulator(model, q, "atr")
    >>> [(o.push, o.reason) for o in sim.outcomes([30.0, 50.0, -30.0])]
    [(30.0, 'survived'), (50.0, 'lift_off'), (-30.0, 'lift_off')]
    >>> sim.survives([10.0, -10.0, -25.0])
    array([ True,  True, False])
    """

    def __init__(self, model: Model, q_ref, strategy: "str | strategies.Strategy" = "lqr",
                 settings: Settings | None = None, criteria: Criteria | None = None,
                 controller: "str | controllers.Controller | LQR | None" = None,
                 locked: bool = False, chunk: int | None = None, *, allow_infeasible: bool = False,
                 push: Push | None = None, lqr: LQRDesign | None = None, integrator: str = "fixed",
                 tolerances: Tolerances | None = None, plant: Robot | None = None, noise: Noise | None = None):
        if integrator not in INTEGRATORS:
            raise ConfigError(f"integrator must be one of {', '.join(INTEGRATORS)}, got {integrator!r}")
        self.integrator = integrator
        self.tolerances = tolerances or Tolerances()
        self.law = strategies.get(strategy)
        named = controller is None or isinstance(controller, (str, controllers.Controller))
        designed: Any = None if named else controller
        self.control_law = controllers.get(controller if isinstance(controller, (str, controllers.Controller))
                                           else None)
        self.chain = model
        self.locked = locked
        self._allow_infeasible = allow_infeasible
        self._lqr = lqr or LQRDesign()
        self._designed_outside = designed is not None  # a design passed in holds at its own pose only
        self.plant = plant
        self._set_pose(q_ref, designed)
        self.strategy = self.law.name
        self.settings = settings or Settings()
        self.criteria = strategies.resolve_criteria(criteria or Criteria())
        self.push = push or Push()
        self.noise = None if noise is None or noise.is_off else noise
        self.chunk = chunk
        self.runs = 0
        self.steps_integrated = 0
        self._variants: dict = {}
        self._compile()

    def _set_pose(self, q_ref, designed: Any = None) -> None:
        """The setpoint q_ref [rad] and what depends on it alone: the (locked) model, the law's design (or
        ``designed``), the plant's model; refuses an infeasible setpoint unless allowed."""
        self.model, self.q_ref = setpoint(self.chain, q_ref, self.locked)  # refuses a non-finite q_ref first
        self._chain_q_ref = np.asarray(q_ref, dtype=float).reshape(self.chain.n)
        if not self._allow_infeasible:
            check_setpoint(self.chain, q_ref)
        self.controller = designed if designed is not None else self.control_law.design(self.model, self.q_ref,
                                                                                         self._lqr)
        self.plant_model = self._plant_model(self.plant)

    def at(self, q_ref) -> "Simulator":
        """This simulator at another setpoint q_ref [rad], its law designed there and its functions kept.

        The same robot, strategy, law, settings, criteria, push, plant and noise; the compiled functions of
        every variant made so far are kept, not looked up again: a pose search's next pose costs the design
        and the parameters only. Its runs are those of ``Simulator(model, q_ref, ...)`` with the same
        arguments, bit for bit.

        Parameters
        ----------
        q_ref : array_like
            The new setpoint [rad], shape (n,).

        Returns
        -------
        Simulator
            A new simulator (this one is unchanged), its ``runs`` and ``steps_integrated`` at 0.

        Raises
        ------
        ConfigError
            The law's design was passed in (``controller`` a designed LQR or an object with ``K`` and
            ``tau_ref``): it holds at its own pose; make a Simulator with a design for the other pose. Also, as
            the constructor's, a torque limit below the steady torque at ``q_ref``.
        ModelError
            A ``q_ref`` that is not finite.
        InfeasibleSetpoint, ControlError
            As the constructor's.

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot, Simulator
        >>> model = Model(Robot.atlas())
        >>> sim = Simulator(model, [0.3546, 1.2473, 1.6096], "atr")
        >>> other = sim.at([0.40, 1.30, 1.60])
        >>> bool(np.array_equal(other.run([20.0]), Simulator(model, [0.40, 1.30, 1.60], "atr").run([20.0])))
        True
        """
        if self._designed_outside:
            raise ConfigError("this simulator's law was designed outside it (a designed controller was passed): "
                              "that design holds at its own pose; make a Simulator with a design for the other pose")
        other = copy.copy(self)
        other._set_pose(q_ref)
        other._parameters()
        other._variants = {key: v._moved_to(other) for key, v in self._variants.items()}
        other.runs = other.steps_integrated = 0
        return other

    def _moved_to(self, base: "Simulator") -> "Simulator":
        """This variant at ``base``'s pose (its own settings, integrator and chunk; its functions kept)."""
        other = copy.copy(self)
        for name in _POSE:
            setattr(other, name, getattr(base, name))
        if other.settings == base.settings:  # the same parameters as the base's
            for name in _PARAMETERS:
                setattr(other, name, getattr(base, name))
        else:
            other._parameters()
        other._variants = {key: v._moved_to(base) for key, v in self._variants.items()}
        other.runs = other.steps_integrated = 0
        return other

    def _plant_model(self, plant: Robot | None) -> Model:
        """The model the plant integrates: ``self.model`` without model error, else the plant robot's
        (its joint-locked lump in a locked simulation); refused unless its chain matches the model's."""
        if plant is None:
            return self.model
        nominal = self.chain.robot
        if not isinstance(plant, Robot):
            raise ModelError(f"plant must be a Robot (or None: the model itself), got {type(plant).__name__}")
        if plant.n != nominal.n or plant.signs != nominal.signs:
            raise ModelError(f"the plant robot {plant.name!r} ({plant.n} links, joint signs {list(plant.signs)}) "
                             f"does not match the model's robot {nominal.name!r} ({nominal.n} links, joint signs "
                             f"{list(nominal.signs)}); a plant must have the same chain layout, only other numbers")
        return setpoint(Model(plant), self._chain_q_ref, self.locked)[0]

    @property
    def model_error(self) -> bool:
        """Whether the plant differs from the law's model or the law sees a noisy state."""
        return self.plant is not None or self.noise is not None

    def _compile(self) -> None:
        """Parameters and functions for the current pose, settings, chunk size and integrator."""
        self._parameters()
        self._functions()

    def _parameters(self) -> None:
        """The compiled calls' parameters of the current pose and settings (the attributes of :data:`_PARAMETERS`):
        theta, the rest pose, a unit push's dq+."""
        s = self.settings
        n = self.model.n
        window_start = s.horizon - self.criteria.window
        self.physics = physics_of(s, self.criteria, self.push, plant=self.plant is not None,
                                  noise=self.noise is not None)
        extra = limit_parameters(self.model, self.controller.tau_ref, self.criteria,
                                 self.chain.n if self.locked else 0)
        if self.physics.pulse != "off":  # where the force acts: on the plant's chain
            extra |= pulse_parameters(self.plant_model, self.q_ref, self.push, s)
        if self.physics.plant:
            extra |= {"P_plant": self.plant_model.P, "rot_plant": self.plant_model.robot.rot}
        if self.physics.plant:  # a first value; the rest pose is found with these parameters below
            extra["q_rest"] = self.q_ref
        self.theta = pack_theta(
            q_ref=self.q_ref, K=self.controller.K, tau_ref=self.controller.tau_ref, rot=self.model.robot.rot,
            P=self.model.P, dt=s.dt, fall=self.criteria.fall_angle, window_start=window_start,
            cop_tol=self.criteria.cop_tol, physics=self.physics, **extra,
        )
        self.q_rest = self._rest_pose()
        if self.physics.plant:
            self.theta[theta_fields(n, self.physics).slice("q_rest")] = self.q_rest
        # dq+ of a unit push [rad/s per kg m/s] on the plant at rest (a push's dq+ is linear in its size)
        self._unit = (np.ravel(self.plant_model.push(self.q_rest, 1.0)) if self.push.is_default
                      else unit_impulse(self.plant_model, self.q_rest, self.push))
        self._theta_args = np.array(self.theta, dtype=float)  # the compiled calls' shared parameters

    def _functions(self) -> None:
        """The compiled functions of the current settings, chunk size and integrator (the same at every pose)."""
        s, n = self.settings, self.model.n
        self.schedule = chunk_schedule(s.steps, self.chunk)
        # the noise the law sees, (2n, steps) (seeded: the same at every pose), and its columns per chunk
        self._noise = None if self.noise is None else self.noise.sequence(n, s.steps)
        self._noise_chunks: list = [()] * len(self.schedule)
        if self._noise is not None:
            starts = np.cumsum([0, *self.schedule])
            self._noise_chunks = [(np.asfortranarray(self._noise[:, a:a + k]),)
                                  for a, k in zip(starts, self.schedule)]
        self._chunk_fns = {k: rollout_function(n, self.model.signs, self.law, k, s.hold_every,
                                               physics=self.physics, controller=self.control_law)[1]
                           for k in set(self.schedule)}
        self.layout = Layout(n, s.hold_every > 0, self.physics)
        self._failure_index = self._failure_rows()
        self._trajectory_fn: ca.Function | None = None
        if self.integrator == "continuous":
            self._compile_continuous()

    def _rest_pose(self) -> np.ndarray:
        """The pose the success test measures from [rad] (:attr:`Criteria.settle_at`): the setpoint, or with a
        plant that differs from the law's model the plant's rest pose under the law, a zero of the accelerations
        at rest found by damped Newton from the setpoint. Where none lies within the fall angle of the
        setpoint (the plant cannot be held still near it), the setpoint: no run then passes the test."""
        if not self.physics.plant or self.criteria.settle_at == "setpoint":
            return self.q_ref.copy()
        fn = rest_function(self.model.n, self.model.signs, self.law, self.physics, self.control_law)
        theta = ca.DM(self.theta)

        def residual(q):
            ddq, jac = fn(q, theta)
            return np.ravel(ddq.full()), jac.full()

        q = self.q_ref.copy()
        r, jac = residual(q)
        for _ in range(REST_ITERATIONS):
            if not np.all(np.isfinite(r)) or np.max(np.abs(r)) < REST_TOL:
                break
            try:
                step = np.linalg.solve(jac, -r)
            except np.linalg.LinAlgError:
                break
            scale = 1.0
            while scale > 1e-4:  # backtracking: the residual's norm must fall
                r_new, jac_new = residual(q + scale * step)
                if np.all(np.isfinite(r_new)) and np.linalg.norm(r_new) < np.linalg.norm(r):
                    break
                scale /= 2
            else:
                break
            q, r, jac = q + scale * step, r_new, jac_new
        near = np.max(np.abs(q - self.q_ref)) < self.criteria.fall_angle
        if np.all(np.isfinite(r)) and np.max(np.abs(r)) < REST_TOL and near:
            return q
        warnings.warn(f"the plant {self.plant_model.robot.name!r} has no rest pose under the law within the fall "
                      f"angle of the setpoint: its runs start at, and are measured from, the setpoint, where it is "
                      f"not at rest (a plant this far from the law's model may survive no push)", RuntimeWarning,
                      stacklevel=4)
        return self.q_ref.copy()

    @property
    def fixed_step_only(self) -> str | None:
        """Why only the fixed-step integrator can run this simulator, or None where the continuous one can.

        The continuous integrator models neither a delayed law (a law acting on samples of the state at
        the step ``dt``: ``"delay"``) nor a model error (a plant other than the law's model, measurement
        noise, a pulse's force seen by the law: ``"model error"``).
        """
        if self.physics.plant or self.physics.noise or self.physics.seen:
            return "model error"
        return "delay" if self.physics.delay else None

    def _compile_continuous(self) -> None:
        """The continuous integrator's functions and call-time control vector."""
        s, c = self.settings, self.criteria
        if self.fixed_step_only == "model error":
            raise ConfigError("the continuous integrator has no model error (plant, noise) nor a law that sees the "
                              "pulse's force yet; use the fixed-step integrator (integrator='fixed', a bound method "
                              "'fast', 'fixed' or 'reference')")
        if self.fixed_step_only == "delay":
            raise ConfigError("the continuous integrator has no delayed law yet (Settings.delay > 0); use the "
                              "fixed-step integrator (integrator='fixed', a bound method 'fixed' or 'reference')")
        hold = s.hold_every > 0
        n, signs = self.model.n, self.model.signs
        self._continuous_fn = continuous_function(n, signs, self.law, hold, self.physics,
                                                  controller=self.control_law)[1]
        self._locate_fn = locate_function(n, signs, self.law, hold, self.physics, controller=self.control_law)
        self.continuous_layout = ContinuousLayout(n, hold, self.physics)
        counted = {"t_fall": True, "t_cop_exit": self.strategy in c.cop_in_rot, "t_liftoff": c.lift_off,
                   "t_invalid": c.alpha_range} | {field: True for field, _ in self.layout.events}
        tol = self.tolerances
        self._ctrl = np.asarray(control_fields().pack({
            "rtol": tol.rtol, "atol": tol.atol, "h_max": tol.h_max, "h0": tol.h0, "h_switch": tol.h_switch,
            "h_min": tol.h_min, "horizon": s.horizon,
            "period": s.hold_every * s.dt, "counts": [float(counted.get(field, False)) for field, _ in CRITERIA]}))

    def variant(self, settings: Settings | None = None, chunk: int | None = None, integrator: str | None = None,
                tolerances: Tolerances | None = None) -> "Simulator":
        """The same simulator with other integration settings, chunk size or integrator, made once and kept.

        The robot, setpoint, strategy, criteria and controller are shared (no new LQR design); the
        variant's counters run on from one use to the next.

        Parameters
        ----------
        settings : Settings, optional
            The variant's integration settings (default: this simulator's).
        chunk : int, optional
            Its chunk size in RK4 steps (default: the head chunks, then the rest).
        integrator : {"fixed", "continuous"}, optional
            Its integrator (default: this simulator's).
        tolerances : Tolerances, optional
            The continuous integrator's error control (default: this simulator's).

        Returns
        -------
        Simulator
            The variant (the same object for the same arguments).

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot, Simulator
        >>> model = Model(Robot.atlas())
        >>> sim = Simulator(model, [0.3546, 1.2473, 1.6096], "atr")
        >>> from balance_opt import Settings
        >>> sim.variant(Settings(dt=0.02)).settings.steps  # a coarse step, 200 of them over 4 s
        200
        """
        key = (settings or self.settings, chunk, integrator or self.integrator, tolerances or self.tolerances)
        if key not in self._variants:
            if integrator is not None and integrator not in INTEGRATORS:
                raise ConfigError(f"integrator must be one of {', '.join(INTEGRATORS)}, got {integrator!r}")
            self._variants[key] = self._make_variant(*key)
        return self._variants[key]

    def _make_variant(self, settings: Settings, chunk: int | None, integrator: str,
                      tolerances: Tolerances) -> "Simulator":
        other = copy.copy(self)
        other._variants = {}
        other.settings = settings
        other.chunk = chunk
        other.integrator = integrator
        other.tolerances = tolerances
        other.runs = 0
        other.steps_integrated = 0
        if settings == self.settings:  # the parameters are this simulator's
            other._functions()
        else:
            other._compile()
        return other

    # --------------------------------------------------------------- pushes
    def initial_states(self, pushes: ArrayLike) -> np.ndarray:
        """The initial states x0 = (q_rest, dq+) right after each push.

        The plant starts at rest at :attr:`q_rest` (the setpoint q_ref unless the plant differs from the
        law's model), then is pushed.

        Parameters
        ----------
        pushes : float or array_like
            Push magnitudes p [kg m/s] (signed: > 0 toward the toes), a number or shape (B,).

        Returns
        -------
        ndarray
            x0: q [rad] then dq [rad/s], shape (B, 2n); dq+ = 0 for a pulse (it acts in the rollout).

        Raises
        ------
        ConfigError
            A push that is not finite.

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot, Simulator
        >>> model = Model(Robot.atlas())
        >>> sim = Simulator(model, [0.3546, 1.2473, 1.6096], "atr")
        >>> sim.initial_states([30.0]).round(3)
        array([[ 0.355,  1.247,  1.61 ,  0.712,  0.424, -0.328]])
        """
        pushes = np.atleast_1d(np.asarray(pushes, dtype=float))
        if not np.isfinite(pushes).all():
            raise ConfigError(f"push must be a finite impulse [kg m/s], got {pushes[~np.isfinite(pushes)][0]}")
        n = self.model.n
        x0 = np.empty((pushes.size, 2 * n))
        x0[:, :n] = self.q_rest  # at rest: the setpoint, or a plant's rest pose
        if self.push.kind == "pulse":
            x0[:, n:] = 0.0
        else:
            np.multiply(pushes.reshape(-1, 1), self._unit, out=x0[:, n:])
        return x0

    def pulse_forces(self, pushes) -> np.ndarray | None:
        """The force of the pulse of each push: its impulse over the duration.

        Parameters
        ----------
        pushes : float or array_like
            Push magnitudes p [kg m/s] (signed: > 0 toward the toes), a number or shape (B,).

        Returns
        -------
        ndarray or None
            The forces [N], shape (B,); None where a push is an impulse.
        """
        if self.push.kind != "pulse":
            return None
        return np.atleast_1d(np.asarray(pushes, dtype=float)) / self.push.duration

    def _failure_rows(self) -> np.ndarray:
        """The rows of the augmented state holding the time of each failure event that counts."""
        L, c = self.layout, self.criteria
        names = ["t_fall", *(field for field, _ in L.events)]
        names += ["t_liftoff"] * c.lift_off + ["t_cop_exit"] * (self.strategy in c.cop_in_rot)
        names += ["t_invalid"] * c.alpha_range
        return np.array([L.index(name) for name in names])

    def _failed_early(self, aug: np.ndarray) -> np.ndarray:
        return np.any(aug[self._failure_index] < NEVER, axis=0)

    def run(self, pushes, locate: bool = True) -> np.ndarray:
        """The final augmented states of a batch of pushes; failed runs are not integrated further.

        Parameters
        ----------
        pushes : float or array_like
            Push magnitudes p [kg m/s] (signed: > 0 toward the toes), a number or shape (B,).
        locate : bool
            With the continuous integrator, locate each failure in its step (:meth:`run_states`).

        Returns
        -------
        ndarray
            The augmented states (the state x, then the failure times and the running summaries of
            :class:`~balance_opt.sim.rollout.Layout`), shape (size, B); a failed run's summaries stop there.
        """
        pushes = np.atleast_1d(np.asarray(pushes, dtype=float))
        return self.run_states(self.initial_states(pushes), self.pulse_forces(pushes), locate)

    def run_states(self, x0, pulse_force=None, locate: bool = True) -> np.ndarray:
        """The final augmented states of runs from any initial states; failed runs stop early, as in :meth:`run`.

        Parameters
        ----------
        x0 : array_like
            Initial states (q [rad], dq [rad/s]), shape (B, 2n) (or (2n,)): any states, not only right after
            a push.
        pulse_force : array_like, optional
            With a pulse, its force per run [N], shape (B,) (default 0).
        locate : bool
            With the continuous integrator, locate each failure in its step (the failure times then those of
            the continuous-time model; False: the time of the first sample where it was seen, which decides
            survival alike, as :meth:`survives` needs no more).

        Returns
        -------
        ndarray
            The augmented states, shape (size, B) (see :meth:`run`).
        """
        x0 = np.atleast_2d(np.asarray(x0, dtype=float))
        if self.physics.pulse != "off" and pulse_force is None:
            pulse_force = np.zeros(x0.shape[0])
        if self.integrator == "continuous":
            return self._run_continuous(x0, pulse_force, locate)
        aug = self.layout.initial(x0, pulse_force)
        active = np.arange(x0.shape[0])
        self.runs += x0.shape[0]
        for steps, noise in zip(self.schedule, self._noise_chunks):
            self.steps_integrated += steps * active.size
            if active.size == x0.shape[0]:
                aug = self._chunk_fns[steps](aug, self._theta_args, *noise)
            else:
                aug[:, active] = self._chunk_fns[steps](aug[:, active], self._theta_args, *noise)
            active = active[~self._failed_early(aug[:, active])]
            if active.size == 0:
                break
        return aug

    def _run_continuous(self, x0: np.ndarray, pulse_force, locate: bool = True) -> np.ndarray:
        """:meth:`run_states` by the continuous integrator: chunks of trial steps until every run is done,
        then each failure located; the augmented states of :attr:`layout`."""
        C = self.continuous_layout
        aug = C.initial(x0, self.tolerances.h0, pulse_force)
        done_row, h_ev_row = C.index("done"), C.index("h_ev")
        fn, theta, ctrl = self._continuous_fn, self._theta_args, self._ctrl
        self.runs += x0.shape[0]
        active = None  # every run is still going (no copy of its columns needed)
        calls = 2 * int(self.settings.horizon / self.tolerances.h_min / TRIALS_PER_CALL) + 10  # h_min all along
        for _ in range(calls):
            if active is None:
                aug = fn(aug, theta, ctrl)
                going = aug[done_row] < 0.5
                if not going.any():
                    break
                if not going.all():
                    active = np.flatnonzero(going)
            else:
                out = fn(aug[:, active], theta, ctrl)
                aug[:, active] = out
                active = active[out[done_row] < 0.5]
                if active.size == 0:
                    break
        else:
            left = x0.shape[0] if active is None else active.size
            raise ModelError(f"the continuous integration of {left} run(s) did not reach the horizon in "
                             f"{calls} calls; loosen Tolerances or use integrator='fixed'")
        self.steps_integrated += int(aug[C.index("accepted")].sum() + aug[C.index("rejected")].sum())
        failed = np.flatnonzero(aug[h_ev_row] > 0)  # the step of a failure that counts
        if locate and failed.size == aug.shape[1]:
            aug = self._locate_fn(aug, theta, ctrl)
        elif locate and failed.size:
            aug[:, failed] = self._locate_fn(aug[:, failed], theta, ctrl)
        return aug[: self.layout.size]

    def outcomes(self, pushes) -> list[Outcome]:
        """The outcome of each push of a batch: survived or the earliest failure, its time and summaries.

        Parameters
        ----------
        pushes : float or array_like
            Push magnitudes p [kg m/s] (signed: > 0 toward the toes), a number or shape (B,).

        Returns
        -------
        list of Outcome
            One :class:`~balance_opt.sim.outcome.Outcome` per push, in order.

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot, Simulator
        >>> model = Model(Robot.atlas())
        >>> sim = Simulator(model, [0.3546, 1.2473, 1.6096], "atr")
        >>> o = sim.outcomes([30.0])[0]
        >>> o.survived, o.reason, round(o.peak_cop, 6)  # ATR held the CoP on the toe edge, 0.18 m
        (True, 'survived', 0.18)
        """
        pushes = np.atleast_1d(np.asarray(pushes, dtype=float))
        aug = self.run(pushes)
        return [self._outcome(float(p), aug[:, j]) for j, p in enumerate(pushes)]

    def survives(self, pushes) -> np.ndarray:
        """Which pushes are survived, decided for the whole batch at once (as ``Outcome.survived``).

        Parameters
        ----------
        pushes : float or array_like
            Push magnitudes p [kg m/s] (signed: > 0 toward the toes), a number or shape (B,).

        Returns
        -------
        ndarray of bool
            Shape (B,).

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot, Simulator
        >>> model = Model(Robot.atlas())
        >>> sim = Simulator(model, [0.3546, 1.2473, 1.6096], "atr")
        >>> sim.survives([30.0, 50.0])
        array([ True, False])
        """
        return self.survived(self.run(pushes, locate=False))  # (no failure need be located to say it)

    def survived(self, aug: np.ndarray) -> np.ndarray:
        """Which columns of final augmented states are survived runs.

        A survived run has no failure event, a finite state, and passes the success test of the criteria.

        Parameters
        ----------
        aug : ndarray
            Final augmented states [SI units per row], shape (size, B), as :meth:`run` returns them.

        Returns
        -------
        ndarray of bool
            Shape (B,).
        """
        L, c, n = self.layout, self.criteria, self.model.n
        x = aug[: 2 * n]
        ok = ~self._failed_early(aug)
        if c.success == "final":  # (a state that is not finite fails both comparisons)
            ok &= np.abs(x[:n] - self.q_rest[:, None]).max(axis=0) < c.q_tol
            ok &= np.abs(x[n:]).max(axis=0) < c.dq_tol
        else:
            ok &= np.isfinite(x).all(axis=0)
            ok &= (aug[L.index("window_dev_max")] < c.q_tol) & (aug[L.index("window_adapted")] < 0.5)
        return ok

    def _outcome(self, push: float, a: np.ndarray) -> Outcome:
        L, c, n = self.layout, self.criteria, self.model.n
        g = lambda name: float(a[L.index(name)])  # noqa: E731
        events = {"fall": g("t_fall")}
        events |= {reason: g(field) for field, reason in L.events}
        if c.lift_off:
            events["lift_off"] = g("t_liftoff")
        if self.strategy in c.cop_in_rot:
            events["cop_left_rot"] = g("t_cop_exit")
        if c.alpha_range:
            events[self.law.invalid_reason] = g("t_invalid")
        x = a[: 2 * n]
        if not np.all(np.isfinite(x)):
            events["fall"] = min(events["fall"], self.settings.horizon)
        t_fail: float | None
        reason, t_fail = min(events.items(), key=lambda kv: kv[1])
        residual = None
        if t_fail >= NEVER:
            if c.success == "final":
                dev, rate = float(np.max(np.abs(x[:n] - self.q_rest))), float(np.max(np.abs(x[n:])))
                ok = dev < c.q_tol and rate < c.dq_tol
            else:
                dev, rate = g("window_dev_max"), float(g("window_adapted") >= 0.5)
                ok = dev < c.q_tol and rate < 0.5
            reason, t_fail = ("survived", None) if ok else ("not_recovered", self.settings.horizon)
            residual = None if ok else (dev, rate)
        cop_min, cop_max = g("cop_min"), g("cop_max")
        last_switch = g("t_last_switch")
        return Outcome(
            push=push,
            survived=reason == "survived",
            reason=reason,
            t_fail=t_fail,
            peak_cop=cop_max if abs(cop_max) >= abs(cop_min) else cop_min,
            cop_range=(cop_min, cop_max),
            last_switch_s=None if last_switch < 0 else last_switch,
            effort=g("effort"),
            effort_rel=g("effort_rel"),
            peak_tau=tuple(float(v) for v in a[L.peak_tau]),
            alpha_range=(g("alpha_min"), g("alpha_max")),
            min_fy=g("fy_min"),
            residual=residual,
        )

    # ----------------------------------------------------------- trajectory
    def trajectory(self, push: float) -> Trajectory:
        """The full sampled trajectory of one push: every RK4 step from t = 0 to the horizon.

        Parameters
        ----------
        push : float
            The push magnitude p [kg m/s] (signed: > 0 toward the toes).

        Returns
        -------
        Trajectory
            t, q, dq, tau, tau_default, cop, grf, com, mode and alpha per sample, and the
            :class:`~balance_opt.sim.outcome.Outcome` (a failed run is integrated to the horizon here).

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot, Simulator
        >>> model = Model(Robot.atlas())
        >>> sim = Simulator(model, [0.3546, 1.2473, 1.6096], "atr")
        >>> tr = sim.trajectory(30.0)
        >>> tr.t.shape, tr.q.shape, tr.outcome.reason
        ((4001,), (4001, 3), 'survived')
        """
        s, n, L = self.settings, self.model.n, self.layout
        if self._trajectory_fn is None:
            self._trajectory_fn = rollout_function(n, self.model.signs, self.law, s.steps, s.hold_every,
                                                   trajectory=True, physics=self.physics,
                                                   controller=self.control_law)[1]
        aug0 = L.initial(self.initial_states([push]), self.pulse_forces([push]))
        noise = () if self._noise is None else (self._noise,)
        aug, diag = (np.asarray(v) for v in self._trajectory_fn(aug0, self.theta, *noise))
        aug = np.hstack([aug0, aug])  # samples 0..N
        diag = np.hstack([diag, diag[:, -1:]])
        x = aug[: 2 * n].T
        t = np.arange(s.steps + 1) * s.dt
        q, dq = x[:, :n], x[:, n:]
        outcome = self._outcome(float(push), aug[:, -1])
        row = {name: diag[i] for i, name in enumerate(DIAGNOSTICS)}
        k = len(DIAGNOSTICS)
        return Trajectory(
            t=t, q=q, dq=dq,
            tau=diag[k : k + n].T, tau_default=diag[k + n : k + 2 * n].T,
            cop=row["cop"], cop_default=row["cop_default"], grf=np.stack([row["fx"], row["fy"]], axis=1),
            com=self.plant_model.com(q), mode=np.rint(row["mode"]).astype(int), alpha=row["alpha"],
            outcome=outcome, strategy=self.strategy, q_ref=self.q_ref,
        )


def simulate(model: Model, q_ref, push: float, strategy: "str | strategies.Strategy" = "lqr", *,
             settings: Settings | None = None, criteria: Criteria | None = None,
             controller: "str | controllers.Controller | LQR | None" = None,
             locked: bool = False, allow_infeasible: bool = False, perturbation: Push | None = None,
             lqr: LQRDesign | None = None, plant: Robot | None = None, noise: Noise | None = None) -> Trajectory:
    """Push the robot at rest at ``q_ref`` with ``push`` [kg m/s] and simulate the closed loop.

    ``perturbation`` says what the push is (default: an impulse along +x at the CoM), ``controller`` the
    default law (a name, a Controller or a designed LQR; default ``lqr``), ``lqr`` its LQR weights.
    Returns the sampled :class:`Trajectory` with its :class:`Outcome`. An infeasible setpoint is refused
    unless ``allow_infeasible`` (see :class:`Simulator`); ``plant`` and ``noise`` add model error (see there)."""
    sim = Simulator(model, q_ref, strategy, settings, criteria, controller, locked, allow_infeasible=allow_infeasible,
                    push=perturbation, lqr=lqr, plant=plant, noise=noise)
    return sim.trajectory(push)
