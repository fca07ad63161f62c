"""The option sets of a simulation, defined once: integration :class:`Settings` and failure :class:`Criteria`.

Each is a frozen pydantic dataclass: the Python API (``Settings(horizon=2.0)``,
``dataclasses.replace``, ``asdict``, hashing), the study YAML (``simulation:`` and
``criteria:``) and the command line (one flag per field, see :func:`option_fields`)
all use these definitions, their defaults and their checks. Adding a field here adds
the YAML key, the CLI flag (``--field-name``) and the Python keyword. A field's
``description`` gives its unit; it is the text of its ``--help`` line.

A bad value raises a :class:`pydantic.ValidationError` (a :class:`ValueError`) whose
message names the field and what to change; :func:`build` turns it into an
:class:`~balance_opt.exceptions.OptionError` of one line.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BeforeValidator, ConfigDict, Field, StrictBool, ValidationError, model_validator
from pydantic.dataclasses import dataclass
from pydantic.fields import FieldInfo

from .exceptions import OptionError

__all__ = ["Settings", "Criteria", "MAX_STEPS", "FALL_ANGLE", "build", "option_fields", "number_fields",
           "describe_error"]

# The most RK4 steps one push may take (1e4 s at dt = 1 ms): beyond it a trajectory alone needs gigabytes.
MAX_STEPS = 10_000_000
FALL_ANGLE = math.pi / 2  # [rad] default fall angle
_CONFIG = ConfigDict(extra="forbid")  # numbers and names are checked by their validators; booleans are Strict


def _finite(v: Any) -> float:
    """A finite real number (numpy scalars included, booleans and strings refused) as a float."""
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ValueError(f"must be a finite number, got {v!r}")
    if not math.isfinite(float(v)):
        raise ValueError(f"must be a finite number, got {v!r}")
    return float(v)


def _positive(v: Any) -> float:
    v = _finite(v)
    if not v > 0:
        raise ValueError(f"must be > 0, got {v:g}")
    return v


def _strategy_names(v: Any) -> tuple[str, ...]:
    """Registered strategy names (or ``file.py:Name`` references), each as its registered name."""
    from . import strategies

    if isinstance(v, str) or not isinstance(v, (list, tuple)):
        raise ValueError(f"must be a list of strategy names, e.g. [lqr], got {v!r}")
    out = []
    for s in v:
        try:
            out.append(strategies.get(s).name)
        except strategies.StrategyError as exc:
            raise ValueError(str(exc)) from None
    return tuple(out)


Positive = Annotated[float, BeforeValidator(_positive)]
Finite = Annotated[float, BeforeValidator(_finite)]


@dataclass(frozen=True, config=_CONFIG)
class Settings:
    """Integration settings of one push: horizon [s], RK4 step dt [s], and an optional
    zero-order-hold control period [s] (a multiple of dt; None evaluates the law continuously)."""

    horizon: Positive = Field(4.0, description="simulated time after the push [s]")
    dt: Positive = Field(1e-3, description="RK4 step [s]")
    control_period: Positive | None = Field(
        None, description="zero-order hold of the default torques [s], a multiple of dt (none: continuous)")

    @model_validator(mode="after")
    def _consistent(self) -> "Settings":
        steps = self.horizon / self.dt
        if abs(steps - round(steps)) > 1e-6 * steps:
            raise ValueError(f"horizon {self.horizon} s must be a whole number of steps dt={self.dt} s")
        if self.control_period is not None:
            k = self.control_period / self.dt
            if abs(k - round(k)) > 1e-6 * max(k, 1) or round(k) < 1:
                raise ValueError(
                    f"control_period {self.control_period} s must be a positive multiple of dt={self.dt} s")
        if steps > MAX_STEPS:
            raise ValueError(f"horizon/dt = {self.horizon:g}/{self.dt:g} = {steps:.3g} RK4 steps per push; at most "
                             f"{MAX_STEPS:.0e} are allowed (a shorter horizon or a larger dt)")
        return self

    @property
    def steps(self) -> int:
        """RK4 steps per push."""
        return int(round(self.horizon / self.dt))

    @property
    def hold_every(self) -> int:
        """RK4 steps per control period (0: the law acts continuously)."""
        return 0 if self.control_period is None else int(round(self.control_period / self.dt))


@dataclass(frozen=True, config=_CONFIG)
class Criteria:
    """What counts as surviving a push (see :mod:`balance_opt.simulate`); angles [rad], rates [rad/s],
    times [s], lengths [m]."""

    cop_in_rot: Annotated[tuple[str, ...], BeforeValidator(_strategy_names)] = Field(
        ("lqr",), description="strategies that fail as soon as the CoP leaves the Region of Trust")
    fall_angle: Positive = Field(FALL_ANGLE, description="a fall: any |q_i - q_ref,i| above it [rad]")
    lift_off: StrictBool = Field(True, description="fail when the ground reaction f_y <= 0 (the foot lifts)")
    alpha_range: StrictBool = Field(
        True, description="fail where the strategy's adaptation is not meaningful (UTR: alpha outside [0, 1])")
    success: Literal["final", "window"] = Field(
        "final", description="final: at rest at the horizon; window: settled over the last `window` s")
    q_tol: Positive = Field(1e-2, description="success: max |q - q_ref| below it [rad]")
    dq_tol: Positive = Field(5e-2, description="success (final): max |dq| below it [rad/s]")
    window: Positive = Field(1.0, description="success (window): the settling window before the horizon [s]")
    cop_tol: Finite = Field(1e-9, description="the CoP may pass a RoT edge by this much before it counts [m]")


def option_fields(cls: type) -> dict[str, FieldInfo]:
    """The fields of an option set in order: ``{name: FieldInfo}`` with ``.default``, ``.annotation``
    and ``.description`` (the meaning and unit)."""
    return dict(cls.__pydantic_fields__)


def number_fields(cls: type) -> list[str]:
    """The names of the real-number fields of an option set (e.g. the axes of a criteria map)."""
    return [name for name, info in cls.__pydantic_fields__.items() if info.annotation is float]


def description(cls: type, name: str) -> str:
    """The description (with unit) of field ``name`` of an option set."""
    return cls.__pydantic_fields__[name].description or ""


def describe_error(exc: ValidationError) -> str:
    """One line per problem of a validation error: ``field: message``."""
    parts = []
    for err in exc.errors(include_url=False):
        where = ".".join(str(p) for p in err["loc"])
        msg = str(err["msg"]).removeprefix("Value error, ")
        parts.append(f"{where}: {msg}" if where else msg)
    return "; ".join(parts)


def build(cls: type, **values: Any):
    """``cls(**values)`` with a bad value reported as a one-line :class:`OptionError`."""
    try:
        return cls(**values)
    except ValidationError as exc:
        raise OptionError(describe_error(exc)) from None
