"""The fast bounds are the reference bounds: over many random feasible poses of Atlas and of
random two-link robots, every strategy (the built-ins and a user's), locked and not, and a
few other settings, ``bounds_of(method="fast")`` differs from the 1 ms bisection
(``method="reference"``) by less than tol on each side, and its bound is confirmed at the
reference step (survived there, and tol more failed)."""

from __future__ import annotations

import math
from functools import lru_cache

import newton_euler as ne
import numpy as np
import pytest

from balance_opt import Model, Robot
from balance_opt.bounds.fast import coarse_settings, fixed_bounds, fixed_bounds_above
from balance_opt.bounds.search import bounds_of
from balance_opt.options import BoundSearch, Criteria, Settings
from balance_opt.poses.manifold import feasible_poses
from balance_opt.sim.simulator import Simulator
from balance_opt.sim.strategies import Adaptation, Strategy, builtin_names

TOL = 0.01  # [kg m/s]
ATLAS = Model(Robot.atlas())
HEIGHTS = (0.70, 0.76, 0.86, 0.96)  # CoM heights of Atlas [m]
POSES_PER_HEIGHT = 24
TWO_LINK_ROBOTS, POSES_PER_ROBOT = 4, 3
# Most cases integrate a 2 s horizon (half the cost; the success test is the same, at 2 s);
# the first pose of each robot and height, and every locked, held and window case, the paper's 4 s.
SHORT = Settings(horizon=2.0)


class Blend(Strategy):
    """A user's strategy: the mean of the ATR and UTR torques. The CoP condition is linear
    in tau, so the mean of two torque vectors that put the CoP on the edge does too."""

    name = "test_blend"

    def adapt(self, s):
        alpha = s.evaluate(s.sym.utr)
        return Adaptation(0.5 * (s.evaluate(s.sym.atr) + alpha * s.tau_default))


BLEND = Blend()
STRATEGIES = (*builtin_names(), BLEND)


@lru_cache(maxsize=None)
def _atlas_poses() -> tuple[np.ndarray, ...]:
    poses = []
    for i, y in enumerate(HEIGHTS):
        q, _ = feasible_poses(ATLAS, y, POSES_PER_HEIGHT, seed=10 + i)
        poses += [(y, p) for p in q]
    return tuple(poses)


def _two_link_poses() -> list[tuple[Model, np.ndarray]]:
    """Random two-link robots, each at rest in a few random poses with the CoM x over the
    middle 60 % of the RoT."""
    rng = np.random.default_rng(2024)
    out = []
    for _ in range(TWO_LINK_ROBOTS):
        model = Model(ne.random_robot(rng, 2))
        lo, hi = model.robot.rot
        found = 0
        while found < POSES_PER_ROBOT:
            q = rng.uniform(-0.4, 0.4, 2)
            if lo + 0.2 * (hi - lo) < model.com(q)[0] < hi - 0.2 * (hi - lo):
                out.append((model, q, found == 0))
                found += 1
    return out


def _label(s) -> str:
    return s if isinstance(s, str) else s.name


def _cases():
    """(id, model, q_ref, strategy, locked, settings, criteria)."""
    cases = []
    atlas = _atlas_poses()
    heights_seen = set()
    for i, (y, q) in enumerate(atlas):
        settings = None if y not in heights_seen else SHORT
        heights_seen.add(y)
        for s in STRATEGIES:
            cases.append((f"atlas{i}-{_label(s)}", ATLAS, q, s, False, settings, None))
    for i, (model, q, first) in enumerate(_two_link_poses()):
        for s in STRATEGIES:
            cases.append((f"two-link{i}-{_label(s)}", model, q, s, False, None if first else SHORT, None))
    for i in range(0, len(atlas), 11):
        for s in ("lqr", "atr", "utr"):
            cases.append((f"atlas{i}-{s}-locked", ATLAS, atlas[i][1], s, True, None, None))
    coarse_only = Settings(dt=0.02)  # no coarser step: the t = 0+ crossings, then the search at 20 ms
    for i in range(2, len(atlas), 5):
        cases.append((f"atlas{i}-lqr-dt20ms", ATLAS, atlas[i][1], "lqr", False, coarse_only, None))
    for i in range(3, len(atlas), 29):
        cases.append((f"atlas{i}-lqr-delay5ms", ATLAS, atlas[i][1], "lqr", False, Settings(delay=0.005), None))
    held, window = Settings(control_period=0.005), Criteria(success="window")
    for i in range(1, len(atlas), 29):
        for s in ("lqr", "atr", "utr"):
            cases.append((f"atlas{i}-{s}-hold5ms", ATLAS, atlas[i][1], s, False, held, None))
            cases.append((f"atlas{i}-{s}-window", ATLAS, atlas[i][1], s, False, None, window))
    return cases


CASES = _cases()
# a quick subset for everyday runs: every strategy once, locked, a two-link robot, a hold, a window
QUICK = {"atlas0-lqr", "atlas0-atr", "atlas0-utr", "atlas0-mnp", "atlas0-test_blend", "atlas0-atr-locked",
         "atlas0-lqr-locked", "two-link0-atr", "two-link0-lqr", "atlas1-utr-hold5ms", "atlas1-atr-window",
         "atlas2-lqr-dt20ms", "atlas3-lqr-delay5ms"}


def _params():
    out = []
    for case in CASES:
        marks = () if case[0] in QUICK else (pytest.mark.slow,)
        out.append(pytest.param(*case[1:], id=case[0], marks=marks))
    return out


def test_the_cases_cover_what_the_claim_says():
    ids = [c[0] for c in CASES]
    assert len(ids) == len(set(ids)) and QUICK <= set(ids)
    poses = {c[0].split("-")[0] if c[0].startswith("atlas") else "-".join(c[0].split("-")[:2]) for c in CASES}
    assert len(poses) >= 100
    for pose in poses:  # every pose under every strategy
        assert {c[3] for c in CASES if c[0].startswith(pose + "-") and not c[4]} >= set(STRATEGIES)


NON_MONOTONE: list[str] = []  # cases whose two answers are both boundaries of a non-monotone survival set


@pytest.mark.parametrize("model, q_ref, strategy, locked, settings, criteria", _params())
def test_fast_bounds_are_the_reference_bounds(model, q_ref, strategy, locked, settings, criteria, record_deviation,
                                              request):
    """Each side within tol of the reference, and its bound confirmed at the reference step
    (survived, and tol more failed). Where not within tol, the survival set is shown not to be
    monotone at the reference step (the case the module's guarantee excludes): the larger
    answer survives while a push between the two fails, so both are boundaries; it is counted."""
    sim = Simulator(model, q_ref, strategy, settings, criteria, locked=locked)
    ref = bounds_of(sim, tol=TOL, method="reference")
    fast = bounds_of(sim, tol=TOL, method="fast")
    assert fast.method == "fast"
    assert [n for n in fast.notes if "p_max" in n] == [n for n in ref.notes if "p_max" in n]
    for sign, f, r in ((+1, fast.p_plus, ref.p_plus), (-1, -fast.p_minus, -ref.p_minus)):
        if abs(f - r) < TOL:
            record_deviation("fast bounds: max |fast - reference| / tol", abs(f - r) / TOL)
            assert list(sim.survives([sign * f, sign * (f + TOL)])) == [True, False] or f == 0.0, (sign, fast)
            continue
        small, large = sorted((f, r))
        between = np.linspace(small, large, 12)[1:-1]
        outcomes = sim.survives(sign * np.r_[large, between])
        assert outcomes[0] and not outcomes[1:].all(), (sign, fast, ref)
        NON_MONOTONE.append(f"{request.node.callspec.id} {'p+' if sign > 0 else 'p-'}: "
                            f"fast {sign * f:.4f}, reference {sign * r:.4f} kg m/s")
        record_deviation("fast bounds: sides on a non-monotone boundary (count)", len(NON_MONOTONE))
        record_deviation("fast bounds: |fast - reference| / tol on a non-monotone boundary", abs(f - r) / TOL)
    record_deviation("fast bounds: steps of fast / steps of reference", fast.steps / max(ref.steps, 1))
    assert len(NON_MONOTONE) <= max(3, len(CASES) // 100), NON_MONOTONE  # rare: at most 1 % of the cases


def test_coarse_settings_keep_the_horizon_and_the_hold():
    assert coarse_settings(Settings()) == Settings(dt=0.02)
    assert coarse_settings(Settings(control_period=0.004)) == Settings(dt=0.004, control_period=0.004)
    assert coarse_settings(Settings(horizon=4.0, dt=0.02)) is None  # no coarser step: the reference path
    assert coarse_settings(Settings(horizon=0.999, dt=0.001)).dt == pytest.approx(0.009)


def test_a_simulator_without_a_coarser_step_takes_the_reference_path():
    sim = Simulator(ATLAS, _atlas_poses()[0][1], "atr", Settings(dt=0.02))
    assert bounds_of(sim, tol=TOL, method="fast").method == "reference"


def test_without_a_coarser_step_lqr_still_takes_its_t0_crossings():
    """At a step with no coarser one the fast path of LQR is the t = 0+ crossings confirmed at that
    step, then the search there: it needs fewer runs than the reference path where a side is set at t = 0+."""
    sim = Simulator(ATLAS, _atlas_poses()[0][1], "lqr", Settings(dt=0.02))
    fast, ref = bounds_of(sim, tol=TOL, method="fast"), bounds_of(sim, tol=TOL, method="reference")
    assert fast.method == "fast" and abs(fast.p_plus - ref.p_plus) < TOL and abs(fast.p_minus - ref.p_minus) < TOL
    assert fast.limit_plus.reason == "cop_left_rot" and fast.limit_plus.t_fail == 0.0
    assert fast.simulations < ref.simulations, (fast.simulations, ref.simulations)


def test_fast_bounds_need_far_fewer_steps():
    sim = Simulator(ATLAS, _atlas_poses()[0][1], "atr")
    ref, fast = bounds_of(sim, tol=TOL, method="reference"), bounds_of(sim, tol=TOL, method="fast")
    assert fast.steps < ref.steps / 2.5, (fast.steps, ref.steps)


def test_method_must_be_known():
    with pytest.raises(ValueError, match="method: Input should be 'fast', 'fixed', 'continuous' or 'reference'"):
        bounds_of(Simulator(ATLAS, _atlas_poses()[0][1], "lqr"), method="quick")


@pytest.mark.parametrize("strategy", ["lqr", "atr"])
def test_a_shift_moves_only_where_the_confirmation_looks_not_the_answer(strategy):
    """``shift`` (a nearby pose's coarse-to-reference offset) centres the confirmation; a wrong
    one costs repair runs but gives bounds within tol of the reference, confirmed at the
    reference step. Bounds.offsets is the offset this pose would pass on."""
    sim = Simulator(ATLAS, _atlas_poses()[1][1], strategy, SHORT)
    ref = bounds_of(sim, tol=TOL, method="reference", check=False)
    plain = bounds_of(sim, tol=TOL, check=False, method="fast")
    for shift in ((0.05, -0.05), plain.offsets):
        b = bounds_of(sim, tol=TOL, check=False, shift=shift, method="fast")
        for sign, f, r in ((+1, b.p_plus, ref.p_plus), (-1, -b.p_minus, -ref.p_minus)):
            assert abs(f - r) < TOL
            assert list(sim.survives([sign * f, sign * (f + TOL)])) == [True, False] or f == 0.0
    good = bounds_of(sim, tol=TOL, check=False, shift=plain.offsets, method="fast")
    assert good.simulations <= plain.simulations
    assert "offsets" not in plain.to_dict()


def test_probes_at_the_reference_step_report_their_failures():
    """Where the simulator has no coarser step the monotonicity probes run at the reference step
    itself: each failed probe is a violation (survival set |p| < 5 with bounds of 10: the probes at
    0.5 and 0.75 of each bound fail, the one at 0.25 survives)."""
    from types import SimpleNamespace

    from balance_opt.bounds.fast import _probe

    class Oracle:
        def survives(self, pushes):
            return np.abs(np.asarray(pushes, float)) < 5.0

    oracle = Oracle()
    sims, violations = _probe(oracle, SimpleNamespace(sim=oracle, survives=oracle.survives), {+1: 10.0, -1: 10.0})
    assert sims == 6 and sorted(violations) == [-7.5, -5.0, 5.0, 7.5]


@pytest.mark.parametrize("strategy", ["lqr", "atr"])
def test_bounds_above_a_floor_at_the_search_step_are_the_fixed_bounds_or_lie_below_the_floor(strategy):
    """fixed_bounds_above at a 20 ms step (no coarser step: LQR takes its t = 0+ crossings, ATR the
    bisection), at 15 random feasible Atlas poses (every sixth of 89) and floors about each one's
    min(p+, -p-): where it gives bounds they are fixed_bounds' own (LQR: the pair bit for bit; ATR, bracketed
    from the floor: within tol);
    where it gives None, fixed_bounds' min(p+, -p-) lies below floor - tol (a failed push there was seen); a
    floor below the bounds never gives None."""
    tol = 0.05
    step = coarse_settings(Settings(), 0.02)
    options = BoundSearch(tol=tol, guess=30.0, spread=0.2, check=False)
    seen = {"none": 0, "kept": 0}
    for _, q in _atlas_poses()[::6]:
        sim = Simulator(ATLAS, q, strategy, step)
        full = fixed_bounds(sim, options, limits=False)
        m = min(full.p_plus, -full.p_minus)
        for floor in (-math.inf, 0.5 * m, m - 3 * tol, m, m + 0.5 * tol, m + tol, m + 3 * tol, m + 10.0):
            b = fixed_bounds_above(sim, options, floor)
            if b is None:
                seen["none"] += 1
                assert m < floor - tol, (q, floor, full)
            else:
                seen["kept"] += 1
                assert b.method == full.method
                if strategy == "lqr":  # the same search, stopped nowhere
                    assert (b.p_plus, b.p_minus) == (full.p_plus, full.p_minus), (q, floor)
                else:  # the bisection starts at the floor instead of the guess: another bracket of the same edge
                    assert abs(b.p_plus - full.p_plus) < tol and abs(b.p_minus - full.p_minus) < tol, (q, floor)
            if floor <= m + tol:  # every failed push lies above the smaller bound m
                assert b is not None, (q, floor, full)
            if floor == -math.inf:  # no floor: the same search, run for run
                assert (b.p_plus, b.p_minus, b.simulations) == (full.p_plus, full.p_minus, full.simulations)
    assert seen["none"] >= 16 and seen["kept"] >= 64, seen


def test_bounds_above_a_floor_with_a_coarser_step():
    """At the 1 ms step (a coarser step serves) only a push failed at the 1 ms step stops the search: LQR's
    t = 0+ confirmation there (a floor above its bounds gives None, one below them the fixed bounds bit for
    bit), never ATR's coarse predictions (the fixed bounds bit for bit, whatever the floor)."""
    q = _atlas_poses()[0][1]
    options = BoundSearch(tol=TOL, check=False)
    for strategy in ("lqr", "atr"):
        sim = Simulator(ATLAS, q, strategy)
        full = fixed_bounds(sim, options, limits=False)
        low = fixed_bounds_above(sim, options, 0.5 * min(full.p_plus, -full.p_minus))
        assert low is not None and (low.p_plus, low.p_minus) == (full.p_plus, full.p_minus), strategy
        high = fixed_bounds_above(sim, options, 1e3)
        if strategy == "lqr":
            assert high is None
        else:
            assert high is not None and (high.p_plus, high.p_minus) == (full.p_plus, full.p_minus)
