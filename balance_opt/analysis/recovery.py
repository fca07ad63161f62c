"""What a recovery does: the ground force and Center of Pressure along a recorded torque history, and the
features that tell one way of recovering from another (how far each joint moves, how long the CoP rides an
edge of the Region of Trust, when it lets go).

Used on the optimal recoveries of the viability bounds (:mod:`balance_opt.viability`) and on the
strategies' simulated runs alike, so that the two are measured by the same rule.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the model only types an argument here
    from balance_opt.dynamics.model import Model

__all__ = ["EDGE", "recovery_samples", "motion_features"]

# [m] a CoP this close to an end of the RoT counts as on that edge: wide enough for a recovery that keeps the
# viability certificate's margin (2 mm by default) inside the RoT, narrow against the RoT (22 cm on Atlas)
EDGE = 5e-3


def recovery_samples(model: "Model", t, x, tau) -> dict[str, np.ndarray]:
    """The ground force, CoP and CoM along a recovery given as states and torques at times ``t``.

    Parameters
    ----------
    model : Model
        The robot's model.
    t : array_like
        Times [s], shape (N,).
    x : array_like
        States, q [rad] then dq [rad/s], shape (N, 2n).
    tau : array_like
        Generalised forces conjugate to q [N m], shape (N, n).

    Returns
    -------
    dict
        ``t`` [s] (N,), ``q`` [rad] and ``dq`` [rad/s] (N, n), ``tau`` [N m] (N, n), ``cop`` [m] (N,)
        (Eq. 3: the CoP these torques produce in each state, with no external force on the robot), ``grf`` [N]
        (N, 2) (f_x, f_y) and ``com`` [m] (N, 2).

    Raises
    ------
    ValueError
        If the shapes do not fit the model's n links.

    Examples
    --------
    >>> import numpy as np
    >>> from balance_opt import Model, Robot
    >>> model = Model(Robot.atlas())
    >>> q = np.array([0.3546, 1.2473, 1.6096])  # at rest at the least-effort pose at y_CoM = 0.76 m [rad]
    >>> s = recovery_samples(model, [0.0], [np.r_[q, 0, 0, 0]], [model.Phi(q)])
    >>> round(float(s["cop"][0]), 4), round(float(s["grf"][0, 1]), 1)  # under the CoM; the weight
    (0.0261, 863.4)
    """
    n = model.n
    t = np.asarray(t, dtype=float).reshape(-1)
    x = np.asarray(x, dtype=float)
    tau = np.asarray(tau, dtype=float)
    if x.shape != (t.size, 2 * n) or tau.shape != (t.size, n):
        raise ValueError(f"a recovery of {t.size} samples of a {n}-link robot needs states of shape "
                         f"({t.size}, {2 * n}) and torques of shape ({t.size}, {n}); got {x.shape} and {tau.shape}")
    q, dq = x[:, :n], x[:, n:]
    return {"t": t, "q": q, "dq": dq, "tau": tau, "cop": np.atleast_1d(model.cop(q, dq, tau)),
            "grf": np.atleast_2d(model.grf(q, dq, tau)), "com": np.atleast_2d(model.com(q))}


def _time_where(t: np.ndarray, mask: np.ndarray) -> float:
    """The time [s] the samples in ``mask`` stand for: each sample counts half of each interval beside it."""
    if t.size < 2:
        return 0.0
    w = np.zeros_like(t)
    dt = np.diff(t)
    w[:-1] += dt / 2
    w[1:] += dt / 2
    return float(np.sum(w[mask]))


def motion_features(t, q, q_ref, cop, rot, tau=None, fy=None, *, edge: float = EDGE) -> dict:
    """How a recorded recovery moves: each joint's largest excursion from the setpoint, and how long the CoP
    rides each edge of the Region of Trust.

    Parameters
    ----------
    t : array_like
        Sample times [s], shape (N,), increasing.
    q : array_like
        Joint angles [rad], shape (N, n).
    q_ref : array_like
        The setpoint [rad], shape (n,).
    cop : array_like
        The CoP xi_x [m], shape (N,).
    rot : (float, float)
        The Region of Trust (heel end, toe end) [m] on the ground x axis.
    tau : array_like, optional
        The torques [N m], shape (N, n), for ``peak_tau``.
    fy : array_like, optional
        The vertical ground force [N], shape (N,), for ``fy_range``.
    edge : float
        A CoP within this distance [m] of an end of the RoT counts as on it (default :data:`EDGE`).

    Returns
    -------
    dict
        ``peak_dev`` [rad] (n,): max |q_i - q_ref,i|; ``peak_signed`` [rad] (n,): q_i - q_ref,i there (its
        sign: which way the joint went furthest); ``t_peak_dev`` [s] (n,): when it is reached;
        ``toe_time`` / ``heel_time`` [s]: how long the CoP is on the toe / heel edge (each sample stands
        for half of each interval beside it); ``toe_first`` / ``heel_first`` [s]: the first sample on that
        edge (None: never); ``last_edge`` [s]: the last sample on either edge (None: never); ``cop_range``
        [m]: (min, max) of the CoP; ``peak_tau`` [N m] (n,): max |tau_i| (None without ``tau``);
        ``fy_range`` [N]: (min, max) of f_y (None without ``fy``).

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> f = motion_features(t, np.zeros((11, 1)), [0.0], np.where(t < 0.3, 0.18, 0.0), (-0.04, 0.18))
    >>> round(f["toe_time"], 3), f["heel_time"], round(f["last_edge"], 1)
    (0.25, 0.0, 0.2)
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    q = np.asarray(q, dtype=float)
    cop = np.asarray(cop, dtype=float).reshape(-1)
    if q.ndim != 2 or q.shape[0] != t.size or cop.size != t.size:
        raise ValueError(f"motion_features needs q of shape (N, n) and a CoP of shape (N,) for {t.size} times; "
                         f"got {q.shape} and {cop.shape}")
    heel, toe = float(rot[0]), float(rot[1])
    signed = q - np.asarray(q_ref, dtype=float).reshape(1, -1)
    dev = np.abs(signed)
    k = dev.argmax(axis=0)
    at_toe, at_heel = cop >= toe - edge, cop <= heel + edge
    on_edge = np.flatnonzero(at_toe | at_heel)

    def first(mask: np.ndarray) -> float | None:
        return float(t[np.argmax(mask)]) if mask.any() else None

    fy = None if fy is None else np.asarray(fy, dtype=float).reshape(-1)
    return {
        "peak_dev": dev.max(axis=0), "peak_signed": signed[k, np.arange(q.shape[1])], "t_peak_dev": t[k],
        "toe_time": _time_where(t, at_toe), "heel_time": _time_where(t, at_heel),
        "toe_first": first(at_toe), "heel_first": first(at_heel),
        "last_edge": float(t[on_edge[-1]]) if on_edge.size else None,
        "cop_range": (float(cop.min()), float(cop.max())),
        "peak_tau": None if tau is None else np.abs(np.asarray(tau, dtype=float)).max(axis=0),
        "fy_range": None if fy is None else (float(fy.min()), float(fy.max())),
    }
