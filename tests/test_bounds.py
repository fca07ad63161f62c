"""Perturbation bounds (balance_opt.bounds.search): ATR/UTR against LQR, a one-link bound worked
by hand, the bisection's bracket, the monotonicity check and the p_max cap."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import brentq

import newton_euler as ne
from balance_opt import Link, Model, Robot
from balance_opt.bounds.bracket import Side, search
from balance_opt.bounds.reference import bounds_above
from balance_opt.bounds.result import Bounds
from balance_opt.bounds.search import bounds_of, perturbation_bounds
from balance_opt.options import BoundSearch
from balance_opt.sim.simulator import Simulator

TOL = 0.01  # [kg m/s]
ATLAS = Model(Robot.atlas())
Q_SSE = np.array([0.3546, 1.2473, 1.6096])  # least-effort pose of Atlas at y_CoM = 0.76 m
POSES = [
    Q_SSE,
    np.array([0.2, 0.4, 0.3]),  # nearly upright
    np.array([0.1, 0.3, 0.4]),
    np.array([0.5, 1.2, 1.0]),  # crouched, CoM over the middle of the foot
    np.array([0.25, 0.9, 1.1]),  # CoM slightly behind the ankle
]
ONE_LINK = Robot(links=(Link(mass=60.0, inertia=5.0, length=1.0, com=0.9, name="body"),), name="one-link")


@pytest.mark.parametrize("q_ref", POSES, ids=lambda q: ",".join(f"{v:g}" for v in q))
def test_atr_and_utr_bounds_are_never_below_lqr(q_ref):
    """The paper's Fig. 4d-f: both torque-reduction strategies survive at least what LQR survives."""
    b = {s: perturbation_bounds(ATLAS, q_ref, s, tol=TOL) for s in ("lqr", "atr", "utr")}
    assert b["lqr"].p_plus > 0 > b["lqr"].p_minus
    for s in ("atr", "utr"):
        assert b[s].p_plus >= b["lqr"].p_plus - TOL, (s, b[s], b["lqr"])
        assert b[s].p_minus <= b["lqr"].p_minus + TOL, (s, b[s], b["lqr"])
        assert not b[s].notes


def test_locked_atr_bound_is_never_below_locked_lqr():
    lqr = perturbation_bounds(ATLAS, Q_SSE, "lqr", tol=TOL, locked=True)
    atr = perturbation_bounds(ATLAS, Q_SSE, "atr", tol=TOL, locked=True)
    assert atr.p_plus >= lqr.p_plus - TOL and atr.p_minus <= lqr.p_minus + TOL


# ------------------------------------------------- one link, by hand
def one_link_lqr_bound(m, inertia_ankle, lc, g, theta, rot):
    """p+ and p- of the LQR law for a one-link pendulum, by hand.

    Lean theta from the vertical, CoM at distance lc, I = inertia about the ankle. Equation of
    motion I theta'' = tau + m g lc sin theta (Phi = -m g lc sin theta); the LQR gain of its
    linearisation (A = [[0, 1], [m g lc cos theta / I, 0]], B = [0, 1/I]) with Q = diag(1, 0),
    R = 0.1. A push p at the CoM gives theta' = p lc cos theta / I = p y_com / I; right after it
    tau = Phi(theta) - K_2 theta', theta'' = (tau - Phi) / I,
    f_y = m g - m lc (sin theta theta'' + cos theta theta'^2) and CoP = -tau / f_y.
    The bound is the push at which that CoP reaches the RoT edge."""
    A = np.array([[0.0, 1.0], [m * g * lc * math.cos(theta) / inertia_ankle, 0.0]])
    B = np.array([[0.0], [1.0 / inertia_ankle]])
    Q, R = np.diag([1.0, 0.0]), np.array([[0.1]])
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    K = (np.linalg.solve(R, B.T @ P))[0]
    phi = -m * g * lc * math.sin(theta)

    def cop(p):
        dth = p * lc * math.cos(theta) / inertia_ankle
        tau = phi - K[1] * dth
        ddth = (tau - phi) / inertia_ankle
        fy = m * g - m * lc * (math.sin(theta) * ddth + math.cos(theta) * dth**2)
        assert fy > 0
        return -tau / fy

    out = []
    for side, edge in ((+1, rot[1]), (-1, rot[0])):
        far = 1.0
        while (cop(side * far) - edge) * side < 0:
            far *= 2
        out.append(brentq(lambda p: cop(p) - edge, 0.0, side * far, xtol=1e-12))
    return tuple(out)


def _lumps():
    """(label, model, pose, one-link numbers) for the one-link robot and the locked Atlas."""
    one = Model(ONE_LINK)
    link = ONE_LINK.links[0]
    cases = []
    for theta in (0.0, 0.05):
        nums = (link.mass, link.inertia + link.mass * link.com**2, link.com, ONE_LINK.gravity, theta)
        cases.append(pytest.param(one, np.array([theta]), False, nums, id=f"one-link-{theta:g}"))
    chain = ne.Chain.from_robot(ATLAS.robot)  # the lump from Newton-Euler kinematics, not from Model.locked
    x, y = ne.com(chain, Q_SSE)
    _, _, coms = ne.kinematics(chain, Q_SSE)
    inertia = chain.J.sum() + chain.m @ np.sum(coms**2, axis=1)
    nums = (chain.m.sum(), inertia, math.hypot(x, y), chain.g, math.atan2(x, y))
    cases.append(pytest.param(ATLAS, Q_SSE, True, nums, id="atlas-locked"))
    return cases


@pytest.mark.parametrize("model, q_ref, locked, nums", _lumps())
def test_one_link_lqr_bound_is_the_push_that_puts_the_cop_on_the_rot_edge(model, q_ref, locked, nums, record_deviation):
    """For one link the LQR CoP is largest right after the push, so the bound is where CoP(0+) reaches the
    RoT edge; the bisected bound brackets the hand calculation, and just beyond it the run fails at t = 0."""
    rot = model.robot.rot
    hand = one_link_lqr_bound(*nums, rot)
    b = perturbation_bounds(model, q_ref, "lqr", tol=TOL, locked=locked)
    print(f"\n{model.robot.name} {'locked ' if locked else ''}LQR: hand p+ = {hand[0]:.4f}, p- = {hand[1]:.4f}; "
          f"bisection p+ = {b.p_plus:.4f}, p- = {b.p_minus:.4f}")
    record_deviation("one-link LQR bound: |bisection - hand| [kg m/s]", max(abs(b.p_plus - hand[0]), abs(b.p_minus - hand[1])))
    assert b.p_plus <= hand[0] < b.p_plus + TOL
    assert b.p_minus >= hand[1] > b.p_minus - TOL
    sim = Simulator(model, q_ref, "lqr", locked=locked)
    just_beyond = [0.5 * (hand[0] + b.p_plus + TOL), 0.5 * (hand[1] + b.p_minus - TOL)]
    for o in sim.outcomes(just_beyond):
        assert (o.reason, o.t_fail) == ("cop_left_rot", 0.0), o
    assert all(sim.survives([b.p_plus, b.p_minus]))


# ------------------------------------------------------ the bisection
@pytest.mark.parametrize("strategy", ["lqr", "atr", "utr"])
def test_bisection_brackets_the_boundary(strategy):
    sim = Simulator(ATLAS, Q_SSE, strategy)
    b = bounds_of(sim, tol=TOL)
    assert isinstance(b, Bounds) and b.tol == TOL and b.simulations > 0
    assert list(sim.survives([b.p_plus, b.p_plus + TOL, b.p_minus, b.p_minus - TOL])) == [True, False, True, False]
    assert b.monotone and b.notes == ()
    assert b.symmetric_cost == pytest.approx((b.p_plus + b.p_minus) ** 2)
    assert b.smaller == min(b.p_plus, -b.p_minus)


def test_tolerance_must_be_positive():
    with pytest.raises(ValueError, match="tol"):
        bounds_of(Simulator(ATLAS, Q_SSE, "lqr"), tol=-0.01)


def test_an_unpushed_robot_that_already_fails_has_zero_bounds_and_a_note():
    """A one-link robot leaning so far that its CoM (0.9 sin 0.25 = 0.22 m) is beyond the RoT's toe edge:
    the LQR CoP at rest is outside the RoT."""
    b = perturbation_bounds(Model(ONE_LINK), [0.25], "lqr", tol=TOL, allow_infeasible=True)
    assert (b.p_plus, b.p_minus) == (0.0, 0.0)
    assert any("unpushed" in note and "cop_left_rot" in note for note in b.notes)


class Stub:
    """A stand-in for Simulator with a prescribed survival set (pushes [kg m/s])."""

    strategy = "stub"

    def __init__(self, survives):
        self._survives = survives
        self.calls = []

    def survives(self, pushes):
        self.calls.extend(np.atleast_1d(pushes).tolist())
        return np.array([bool(self._survives(p)) for p in np.atleast_1d(pushes)])

    def outcomes(self, pushes):
        raise AssertionError("not needed when p = 0 is survived")


def test_monotonicity_check_reports_a_non_monotone_survival_set():
    """Survived: |p| < 5 or 16 < |p| < 30. The bisection finds the outer edge at 30; the check
    probes below it and finds failures (at 7.5 kg m/s)."""
    b = bounds_of(Stub(lambda p: abs(p) < 5 or 16 < abs(p) < 30), tol=TOL)
    assert 30 - TOL <= b.p_plus < 30 and -30 < b.p_minus <= -30 + TOL
    assert not b.monotone
    assert any("not monotone" in note for note in b.notes)


def test_monotonicity_check_is_quiet_on_a_real_case():
    b = perturbation_bounds(ATLAS, Q_SSE, "atr", tol=TOL, check=True)
    assert b.monotone and b.notes == ()


def test_p_max_caps_a_bound_with_a_note():
    b = perturbation_bounds(ATLAS, Q_SSE, "atr", tol=TOL, p_max=30.0)
    assert b.p_plus == 30.0
    assert any(note.startswith("p+") and "p_max" in note for note in b.notes)
    assert not any(note.startswith("p-") for note in b.notes)  # p- (about -21) is below the cap
    assert Simulator(ATLAS, Q_SSE, "atr").survives([30.0])[0]


def test_p_max_note_only_when_p_max_itself_is_survived():
    """A bound below p_max is bisected normally even if the doubling steps would overshoot p_max
    (here: true p+ = 12, start 10, step 10, p_max 15); no push beyond p_max is ever tried."""
    stub = Stub(lambda p: -5 <= p <= 12)
    b = bounds_of(stub, tol=TOL, guess=10.0, p_max=15.0)
    assert 12 - TOL < b.p_plus <= 12 and b.notes == ()
    assert max(abs(p) for p in stub.calls) <= 15.0
    b = bounds_of(Stub(lambda p: True), tol=TOL, guess=10.0, p_max=100.0)
    assert (b.p_plus, b.p_minus) == (100.0, -100.0) and len(b.notes) == 2


def test_each_side_brackets_from_its_own_spread():
    """spread = (p+, p-): each side's first step is its own multiple of its guess; a side searched with a
    pair runs the same pushes as that side searched with its spread alone (the sides do not interact)."""
    edge = lambda p: -20.3 < p < 10.004  # noqa: E731
    pushes = {}
    for spread in ((0.001, 0.5), 0.001, 0.5):
        stub = Stub(edge)
        b = bounds_of(stub, tol=TOL, guess=(10.0, 20.0), spread=spread, check=False, limits=False)
        assert 10.004 - TOL <= b.p_plus < 10.004 and -20.3 < b.p_minus <= -20.3 + TOL
        pushes[spread] = stub.calls
    plus = lambda calls: [p for p in calls if p > 0]  # noqa: E731
    minus = lambda calls: [p for p in calls if p < 0]  # noqa: E731
    assert plus(pushes[(0.001, 0.5)]) == plus(pushes[0.001])
    assert minus(pushes[(0.001, 0.5)]) == minus(pushes[0.5])
    assert len(plus(pushes[0.001])) < len(plus(pushes[0.5]))  # the guess 10 lies 0.004 below p+


def test_a_search_stops_where_its_stop_says_so():
    sides = [Side(+1, 10.0, 1.0), Side(-1, 10.0, 1.0)]
    calls = []

    def survives(pushes):
        calls.append(list(pushes))
        return [abs(p) < 12.34 for p in pushes]

    search(survives, sides, TOL, 100.0, [], stop=lambda s: any(side.hi is not None for side in s))
    assert len(calls) == 3 and all(side.lo == 11.0 and side.hi == 13.0 for side in sides)  # 10, 11, 13: stop


def test_bounds_above_a_floor_stop_after_one_round_below_it_and_equal_the_reference_above_it():
    """bounds_above: a floor above p+ = 12.3 ends after one round at floor - tol (p+ fails there; the unpushed
    robot need not run); a floor below both bounds gives the reference path's bounds to within tol."""
    edge = lambda p: -20.3 < p < 12.3  # noqa: E731
    stub = Stub(edge)
    options = BoundSearch(tol=TOL, guess=(12.0, 20.0), spread=0.01, check=False)
    assert bounds_above(stub, options, 15.0) is None
    assert stub.calls == [15.0 - TOL, -(15.0 - TOL)]
    b = bounds_above(Stub(edge), options, 10.0)
    assert 12.3 - TOL <= b.p_plus < 12.3 and -20.3 < b.p_minus <= -20.3 + TOL
    assert b.p_plus + TOL > 10.0  # kept: within tol of the floor or above it
    ref = bounds_of(Stub(edge), tol=TOL, method="reference", check=False, limits=False)
    assert abs(b.p_plus - ref.p_plus) < TOL and abs(b.p_minus - ref.p_minus) < TOL
    assert bounds_above(Stub(edge), options, -math.inf).simulations == bounds_of(
        Stub(edge), options, limits=False, method="reference").simulations


def test_bounds_above_runs_the_unpushed_robot_after_the_floor_round_and_keeps_its_verdict():
    """Both sides survive the floor round: the unpushed robot runs next (once) and the search goes on from the
    round; where the unpushed robot fails (a survival set that is not monotone), its bounds are 0 as the
    reference path's; below the floor the unpushed robot's failure does not matter (None either way)."""
    edge = lambda p: -20.3 < p < 12.3  # noqa: E731
    stub = Stub(edge)
    b = bounds_above(stub, BoundSearch(tol=TOL, guess=(12.0, 20.0), spread=0.01, check=False), 8.0)
    assert stub.calls[:3] == [8.0 - TOL, -(8.0 - TOL), 0.0] and stub.calls.count(0.0) == 1
    assert 12.3 - TOL <= b.p_plus < 12.3 and -20.3 < b.p_minus <= -20.3 + TOL

    class FailsUnpushed(Stub):
        def outcomes(self, pushes):
            return Simulator(ATLAS, Q_SSE, "lqr").outcomes([400.0])  # a failure, for its reason

    not_monotone = lambda p: p != 0.0 and edge(p)  # noqa: E731
    b = bounds_above(FailsUnpushed(not_monotone), BoundSearch(tol=TOL, guess=(12.0, 20.0), check=False), 8.0)
    assert (b.p_plus, b.p_minus) == (0.0, 0.0) and "unpushed" in b.notes[0]
    assert b.simulations == 4  # the floor round, the unpushed robot, and its outcome run again for its reason
    ref = bounds_of(FailsUnpushed(not_monotone), tol=TOL, method="reference", check=False, limits=False)
    assert bounds_above(FailsUnpushed(not_monotone), BoundSearch(tol=TOL, check=False),
                        -math.inf).simulations == ref.simulations == 2
    assert bounds_above(FailsUnpushed(not_monotone), BoundSearch(tol=TOL, guess=(12.0, 20.0), check=False),
                        15.0) is None
