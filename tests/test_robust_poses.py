"""Robust poses against independent scans: the LQR optimum at 0.96 m on the knee limit, a
two-link robot's height curve, a one-link robot's single pose (the helpers of test_poses:
Newton-Euler constraint violations and re-measured LQR bounds)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import newton_euler as ne
from balance_opt import Link, Model, Robot
from balance_opt.poses.optimise import optimise_pose
from test_poses import ATLAS, FEAS_TOL, ONE, SLACK, lqr_bounds, smaller, violation


@pytest.fixture(scope="module")
def atlas():
    return Model(ATLAS)


@pytest.mark.slow
def test_the_lqr_robust_pose_at_0_96_m_is_at_least_as_robust_as_every_straight_knee_pose(atlas):
    """At y_CoM = 0.96 m the LQR optimum sits on the knee limit (straight knee), which interior
    samples never reach: the returned pose must match or beat a scan of that face (poses with
    q2 = 0 at the height: one ankle angle each, the hip solved from the height by bisection on the
    Newton-Euler CoM), each re-measured here."""
    chain = ne.Chain.from_robot(ATLAS)
    y = 0.96
    res = optimise_pose(atlas, y, "robust", "lqr")
    assert violation(ATLAS, chain, res.q, y) <= FEAS_TOL
    b = lqr_bounds(atlas, res.q)
    face = []
    for q1 in np.linspace(0.0, 0.2, 21):
        lo, hi = 0.0, 1.5  # y_com falls as the hip bends (the knee straight)
        f = lambda q3: ne.com(chain, np.array([q1, 0.0, q3]))[1] - y  # noqa: E731
        if f(lo) < 0 or f(hi) > 0:
            continue
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if f(mid) > 0 else (lo, mid)
        q = np.array([q1, 0.0, 0.5 * (lo + hi)])
        if violation(ATLAS, chain, q, y) <= FEAS_TOL:
            face.append(smaller(lqr_bounds(atlas, q)))
    assert len(face) >= 5
    print(f"\nrobust LQR y=0.96: p+ {b.p_plus:.4f}, p- {b.p_minus:.4f} at q={np.round(res.q, 4).tolist()}; "
          f"best straight-knee pose min(p+,-p-) = {max(face):.4f} of {len(face)}")
    assert abs(b.p_plus + b.p_minus) <= 0.1
    assert smaller(b) >= max(face) - SLACK


def test_a_two_link_maximin_pose_matches_or_beats_a_scan_of_its_height_curve():
    """Two links: at a fixed height the poses form a curve (two branches, the knee bent either
    way). Scan it with the Newton-Euler CoM (q1 on a grid, q2 by bisection on each branch) and
    re-measure the LQR bounds there; the search's pose must match or beat the best."""
    two = Robot(links=(Link(mass=30, inertia=2, length=0.5, com=0.25, lower=-1.0, upper=1.0),
                       Link(mass=30, inertia=2, length=0.5, com=0.25, lower=-1.5, upper=1.5)))
    model, chain, y = Model(two), ne.Chain.from_robot(two), 0.4
    res = optimise_pose(model, y, "maximin", "lqr", starts=8)
    assert res.status == "Converged" and violation(two, chain, res.q, y) <= FEAS_TOL
    scan = []
    for q1 in np.linspace(-1.0, 1.0, 41):
        for a, b in ((0.0, 1.5), (-1.5, 0.0)):  # y_com falls as |q2| grows on either branch
            f = lambda q2: ne.com(chain, np.array([q1, q2]))[1] - y  # noqa: E731
            if np.sign(f(a)) == np.sign(f(b)):
                continue
            for _ in range(60):
                mid = 0.5 * (a + b)
                a, b = (mid, b) if np.sign(f(mid)) == np.sign(f(a)) else (a, mid)
            q = np.array([q1, 0.5 * (a + b)])
            if violation(two, chain, q, y) <= FEAS_TOL:
                scan.append(smaller(lqr_bounds(model, q)))
    assert len(scan) >= 10
    assert smaller(lqr_bounds(model, res.q)) >= max(scan) - SLACK


def test_a_one_link_robust_pose_is_the_one_pose_at_its_height():
    """One link: the height leaves one pose inside the RoT (theta = asin(1/9), by hand above);
    the search has nothing to move and says it converged."""
    res = optimise_pose(Model(ONE), math.sqrt(0.8), "maximin", "lqr", starts=4)
    assert res.q[0] == pytest.approx(math.asin(1 / 9), abs=1e-8)
    assert res.status == "Converged" and res.bounds.p_plus > 0 > res.bounds.p_minus


def test_the_status_is_converged_where_a_converged_search_ended_at_the_returned_pose():
    """Searches from several starts often end at one optimum, some at their iteration limit: the pose
    counts as converged where a converged search ended within the given distance of it, and only there."""
    from balance_opt.poses.manifold import CONVERGED, ITERATION_LIMIT, SearchEnd
    from balance_opt.poses.robust import _status

    q = np.array([0.79, 1.70, 1.13])
    limit = SearchEnd(q + 1e-4, 20.0, ITERATION_LIMIT, 25, 57, 5e-3)
    near = SearchEnd(q + 8e-3, 20.0, CONVERGED, 22, 48, 5e-3)
    far = SearchEnd(q + 0.2, 18.0, CONVERGED, 10, 20, 5e-3)
    assert _status([limit, near, far], q, 0.01) == CONVERGED
    assert _status([limit, far], q, 0.01) == ITERATION_LIMIT  # the nearest end's status
    assert _status([limit, near], q, 0.005) == ITERATION_LIMIT
    assert _status([], q, 0.01) == "starts only"


@pytest.mark.slow
def test_an_optimum_on_a_joint_limit_face_is_found_from_a_face_start():
    """Talos's MNP-robust pose at 0.716 m has the knee straight, on its limit: the interior optimum the
    best starts lead to is 1.2 kg m/s worse (min(p+, -p-) 32.91). The local search from the best face
    start finds it, and the polish at the reference step makes it symmetric; its bounds are checked by a
    fresh bisection at the reference step."""
    from pathlib import Path

    from balance_opt.bounds.search import perturbation_bounds

    talos = Model(Robot.load(Path(__file__).parents[1] / "balance_opt" / "robots" / "talos.yaml"))
    res = optimise_pose(talos, 0.716, "robust", "mnp")
    # the knee on its lower limit (the polish's last trust-region step may end up to 1e-7 rad inside it)
    assert res.q[1] == pytest.approx(0.0, abs=1e-6)
    # symmetric to sym_tol at the reference step (the 20 ms search step alone left |p+ + p-| = 0.19 here)
    assert abs(res.bounds.p_plus + res.bounds.p_minus) <= 0.05
    b = perturbation_bounds(talos, res.q, "mnp", tol=0.01, check=False)
    assert min(b.p_plus, -b.p_minus) > 34.0 > 32.91 + 1.0


@pytest.mark.slow
def test_a_robust_pose_optimises_the_bounds_of_the_given_lqr_weights():
    """optimise_pose(lqr=...) searches with that design: the returned bounds are those of a fresh
    bisection at the pose with it, and not those of the paper's weights there."""
    from balance_opt.bounds.search import perturbation_bounds
    from balance_opt.options import LQRDesign
    from balance_opt.options import Settings

    short, lqr, atlas = Settings(horizon=2.0), LQRDesign(coordinates="absolute"), Model(ATLAS)
    res = optimise_pose(atlas, 0.86, "maximin", "lqr", starts=4, refine=1, max_iter=5, settings=short, lqr=lqr)
    b = perturbation_bounds(atlas, res.q, "lqr", tol=1e-3, settings=short, lqr=lqr, check=False)
    assert abs(b.p_plus - res.bounds.p_plus) < 2e-3 and abs(b.p_minus - res.bounds.p_minus) < 2e-3
    paper = perturbation_bounds(atlas, res.q, "lqr", tol=1e-3, settings=short, check=False)
    assert abs(paper.smaller - b.smaller) > 0.5


def test_a_study_plans_its_robust_poses_with_its_lqr_weights_and_push(tmp_path):
    from balance_opt.study.load import load_config
    from balance_opt.study.run import plan_config

    cfg = tmp_path / "s.yaml"
    cfg.write_text("study: s\nheights: [0.76]\nposes: [robust-atr]\nbounds: {strategies: [atr]}\n"
                   "lqr: {coordinates: absolute}\nperturbation: {direction: 0.2}\n")
    specs, _ = plan_config(load_config(cfg))
    pose = next(s for s in specs if s.kind == "pose").build({})
    assert pose.lqr.coordinates == "absolute" and pose.perturbation.direction == 0.2
