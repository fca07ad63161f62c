"""Viability bounds against independent routes: a closed form, and the built-in strategies' own bounds.

* A one-link robot on a foot wide enough that the CoP never binds, with an ankle torque limit u, is
  recoverable exactly from the pushes whose kinetic energy the limited torque can absorb before gravity
  overcomes it: ``1/2 I w0^2 = integral_{theta_0}^{asin(u / (m g l))} (u - m g l sin theta) dtheta``
  (the supremum as the recovery horizon grows). The certified bound is within 1 % of it at the default
  horizon, closer at a longer one, and never above it.
* Over random poses of random 1-3-link robots the certified optimal-control bound alone (the tracking
  law's, without counting the strategies' own bounds) is at least the best built-in strategy's bound
  minus the certificate's tolerance: the optimiser finds at least what a switching law does.
* Every reported bound is certified: the tracking law's run at it survives in the simulation, and the
  run's states satisfy the CoP and ground-force conditions by the Newton-Euler reference.
"""

from __future__ import annotations

import math

import newton_euler as ne
import numpy as np
import pytest

from balance_opt import Criteria, Model, Robot, Settings
from balance_opt.robot.model import Link
from balance_opt.viability.options import ViabilitySearch
from balance_opt.viability.search import viability_bounds

MASS, INERTIA, LENGTH, G = 60.0, 5.0, 1.0, 9.81  # [kg], [kg m^2] about the CoM, [m], [m/s^2]
THETA0 = 0.05  # [rad] the setpoint's lean
U = 0.6 * MASS * G * LENGTH  # [N m] the ankle torque limit


def stick() -> Robot:
    link = Link(mass=MASS, inertia=INERTIA, length=LENGTH, com=LENGTH, lower=-1.5, upper=1.5)
    return Robot(links=(link,), foot=(-1.0, 1.0), rot=(-0.95, 0.95), gravity=G, name="stick")


def energy_bound() -> float:
    """The closed-form supremum [kg m/s] of the one-link robot's recoverable forward push."""
    inertia = INERTIA + MASS * LENGTH**2  # about the ankle
    mgl = MASS * G * LENGTH
    top = math.asin(U / mgl)
    absorbed = U * (top - THETA0) + mgl * (math.cos(top) - math.cos(THETA0))  # the integral [J]
    w0 = math.sqrt(2 * absorbed / inertia)
    return inertia * w0 / (LENGTH * math.cos(THETA0))  # an impulse p at the CoM gives w0 = p l cos(theta0) / I


CRITERIA = Criteria(torque_limit=[U], torque_limit_action="saturate")


@pytest.fixture(scope="module")
def stick_bounds():
    """The stick's viability p+ at the default options (shared by the tests that read it)."""
    return viability_bounds(Model(stick()), np.array([THETA0]), criteria=CRITERIA, strategies=("lqr",), sides=(1,))


def test_the_energy_bound_is_met_within_one_percent_at_the_default_horizon(stick_bounds):
    exact = energy_bound()
    b = stick_bounds
    assert b.plus.tracked is not None
    assert b.plus.tracked == pytest.approx(exact, rel=0.01)
    assert b.plus.tracked <= exact * (1 + 1e-4)  # a certified push is recoverable, so within the supremum
    assert b.plus.nlp <= exact * (1 + 1e-4)
    assert b.plus.bound >= b.strategies["lqr"].p_plus  # the reported bound: never below a strategy's


@pytest.mark.slow
def test_the_bound_converges_to_the_energy_bound_as_the_horizon_grows():
    exact = energy_bound()
    gaps = []
    for recovery in (ViabilitySearch().recovery, 2 * ViabilitySearch().recovery):
        b = viability_bounds(Model(stick()), np.array([THETA0]), settings=Settings(horizon=6.0), criteria=CRITERIA,
                             strategies=("lqr",), sides=(1,), recovery=recovery)
        gaps.append(exact - b.plus.tracked)
    assert -1e-4 * exact <= gaps[1] < gaps[0]
    assert gaps[1] < 1e-3 * exact


def _random_cases(count: int, seed: int):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        n = int(rng.integers(1, 4))
        model = Model(ne.random_robot(rng, n))
        lo, hi = model.robot.rot
        for _ in range(200):
            q = rng.uniform(-0.3, 0.3, n)
            if lo + 0.25 * (hi - lo) < model.com(q)[0] < hi - 0.25 * (hi - lo):
                out.append(pytest.param(model, q, id=f"n{n}-{len(out)}"))
                break
    return out


def _check_certified(model, q, b):
    for s in (b.plus, b.minus):
        best = max(abs(x.p_plus if s.side > 0 else x.p_minus) for x in b.strategies.values())
        assert s.tracked is not None, s
        assert abs(s.tracked) >= best - s.tol - 0.01, s  # 0.01: the strategies' own bisection tolerance
        assert abs(s.bound) >= best - 1e-12
        assert s.outcome is not None and s.outcome.survived


# the random cases of seed 11 (their ids give the links): the one-link ones at the default options, the
# others on a coarser problem (a shorter recovery on a coarser mesh, one rollout start, a coarser
# certificate) that still leaves the optimum far above the switching laws
RANDOM = _random_cases(5, seed=11)
COARSE = dict(recovery=1.5, mesh=0.05, rollout_starts=1, certify_tol=0.5)


@pytest.mark.slow
@pytest.mark.parametrize("model, q", [c for c in RANDOM if c.id.startswith("n1")])
def test_the_certified_bound_is_at_least_the_best_strategys_on_one_link(model, q):
    b = viability_bounds(model, q, settings=Settings(horizon=3.0))
    _check_certified(model, q, b)


@pytest.mark.slow
@pytest.mark.parametrize("model, q", [c for c in RANDOM if not c.id.startswith("n1")])
def test_the_certified_bound_is_at_least_the_best_strategys(model, q):
    b = viability_bounds(model, q, settings=Settings(horizon=3.0), **COARSE)
    _check_certified(model, q, b)


@pytest.mark.slow
def test_the_certified_bound_is_at_least_the_best_strategys_of_two():
    (case,) = _random_cases(1, seed=7)
    model, q = case.values
    b = viability_bounds(model, q, settings=Settings(horizon=3.0), strategies=("lqr", "atr"), **COARSE)
    _check_certified(model, q, b)


def test_a_certified_run_meets_the_ground_conditions_by_newton_euler(stick_bounds):
    """The tracking law's run at the certified p+ of the stick, checked sample by sample with the
    Newton-Euler reference: f_y > 0 and the CoP inside the RoT, from the run's states and torques."""
    from balance_opt.viability.search import Certifier

    model = Model(stick())
    b = stick_bounds
    cert = Certifier(model, np.array([THETA0]), ViabilitySearch(), criteria=CRITERIA)
    o = cert.options
    ref = cert.tracker.recovery_reference(cert.transcription, b.plus.recovery, (o.track_q, o.track_dq, o.track_r))
    traj = cert.tracker.trajectory(b.plus.tracked, ref)
    assert traj.outcome.survived
    chain = ne.Chain.from_robot(model.robot)
    lo, hi = model.robot.rot
    for k in range(0, len(traj.t) - 1, 7):
        ddq = ne.forward_dynamics(chain, traj.q[k], traj.dq[k], traj.tau[k])
        r = ne.inverse_dynamics(chain, traj.q[k], traj.dq[k], ddq)
        assert r.grf[1] > 0
        assert lo - 1e-9 <= r.cop <= hi + 1e-9
        assert abs(traj.tau[k][0]) <= U * (1 + 1e-12)


def test_the_command_line_builds_the_options_from_its_flags():
    from balance_opt.cli.flags import option_set_from_args
    from balance_opt.cli.main import build_parser

    args = build_parser().parse_args(["viability", "--y-com", "0.76", "--viability-mesh", "0.02",
                                      "--viability-projection", "atr", "--side", "plus"])
    o = option_set_from_args(args, ViabilitySearch, "viability")
    assert (o.mesh, o.projection, o.intervals, args.side) == (0.02, "atr", 125, "plus")


@pytest.mark.slow
def test_a_warm_start_from_a_neighbour_reaches_the_cold_bound_from_one_start():
    """The certified p+ of the stick at one lean, warm-started from the neighbouring lean's bounds: one start
    (the neighbour's optimum, labelled warm) and the same certified bound as from the strategy's rollout."""
    model = Model(stick())
    near = viability_bounds(model, np.array([THETA0 + 0.01]), criteria=CRITERIA, strategies=("lqr",), sides=(1,))
    cold = viability_bounds(model, np.array([THETA0]), criteria=CRITERIA, strategies=("lqr",), sides=(1,))
    warm = viability_bounds(model, np.array([THETA0]), criteria=CRITERIA, strategies=("lqr",), sides=(1,), warm=near)
    assert [o["start"] for o in warm.plus.optima] == ["warm"]
    assert [o["start"] for o in cold.plus.optima] == ["lqr"]
    assert warm.plus.bound == pytest.approx(cold.plus.bound, abs=cold.plus.tol)
    assert near.plus.bound < cold.plus.bound  # leaning further toward the toes leaves less room forward


@pytest.mark.slow
def test_a_warm_start_that_fails_falls_back_on_the_strategies_rollouts():
    """A neighbour whose optimum IPOPT cannot start from (NaN states) is tried, fails, and the side is solved
    from the strategy's rollout instead: the same certified bound as a cold start."""
    from dataclasses import replace

    model = Model(stick())
    cold = viability_bounds(model, np.array([THETA0]), criteria=CRITERIA, strategies=("lqr",), sides=(1,))
    broken = replace(cold.plus.optimum, x=np.full_like(cold.plus.optimum.x, np.nan))
    warm = replace(cold, plus=replace(cold.plus, optimum=broken))
    b = viability_bounds(model, np.array([THETA0]), criteria=CRITERIA, strategies=("lqr",), sides=(1,), warm=warm)
    starts = [o["start"] for o in b.plus.optima]
    assert starts == ["warm", "lqr"] and not b.plus.optima[0]["ok"]
    assert b.plus.bound == pytest.approx(cold.plus.bound, abs=cold.plus.tol)


@pytest.mark.slow
def test_the_neighbours_multipliers_start_ipopt_nearer_the_optimum(atlas):
    """Atlas's NLP at the 0.76 m least-effort pose, from the 0.75 m pose's optimum: with that solve's
    multipliers too (IPOPT's warm start) an optimum within 0.1 % in fewer iterations than from its primal
    point alone (27 against 56 when written); multipliers of another shape are ignored (the primal start)."""
    from balance_opt.poses.effort import least_effort_pose
    from balance_opt.viability.problem import Transcription

    fast = ViabilitySearch(recovery=1.5, mesh=0.02)
    near = Transcription(atlas, least_effort_pose(atlas, 0.75).q, options=fast)
    rest = np.tile(np.r_[near.q_ref, np.zeros(3)], (near.N, 1))
    rollout = near.pack(60.0, rest, np.tile(near.tau_ref, (near.N + 1, 1)))
    r_near = near.maximise(1, rollout)
    assert r_near.ok and r_near.multipliers is not None
    tr = Transcription(atlas, least_effort_pose(atlas, 0.76).q, options=fast)
    primal = tr.maximise(1, tr.warm(r_near), "primal")
    warm = tr.maximise(1, tr.warm(r_near), "warm", multipliers=r_near.multipliers)
    assert primal.ok and warm.ok
    assert warm.push == pytest.approx(primal.push, rel=1e-3)  # a local optimum: on this coarse mesh 0.06 % apart
    assert warm.iterations < primal.iterations
    other = tr.maximise(1, tr.warm(r_near), "mismatched", multipliers=(np.zeros(3), np.zeros(2)))
    assert other.iterations == primal.iterations and other.push == primal.push


@pytest.mark.slow
def test_halving_the_mesh_moves_atlas_certified_bounds_by_at_most_half_a_percent():
    """Converged in the mesh: at the Fig. 5 pose (the least-effort pose at 0.76 m) the certified bounds at the
    default mesh (10 ms) and at half of it lie within 0.5 % of each other (measured: +0.33 % / +0.10 %; p+
    converges at about first order, so the 5 ms bound is the larger)."""
    from balance_opt.poses.effort import least_effort_pose

    model = Model(Robot.atlas())
    q = least_effort_pose(model, 0.76).q
    default = viability_bounds(model, q)
    half = viability_bounds(model, q, mesh=ViabilitySearch().mesh / 2)
    for a, b in ((default.plus, half.plus), (default.minus, half.minus)):
        assert a.certified_by == b.certified_by == "tracking", (a, b)
        assert abs(b.bound - a.bound) <= 0.005 * abs(a.bound), (a.bound, b.bound)
