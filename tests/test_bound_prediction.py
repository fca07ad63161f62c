"""Where the robust search's bisections start (:func:`balance_opt.poses.robust.predicted_bounds`): exact on a
bound field that is linear in the pose, the nearest pose's bounds far from every pose evaluated, and, on real
simulations, bounds from the predicted starts within tol of bisections started cold at the reference step."""

from __future__ import annotations

import numpy as np
import pytest

from balance_opt import Model, Robot, Settings, Simulator
from balance_opt.bounds.search import bounds_of
from balance_opt.options import PoseSearch
from balance_opt.poses import robust
from balance_opt.poses.manifold import manifold_scan
from balance_opt.poses.problem import pose_problem
from balance_opt.poses.robust import BoundsAt, predicted_bounds

TOL = 1e-3


def test_a_linear_field_is_predicted_to_within_the_ridge_and_steps_by_a_share_of_the_change():
    rng = np.random.default_rng(3)
    gradient = rng.normal(0.0, 20.0, (3, 2))  # [kg m/s per rad]
    base = np.array([0.3, 1.2, 1.6])
    poses = base + rng.uniform(-0.03, 0.03, (8, 3))
    field = lambda q: np.array([30.0, 25.0]) + (q - base) @ gradient  # noqa: E731
    values = np.array([field(q) for q in poses])
    q = poses[0] + np.array([0.005, -0.004, 0.002])
    guess, spread = predicted_bounds(poses, values, q, TOL)
    change = field(q) - values[0]
    # the ridge (1e-2 against weighted differences of 10-60) shrinks the gradient by well under 1 %
    assert np.allclose(guess, field(q), atol=0.01 * np.abs(change).max() + 1e-9)
    steps = np.asarray(spread) * np.asarray(guess)
    assert np.allclose(steps, np.maximum(TOL, robust.STEP_SHARE * np.abs(np.asarray(guess) - values[0])), rtol=1e-6)


def test_with_too_few_poses_for_a_model_the_nearest_bounds_start_with_a_fixed_spread():
    poses = np.array([[0.0, 0.0, 0.0], [0.3, 0.3, 0.3]])
    values = np.array([[30.0, 20.0], [10.0, 12.0]])
    guess, spread = predicted_bounds(poses, values, np.array([0.2, 0.25, 0.3]), TOL)
    assert guess == (10.0, 12.0) and spread == (robust.STARTS_SPREAD,) * 2
    guess, spread = predicted_bounds(poses, values, np.array([0.01, 0.0, 0.0]), TOL)
    assert guess == (30.0, 20.0) and spread == (robust.NEAR_SPREAD,) * 2


def test_far_from_every_pose_the_model_predicts_and_steps_by_a_share_of_the_guess():
    rng = np.random.default_rng(5)
    gradient = rng.normal(0.0, 20.0, (3, 2))  # [kg m/s per rad]
    poses = rng.uniform(-0.3, 0.3, (12, 3))
    field = lambda q: np.array([30.0, 25.0]) + q @ gradient  # noqa: E731
    q = poses[0] + np.array([0.08, -0.06, 0.07])  # beyond NEAR of every pose evaluated
    poses = poses[np.max(np.abs(poses - q), axis=1) >= robust.NEAR]
    guess, spread = predicted_bounds(poses, np.array([field(p) for p in poses]), q, TOL)
    assert np.allclose(guess, field(q), rtol=0.01)
    assert np.allclose(spread, robust.FAR_SHARE)  # FAR_SHARE * guess exceeds tol here


def test_a_pose_that_survives_nothing_is_left_out_of_the_model_and_a_guess_stays_positive():
    poses = np.array([[0.0, 0.0], [0.01, 0.0], [0.0, 0.01], [0.01, 0.01], [0.02, 0.0]])
    values = np.array([[5.0, 5.0], [0.0, 0.0], [1.0, 5.0], [2.0, 6.0], [6.0, 4.0]])  # pose 1 survives nothing
    q = np.array([0.004, -0.006])  # nearest: pose 0
    without = predicted_bounds(np.delete(poses, 1, 0), np.delete(values, 1, 0), q, TOL)
    assert predicted_bounds(poses, values, q, TOL) == without
    # p+ falls by 4 per 0.01 rad of the second joint from pose 2 on: at 0.04 the line predicts about -11,
    # so the nearest pose's 1 is kept, and the step stays positive
    guess, spread = predicted_bounds(poses, values, np.array([0.0, 0.04]), TOL)
    assert guess[0] == 1.0 and guess[1] > 0 and all(s > 0 for s in spread)


def nearest_only(poses, magnitudes, q, tol):
    """The bisections' start before the prediction: the nearest pose's bounds, stepping by 3 % of them
    (25 % beyond NEAR)."""
    d = np.max(np.abs(poses - q), axis=1)
    i = int(np.argmin(d))
    spread = robust.NEAR_SPREAD if d[i] < robust.NEAR else robust.STARTS_SPREAD
    return (float(magnitudes[i][0]), float(magnitudes[i][1])), (spread, spread)


@pytest.mark.parametrize("strategy", ["atr", "utr"])
def test_bounds_from_predicted_starts_match_cold_bisections_at_nearby_poses_with_fewer_runs(strategy,
                                                                                           monkeypatch):
    """Difference-step-like poses around two manifold poses of Atlas at 0.76 m, at the search's 20 ms step:
    each pose's bounds from BoundsAt (its starts predicted from the poses before it) against a bisection from
    the default start (guess 40, spread 1) at the reference step; the predicted starts take fewer
    simulations than starts at the nearest pose's bounds."""
    model = Model(Robot.atlas())
    pb, y = pose_problem(model), 0.76
    settings = Settings(dt=0.02)
    rng = np.random.default_rng(11)
    poses = [q for centre in manifold_scan(model, pb, y, 2, PoseSearch().seed)[:2]
             for q in [centre] + [centre + rng.uniform(-0.01, 0.01, 3) for _ in range(5)]]
    runs = []
    bounds_of_search = robust.bounds_of
    monkeypatch.setattr(robust, "bounds_of", lambda *a, **k: runs.append(b := bounds_of_search(*a, **k)) or b)
    fn = BoundsAt(model, y, strategy, TOL, settings, None, method="fixed")
    for q in poses:
        b = fn(q)
        pose = fn.cache[np.asarray(q, dtype=float).tobytes()][0]
        sim = Simulator(model, pose, strategy, settings, allow_infeasible=True)
        cold = bounds_of(sim, tol=TOL, method="reference", check=False, limits=False)
        assert abs(b[0] - cold.p_plus) < TOL and abs(b[1] - cold.p_minus) < TOL, (q, b, cold)
    predicted = sum(b.simulations for b in runs)
    runs.clear()
    monkeypatch.setattr(robust, "predicted_bounds", nearest_only)
    fn = BoundsAt(model, y, strategy, TOL, settings, None, method="fixed")
    for q in poses:
        fn(q)
    assert len(runs) == len(poses) == 12
    assert predicted < 0.9 * sum(b.simulations for b in runs)


@pytest.mark.parametrize("strategy", ["atr", "mnp"])
def test_a_pose_stopped_below_the_floor_is_below_it_and_one_kept_has_its_full_bounds(strategy):
    """BoundsAt.above on scan poses of Atlas at 0.76 m (the search's 20 ms step, tol 0.05 as the scan's): a
    pose it stops is below the floor by a cold bisection at the reference step; a pose it keeps has that
    bisection's bounds to within tol."""
    model = Model(Robot.atlas())
    pb, y, tol = pose_problem(model), 0.76, robust.SCAN_TOL
    settings = Settings(dt=0.02)
    poses = manifold_scan(model, pb, y, 12, 5)
    stopped = kept = 0
    for floor in (-np.inf, 20.0, 30.0):
        fn = BoundsAt(model, y, strategy, tol, settings, None, method="fixed")
        for q in poses:
            b = fn.above(q, floor)
            pose = fn.below.get(q.tobytes(), None) if b is None else fn.cache[q.tobytes()][0]
            cold = bounds_of(Simulator(model, pose, strategy, settings, allow_infeasible=True), tol=tol,
                             method="reference", check=False, limits=False)
            if b is None:
                assert min(cold.p_plus, -cold.p_minus) < floor - tol, (q, floor, cold)
                stopped += 1
            else:
                assert abs(b[0] - cold.p_plus) < tol and abs(b[1] - cold.p_minus) < tol, (q, b, cold)
                kept += 1
    assert stopped >= 3 and kept >= 12


@pytest.mark.slow
def test_the_scan_finds_the_same_best_as_without_stopping_below_the_floor(monkeypatch):
    """A robust search's certificate with the scan's poses stopped below the floor against the same search
    with every scan pose bisected in full: the same poses counted, the best min(p+, -p-) within opt_tol."""
    from balance_opt.poses.optimise import optimise_pose

    model = Model(Robot.atlas())
    kw = dict(starts=4, refine=1, scan=40, max_iter=4, settings=Settings(horizon=2.0))
    above, stopped = BoundsAt.above, []

    def counted(self, q, floor):
        b = above(self, q, floor)
        stopped.append(b is None)
        return b

    monkeypatch.setattr(BoundsAt, "above", counted)
    stopping = optimise_pose(model, 0.81, "robust", "atr", **kw).certificate
    assert sum(stopped) >= 10  # most scan poses stop below the floor
    monkeypatch.setattr(BoundsAt, "above", lambda self, q, floor: self(q))
    full = optimise_pose(model, 0.81, "robust", "atr", **kw).certificate
    smaller = lambda c: min(c["scan_bounds"][0], -c["scan_bounds"][1])  # noqa: E731
    assert stopping["scan_poses"] == full["scan_poses"] >= 30
    assert abs(smaller(stopping) - smaller(full)) <= 2 * PoseSearch().opt_tol
