"""What a simulation returns: the :class:`Outcome` of a push and its sampled :class:`Trajectory`."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["Outcome", "Trajectory"]


@dataclass(frozen=True)
class Outcome:
    """Result of one push: survived or not, why, and what the run cost.

    Attributes
    ----------
    push : float
        The push p [kg m/s].
    survived : bool
        Whether the run survived (no failure event, and the success test held).
    reason : str
        ``"survived"`` or the earliest failure: ``"cop_left_rot"``, ``"lift_off"``,
        the strategy's ``invalid_reason`` (UTR: ``"alpha_out_of_range"``), ``"fall"``, the limits'
        ``"torque_limit"``, ``"slip"``, ``"joint_limit"``, or ``"not_recovered"`` (their meanings and
        figure labels: :data:`balance_opt.reasons.REASONS`).
    t_fail : float or None
        The failure's time [s] (the horizon for ``not_recovered``, None when survived).
    peak_cop : float
        The CoP of largest magnitude [m].
    cop_range : (float, float)
        The CoP's (min, max) [m].
    last_switch_s : float or None
        The time of the last change between default and adapted torques [s] (None if never).
    effort : float
        The integral of ``|tau|^2`` [N^2 m^2 s].
    effort_rel : float
        The integral of ``|tau - Phi(q_ref)|^2`` [N^2 m^2 s].
    peak_tau : tuple of float
        ``max |tau_i|`` per joint [N m].
    alpha_range : (float, float)
        The (min, max) of the strategy's reported reduction factor alpha [-] (1 where it has none).
    min_fy : float
        The smallest vertical ground reaction f_y [N].
    residual : (float, float) or None
        For ``not_recovered`` only (else None), how far the run is from the success test at the
        horizon: (``max |q - q_rest|`` [rad], ``max |dq|`` [rad/s]) for ``success="final"``,
        (``max |q - q_rest|`` over the window [rad], 1.0 if the adapted law acted inside the window
        else 0.0) for ``success="window"``; ``q_rest`` is the setpoint unless a plant rests elsewhere
        (:attr:`balance_opt.options.Criteria.settle_at`).
    """

    push: float
    survived: bool
    reason: str
    t_fail: float | None
    peak_cop: float
    cop_range: tuple[float, float]
    last_switch_s: float | None
    effort: float
    effort_rel: float
    peak_tau: tuple[float, ...]
    alpha_range: tuple[float, float]
    min_fy: float
    residual: tuple[float, float] | None = None

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Trajectory:
    """A rollout sampled every dt: arrays of shape (N+1, ...) with t [s], q [rad], dq [rad/s],
    tau and tau_default [N m] (the last sample repeats the one before), cop and cop_default [m],
    grf (f_x, f_y) [N], com (x, y) [m], mode (+1 toe edge, -1 heel edge, 0 default), alpha."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    tau_default: np.ndarray
    cop: np.ndarray
    cop_default: np.ndarray
    grf: np.ndarray
    com: np.ndarray
    mode: np.ndarray
    alpha: np.ndarray
    outcome: Outcome
    strategy: str
    q_ref: np.ndarray

    def write_csv(self, path) -> str:
        """Write the samples as CSV: t [s], q_i [rad], dq_i [rad/s], tau_i and tau_default_i [N m], cop and
        cop_default [m], fx and fy [N], x_com and y_com [m], mode (+1 toe, -1 heel, 0 default), alpha;
        every number with all its digits. Returns the path written."""
        import csv

        n = self.q.shape[1]
        cols = (["t"] + [f"q{i + 1}" for i in range(n)] + [f"dq{i + 1}" for i in range(n)]
                + [f"tau{i + 1}" for i in range(n)] + [f"tau_default{i + 1}" for i in range(n)]
                + ["cop", "cop_default", "fx", "fy", "x_com", "y_com", "mode", "alpha"])
        data = np.column_stack([self.t, self.q, self.dq, self.tau, self.tau_default, self.cop, self.cop_default,
                                self.grf, self.com, self.mode, self.alpha])
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            for row in data:
                w.writerow([repr(float(v)) for v in row])
        return str(path)
