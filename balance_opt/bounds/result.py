"""The result of a bound search: :class:`Bounds` (p+, p-) and what limits each side (:class:`Limit`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

__all__ = ["Bounds", "Limit", "REASONS"]

# every reason a Limit can give (the failure reasons of an Outcome, and a side capped at p_max)
REASONS = {
    "cop_left_rot": "the CoP left the Region of Trust (a strategy listed in Criteria.cop_in_rot, LQR by default)",
    "lift_off": "the vertical ground reaction force f_y reached 0 (the whole foot would leave the ground)",
    "alpha_out_of_range": "UTR's scale alpha left [0, 1] (a strategy's invalid adaptation)",
    "fall": "a joint left q_ref by more than Criteria.fall_angle (or the state diverged)",
    "torque_limit": "a strategy's torque exceeded Criteria.torque_limit (torque_limit_action: fail)",
    "slip": "the foot slipped: |f_x| > Criteria.mu f_y",
    "joint_limit": "a joint left the robot's [lower, upper] (Criteria.joint_limits)",
    "not_recovered": "no failure event, but the success test failed at the horizon (residual given)",
    "p_max": "no failing push: the side survived p_max",
}



@dataclass(frozen=True)
class Limit:
    """What ends the first failing push just beyond a bound: that push [kg m/s] (signed; None
    when capped at p_max), the reason (see :data:`REASONS`), the time of the failure t_fail [s]
    (the horizon for ``not_recovered``) and for ``not_recovered`` the residual at the horizon
    (:attr:`Outcome.residual <balance_opt.sim.simulator.Outcome.residual>`, else None)."""

    push: float | None
    reason: str
    t_fail: float | None = None
    residual: tuple[float, float] | None = None

    @classmethod
    def of(cls, outcome) -> "Limit":
        t = None if outcome.t_fail is None else round(float(outcome.t_fail), 9)  # the step sum's rounding off
        # the residual to 6 significant digits: a diagnostic, the same from compiled and interpreted runs
        residual = None if outcome.residual is None else (float(f"{outcome.residual[0]:.6g}"),
                                                          float(f"{outcome.residual[1]:.6g}"))
        return cls(float(outcome.push), outcome.reason, t, residual)


@dataclass(frozen=True)
class Bounds:
    """p_plus >= 0 and p_minus <= 0 [kg m/s], the number of simulations used, and notes.

    ``steps`` is the number of RK4 steps integrated over all those simulations (0 where
    not counted) and ``method`` the path that found the bounds ("fast" or "reference").
    ``limit_plus`` and ``limit_minus`` say what limits each side (:class:`Limit`; None where
    not asked for, ``limits=False``)."""

    strategy: str
    p_plus: float
    p_minus: float
    tol: float
    simulations: int
    monotone: bool = True
    notes: tuple[str, ...] = ()
    steps: int = 0
    method: str = "reference"
    limit_plus: Limit | None = None
    limit_minus: Limit | None = None
    # fast path: per side (p+, p-) the reference-step bound's centre minus the coarse prediction's
    # [kg m/s of |p|] (None where not predicted); pass it as ``shift`` at a nearby pose. Not stored.
    offsets: tuple[float | None, float | None] | None = field(default=None, compare=False)

    @property
    def symmetric_cost(self) -> float:
        """The paper's J = (p+ + p-)^2 [(kg m/s)^2]."""
        return (self.p_plus + self.p_minus) ** 2

    @property
    def smaller(self) -> float:
        """min(p+, -p-) [kg m/s], the smaller magnitude of both bounds (Fig. 6)."""
        return min(self.p_plus, -self.p_minus)

    def to_dict(self) -> dict:
        d = asdict(self)
        d.pop("offsets")
        d["notes"] = list(self.notes)
        return d

