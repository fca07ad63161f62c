"""The bounds of the continuous-time model are the fixed-step bounds: over more than 500 cases (random
feasible poses of Atlas and of random 2- to 5-link robots, every strategy (the built-ins and a user's),
locked, force pulses at the CoM and at a point, a zero-order hold, a delay, the settling window, torque
limits that fail or saturate, friction and joint limits) ``bounds_of(method="continuous")`` lies within tol
of the 1 ms RK4 bound *and* of the 0.25 ms RK4 bound on each side, and its bound is confirmed by its own
integrator (survived, and tol more failed). Where the 1 ms bound is not within tol (a pulse's end, a
hold instant or a torque saturation at the peak of the CoP, which the fixed step samples only at its
step starts), the fixed-step bound is shown to converge to the continuous one as dt -> 0. Where a side
is otherwise not within tol, the survival set is shown not to be monotone there (the case the search's
guarantee excludes); such sides are counted and rare."""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache

import newton_euler as ne
import numpy as np
import pytest

from balance_opt import Model, Robot
from balance_opt.bounds.continuous import DELAY_NOTE
from balance_opt.bounds.search import bounds_of
from balance_opt.options import Criteria, Push, Settings
from balance_opt.poses.manifold import feasible_poses
from balance_opt.sim.simulator import Simulator
from balance_opt.sim.strategies import Adaptation, Strategy, builtin_names

TOL = 0.01  # [kg m/s]
FINE_DT = 0.25e-3  # [s] the second fixed-step reference
ATLAS = Model(Robot.atlas())
HEIGHTS = (0.70, 0.76, 0.86, 0.96)  # CoM heights of Atlas [m]
POSES_PER_HEIGHT = 12
LINKS = (2, 3, 4, 5)  # random robots of these many links
ROBOTS_PER_SIZE, POSES_PER_ROBOT = 3, 3
SHORT = Settings(horizon=2.0)  # most cases: a 2 s horizon (the success test is the same, at 2 s)


class Blend(Strategy):
    """A user's strategy: the mean of the ATR and UTR torques (the CoP condition is linear in tau)."""

    name = "test_cont_blend"

    def adapt(self, s):
        alpha = s.evaluate(s.sym.utr)
        return Adaptation(0.5 * (s.evaluate(s.sym.atr) + alpha * s.tau_default))


STRATEGIES = (*builtin_names(), Blend())


def _label(s) -> str:
    return s if isinstance(s, str) else s.name


@lru_cache(maxsize=None)
def _atlas_poses() -> tuple:
    poses = []
    for i, y in enumerate(HEIGHTS):
        q, _ = feasible_poses(ATLAS, y, POSES_PER_HEIGHT, seed=40 + i)
        poses += [(y, p) for p in q]
    return tuple(poses)


@lru_cache(maxsize=None)
def _random_poses() -> tuple:
    """Random n-link robots (alternating joint signs, so that each size is one compiled layout), each at
    rest in a few random poses with the CoM x over the middle 60 % of the RoT."""
    rng = np.random.default_rng(723)
    out = []
    for n in LINKS:
        for r in range(ROBOTS_PER_SIZE):
            model = Model(ne.random_robot(rng, n, signs=[(-1) ** k for k in range(n)]))
            lo, hi = model.robot.rot
            found = 0
            while found < POSES_PER_ROBOT:
                q = rng.uniform(-0.3, 0.3, n)
                if lo + 0.2 * (hi - lo) < model.com(q)[0] < hi - 0.2 * (hi - lo):
                    out.append((f"n{n}r{r}p{found}", model, q))
                    found += 1
    return tuple(out)


def _limits(model: Model, q) -> tuple[float, ...]:
    """Torque limits [N m] that bind in a recovery: 1.5 |Phi(q)| + 20 N m per joint."""
    return tuple(float(v) for v in 1.5 * np.abs(model.Phi(np.asarray(q))) + 20.0)


def _cases():
    """(id, model, q_ref, strategy, locked, settings, criteria, push)."""
    cases = []
    atlas = _atlas_poses()
    for i, (_, q) in enumerate(atlas):
        settings = None if i % POSES_PER_HEIGHT == 0 else SHORT
        for s in STRATEGIES:
            cases.append((f"atlas{i}-{_label(s)}", ATLAS, q, s, False, settings, None, None))
    for key, model, q in _random_poses():
        for s in STRATEGIES:
            cases.append((f"{key}-{_label(s)}", model, q, s, False, SHORT, None, None))
    for i in range(0, len(atlas), 6):
        q = atlas[i][1]
        for s in ("lqr", "atr", "utr"):
            cases.append((f"atlas{i}-{s}-locked", ATLAS, q, s, True, SHORT, None, None))
    held, window = Settings(horizon=2.0, control_period=0.005), Criteria(success="window")
    com_pulse, point_pulse = Push(kind="pulse", duration=0.1), Push(kind="pulse", duration=0.05, height=1.0)
    for i in range(1, len(atlas), 4):
        q = atlas[i][1]
        for s in ("lqr", "atr", "utr", "mnp"):
            cases.append((f"atlas{i}-{s}-hold5ms", ATLAS, q, s, False, held, None, None))
            cases.append((f"atlas{i}-{s}-window", ATLAS, q, s, False, Settings(horizon=3.0), window, None))
            cases.append((f"atlas{i}-{s}-pulse", ATLAS, q, s, False, SHORT, None, com_pulse))
            cases.append((f"atlas{i}-{s}-pulse-point", ATLAS, q, s, False, SHORT, None, point_pulse))
            limits = _limits(ATLAS, q)
            cases.append((f"atlas{i}-{s}-torque-fail", ATLAS, q, s, False, SHORT,
                          Criteria(torque_limit=limits), None))
            cases.append((f"atlas{i}-{s}-torque-saturate", ATLAS, q, s, False, SHORT,
                          Criteria(torque_limit=limits, torque_limit_action="saturate"), None))
            cases.append((f"atlas{i}-{s}-slip", ATLAS, q, s, False, SHORT, Criteria(mu=0.5), None))
            cases.append((f"atlas{i}-{s}-joints", ATLAS, q, s, False, SHORT, Criteria(joint_limits=True), None))
    for i in range(3, len(atlas), 16):
        cases.append((f"atlas{i}-lqr-delay5ms", ATLAS, atlas[i][1], "lqr", False,
                      Settings(horizon=2.0, delay=0.005), None, None))
    return cases


CASES = _cases()
# everyday runs: every strategy, locked, a random robot of each size, a hold, a window, a pulse, the limits
QUICK = {"atlas0-lqr", "atlas0-atr", "atlas0-utr", "atlas0-mnp", "atlas0-test_cont_blend", "atlas0-atr-locked",
         "atlas0-lqr-locked", "n2r0p0-atr", "n3r0p0-utr", "n4r0p0-lqr", "atlas13-utr", "atlas1-atr-hold5ms",
         "atlas1-utr-window", "atlas1-atr-pulse", "atlas1-lqr-pulse-point", "atlas1-atr-torque-fail",
         "atlas1-utr-torque-saturate", "atlas1-atr-slip", "atlas1-lqr-joints", "atlas3-lqr-delay5ms",
         "atlas13-lqr", "atlas13-atr", "atlas25-utr", "atlas37-mnp", "atlas1-lqr-hold5ms", "atlas5-mnp-window",
         "atlas5-utr-pulse", "atlas5-lqr-torque-fail", "atlas9-atr-joints", "atlas9-utr-slip"}

NON_MONOTONE: list[str] = []
NOT_CONVERGED: list[str] = []  # sides where the fixed-step bound at 1 ms is not converged in dt


def _params():
    return [pytest.param(*case[1:], id=case[0], marks=() if case[0] in QUICK else (pytest.mark.slow,))
            for case in CASES]


def test_the_cases_cover_what_the_claim_says():
    ids = [c[0] for c in CASES]
    assert len(ids) == len(set(ids)) and QUICK <= set(ids) and len(ids) >= 500, len(ids)
    assert {c[1].n for c in CASES} >= {2, 3, 4, 5}
    assert {_label(c[3]) for c in CASES} >= {_label(s) for s in STRATEGIES}


def _fine(sim: Simulator) -> Simulator:
    s = sim.settings
    return sim.variant(Settings(horizon=s.horizon, dt=FINE_DT, control_period=s.control_period, delay=s.delay))


LADDER = (1e-3, 2.5e-4, 6.25e-5, 1.5625e-5)  # [s] the fixed steps of a side where 1 ms is not converged


def _side(b, sign: int) -> float:
    return b.p_plus if sign > 0 else -b.p_minus


def _fixed_at(sim: Simulator, sign: int, dt: float) -> float:
    """One side's fixed-step bound [kg m/s] at step dt [s], to tol / 10."""
    s = sim.settings
    variant = sim.variant(Settings(horizon=s.horizon, dt=dt, control_period=s.control_period))
    return _side(bounds_of(variant, tol=TOL / 10, method="fixed", check=False, limits=False), sign)


def _converges(sim: Simulator, sign: int) -> tuple[bool, str, float, float]:
    """Whether the fixed-step bound of one side converges to the continuous one as dt -> 0 (to tol / 10):
    down :data:`LADDER` until it is within tol of it, or extrapolated to dt = 0 from the last two steps
    (the error first order in dt) within tol, each step nearer than at 1 ms. Returns (converges, what
    was seen, |continuous - 1 ms|, |continuous - finest|) [kg m/s]."""
    c = _side(bounds_of(sim, tol=TOL / 10, method="continuous", check=False, limits=False), sign)
    seen = [(LADDER[0], _fixed_at(sim, sign, LADDER[0]))]
    if abs(seen[0][1] - c) < TOL:  # within tol once both are bisected finer
        return True, f"continuous {c:.4f}, 1 ms {seen[0][1]:.4f}", abs(seen[0][1] - c), abs(seen[0][1] - c)
    for dt in LADDER[1:]:
        seen.append((dt, _fixed_at(sim, sign, dt)))
        r, r_prev = seen[-1][1], seen[-2][1]
        if len(seen) >= 3 and (abs(r - c) < TOL or abs((4 * r - r_prev) / 3 - c) < TOL):
            break
    text = f"continuous {c:.4f}, RK4 " + ", ".join(f"{dt * 1e6:g} us {r:.4f}" for dt, r in seen)
    r1, r, r_prev = seen[0][1], seen[-1][1], seen[-2][1]
    ok = abs(r - c) < abs(r1 - c) and min(abs(r - c), abs((4 * r - r_prev) / 3 - c)) < TOL
    return ok, text, abs(r1 - c), abs(r - c)


@pytest.mark.parametrize("model, q_ref, strategy, locked, settings, criteria, push", _params())
def test_continuous_bounds_are_the_fixed_step_bounds(model, q_ref, strategy, locked, settings, criteria, push,
                                                     record_deviation, request):
    """Each side within tol of the 1 ms and of the 0.25 ms RK4 bound, and confirmed by the continuous
    integrator. Where the 1 ms bound is further than tol, the fixed-step bound is shown not converged
    in dt there (a criterion whose peak the fixed step samples only at its step starts): bisected to
    tol / 10 it is within tol, or at a finer step (down to 15.6 us) it is nearer the continuous bound than
    at 1 ms and within tol of it (or, extrapolated to dt = 0 from the last two steps, its error being
    first order in dt, within tol). Otherwise the continuous survival set is not monotone between the answers."""
    sim = Simulator(model, q_ref, strategy, settings, criteria, locked=locked, push=push)
    cont = bounds_of(sim, tol=TOL, method="continuous")
    refs = {"1 ms": bounds_of(sim, tol=TOL, method="fixed")}
    if sim.settings.delay_steps:  # the delayed law is sampled at dt: a finer step is another model
        assert cont.method == "fixed" and DELAY_NOTE in cont.notes
    else:
        assert cont.method == "continuous"
        refs["0.25 ms"] = bounds_of(_fine(sim), tol=TOL, method="fixed")
    cont_sim = sim.variant(integrator="continuous") if not sim.settings.delay_steps else sim
    for name, ref in refs.items():
        assert [n for n in cont.notes if "p_max" in n] == [n for n in ref.notes if "p_max" in n]
    for sign, c in ((+1, cont.p_plus), (-1, -cont.p_minus)):
        side = f"{request.node.callspec.id} {'p+' if sign > 0 else 'p-'}"
        fixed = {name: (ref.p_plus if sign > 0 else -ref.p_minus) for name, ref in refs.items()}
        if all(abs(c - r) < TOL for r in fixed.values()):
            for name, r in fixed.items():
                record_deviation(f"continuous bounds: max |continuous - {name} RK4| / tol", abs(c - r) / TOL)
            continue
        if len(fixed) == 2 and abs(c - fixed["1 ms"]) >= TOL:
            ok, seen, dev1, dev_fine = _converges(sim, sign)
            assert ok, (side, seen)
            NOT_CONVERGED.append(f"{side}: {seen} kg m/s")
            record_deviation("continuous bounds: sides where RK4 at 1 ms is not converged (count)", len(NOT_CONVERGED))
            record_deviation("continuous bounds: there, max |continuous - 1 ms RK4| [kg m/s]", dev1)
            record_deviation("continuous bounds: there, max |continuous - finest RK4| [kg m/s]", dev_fine)
            continue
        r = max(fixed.values(), key=lambda v: abs(v - c))
        small, large = sorted((c, r))
        between = np.linspace(small, large, 12)[1:-1]
        outcomes = cont_sim.survives(sign * np.r_[large, between])
        assert outcomes[0] and not outcomes[1:].all(), (side, cont, refs)
        NON_MONOTONE.append(f"{side}: continuous {c:.4f}, RK4 {r:.4f} kg m/s")
        record_deviation("continuous bounds: sides on a non-monotone boundary (count)", len(NON_MONOTONE))
    for sign, c in ((+1, cont.p_plus), (-1, -cont.p_minus)):
        if c > 0 and not any("p_max" in n for n in cont.notes):
            assert list(cont_sim.survives([sign * c, sign * (c + TOL)])) == [True, False], (sign, cont)
    if cont.method == "continuous" and refs["1 ms"].steps:
        record_deviation("continuous bounds: steps of continuous / steps of 1 ms fixed",
                         cont.steps / refs["1 ms"].steps)
    assert len(NON_MONOTONE) <= max(3, len(CASES) // 100), NON_MONOTONE
    assert len(NOT_CONVERGED) <= len(CASES) // 10, NOT_CONVERGED


def test_a_delay_takes_the_fixed_step_path_and_says_so():
    sim = Simulator(ATLAS, _atlas_poses()[0][1], "atr", Settings(horizon=1.0, delay=0.004))
    b = bounds_of(sim, tol=0.05, method="continuous", check=False)
    assert b.method == "fixed" and DELAY_NOTE in b.notes
    assert replace(b, method="fast", notes=b.notes[:-1]) == bounds_of(sim, tol=0.05, method="fast", check=False)
