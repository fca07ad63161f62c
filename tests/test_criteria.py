"""The failure criteria of the compiled rollout step, pinned on hand-made states, both sides of each.

One RK4 step of :func:`balance_opt.sim.rollout.rollout_function` (``steps=1``, with its per-step
diagnostics) is evaluated from a state at the start time ``t_k = k dt``. A failure that fires
in that step records exactly ``t_k`` (the step's start); one that does not leaves ``NEVER``.
The states are placed just on either side of each threshold with the independent plain-numpy
Newton-Euler of ``tests/newton_euler.py`` (forward dynamics, then the ground reaction and CoP
of the resulting motion), never with the compiled model itself:

* lift-off: the ground reaction ``f_y`` of the default law just above and just below 0;
* fall: a joint ``fall_angle`` plus or minus 1e-9 rad away from ``q_ref``, in both directions;
* CoP: the default CoP just inside and just outside the toe (hi) and heel (lo) edges of the RoT;
* UTR: alpha just above 0 (inside [0, 1]) and just below 0, and just above 1 (next to a state
  whose default CoP is just inside the RoT), with alpha checked against the reduction factor
  that puts the Newton-Euler CoP on the edge.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest
from scipy.optimize import brentq

import newton_euler as ne
from balance_opt import LQR, Link, Model, Robot
from balance_opt.sim import strategies
from balance_opt.sim.rollout import DIAGNOSTICS, NEVER, SUMMARY, pack_theta, rollout_function

DT = 1e-3
K_STEP = 7  # the hand-made states are at t = 7 dt
T_K = K_STEP * DT
COP_TOL = 1e-9
ONE_LINK = Robot(links=(Link(mass=60.0, inertia=5.0, length=1.0, com=0.9, name="body"),), name="one-link")
ATLAS = Robot.atlas()
Q_ONE = np.array([0.05])
Q_SSE = np.array([0.3546, 1.2473, 1.6096])  # Atlas's least-effort pose at y_CoM = 0.76 m
# An Atlas state (q [rad], dq [rad/s]) in which zero torques would lift the foot (f_y < 0) while the
# default torques keep it down with their CoP beyond the toe: there UTR's reduction factor exceeds 1.
X_ALPHA_ABOVE_1 = np.array([-0.77963984, -0.05015525, 1.27321491, -5.44566105, -14.98230345, 1.48992402])


class Case:
    """A robot at its setpoint under a strategy, with the 1-step compiled rollout."""

    def __init__(self, robot: Robot, q_ref, strategy: str, fall: float = np.pi / 2):
        self.robot, self.q_ref, self.n = robot, np.asarray(q_ref, float), robot.n
        self.model = Model(robot)
        self.chain = ne.Chain.from_robot(robot)
        lqr = LQR(self.model, self.q_ref)
        self.layout, self.fn = rollout_function(self.n, self.model.signs, strategies.get(strategy), 1,
                                                trajectory=True)
        self.theta = pack_theta(q_ref=self.q_ref, K=lqr.K, tau_ref=lqr.tau_ref, rot=robot.rot, P=self.model.P,
                                dt=DT, fall=fall, window_start=0.0, cop_tol=COP_TOL)

    def step(self, x) -> tuple[dict, dict]:
        """(summaries after the step, diagnostics at its start) from state x at t = T_K."""
        L = self.layout
        aug0 = L.initial(np.atleast_2d(np.asarray(x, float)))
        aug0[L.index("t")] = T_K
        aug1, diag = (np.asarray(v)[:, 0] for v in self.fn(aug0, self.theta))
        k, n = len(DIAGNOSTICS), self.n
        rows = {name: diag[i] for i, name in enumerate(DIAGNOSTICS)}
        rows |= {"tau": diag[k : k + n], "tau_default": diag[k + n : k + 2 * n], "x": aug1[: 2 * n]}
        return {name: aug1[L.index(name)] for name in SUMMARY}, rows

    def ne_contact(self, x, tau) -> tuple[float, float]:
        """(f_y [N], CoP [m]) of the Newton-Euler chain in state x under torques tau."""
        q, dq = np.asarray(x[: self.n], float), np.asarray(x[self.n :], float)
        r = ne.inverse_dynamics(self.chain, q, dq, ne.forward_dynamics(self.chain, q, dq, tau))
        return float(r.grf[1]), float(r.cop)

    def state(self, dq) -> np.ndarray:
        return np.r_[self.q_ref, np.atleast_1d(dq)]


@lru_cache(maxsize=None)
def case(robot: str, strategy: str, fall: float = np.pi / 2) -> Case:
    return Case(*{"one": (ONE_LINK, Q_ONE), "atlas": (ATLAS, Q_SSE)}[robot], strategy, fall)


def fired(summary: dict, name: str) -> bool:
    """Whether event ``name`` fired in the step, asserting it is at the step's start exactly if so."""
    if summary[name] >= NEVER:
        return False
    assert summary[name] == T_K, f"{name} recorded at {summary[name]!r}, not at the step's start {T_K!r}"
    return True


def crossing(g, a: float, b: float) -> float:
    """The root of g in [a, b] (a sign change there is asserted)."""
    assert np.sign(g(a)) != np.sign(g(b)), (a, g(a), b, g(b))
    return brentq(g, a, b, xtol=1e-14, rtol=1e-15)


# ------------------------------------------------------------------------ lift-off
@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_lift_off_fires_exactly_when_fy_is_not_positive(direction):
    c = case("one", "lqr")

    def fy(dq):  # Newton-Euler f_y under the default law's torques at (q_ref, dq)
        return c.ne_contact(c.state(dq), c.step(c.state(dq))[1]["tau"])[0]

    dq0 = crossing(fy, 0.5 * direction, 10.0 * direction)  # fast rotation: the centripetal lift
    for rel, lifts in ((1 - 1e-6, False), (1 + 1e-6, True)):
        x = c.state(dq0 * rel)
        summary, rows = c.step(x)
        f_ne = c.ne_contact(x, rows["tau"])[0]
        assert (f_ne <= 0) == lifts and abs(f_ne) < 1.0  # just above / just below zero
        assert rows["fy"] == pytest.approx(f_ne, abs=1e-6)
        assert fired(summary, "t_liftoff") == lifts
        assert summary["fy_min"] == rows["fy"]


# ---------------------------------------------------------------------------- fall
@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("joint", [0, 1, 2])
def test_fall_fires_beyond_plus_and_minus_fall_angle(sign, joint):
    fall = 0.3
    c = case("atlas", "lqr", fall)
    for offset, falls in ((fall - 1e-9, False), (fall + 1e-9, True)):
        q = c.q_ref.copy()
        q[joint] += sign * offset
        x = np.r_[q, 0.0, 0.0, 0.0]
        summary, rows = c.step(x)
        assert fired(summary, "t_fall") == falls
        assert summary["t"] == pytest.approx(T_K + DT, abs=1e-15)
        if falls:  # frozen where it fell
            np.testing.assert_array_equal(rows["x"], x)
        else:
            assert not np.array_equal(rows["x"], x)


# ----------------------------------------------------------------------------- CoP
@pytest.mark.parametrize("edge, bracket", [("hi", (0.0, 3.0)), ("lo", (-3.0, 0.0))])
def test_cop_exit_fires_just_outside_each_rot_edge(edge, bracket):
    c = case("one", "lqr")
    lo, hi = ONE_LINK.rot
    xi = {"lo": lo, "hi": hi}[edge]

    def cop(dq):  # Newton-Euler CoP under the default law's torques at (q_ref, dq)
        x = c.state(dq)
        return c.ne_contact(x, c.step(x)[1]["tau"])[1]

    dq0 = crossing(lambda v: cop(v) - xi, *bracket)
    slope = (cop(dq0 + 1e-4) - cop(dq0 - 1e-4)) / 2e-4
    for excess in (-1e-6, 1e-6):  # [m] beyond the edge (outward positive)
        outward = 1.0 if edge == "hi" else -1.0
        dq = dq0 + outward * excess / slope
        summary, rows = c.step(c.state(dq))
        beyond = outward * (c.ne_contact(c.state(dq), rows["tau"])[1] - xi)
        assert beyond == pytest.approx(excess, rel=1e-2)
        assert rows["cop"] == pytest.approx(xi + outward * beyond, abs=1e-9)
        assert fired(summary, "t_cop_exit") == (excess > COP_TOL)


# ----------------------------------------------------------------------------- UTR
def _alpha_on_edge(c: Case, x, tau_d, xi: float, a: float, b: float) -> float:
    """The factor alpha in [a, b] with the Newton-Euler CoP of alpha * tau_d on the edge xi."""
    return crossing(lambda al: c.ne_contact(x, al * tau_d)[1] - xi, a, b)


def test_utr_alpha_just_below_zero_fails_and_just_above_is_valid():
    c = case("one", "utr")
    hi = ONE_LINK.rot[1]
    # alpha = 0 where zero torques already hold the CoP on the toe edge, i.e. where f_y(tau=0) = 0
    dq0 = crossing(lambda v: c.ne_contact(c.state(v), np.zeros(1))[0], 2.0, 5.0)
    for rel, valid in ((1 - 1e-6, True), (1 + 1e-6, False)):
        summary, rows = c.step(c.state(dq0 * rel))
        assert rows["mode"] == 1 and abs(rows["alpha"]) < 1e-3
        assert (rows["alpha"] >= 0) == valid
        fy, cop = c.ne_contact(c.state(dq0 * rel), rows["alpha"] * rows["tau_default"])
        assert cop == pytest.approx(hi, abs=1e-6)  # alpha puts the CoP on the edge (independently)
        assert fired(summary, "t_invalid") == (not valid)


def test_utr_alpha_inside_zero_one_is_valid():
    c = case("one", "utr")
    x = c.state(1.0)
    summary, rows = c.step(x)
    assert rows["mode"] == 1 and 0.05 < rows["alpha"] < 0.95
    alpha = _alpha_on_edge(c, x, rows["tau_default"], ONE_LINK.rot[1], 0.0, 1.0)
    assert rows["alpha"] == pytest.approx(alpha, rel=1e-8)
    assert not fired(summary, "t_invalid")
    assert summary["alpha_min"] == rows["alpha"] and summary["alpha_max"] == 1.0


def test_utr_alpha_just_above_one_fails():
    c = case("atlas", "utr")
    hi = ATLAS.rot[1]

    def state(v):
        x = X_ALPHA_ABOVE_1.copy()
        x[2] = v
        return x

    def cop_default(v):  # Newton-Euler CoP of the default torques
        return c.ne_contact(state(v), c.step(state(v))[1]["tau_default"])[1]

    assert c.ne_contact(X_ALPHA_ABOVE_1, np.zeros(3))[0] < 0  # zero torques would lift the foot
    v0 = crossing(lambda v: cop_default(v) - hi, X_ALPHA_ABOVE_1[2] - 0.0025, X_ALPHA_ABOVE_1[2] + 0.0075)
    slope = (cop_default(v0 + 1e-5) - cop_default(v0 - 1e-5)) / 2e-5
    for excess in (-1e-6, 1e-6):  # default CoP [m] past the toe edge
        x = state(v0 + excess / slope)
        summary, rows = c.step(x)
        assert cop_default(x[2]) - hi == pytest.approx(excess, rel=1e-2)
        if excess < 0:  # inside the RoT: the default law acts, nothing to check
            assert rows["mode"] == 0 and not fired(summary, "t_invalid")
            continue
        alpha = _alpha_on_edge(c, x, rows["tau_default"], hi, 1.0, 1.5)
        assert rows["mode"] == 1 and rows["alpha"] == pytest.approx(alpha, rel=1e-6) and alpha > 1 + 1e-9
        assert fired(summary, "t_invalid")
