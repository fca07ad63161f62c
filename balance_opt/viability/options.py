"""The options of a viability bound: :class:`ViabilitySearch`.

A frozen pydantic dataclass in the style of :mod:`balance_opt.options`: the Python keyword, the
command line's flag (``--recovery``, ``--mesh``, ...; :func:`balance_opt.cli.flags.add_option_group`)
and the check of each value are one definition. A field's ``description`` gives its unit.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BeforeValidator, ConfigDict, Field, StrictBool, model_validator
from pydantic.dataclasses import dataclass

from balance_opt.options import MAX_HORIZON, MAX_PUSH, finite_number

__all__ = ["ViabilitySearch", "BUILTIN_STARTS"]

BUILTIN_STARTS = ("lqr", "atr", "utr", "mnp")  # the strategies whose rollouts start the NLP and floor the bound


def _positive(v: Any) -> float:
    v = finite_number(v)
    if not v > 0:
        raise ValueError(f"must be > 0, got {v:g}")
    return v


def _non_negative(v: Any) -> float:
    v = finite_number(v)
    if not v >= 0:
        raise ValueError(f"must be >= 0, got {v:g}")
    return v


def _count(minimum: int, maximum: int):
    def check(v: Any) -> int:
        if isinstance(v, bool) or not isinstance(v, int) or not minimum <= v <= maximum:
            raise ValueError(f"must be a whole number in [{minimum}, {maximum}], got {v!r}")
        return int(v)
    return BeforeValidator(check)


def _names(v: Any) -> tuple[str, ...]:
    if isinstance(v, str) or not isinstance(v, (list, tuple)):
        raise ValueError(f"must be a list of strategy names, e.g. [atr, mnp], got {v!r}")
    if not all(isinstance(s, str) and s.strip() for s in v):
        raise ValueError(f"must be a list of strategy names, got {v!r}")
    return tuple(s.strip() for s in v)


Positive = Annotated[float, BeforeValidator(_positive)]
NonNegative = Annotated[float, BeforeValidator(_non_negative)]


@dataclass(frozen=True, config=ConfigDict(extra="forbid"))
class ViabilitySearch:
    """How a viability bound is computed: the transcription, the multistart and the certificate.

    The optimal-control problem (:mod:`balance_opt.viability.problem`) maximises the push p (or
    minimises it, for p-) over the torques on a mesh of ``recovery / mesh`` intervals, each integrated by
    ``substeps`` RK4 steps, subject to the CoP in the Region of Trust and ``f_y >= f_min`` at every node
    and every interval's midpoint, the criteria's torque and friction limits, the fall angle, the robot's joint limits
    and linear constraints (``robot_limits``) and rest at the setpoint at ``recovery``. The certificate
    (:mod:`balance_opt.viability.tracking`) tracks the optimal trajectory with a time-varying LQR of
    weights ``track_q``, ``track_dq``, ``track_r`` and then holds the setpoint with the default LQR,
    simulated by the simulator's step and criteria over its whole horizon.

    Parameters
    ----------
    recovery : float
        The recovery horizon T [s]: the robot is at rest at its setpoint at T (at most the simulation
        horizon, a whole number of mesh intervals).
    mesh : float
        The mesh interval [s]: the torques are linear over each, between their values at its ends (a
        first-order hold), a whole multiple of the simulation step ``Settings.dt``.
    substeps : int
        RK4 steps per mesh interval in the transcription, 1 to 50 (default 2: the midpoint check needs two;
        on Atlas at 0.76 m, 4 moved the certified bounds by under 0.01 % at twice the solve time).
    f_min : float
        The least vertical ground reaction along the optimal trajectory [N], > 0.
    cop_margin : float
        The optimal trajectory keeps its CoP this far inside each edge of the Region of Trust [m], >= 0.
    angle_margin : float
        The trajectory keeps every joint this far inside the fall angle (and, where the criteria count
        joint limits, inside the robot's limits) [rad], >= 0, so that the law tracking it does not fail there.
    certify_f_min : float
        The certificate's recoveries keep ``f_y`` at least this fraction of the robot's weight [-], in [0, 1).
    certify_cop_margin : float
        The certificate's recoveries keep their CoP this far inside each RoT edge [m], >= 0.
    projection : {"mnp", "atr", "utr"}
        The strategy whose adaptation the certificate's law applies where its CoP leaves the RoT.
    robot_limits : bool
        Keep the joints within the robot's limits and its linear constraints (Eq. 15) along the trajectory.
    max_rate : float
        The largest joint rate along the trajectory [rad/s], > 0 (a box for the solver).
    smoothing : float
        The weight of the squared torque increments between nodes in the objective, per increment over
        20 ms (scaled to the mesh, so the problem does not change with it) [-: the push in units of
        mass x 0.5 m/s, the torques in units of weight x CoM height], >= 0 (0: none).
    strategies : tuple of str
        The built-in strategies whose bounds floor the result and whose rollouts start the solver.
    rollout_starts : int
        How many of the strategies' rollouts start the solver, the best strategy's first, 1 to 20 (default 1:
        on Atlas at 0.76 m the rollouts of all four built-ins reached the same optimum to 1e-4 kg m/s, at four
        times the cost); the others still floor the result.
    starts : int
        Further seeded starts (the best strategy's rollout with random torque perturbations), 0 to 50.
    seed : int
        The seed of those starts, >= 0.
    certify_tol : float
        The bisection tolerance of the certified bound [kg m/s], > 0: a push ``certify_tol`` above it was
        not certified.
    track_q, track_dq, track_r : float
        The tracking LQR's weights on the joint angle [1/rad^2], joint rate [s^2/rad^2] and torque
        [1/(N m)^2] deviations, > 0 each except ``track_dq`` (>= 0).
    max_iter : int
        IPOPT's iterations per solve, 10 to 10000.
    tol : float
        IPOPT's tolerance [-], > 0.
    expand : bool
        Expand the NLP to CasADi's scalar graph before solving (faster solves, a longer build).

    Raises
    ------
    pydantic.ValidationError
        A value out of range; the message names the field. It is a :class:`ValueError`.

    Examples
    --------
    >>> from balance_opt.viability.options import ViabilitySearch
    >>> ViabilitySearch().intervals
    250
    >>> ViabilitySearch(mesh=0.02).intervals
    125
    """

    recovery: Positive = Field(default=2.5, description="recovery horizon: at rest at the setpoint by then [s]")
    mesh: Positive = Field(default=0.01, description="mesh interval of the (piecewise linear) torques [s], "
                                                     "a multiple of dt")
    substeps: Annotated[int, _count(1, 50)] = Field(default=2, description="RK4 steps per mesh interval")
    f_min: Positive = Field(default=1.0, description="least vertical ground reaction along the trajectory [N]")
    cop_margin: NonNegative = Field(default=0.0, description="CoP kept this far inside the RoT edges [m]")
    angle_margin: NonNegative = Field(default=0.02, description="joints kept this far inside the fall angle "
                                                                "(and counted joint limits) [rad]")
    certify_f_min: NonNegative = Field(default=0.02, description="certificate: least f_y of a tracked recovery, "
                                                                 "a fraction of the weight [-]")
    certify_cop_margin: NonNegative = Field(default=0.002, description="certificate: CoP of a tracked recovery "
                                                                       "this far inside the RoT edges [m]")
    projection: Literal["mnp", "atr", "utr"] = Field(
        default="mnp", description="certificate: the adaptation where the law's CoP leaves the RoT")
    robot_limits: StrictBool = Field(default=True, description="keep the robot's joint limits and linear "
                                                               "constraints along the trajectory")
    max_rate: Positive = Field(default=30.0, description="largest joint rate along the trajectory [rad/s]")
    smoothing: NonNegative = Field(default=1e-3, description="weight of the squared torque increments "
                                                             "per 20 ms, scaled [-]")
    strategies: Annotated[tuple[str, ...], BeforeValidator(_names)] = Field(
        default=BUILTIN_STARTS, description="built-in strategies whose bounds floor the result and start the solver")
    rollout_starts: Annotated[int, _count(1, 20)] = Field(default=1, description="how many of "
                                                          "the strategies' rollouts (best first) start the solver")
    starts: Annotated[int, _count(0, 50)] = Field(default=0, description="further seeded starts (perturbed)")
    seed: Annotated[int, _count(0, 2**31 - 1)] = Field(default=0, description="seed of the further starts")
    certify_tol: Positive = Field(default=0.05, description="bisection tolerance of the certified bound [kg m/s]")
    track_q: Positive = Field(default=1e4, description="tracking LQR: weight of the angle deviations [1/rad^2]")
    track_dq: NonNegative = Field(default=1e2, description="tracking LQR: weight of the rate deviations "
                                                           "[s^2/rad^2]")
    track_r: Positive = Field(default=1e-2, description="tracking LQR: weight of the torque deviations "
                                                        "[1/(N m)^2]")
    max_iter: Annotated[int, _count(10, 10000)] = Field(default=1000, description="IPOPT iterations per solve")
    tol: Positive = Field(default=1e-8, description="IPOPT tolerance [-]")
    expand: StrictBool = Field(default=False, description="expand the NLP to a scalar graph (faster solves, "
                                                          "a much longer build)")

    @model_validator(mode="after")
    def _consistent(self) -> "ViabilitySearch":
        if self.recovery > MAX_HORIZON:
            raise ValueError(f"recovery {self.recovery:g} s is over {MAX_HORIZON:g} s; it is in seconds")
        k = self.recovery / self.mesh
        if abs(k - round(k)) > 1e-6 * k or round(k) < 2:
            raise ValueError(f"recovery {self.recovery:g} s must be a whole number (>= 2) of mesh intervals "
                             f"{self.mesh:g} s")
        if not self.certify_f_min < 1:
            raise ValueError(f"certify_f_min is a fraction of the weight below 1, got {self.certify_f_min:g}")
        if self.certify_tol > MAX_PUSH:
            raise ValueError(f"certify_tol must be at most {MAX_PUSH:g} kg m/s")
        return self

    @property
    def intervals(self) -> int:
        """The mesh intervals of the recovery horizon, ``recovery / mesh``."""
        return int(round(self.recovery / self.mesh))

    def reach(self, fall_angle: float) -> float:
        """The largest excursion [rad] of any joint from the setpoint the transcription allows: the fall angle
        ``fall_angle`` [rad] less ``angle_margin``, at least half the fall angle (the robot's joint ranges can
        stop a joint sooner).

        Examples
        --------
        >>> import math
        >>> round(ViabilitySearch().reach(math.pi / 2), 4)
        1.5508
        """
        return max(fall_angle - self.angle_margin, 0.5 * fall_angle)
