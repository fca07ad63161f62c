"""The option sets, defined once: of a simulation, integration :class:`Settings`, failure :class:`Criteria`
(the physical limits among them), the perturbation :class:`Push` and the default law's :class:`LQRDesign`;
of the searches, the bisection of the bounds :class:`BoundSearch` and the pose optimisation :class:`PoseSearch`.

Each is a frozen pydantic dataclass: the Python API (``Settings(horizon=2.0)``,
``dataclasses.replace``, ``asdict``, hashing), the study YAML (``simulation:`` and
``criteria:``; ``bounds:`` and ``optimiser:`` for the searches) and the command line (one flag per
field, see :func:`option_fields`) all use these definitions, their defaults and their checks. Adding a
field here adds the YAML key, the CLI flag (``--field-name``) and the Python keyword. A field's
``description`` gives its unit; it is the text of its ``--help`` line.

A bad value raises a :class:`pydantic.ValidationError` (a :class:`ValueError`) whose
message names the field and what to change; :func:`build` turns it into an
:class:`~balance_opt.errors.OptionError` of one line.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BeforeValidator, ConfigDict, Field, StrictBool, ValidationError, model_validator
from pydantic.dataclasses import dataclass, is_pydantic_dataclass
from pydantic.fields import FieldInfo

from balance_opt._util.limits import MAX_STARTS
from balance_opt.errors import OptionError

__all__ = ["Settings", "Criteria", "Push", "Noise", "LQRDesign", "BoundSearch", "PoseSearch", "MAX_STEPS", "FALL_ANGLE",
           "MIN_RELATIVE_TOL", "METHODS", "MAP_METHODS", "MAX_PUSH", "MAX_ANGLE", "MAX_DIRECTION", "MAX_COP_TOL",
           "MAX_HORIZON", "MAX_DT", "MAX_FALL_ANGLE", "MAX_HEIGHT", "build",
           "finite_number", "option_fields", "number_fields", "describe_error"]

# The most RK4 steps one push may take (the 60 s horizon at dt = 6 us): beyond it a trajectory alone needs gigabytes.
MAX_STEPS = 10_000_000
FALL_ANGLE = math.pi / 2  # [rad] default fall angle
MIN_RELATIVE_TOL = 1e-12  # a bound's tol / p_max below this: the bisection would go below double resolution
METHODS = ("continuous", "fixed", "fast", "reference")  # the paths of the bound search (balance_opt.bounds.search)
MAP_METHODS = ("continuous", "fixed")  # how a survival map's cells and row bounds are integrated
# The plausible ranges of the inputs with no natural bound: a push (an impulse or a pulse's F * duration) beyond
# MAX_PUSH overflows the state to inf and nan in the first step; a joint angle beyond MAX_ANGLE or a push direction
# beyond MAX_DIRECTION is no angle anyone means (cos and sin of 1e300 are rounding noise).
MAX_PUSH = 1e6  # [kg m/s]
MAX_ANGLE = 4 * math.pi  # [rad] |q_i| of a pose
MAX_DIRECTION = 2 * math.pi  # [rad] |direction| of a push
MAX_COP_TOL = 1.0  # [m] a CoP tolerance beyond a foot's length (not counting RoT exits at all: cop_in_rot [])
# Beyond these a value is in another unit (ms for s, degrees for rad, cm for m), never a setting anyone means
# for a humanoid's push recovery (which is over within seconds); each is refused with the conversion.
MAX_HORIZON = 60.0  # [s] the simulated time after a push
MAX_DT = 0.05  # [s] the RK4 step (above DT_ACCURACY_LIMIT, 5 ms, a warning says results may be inaccurate)
MAX_FALL_ANGLE = math.pi  # [rad] a joint turned further from its setpoint has fallen whatever the threshold
MAX_HEIGHT = 5.0  # [m] a height above the ankle (of a push point, of the CoM)
_CONFIG = ConfigDict(extra="forbid")  # numbers and names are checked by their validators; booleans are Strict


def finite_number(v: Any, text: bool = False) -> float:
    """A finite real number as a float: the one check of every real-valued input (option fields,
    command-line numbers, task inputs, robot and pose numbers).

    Parameters
    ----------
    v : int, float, numpy scalar (or str, with ``text``)
        The value; booleans are refused.
    text : bool
        Parse a string (``"0.5"``, ``"1e-3"``: a command-line value); else a string is refused.

    Raises
    ------
    ValueError
        ``must be a finite number, got ...`` for anything else (``nan``, ``inf``, ``"x"``, ``True``).
    """
    if isinstance(v, str) and text:
        try:
            v = float(v)
        except ValueError:
            raise ValueError(f"must be a finite number, got {v!r}") from None
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ValueError(f"must be a finite number, got {v!r}")
    if not math.isfinite(float(v)):
        raise ValueError(f"must be a finite number, got {v!r}")
    return float(v)




def _positive(v: Any) -> float:
    v = finite_number(v)
    if not v > 0:
        raise ValueError(f"must be > 0, got {v:g}")
    return v


def _strategy_names(v: Any) -> tuple[str, ...]:
    """Strategy references: registered names or ``path/to/file.py:Name``. Whether each names a strategy is
    checked where the strategies are known (:func:`balance_opt.sim.strategies.resolve_criteria`, which every
    simulator applies, and a study's checks)."""
    if isinstance(v, str) or not isinstance(v, (list, tuple)):
        raise ValueError(f"must be a list of strategy names, e.g. [lqr], got {v!r}")
    out = []
    for s in v:
        if not isinstance(s, str) or not s.strip():
            raise ValueError(f"must be a list of strategy names, e.g. [lqr], got the entry {s!r}")
        out.append(s.strip())
    return tuple(out)


def _non_negative(v: Any) -> float:
    v = finite_number(v)
    if not v >= 0:
        raise ValueError(f"must be >= 0, got {v:g}")
    return v


def _torque_limits(v: Any) -> tuple[float | None, ...] | None:
    """Per-joint torque limits [N m]: a list of numbers, each > 0, ``null`` (or ``inf``, stored as
    None so that the option set stays JSON) for a joint without a limit."""
    if v is None:
        return None
    if isinstance(v, str) or not isinstance(v, (list, tuple, np.ndarray)) or len(v) == 0:
        raise ValueError(f"must be a list of per-joint torque limits [N m], e.g. [150, null, null], got {v!r}")
    out: list[float | None] = []
    for i, x in enumerate(v):  # [i]: 0-based, as the sweep keys
        if x is None or (isinstance(x, (float, np.floating)) and x == math.inf):
            out.append(None)
            continue
        if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)) or math.isnan(float(x)):
            raise ValueError(f"entry [{i}] must be a number [N m] (null: unlimited), got {x!r}")
        if not float(x) > 0:
            raise ValueError(f"entry [{i}]: a torque limit must be > 0 N m (null: unlimited), got {float(x):g}")
        out.append(float(x))
    return tuple(out)


def _whole(minimum: int, maximum: int | None = None):
    """A validator: a whole number (int or numpy integer; not a bool, a float or a string) >= ``minimum``
    (and <= ``maximum``: a size of work, see :mod:`balance_opt._util.limits`)."""
    def check(v: Any) -> int:
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise ValueError(f"must be a whole number >= {minimum}, got {v!r}")
        if v < minimum:
            raise ValueError(f"must be a whole number >= {minimum}, got {v}")
        if maximum is not None and v > maximum:
            raise ValueError(f"must be a whole number <= {maximum:,} (the work limit), got {int(v):,}")
        return int(v)
    return BeforeValidator(check)


def _direction(v: Any) -> float:
    v = finite_number(v)
    if not abs(v) <= MAX_DIRECTION:
        raise ValueError(f"must be an angle within [-2 pi, 2 pi] rad (|direction| <= {MAX_DIRECTION:.4f}), got {v:g}")
    return v


def _cop_tol(v: Any) -> float:
    v = _non_negative(v)
    if not v <= MAX_COP_TOL:
        raise ValueError(f"must be at most {MAX_COP_TOL:g} m (beyond any foot; to not count RoT exits at all, give "
                         f"cop_in_rot an empty list), got {v:g}")
    return v


def _push_size(v: Any) -> float:
    """A push magnitude [kg m/s]: > 0 and at most MAX_PUSH."""
    v = _positive(v)
    if not v <= MAX_PUSH:
        raise ValueError(f"must be at most {MAX_PUSH:g} kg m/s (a plausible push), got {v:g}")
    return v


def _at_most(limit: float, unit: str, hint, limit_text: str = ""):
    """A validator: a number > 0 and at most ``limit`` [``unit``] (``limit_text``: the limit in words); beyond
    it the message suggests the unit (``hint(value)``: the value read in the unit the user probably meant)."""
    def check(v: Any) -> float:
        v = _positive(v)
        if not v <= limit:
            raise ValueError(f"{v:g} {unit} is over {limit_text or f'{limit:g} {unit}'}; {hint(v)}")
        return v
    return BeforeValidator(check)


def _seconds_hint(v: float) -> str:
    return "it is in seconds" + (f" ({v:g} ms = {v / 1000:g} s)" if v / 1000 <= MAX_HORIZON else "")


def _radians_hint(v: float) -> str:
    return "it is in radians" + (f" ({v:g} deg = {math.radians(v):.4f} rad)" if abs(v) <= 360 else "")


def _metres_hint(v: float) -> str:
    return "it is in metres" + (f" ({v:g} cm = {v / 100:g} m)" if v / 100 <= MAX_HEIGHT else "")


Positive = Annotated[float, BeforeValidator(_positive)]
Finite = Annotated[float, BeforeValidator(finite_number)]
NonNegative = Annotated[float, BeforeValidator(_non_negative)]


@dataclass(frozen=True, config=_CONFIG)
class Settings:
    """Integration settings of one push: the horizon, the RK4 step, the control period and a delay.

    The same fields are the study YAML's ``simulation:`` keys and the command line's ``--horizon``,
    ``--dt``, ``--control-period`` and ``--delay``.

    Parameters
    ----------
    horizon : float
        Simulated time after the push [s], > 0 and at most 60 (a longer one is in ms, not s), a whole
        number of steps ``dt`` (at most 1e7 steps).
    dt : float
        The fixed RK4 step [s], > 0 and at most 0.05. Above 5 ms the command line and a study warn (the
        bounds were measured to agree with a 0.5 ms step to within 0.01 kg m/s up to 5 ms).
    control_period : float or None
        Zero-order hold of the default torques [s], a positive multiple of ``dt``; None evaluates the
        law at every RK4 stage (continuously).
    delay : float
        Sensing/actuation delay [s], a whole multiple of ``dt`` shorter than the horizon: the law acts
        on the state this old (0: none).

    Raises
    ------
    pydantic.ValidationError
        A value out of range or inconsistent (a horizon that is not a whole number of steps, a horizon
        over 60 s or a step over 0.05 s, which suggest milliseconds, ...); the message names the field. It
        is a :class:`ValueError`.

    Examples
    --------
    >>> from balance_opt import Settings
    >>> Settings(horizon=2.0).steps
    2000
    >>> Settings(dt=0.002, control_period=0.01).hold_every
    5
    """

    horizon: Annotated[float, _at_most(MAX_HORIZON, "s", _seconds_hint)] = Field(
        default=4.0, description="simulated time after the push [s], at most 60")
    dt: Annotated[float, _at_most(MAX_DT, "s", _seconds_hint)] = Field(
        default=1e-3, description="RK4 step [s], at most 0.05")
    control_period: Positive | None = Field(
        default=None, description="zero-order hold of the default torques [s], a multiple of dt (none: continuous)")
    delay: NonNegative = Field(
        default=0.0, description="sensing/actuation delay: the law acts on the state this old [s], a multiple of dt "
                         "(0: none)")

    @model_validator(mode="after")
    def _consistent(self) -> "Settings":
        steps = self.horizon / self.dt
        too_many = not steps <= MAX_STEPS  # also an infinite ratio (horizon 1e308), which cannot be rounded
        if too_many or abs(steps - round(steps)) > 1e-6 * steps:
            if too_many:
                raise ValueError(f"horizon/dt = {self.horizon:g}/{self.dt:g} = {steps:.3g} RK4 steps per push; at "
                                 f"most {MAX_STEPS:.0e} are allowed (a shorter horizon or a larger dt)")
            raise ValueError(f"horizon {self.horizon} s must be a whole number of steps dt={self.dt} s")
        if self.control_period is not None:
            k = self.control_period / self.dt
            if not k <= MAX_STEPS:  # longer than any horizon (and possibly too large to round)
                raise ValueError(f"control_period {self.control_period:g} s is {k:.3g} steps dt={self.dt:g} s; at "
                                 f"most {MAX_STEPS:.0e} are allowed (a shorter period, or none: continuous)")
            if abs(k - round(k)) > 1e-6 * max(k, 1) or round(k) < 1:
                raise ValueError(
                    f"control_period {self.control_period} s must be a positive multiple of dt={self.dt} s")
        if self.delay >= self.horizon:  # before the multiple of dt: a huge delay cannot be rounded
            raise ValueError(f"delay {self.delay} s must be shorter than the horizon {self.horizon} s")
        k = self.delay / self.dt
        if abs(k - round(k)) > 1e-6 * max(k, 1):
            raise ValueError(f"delay {self.delay} s must be a whole multiple of dt={self.dt} s (0: none)")
        return self

    @property
    def steps(self) -> int:
        """RK4 steps per push."""
        return int(round(self.horizon / self.dt))

    @property
    def hold_every(self) -> int:
        """RK4 steps per control period (0: the law acts continuously)."""
        return 0 if self.control_period is None else int(round(self.control_period / self.dt))

    @property
    def delay_steps(self) -> int:
        """RK4 steps of the sensing/actuation delay (0: the law acts on the current state)."""
        return int(round(self.delay / self.dt))


@dataclass(frozen=True, config=_CONFIG)
class Criteria:
    """What counts as surviving a push: the failure criteria, the physical limits and the success test.

    A run fails at the earliest failure event that these criteria count; a run without one survives
    if it passes the success test. The physical limits (``torque_limit``, ``mu``, ``joint_limits``) are
    off by default. The same fields are the study YAML's ``criteria:`` keys and the command line's
    ``--cop-in-rot``, ``--fall-angle``, ... (see :mod:`balance_opt.sim.simulator` and the concepts page).

    Parameters
    ----------
    cop_in_rot : tuple of str
        The strategies that fail (``cop_left_rot``) as soon as their CoP leaves the Region of Trust:
        names or ``path/file.py:Name`` references (default ``("lqr",)``, the paper's definition).
    fall_angle : float
        A fall: any ``|q_i - q_ref,i|`` above it [rad], in (0, pi] (default pi/2; a larger value is in
        degrees, not radians); the rollout freezes there.
    lift_off : bool
        Fail (``lift_off``) when the ground reaction ``f_y <= 0``: the foot would leave the ground.
    alpha_range : bool
        Fail where a strategy's adaptation is not meaningful (its ``invalid_reason``; UTR:
        ``alpha_out_of_range`` for alpha outside [0, 1]).
    success : {"final", "window"}
        ``final``: at the horizon ``max |q - q_rest| < q_tol`` and ``max |dq| < dq_tol``; ``window``: over
        the last ``window`` seconds the default law active throughout and ``max |q - q_rest| < q_tol``
        (``q_rest``: see ``settle_at``).
    settle_at : {"rest", "setpoint"}
        Where a run starts at rest and must come back to. ``rest`` (the default): the plant's *rest pose*
        under the law, the equilibrium where the law's torques hold the plant still, which is the setpoint
        itself unless the plant differs from the law's model (``Simulator(plant=...)``; a 10 % heavier
        plant under the nominal law rests up to 0.2 rad from the setpoint): the plant stands there before
        the push, is pushed there and recovers by coming back to rest there. Where no rest pose lies within
        the fall angle of the setpoint, the setpoint (with a warning). ``setpoint``: always ``q_ref``, so a
        plant that rests off the setpoint starts out of equilibrium and survives no push.
    q_tol : float
        Success: the largest joint deviation from the rest pose (``settle_at``) [rad], in (0, pi].
    dq_tol : float
        Success (``final``): the largest joint rate at the horizon [rad/s], > 0.
    window : float
        Success (``window``): the settling window before the horizon [s], shorter than the horizon.
    cop_tol : float
        How far the CoP may pass a RoT edge before ``cop_in_rot`` counts it [m], >= 0.
    torque_limit : tuple of (float or None), or None
        Per-joint torque limits ``|tau_i| <= limit_i`` [N m], one per joint, None (or inf) for an
        unlimited joint; None: no limits. A limit below the setpoint's steady torque is refused.
    torque_limit_action : {"fail", "saturate"}
        ``fail``: a failure ``torque_limit`` once a strategy's torque exceeds a limit; ``saturate``: the
        plant clips the torques to the limits and the dynamics decide.
    mu : float or None
        Friction coefficient [-], >= 0: ``|f_x| > mu f_y`` is a failure ``slip`` (None: no friction limit).
    joint_limits : bool
        Fail (``joint_limit``) when a joint leaves the robot's ``[lower, upper]`` during recovery.

    Raises
    ------
    pydantic.ValidationError
        A value out of range; the message names the field. It is a :class:`ValueError`.

    Examples
    --------
    >>> from balance_opt import Criteria
    >>> Criteria().cop_in_rot, Criteria().success
    (('lqr',), 'final')
    >>> Criteria(mu=0.6, torque_limit=[150, None, None]).torque_limit
    (150.0, None, None)
    """

    cop_in_rot: Annotated[tuple[str, ...], BeforeValidator(_strategy_names)] = Field(
        default=("lqr",), description="strategies that fail as soon as the CoP leaves the Region of Trust")
    fall_angle: Annotated[float, _at_most(MAX_FALL_ANGLE, "rad", _radians_hint, "pi rad (3.1416)")] = Field(
        default=FALL_ANGLE, description="a fall: any |q_i - q_ref,i| above it [rad], at most pi")
    lift_off: StrictBool = Field(default=True, description="fail when the ground reaction f_y <= 0 (the foot lifts)")
    alpha_range: StrictBool = Field(
        default=True, description="fail where the strategy's adaptation is not meaningful (UTR: alpha outside [0, 1])")
    success: Literal["final", "window"] = Field(
        default="final", description="final: at rest at the horizon; window: settled over the last `window` s")
    settle_at: Literal["rest", "setpoint"] = Field(
        default="rest", description="success measures |q - q_rest| from the plant's rest pose under the law (rest; "
                                    "the setpoint without model error) or |q - q_ref| (setpoint)")
    q_tol: Annotated[float, _at_most(MAX_FALL_ANGLE, "rad", _radians_hint, "pi rad (3.1416)")] = Field(
        default=1e-2, description="success: max |q - q_rest| below it [rad], at most pi")
    dq_tol: Positive = Field(default=5e-2, description="success (final): max |dq| below it [rad/s]")
    window: Positive = Field(default=1.0, description="success (window): the settling window before the horizon [s]")
    cop_tol: Annotated[float, BeforeValidator(_cop_tol)] = Field(
        default=1e-9, description="the CoP may pass a RoT edge by this much before it counts [m], 0 to 1")
    torque_limit: Annotated[tuple[float | None, ...] | None, BeforeValidator(_torque_limits)] = Field(
        default=None, description="per-joint torque limits |tau_i| <= limit_i [N m], one per joint, none (or inf): "
                                  "that joint unlimited (none: no limits)")
    torque_limit_action: Literal["fail", "saturate"] = Field(
        default="fail", description="fail: a failure torque_limit once a strategy's torque exceeds a limit; saturate: "
                                    "the plant clips the torque to the limits and the dynamics decide")
    mu: NonNegative | None = Field(
        default=None,
        description="friction coefficient [-]: |f_x| > mu f_y is a failure slip (none: no friction limit)")
    joint_limits: StrictBool = Field(
        default=False, description="fail (joint_limit) when a joint leaves the robot's [lower, upper] during recovery")


def _matrix(v: Any) -> tuple | None:
    """LQR weights: a diagonal (a list of numbers) or a full matrix (a list of rows), finite."""
    if v is None:
        return None
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, str) or not isinstance(v, (list, tuple)) or len(v) == 0:
        raise ValueError(f"must be a diagonal [w1, w2, ...] or a matrix [[...], [...]], got {v!r}")
    if all(isinstance(row, (list, tuple, np.ndarray)) for row in v):
        rows = tuple(tuple(finite_number(x) for x in row) for row in v)
        if any(len(row) != len(rows) for row in rows):
            raise ValueError(f"a full weight matrix must be square, got rows of lengths {[len(r) for r in rows]}")
        return rows
    return tuple(finite_number(x) for x in v)


Weights = Annotated[tuple | None, BeforeValidator(_matrix)]


@dataclass(frozen=True, config=_CONFIG)
class Push:
    """The perturbation whose signed magnitude p a simulation or a bound varies.

    ``impulse``: an impulse p [kg m/s] (``dq+ = M^-1 J_r^T u p``); ``pulse``: a force of p / duration [N]
    for ``duration`` [s] from t = 0, so p is the pulse's impulse F * duration [kg m/s] and bounds are in
    those terms. It acts at the overall CoM (no ``height`` or ``link``), at the chain's point at ``height``
    [m] above the ankle in the setpoint, or at ``offset`` [m] along link ``link`` (1-based) from its lower
    joint; along ``u = (cos direction, sin direction)`` (``direction`` [rad] from +x toward +y; 0: +x).
    The default, ``Push()``, is the paper's push: an impulse along +x at the CoM. The same fields are a
    study's ``perturbation:`` keys and the command line's ``--push-*`` flags.

    Parameters
    ----------
    kind : {"impulse", "pulse"}
        An instantaneous impulse, or a constant force for ``duration`` seconds.
    height : float or None
        The push point's height above the ankle in the setpoint [m], in (0, 5] (None: the CoM, or ``link``).
    link : int or None
        The link the push point is on, 1 = the lowest (with ``offset``; None: the CoM, or ``height``).
    offset : float
        The push point's distance along ``link`` from its lower joint [m], >= 0.
    direction : float
        The push direction from +x toward +y [rad], within [-2 pi, 2 pi] (0: horizontal, toward the toes).
    duration : float or None
        The pulse's duration [s] (``kind="pulse"`` only; it must end within the horizon).
    law_sees_force : bool
        ``kind="pulse"`` only: the law's model includes the pulse's force (its generalised force
        ``J_r^T F`` and ``-F`` in the ground reaction), so that the switching test and ATR's, UTR's and MNP's
        edge condition use the true CoP and an adapting strategy keeps it in the RoT during the pulse.
        False (the default, the paper's law): the law is blind to the force and the true CoP may leave
        the RoT while the pulse lasts. It is a property of the perturbation (what the robot's sensing knows
        of it), so it lives here with the pulse it describes.

    Raises
    ------
    pydantic.ValidationError
        A value out of range, a pulse without a duration, a point given both by height and by link;
        the message names the field. It is a :class:`ValueError`.

    Examples
    --------
    >>> from balance_opt import Push
    >>> Push().is_default, Push().at_com
    (True, True)
    >>> shove = Push(kind="pulse", duration=0.1, height=1.2)  # 0.1 s at 1.2 m: p = F * 0.1 s
    >>> shove.at_com, shove.is_default
    (False, False)
    """

    kind: Literal["impulse", "pulse"] = Field(default="impulse", description="impulse (instantaneous) or pulse "
                                                                             "(a force for duration s)")
    height: Annotated[float, _at_most(MAX_HEIGHT, "m", _metres_hint)] | None = Field(
        default=None, description="push point: height above the ankle in the setpoint [m] (none: the CoM, or "
                                  "link/offset)")
    link: Annotated[int, _whole(1)] | None = Field(default=None, description="push point: link number, 1 = the "
                                                                               "lowest (with offset; none: the CoM "
                                                                               "or height)")
    offset: NonNegative = Field(default=0.0, description="push point: distance along the link from its lower joint [m]")
    direction: Annotated[float, BeforeValidator(_direction)] = Field(
        default=0.0, description="push direction from +x toward +y [rad], within [-2 pi, 2 pi] (0: horizontal, +x)")
    duration: Positive | None = Field(default=None, description="pulse duration [s] (kind pulse only)")
    law_sees_force: StrictBool = Field(default=False, description="the law's model includes the pulse's force "
                                                                  "(kind pulse only; default: blind to it)")

    @model_validator(mode="after")
    def _consistent(self) -> "Push":
        if self.law_sees_force and self.kind != "pulse":
            raise ValueError("law_sees_force applies to kind pulse only (an impulse has no force during the run)")
        if self.kind == "pulse" and self.duration is None:
            raise ValueError("a pulse needs its duration [s], e.g. duration: 0.05")
        if self.kind == "impulse" and self.duration is not None:
            raise ValueError("duration applies to kind pulse only; remove it or set kind: pulse")
        if self.height is not None and self.link is not None:
            raise ValueError("give the push point by height or by link and offset, not both")
        if self.link is None and self.offset != 0.0:
            raise ValueError("offset needs link (the link it is measured along)")
        return self

    @property
    def at_com(self) -> bool:
        """Whether the push acts at the overall CoM."""
        return self.height is None and self.link is None

    @property
    def is_default(self) -> bool:
        """The paper's push: an impulse along +x at the CoM."""
        return self == Push()


@dataclass(frozen=True, config=_CONFIG)
class Noise:
    """Measurement noise on the state the law sees (not the plant): seeded, reproducible.

    At every RK4 step k the law acts on ``x_k + w_k`` with ``w_k = (sigma_q e_q, sigma_dq e_dq)``, ``e``
    independent standard normal numbers drawn by ``numpy.random.default_rng(seed)`` for the whole horizon
    (held over the step's RK4 stages). Every push of a simulator sees the same sequence, so the outcome of a
    push is a function of the push and the seed (a bound is well defined); another seed is another
    realisation. Zero sigmas are no noise (the simulator then runs exactly the noise-free rollout).

    Parameters
    ----------
    q : float
        sigma_q, the standard deviation of the joint angles' noise [rad], >= 0.
    dq : float
        sigma_dq, the standard deviation of the joint rates' noise [rad/s], >= 0.
    seed : int
        The seed of the noise sequence, >= 0.

    Examples
    --------
    >>> from balance_opt.options import Noise
    >>> Noise(q=1e-3, dq=1e-2, seed=7).is_off, Noise().is_off
    (False, True)
    """

    q: NonNegative = Field(default=0.0, description="joint angle noise standard deviation [rad]")
    dq: NonNegative = Field(default=0.0, description="joint rate noise standard deviation [rad/s]")
    seed: Annotated[int, _whole(0)] = Field(default=0, description="seed of the noise sequence")

    @property
    def is_off(self) -> bool:
        """Whether both standard deviations are zero (no noise)."""
        return self.q == 0.0 and self.dq == 0.0

    def sequence(self, n: int, steps: int) -> np.ndarray:
        """The noise sequence of a run: one column per RK4 step, drawn from ``seed``.

        Parameters
        ----------
        n : int
            The chain's joints.
        steps : int
            The RK4 steps of the horizon.

        Returns
        -------
        ndarray
            Shape (2n, steps): rows q [rad] then dq [rad/s], column k added to the state the law sees at step k.
        """
        e = np.random.default_rng(self.seed).standard_normal((2 * n, steps))
        return e * np.r_[np.full(n, self.q), np.full(n, self.dq)][:, None]


@dataclass(frozen=True, config=_CONFIG)
class LQRDesign:
    """The default law's LQR weights, as plain data (a study's ``lqr:``, the ``--lqr-*`` flags).

    ``Q`` weighs x = (q, dq) (2n) and ``R`` the torques (n), each a diagonal or a full matrix (None:
    the paper's ``Q = diag(1 I, 0 I)``, ``R = 0.1 I``), in ``coordinates``: the relative joint angles of
    Eq. (1) or the absolute link angles (see :class:`balance_opt.dynamics.lqr.LQR`).

    Parameters
    ----------
    Q : sequence of float, sequence of sequences of float, or None
        State weights on (q, dq) [-]: a diagonal of 2n values or a 2n x 2n matrix (None: diag(1 I, 0 I)).
    R : sequence of float, sequence of sequences of float, or None
        Torque weights [-]: a diagonal of n values or an n x n matrix (None: 0.1 I).
    coordinates : {"relative", "absolute"}
        What Q and R weigh: the relative joint angles (Eq. 1) or the absolute link angles.

    Raises
    ------
    pydantic.ValidationError
        A weight that is not finite, a matrix that is not square; the message names the field. (Whether
        the sizes fit the robot and the matrices are definite is checked by :class:`~balance_opt.dynamics.lqr.LQR`.)

    Examples
    --------
    >>> from balance_opt import LQRDesign
    >>> Q, R = LQRDesign(Q=[1, 1, 1, 0, 0, 0], R=[0.1, 0.1, 0.1]).matrices()
    >>> Q.shape, R.shape
    ((6, 6), (3, 3))
    >>> LQRDesign().matrices()  # the paper's weights
    (None, None)
    """

    Q: Weights = Field(default=None, description="state weights on (q, dq): a diagonal of 2n values or a 2n x 2n "
                                                 "matrix [-] (none: diag(1 I, 0 I))")
    R: Weights = Field(default=None, description="torque weights: a diagonal of n values or an n x n matrix [-] "
                                                 "(none: 0.1 I)")
    coordinates: Literal["relative", "absolute"] = Field(
        default="relative", description="what Q and R weigh: relative joint angles (Eq. 1) or absolute link angles")

    def matrices(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The weights as arrays (a diagonal made a matrix).

        Returns
        -------
        Q, R : ndarray or None
            Q [-], shape (2n, 2n), and R [-], shape (n, n); None where the paper's default applies.
        """
        def full(w):
            if w is None:
                return None
            a = np.asarray(w, dtype=float)
            return np.diag(a) if a.ndim == 1 else a
        return full(self.Q), full(self.R)


def _one_or_pair(item, what: str, pair: str):
    """A validator of one value for both sides of a bound search, or a pair ``pair`` (p+ first), each by
    ``item``."""
    def check(v: Any):
        if isinstance(v, (list, tuple, np.ndarray)) and not isinstance(v, str):
            if len(v) == 1:
                return item(v[0])
            if len(v) != 2:
                raise ValueError(f"must be one {what} or two, {pair}, got {v!r}")
            return (item(v[0]), item(v[1]))
        return item(v)
    return check


# where a bound's bracketing starts [kg m/s], and its first step as a multiple of that [-]:
# one for both sides, or (p+, |p-|)
_guess = _one_or_pair(_push_size, "magnitude", "(p+, |p-|) [kg m/s]")
_spread = _one_or_pair(_positive, "multiple", "(p+, p-) of the guess [-]")


@dataclass(frozen=True, config=_CONFIG)
class BoundSearch:
    """How the perturbation bounds are searched: the tolerance, the path, the bracketing and the cap.

    The options of :func:`balance_opt.bounds.search.bounds_of` and
    :func:`~balance_opt.bounds.search.perturbation_bounds`, a study's ``bounds:`` keys and the ``bounds``
    command's ``--tol``, ``--check``, ``--method``, ``--guess``, ``--spread``, ``--p-max``.

    Parameters
    ----------
    tol : float
        The bisection tolerance of each bound [kg m/s], > 0: ``p_plus <= true bound < p_plus + tol``.
    check : bool
        Test survival at 0.25, 0.5 and 0.75 of each bound (monotonicity; a violation is noted in
        ``Bounds.notes``).
    method : {"continuous", "fixed", "fast", "reference"}
        ``continuous`` (the default): the bounds of the continuous-time model (error-controlled
        integration, failures located in time; a delayed law or a model error takes the fixed-step path,
        noted); ``fixed`` (``fast`` is its former name): the bounds at the fixed RK4 step ``Settings.dt``, a
        coarse-step prediction confirmed at that step; ``reference``: bisection at the fixed step. ``fixed``
        and ``reference`` give the same bounds to within ``tol``, and ``continuous`` too where the fixed
        step resolves the criteria (see :mod:`balance_opt.bounds.search`).
    guess : float or (float, float)
        Where each side's bracketing starts [kg m/s]: one magnitude, or ``(p+, |p-|)``.
    spread : float or (float, float)
        The first bracketing step as a multiple of the guess [-], > 0: one for both sides, or
        ``(p+, p-)``.
    p_max : float
        No larger push is tried [kg m/s], at most 1e6; a side that survives it is reported as ``p_max``.

    Raises
    ------
    pydantic.ValidationError
        A value out of range, or a ``tol`` that double precision cannot resolve at ``p_max``; the message
        names the field. It is a :class:`ValueError`.

    Examples
    --------
    >>> from balance_opt import BoundSearch
    >>> BoundSearch().tol, BoundSearch().method
    (0.01, 'continuous')
    >>> BoundSearch(guess=(45.0, 20.0)).magnitudes
    (45.0, 20.0)
    """

    tol: Positive = Field(default=0.01, description="bisection tolerance of each bound [kg m/s]")
    check: StrictBool = Field(default=True, description="test survival at 0.25, 0.5 and 0.75 of each bound "
                                                        "(monotonicity; a violation is noted)")
    method: Literal["fast", "fixed", "continuous", "reference"] = Field(
        default="continuous", description="continuous: the continuous-time model's bounds (error-controlled steps, "
                                          "located failures); fixed (or fast): coarse-step prediction confirmed at "
                                          "the fixed RK4 step; reference: bisection at that step (the same bounds "
                                          "to within tol)")
    guess: Annotated[float | tuple[float, float], BeforeValidator(_guess)] = Field(
        default=40.0, description="where each side's bracketing starts: one magnitude, or p+,|p-| [kg m/s]")
    spread: Annotated[float | tuple[float, float], BeforeValidator(_spread)] = Field(
        default=1.0, description="the first bracketing step as a multiple of the guess: one, or p+,p- [-]")
    p_max: Annotated[float, BeforeValidator(_push_size)] = Field(
        default=2000.0, description="no larger push is tried; a side that survives it is reported as p_max [kg m/s], "
                                    "at most 1e6")

    @model_validator(mode="after")
    def _resolvable(self) -> "BoundSearch":
        if self.tol < MIN_RELATIVE_TOL * self.p_max:
            raise ValueError(f"tol = {self.tol:g} kg m/s is below what double precision resolves for pushes up to "
                             f"p_max = {self.p_max:g} kg m/s; it needs tol >= {MIN_RELATIVE_TOL * self.p_max:g} kg m/s")
        return self

    @property
    def magnitudes(self) -> tuple[float, float]:
        """The guess as ``(p+, |p-|)`` [kg m/s]."""
        return self.guess if isinstance(self.guess, tuple) else (self.guess, self.guess)

    @property
    def spreads(self) -> tuple[float, float]:
        """The spread as ``(p+, p-)`` [-]."""
        return self.spread if isinstance(self.spread, tuple) else (self.spread, self.spread)


@dataclass(frozen=True, config=_CONFIG)
class PoseSearch:
    """How a pose is optimised: the multistart, and the robust criteria's local searches and bounds.

    The options of :func:`balance_opt.poses.optimise.optimise_pose`, a study's ``optimiser:`` keys and the
    ``pose`` command's ``--starts``, ``--seed``, ``--refine``, ``--opt-tol``, ``--sym-tol``, ``--fd-step``,
    ``--max-iter`` and ``--scan``.

    Parameters
    ----------
    starts : int
        Seeded space-filling starts (least effort: IPOPT multistart; robust criteria: the poses the
        local searches start from), at least 1 and at most 100000.
    seed : int
        The seed of the starts, >= 0.
    refine : int
        Robust criteria: local searches from the best starts, >= 1.
    opt_tol : float
        Robust criteria: the bound tolerance inside the optimisation [kg m/s], > 0.
    sym_tol : float
        Robust criterion: ``|p+ + p-|`` counted as symmetric [kg m/s], > 0.
    fd_step : float
        Robust criteria: the finite-difference step of the bound gradients, also the smallest trust
        radius [rad], > 0.
    max_iter : int
        Robust criteria: iterations per local search, >= 1.
    scan : int
        Robust criteria: poses of a dense scan of the height manifold that the result must match or beat,
        reported as a certificate (0: no scan; at most 100000).

    Raises
    ------
    pydantic.ValidationError
        A value out of range; the message names the field. It is a :class:`ValueError`.

    Examples
    --------
    >>> from balance_opt import PoseSearch
    >>> PoseSearch().starts, PoseSearch(starts=4, scan=200).effort_part == PoseSearch(starts=4)
    (16, True)
    """

    starts: Annotated[int, _whole(1, MAX_STARTS)] = Field(default=16, description="seeded space-filling starts "
                                                                                  "(at most 100000)")
    seed: Annotated[int, _whole(0)] = Field(default=0, description="seed of the starts")
    refine: Annotated[int, _whole(1)] = Field(
        default=2, description="robust criteria: local searches from the best starts")
    opt_tol: Positive = Field(default=1e-3, description="robust criteria: bound tolerance inside the optimisation "
                                                        "[kg m/s]")
    sym_tol: Positive = Field(default=0.05, description="robust criterion: |p+ + p-| counted as symmetric [kg m/s]")
    fd_step: Positive = Field(default=5e-3, description="robust criteria: finite-difference step of the bound "
                                                        "gradients, also the smallest trust radius [rad]")
    max_iter: Annotated[int, _whole(1)] = Field(default=25, description="robust criteria: iterations per local "
                                                                        "search")
    scan: Annotated[int, _whole(0, MAX_STARTS)] = Field(
        default=0, description="robust criteria: poses of a dense scan of the height manifold that the result must "
                               "match or beat, reported as a certificate (0: no scan; at most 100000)")

    @model_validator(mode="after")
    def _resolvable(self) -> "PoseSearch":
        p_max = BoundSearch().p_max  # the inner bounds search pushes up to the default p_max
        if self.opt_tol < MIN_RELATIVE_TOL * p_max:
            raise ValueError(f"opt_tol = {self.opt_tol:g} kg m/s is below what double precision resolves for pushes "
                             f"up to {p_max:g} kg m/s; it needs opt_tol >= {MIN_RELATIVE_TOL * p_max:g} kg m/s")
        return self

    @property
    def effort_part(self) -> "PoseSearch":
        """The fields a least-effort pose depends on (starts, seed), the others at their defaults.

        What the store key of a least-effort pose hashes.
        """
        return PoseSearch(starts=self.starts, seed=self.seed)


def option_fields(cls: type) -> dict[str, FieldInfo]:
    """The fields of an option set in order: ``{name: FieldInfo}`` with ``.default``, ``.annotation``
    and ``.description`` (the meaning and unit)."""
    assert is_pydantic_dataclass(cls), f"{cls!r} is not an option set (a pydantic dataclass)"
    return dict(cls.__pydantic_fields__)


def number_fields(cls: type) -> list[str]:
    """The names of the real-number fields of an option set (e.g. the axes of a criteria map)."""
    return [name for name, info in option_fields(cls).items() if info.annotation is float]


def description(cls: type, name: str) -> str:
    """The description (with unit) of field ``name`` of an option set."""
    return option_fields(cls)[name].description or ""


def describe_error(exc: ValidationError) -> str:
    """One line per problem of a validation error: ``field: message``."""
    parts = []
    for err in exc.errors(include_url=False):
        where = ".".join(str(p) for p in err["loc"])
        msg = str(err["msg"]).removeprefix("Value error, ")
        parts.append(f"{where}: {msg}" if where else msg)
    return "; ".join(parts)


def build(cls: type, base: Any = None, **values: Any):
    """Option set ``cls`` with ``values``: ``base`` (an instance of ``cls``; None: the defaults) with those
    fields replaced, or ``base`` itself where nothing is replaced. A bad value or an unknown name is a
    one-line :class:`OptionError` (the unknown name with the options there are)."""
    if base is not None and not values:
        return base
    unknown = sorted(set(values) - set(option_fields(cls)))
    if unknown:
        raise OptionError(f"{', '.join(unknown)}: not an option of {cls.__name__}; the options are "
                          f"{', '.join(option_fields(cls))}")
    if base is not None:
        values = {name: getattr(base, name) for name in option_fields(cls)} | values
    try:
        return cls(**values)
    except ValidationError as exc:
        raise OptionError(describe_error(exc)) from None
