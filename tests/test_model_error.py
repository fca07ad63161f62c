"""Model error (issue 26, item 3): a plant other than the law's model, measurement noise, and a law that
sees a pulse's force.

* The defaults (no plant, no noise, a force-blind law) give the toolkit's results before these options:
  the numbers below were taken from rollouts whose generated C is byte-identical to the one before the
  change (the compiled-library cache, keyed by the source's hash, compiled nothing new for them); verdicts
  are compared exactly, numbers to 1e-9 relative (another compiler may round differently) and bounds
  to their bisection tolerance.
* A plant built separately but equal to the nominal robot gives exactly the nominal run.
* A plant with 10 % more mass agrees with the Newton-Euler closed loop of ``closed_loop_reference``
  run with the law's gain designed on the nominal robot and the plant robot's dynamics, to the
  tolerances of test_simulate.py.
* A plant that rests off the setpoint: the success test measures from its rest pose under the law
  (``Criteria.settle_at="rest"``). That pose is checked by Newton-Euler statics (the law's torque there
  equals the plant's gravity torque) and by the Newton-Euler closed loop run unpushed from the setpoint,
  which comes to rest there; with ``settle_at="setpoint"`` such a plant survives no push.
* Noise: a seed reproduces exactly, another seed differs, zero sigmas are no noise.
* ``Push(law_sees_force=True)`` keeps the true CoP in the RoT during a pulse under ATR and MNP.
"""

from __future__ import annotations

import newton_euler as ne
import numpy as np
import pytest
from closed_loop_reference import ReferenceLoop

from balance_opt import LQR, Criteria, Model, Push, Robot, Settings, perturbation_bounds
from balance_opt.errors import ConfigError, ModelError, RobotError
from balance_opt.options import Noise
from balance_opt.robot.error import perturbed
from balance_opt.sim.simulator import Simulator

ATLAS = Robot.atlas()
MODEL = Model(ATLAS)
Q_SSE = np.array([0.3546, 1.2473, 1.6096])  # the least-effort pose of Atlas at y_CoM = 0.76 m [rad]
PUSHES = [10.0, 30.0, -15.0, 45.0]
PULSE = Push(kind="pulse", duration=0.1)
# the tolerances of test_simulate.py against the reference loop
Q_ERR, DQ_ERR, COP_ERR = 2e-5, 2e-4, 2e-6  # [rad], [rad/s], [m]

# (reason, t_fail, peak_cop, effort, min_fy) per push of PUSHES, as float.hex, before model error existed
GOLDEN = {
    "lqr": [("survived", None, "0x1.59130cc4d03a7p-4", "0x1.a591596b6e0cdp+16", "0x1.a31e508619cf6p+9"),
            ("cop_left_rot", "0x0.0p+0", "0x1.b26d058a672d7p-3", "0x1.00f9c0253da9dp+13", "0x1.89145034e2099p+9"),
            ("cop_left_rot", "0x0.0p+0", "-0x1.c2fe1f2ad55d8p-5", "0x1.83d96a47d0a7dp+12", "0x1.ac8dff2d8b863p+9"),
            ("cop_left_rot", "0x0.0p+0", "0x1.4809d72124ac5p-2", "0x1.77b7e6875df77p+13", "0x1.74d3165a6bb82p+9")],
    "atr": [("survived", None, "0x1.59130cc4d03a7p-4", "0x1.a591596b6e0cdp+16", "0x1.a31e508619cf6p+9"),
            ("survived", None, "0x1.70a3d70a3d70cp-3", "0x1.ba13e2ccc02adp+16", "0x1.714a3c2e9d63bp+9"),
            ("survived", None, "-0x1.47ae147ae147ep-5", "0x1.a0edaa4933cf1p+16", "0x1.ab7472a0c3824p+9"),
            ("lift_off", "0x1.fbe76c8b4395fp-2", "0x1.70a3d70a3d809p-3", "0x1.e1167e3d5491dp+16",
             "-0x1.0a419c1bec5cfp+13")],
    "utr": [("survived", None, "0x1.59130cc4d03a7p-4", "0x1.a591596b6e0cdp+16", "0x1.a31e508619cf6p+9"),
            ("survived", None, "0x1.70a3d70a3d70dp-3", "0x1.bfb517ce4e536p+16", "0x1.cc845741501b8p+8"),
            ("survived", None, "-0x1.47ae147ae147dp-5", "0x1.b53dbc2f1735dp+16", "0x1.6b44495ed5be0p+8"),
            ("fall", "0x1.70a3d70a3d70fp-2", "0x1.70a3d70a3d712p-3", "0x1.7b63af434f16bp+10", "0x1.993e0b1af6e08p+7")],
    "mnp": [("survived", None, "0x1.59130cc4d03a7p-4", "0x1.a591596b6e0cdp+16", "0x1.a31e508619cf6p+9"),
            ("survived", None, "0x1.70a3d70a3d70cp-3", "0x1.b9418e5f607cbp+16", "0x1.9b5a4e0a6f7f0p+9"),
            ("survived", None, "-0x1.47ae147ae147fp-5", "0x1.a0c776369b79fp+16", "0x1.aa2c1afc7bf83p+9"),
            ("survived", None, "0x1.70a3d70a3d70dp-3", "0x1.cc5da53b07844p+16", "0x1.899e923f3c8fbp+9")],
    "atr_pulse": [("survived", None, "0x1.376e8d87867b3p-4", "0x1.a5610da85940dp+16", "0x1.a6df508834970p+9"),
                  ("survived", None, "0x1.7763d16b47271p-3", "0x1.b7ea356cc5da3p+16", "0x1.93edba7b097bap+9"),
                  ("survived", None, "-0x1.47ae147ae147dp-5", "0x1.a0b647d25cb6cp+16", "0x1.abb384cc145d0p+9"),
                  ("survived", None, "0x1.7f01871b9cb84p-3", "0x1.dd607cd1315a7p+16", "0x1.476ad0325d93ap+9")],
}
# perturbation_bounds(tol=0.1) at Q_SSE before model error existed: (p_plus, p_minus) as float.hex
GOLDEN_BOUNDS = {"lqr": ("0x1.92b9ad8f2c6f4p+4", "-0x1.82579e7075dbep+3"),
                 "atr": ("0x1.615c000000000p+5", "-0x1.4de8000000000p+4")}


def _rows(outcomes):
    """The outcomes exactly (two runs of one machine's compiled code compared with each other)."""
    return [(o.reason, None if o.t_fail is None else o.t_fail.hex(), o.peak_cop.hex(), o.effort.hex(),
             o.min_fy.hex()) for o in outcomes]


def _check(outcomes, golden):
    """Verdicts exactly; t_fail, peak CoP, effort and least f_y to 1e-9 relative (1e-12 absolute)."""
    assert [o.reason for o in outcomes] == [g[0] for g in golden]
    for o, g in zip(outcomes, golden):
        assert (o.t_fail is None) == (g[1] is None)
        got = [o.peak_cop, o.effort, o.min_fy] + ([] if o.t_fail is None else [o.t_fail])
        want = [float.fromhex(v) for v in g[2:]] + ([] if g[1] is None else [float.fromhex(g[1])])
        assert got == pytest.approx(want, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("case", sorted(GOLDEN))
def test_defaults_give_the_results_of_before(case):
    strategy, push = (case[:3], PULSE) if case.endswith("_pulse") else (case, None)
    _check(Simulator(MODEL, Q_SSE, strategy, push=push).outcomes(PUSHES), GOLDEN[case])
    # the explicit defaults: no plant, noise off (zero sigmas), a force-blind law
    explicit = Push(kind="pulse", duration=0.1, law_sees_force=False) if push else None
    sim = Simulator(MODEL, Q_SSE, strategy, push=explicit, plant=None, noise=Noise(q=0.0, dq=0.0, seed=5))
    assert not sim.model_error and sim.physics.tag == ("Fc" if push else "")
    _check(sim.outcomes(PUSHES), GOLDEN[case])


@pytest.mark.parametrize("strategy", sorted(GOLDEN_BOUNDS))
def test_default_bounds_are_those_of_before(strategy):
    b = perturbation_bounds(MODEL, Q_SSE, strategy, tol=0.1)
    want = [float.fromhex(v) for v in GOLDEN_BOUNDS[strategy]]
    assert [b.p_plus, b.p_minus] == pytest.approx(want, abs=0.1)  # within the bisection's tolerance


@pytest.mark.parametrize("strategy", ["lqr", "atr", "utr", "mnp"])
def test_a_plant_equal_to_the_model_gives_the_nominal_run_exactly(strategy):
    twin = Robot.from_dict(ATLAS.to_dict())  # built separately, equal numbers
    assert twin is not ATLAS
    nominal = Simulator(MODEL, Q_SSE, strategy)
    sim = Simulator(MODEL, Q_SSE, strategy, plant=twin)
    assert sim.physics.plant and sim.model_error
    assert _rows(sim.outcomes(PUSHES)) == _rows(nominal.outcomes(PUSHES))
    a, b = nominal.trajectory(30.0), sim.trajectory(30.0)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.cop, b.cop) and np.array_equal(a.tau, b.tau)


def test_a_plant_equal_to_the_model_under_a_pulse_gives_the_nominal_run_exactly():
    nominal = Simulator(MODEL, Q_SSE, "atr", push=PULSE)
    sim = Simulator(MODEL, Q_SSE, "atr", push=PULSE, plant=perturbed(ATLAS))
    assert _rows(sim.outcomes(PUSHES)) == _rows(nominal.outcomes(PUSHES))


@pytest.mark.parametrize("strategy, push", [("lqr", 15.0), ("atr", 40.0), ("mnp", 40.0)])
def test_a_heavier_plant_agrees_with_the_newton_euler_loop(strategy, push):
    """10 % more mass in the plant; the gain, tau_ref and the law's CoP model are the nominal robot's."""
    heavy = perturbed(ATLAS, mass=1.1)
    K = LQR(MODEL, Q_SSE).K
    sim = Simulator(MODEL, Q_SSE, strategy, plant=heavy)
    assert np.array_equal(sim.controller.K, K)
    tr = sim.trajectory(push)
    assert np.max(np.abs(sim.q_rest - Q_SSE)) > 0.05  # the plant rests off the setpoint, and is pushed there
    ref = ReferenceLoop(ATLAS, Q_SSE, K, strategy, plant=heavy, q0=sim.q_rest).run(push, 1.0)
    N = len(ref.t)
    assert np.allclose(tr.t[:N], ref.t, atol=1e-12)
    assert np.abs(tr.q[:N] - ref.q).max() <= Q_ERR
    assert np.abs(tr.dq[:N] - ref.dq).max() <= DQ_ERR
    same = tr.mode[:N] == ref.mode
    assert same.mean() > 0.95
    assert np.abs(tr.cop[:N][same] - ref.cop[same]).max() <= COP_ERR
    # and the model error matters: the nominal run differs from the plant's by far more
    nominal = Simulator(MODEL, Q_SSE, strategy).trajectory(push)
    assert np.abs(nominal.q[:N] - ref.q).max() > 100 * Q_ERR
    if strategy != "lqr":  # the law puts its model's CoP on the edge; the plant's true CoP is elsewhere
        assert (ref.mode != 0).any()


@pytest.mark.parametrize("factors", [{"mass": 1.1}, {"mass": 0.9, "com": 1.1}, {"length": 1.05}])
def test_the_rest_pose_of_a_plant_is_its_newton_euler_statics(factors):
    """The law's torque at the rest pose holds the plant still: tau_ref - K_q (q_rest - q_ref) equals the
    plant's Newton-Euler gravity torque there; without a plant the rest pose is the setpoint."""
    plant = perturbed(ATLAS, **factors)
    sim = Simulator(MODEL, Q_SSE, "atr", plant=plant)
    K = LQR(MODEL, Q_SSE).K
    tau_ref = ne.gravity_terms(ne.Chain.from_robot(ATLAS), Q_SSE)
    held = tau_ref - K[:, :3] @ (sim.q_rest - Q_SSE)
    assert np.allclose(held, ne.gravity_terms(ne.Chain.from_robot(plant), sim.q_rest), rtol=0, atol=1e-6)
    assert np.max(np.abs(sim.q_rest - Q_SSE)) > 0.01  # it rests farther than the success test's q_tol
    assert np.array_equal(Simulator(MODEL, Q_SSE, "atr").q_rest, Q_SSE)
    strict = Simulator(MODEL, Q_SSE, "atr", plant=plant, criteria=Criteria(settle_at="setpoint"))
    assert np.array_equal(strict.q_rest, Q_SSE)


@pytest.mark.slow
def test_a_heavier_plant_comes_to_rest_at_its_rest_pose():
    """Released at the setpoint, the Newton-Euler closed loop of the heavier plant ends at rest at the
    simulator's rest pose; the simulator's runs start there (at rest, then pushed), so the unpushed run
    passes the success test, and a push it recovers from too."""
    heavy = perturbed(ATLAS, mass=1.1)
    sim = Simulator(MODEL, Q_SSE, "atr", plant=heavy)
    ref = ReferenceLoop(ATLAS, Q_SSE, LQR(MODEL, Q_SSE).K, "atr", plant=heavy).run(0.0, 4.0, dt_sample=0.01)
    assert np.abs(ref.q[-1] - sim.q_rest).max() < 1e-3
    assert np.abs(ref.dq[-1]).max() < 1e-2
    assert sim.survives([0.0, 20.0]).tolist() == [True, True]
    assert np.array_equal(sim.initial_states([0.0])[0], np.r_[sim.q_rest, np.zeros(3)])
    still = sim.trajectory(0.0)
    assert np.abs(still.q - sim.q_rest).max() < 1e-9  # at rest it stays at rest
    strict = Simulator(MODEL, Q_SSE, "atr", plant=heavy, criteria=Criteria(settle_at="setpoint"))
    assert strict.outcomes([0.0])[0].reason == "not_recovered"


def test_a_plant_with_no_rest_pose_near_the_setpoint_is_said_and_measured_from_the_setpoint():
    """Twice the mass: the nominal law holds no rest pose within the fall angle; a warning says so, the runs
    start at the setpoint and the unpushed run does not recover."""
    with pytest.warns(RuntimeWarning, match="has no rest pose under the law within the fall angle"):
        sim = Simulator(MODEL, Q_SSE, "atr", plant=perturbed(ATLAS, mass=2.0))
    assert np.array_equal(sim.q_rest, Q_SSE)
    assert not sim.survives([0.0])[0]


def test_a_heavier_plant_has_bounds_near_the_nominal_ones():
    """With the rest-pose test the heavier plant's ATR bounds are within 30 % of the nominal ones (not 0)."""
    heavy = perturbed(ATLAS, mass=1.1)
    nominal = perturbation_bounds(MODEL, Q_SSE, "atr", tol=0.1)
    plant = perturbation_bounds(MODEL, Q_SSE, "atr", tol=0.1, plant=heavy)
    assert 0.7 < plant.p_plus / nominal.p_plus < 1.3
    assert 0.7 < plant.p_minus / nominal.p_minus < 1.3


def test_a_plant_must_have_the_same_chain_layout():
    one = Robot(links=ATLAS.links[:2], name="two-link")
    with pytest.raises(ModelError, match="same chain layout"):
        Simulator(MODEL, Q_SSE, "atr", plant=one)
    flipped = Robot(links=(ATLAS.links[0], ATLAS.links[1].__class__(**{**ATLAS.links[1].__dict__, "sign": 1}),
                           ATLAS.links[2]), name="flipped")
    with pytest.raises(ModelError, match="joint signs"):
        Simulator(MODEL, Q_SSE, "atr", plant=flipped)


def test_model_error_needs_the_fixed_step_integrator():
    with pytest.raises(ConfigError, match="continuous integrator"):
        Simulator(MODEL, Q_SSE, "atr", plant=perturbed(ATLAS, mass=1.05), integrator="continuous")
    with pytest.raises(ConfigError, match="continuous integrator"):
        Simulator(MODEL, Q_SSE, "atr", noise=Noise(q=1e-3), integrator="continuous")


def test_perturbed_scales_each_field():
    r = perturbed(ATLAS, mass=1.1, com=(1.0, 1.05, 1.0), length=0.95, inertia=2.0, gravity=0.5, rot=0.9)
    for a, b, k in zip(ATLAS.links, r.links, (1.0, 1.05, 1.0)):
        assert b.mass == pytest.approx(1.1 * a.mass) and b.com == pytest.approx(k * a.com)
        assert b.length == pytest.approx(0.95 * a.length) and b.inertia == pytest.approx(2 * a.inertia)
        assert (b.sign, b.lower, b.upper) == (a.sign, a.lower, a.upper)
    assert r.gravity == pytest.approx(0.5 * ATLAS.gravity) and r.foot == ATLAS.foot
    assert r.rot == pytest.approx((0.9 * ATLAS.rot[0], 0.9 * ATLAS.rot[1]))
    assert perturbed(ATLAS) == ATLAS
    with pytest.raises(RobotError, match="factor mass"):
        perturbed(ATLAS, mass=0.0)
    with pytest.raises(RobotError, match="one per link"):
        perturbed(ATLAS, mass=(1.0, 1.0))
    with pytest.raises(RobotError, match="outside the link"):
        perturbed(ATLAS, com=3.0)


def test_the_plant_rot_is_the_cop_failure_test():
    """The law enforces the nominal RoT; the CoP failure test (here of LQR) uses the plant's."""
    nominal = Simulator(MODEL, Q_SSE, "lqr").outcomes([26.0])[0]
    wide = Simulator(MODEL, Q_SSE, "lqr", plant=perturbed(ATLAS, rot=1.1)).outcomes([26.0])[0]
    narrow = Simulator(MODEL, Q_SSE, "lqr", plant=perturbed(ATLAS, rot=0.5)).outcomes([20.0])[0]
    assert nominal.reason == "cop_left_rot" and 0.18 < nominal.peak_cop < 0.198
    assert wide.reason == "survived"
    assert narrow.reason == "cop_left_rot" and Simulator(MODEL, Q_SSE, "lqr").outcomes([20.0])[0].survived


# ------------------------------------------------------------------ noise
def test_noise_is_reproducible_and_seeded():
    noisy = Noise(q=2e-3, dq=2e-2, seed=11)
    a = Simulator(MODEL, Q_SSE, "atr", noise=noisy)
    b = Simulator(MODEL, Q_SSE, "atr", noise=Noise(q=2e-3, dq=2e-2, seed=11))
    c = Simulator(MODEL, Q_SSE, "atr", noise=Noise(q=2e-3, dq=2e-2, seed=12))
    assert _rows(a.outcomes(PUSHES)) == _rows(b.outcomes(PUSHES))
    assert _rows(a.outcomes(PUSHES)) != _rows(c.outcomes(PUSHES))
    ta, tb, tc = a.trajectory(30.0), b.trajectory(30.0), c.trajectory(30.0)
    assert np.array_equal(ta.q, tb.q) and not np.array_equal(ta.q, tc.q)
    # a batch and single runs see the same noise (the sequence is per simulator, not per batch position)
    assert _rows(a.outcomes([30.0])) == _rows(a.outcomes(PUSHES))[1:2]
    # the chunked summary run and the trajectory integrate the same noisy loop
    assert ta.outcome.effort == pytest.approx(a.outcomes([30.0])[0].effort, rel=1e-12)


def test_zero_noise_is_no_noise():
    plain = Simulator(MODEL, Q_SSE, "atr")
    zero = Simulator(MODEL, Q_SSE, "atr", noise=Noise(q=0.0, dq=0.0, seed=3))
    assert zero.noise is None and _rows(zero.outcomes(PUSHES)) == _rows(plain.outcomes(PUSHES))
    # the noise path itself, with noise far below round-off, gives the noise-free numbers
    tiny = Simulator(MODEL, Q_SSE, "atr", noise=Noise(q=1e-300, dq=1e-300, seed=3))
    assert tiny.physics.noise
    for o, p in zip(tiny.outcomes(PUSHES), plain.outcomes(PUSHES)):
        assert o.reason == p.reason and o.peak_cop == pytest.approx(p.peak_cop, abs=1e-12)
        assert o.effort == pytest.approx(p.effort, rel=1e-12)


def test_noise_acts_on_the_law_not_on_the_plant():
    """Unpushed, the robot at rest moves only because the law sees noise; with noise on q only, the
    sensed rates stay exact."""
    tr = Simulator(MODEL, Q_SSE, "lqr", noise=Noise(q=1e-3, seed=0)).trajectory(0.0)
    assert np.abs(tr.q - Q_SSE).max() > 1e-6
    assert np.all(Simulator(MODEL, Q_SSE, "lqr").trajectory(0.0).q == Q_SSE)


# ------------------------------------------------------------------ the pulse's force seen by the law
@pytest.mark.parametrize("strategy", ["atr", "utr", "mnp"])
def test_a_law_that_sees_the_pulse_keeps_the_true_cop_in_the_rot(strategy):
    lo, hi = ATLAS.rot
    during = {}
    for seen in (False, True):
        sim = Simulator(MODEL, Q_SSE, strategy, push=Push(kind="pulse", duration=0.1, law_sees_force=seen))
        tr = sim.trajectory(30.0)
        k = tr.t < 0.1
        assert (tr.mode[k] != 0).any() == seen  # only a law that sees the force adapts during the pulse
        during[seen] = max(tr.cop[k].max() - hi, lo - tr.cop[k].min())
    assert during[False] > 1e-3  # blind: the true CoP leaves the RoT by millimetres
    assert during[True] <= 1e-9


def test_law_sees_force_is_a_pulse_option():
    with pytest.raises(ValueError, match="kind pulse only"):
        Push(law_sees_force=True)
    assert Push(kind="pulse", duration=0.1, law_sees_force=True) != PULSE


# ------------------------------------------------------------------ in a study (plant:, noise:)
STUDY = """\
study: plant
heights: [0.76]
poses: [effort]
bounds: {strategies: [atr], tol: 0.05}
simulation: {horizon: 2.0}
criteria: {q_tol: 0.3, dq_tol: 0.3}
optimiser: {starts: 2}
plant: {mass: 1.1}
noise: {q: 0.0, dq: 0.0, seed: 3}
"""


def test_a_study_plans_its_bounds_on_the_plant(tmp_path):
    from balance_opt.study.load import load_config
    from balance_opt.study.planning import plan

    (tmp_path / "s.yaml").write_text(STUDY)
    study = load_config(tmp_path / "s.yaml").studies[0]
    assert study.plant == perturbed(ATLAS, mass=1.1)
    (spec,) = [s for s in plan(study) if s.kind == "bound"]
    task = spec.build({spec.deps[0]: {"q": list(Q_SSE)}})
    assert task.plant == perturbed(ATLAS, mass=1.1) and task.noise.is_off
    assert task.robot == ATLAS  # the laws are designed on the study's robot


@pytest.mark.parametrize("change, word", [
    ("plant: {mass: 1.1}", "plant: {mass: -1.0}"),
    ("plant: {mass: 1.1}", "plant: {robot: {name: two, foot: [-0.1, 0.2], rot: [-0.08, 0.18], links: "
                           "[{mass: 30, inertia: 1, length: 0.5, com: 0.25}, {mass: 30, inertia: 1, length: 0.5, "
                           "com: 0.25}]}}"),
])
def test_a_bad_plant_is_refused_naming_the_key(tmp_path, change, word):
    from balance_opt.study.load import load_config

    (tmp_path / "s.yaml").write_text(STUDY.replace(change, word))
    with pytest.raises(ConfigError, match="plant"):
        load_config(tmp_path / "s.yaml")


@pytest.mark.slow
def test_a_studys_bound_on_the_plant_is_the_simulators(tmp_path):
    from balance_opt.bounds.search import bounds_of
    from balance_opt.options import BoundSearch, Criteria, Settings
    from balance_opt.study.load import load_config
    from balance_opt.study.run import run_config
    from balance_opt.study.tables import read_csv

    (tmp_path / "s.yaml").write_text(STUDY)
    run_config(load_config(tmp_path / "s.yaml"), out=tmp_path / "out", workers=0, progress=False,
               log=lambda m: None, figures=False)
    (row,) = read_csv(tmp_path / "out" / "tables" / "bounds.csv")
    (pose,) = read_csv(tmp_path / "out" / "tables" / "poses.csv")
    q = [pose[f"q{i}"] for i in (1, 2, 3)]
    sim = Simulator(MODEL, q, "atr", Settings(horizon=2.0), Criteria(q_tol=0.3, dq_tol=0.3),
                    plant=perturbed(ATLAS, mass=1.1))
    b = bounds_of(sim, BoundSearch(tol=0.05))
    assert (row["p_plus"], row["p_minus"]) == pytest.approx((b.p_plus, b.p_minus), abs=1e-12)
    nominal = bounds_of(Simulator(MODEL, q, "atr", Settings(horizon=2.0), Criteria(q_tol=0.3, dq_tol=0.3)),
                        BoundSearch(tol=0.05))
    assert row["p_plus"] != pytest.approx(nominal.p_plus, abs=0.1)  # the plant moves the bound


def test_a_study_with_a_plant_refuses_maps(tmp_path):
    from balance_opt.study.load import load_config

    text = STUDY + "maps:\n  - {name: m, strategies: [atr], axis: height, values: [0.5], pushes: [-10, 10]}\n"
    (tmp_path / "s.yaml").write_text(text)
    with pytest.raises(ConfigError, match="a survival map takes no plant or noise"):
        load_config(tmp_path / "s.yaml")


def test_the_default_bounds_of_a_plant_or_noise_are_the_fixed_step_ones_and_say_so():
    """The continuous-time integration has no model error: the default bound method takes the fixed-step
    path there, names it in ``Bounds.method`` and says why in its notes; its bounds are ``method="fixed"``'s."""
    from balance_opt.bounds.continuous import MODEL_ERROR_NOTE
    from balance_opt.bounds.search import bounds_of
    for sim in (Simulator(MODEL, Q_SSE, "atr", Settings(horizon=2.0), plant=perturbed(ATLAS, mass=1.1)),
                Simulator(MODEL, Q_SSE, "lqr", Settings(horizon=2.0), noise=Noise(q=1e-4, seed=3))):
        b, fixed = bounds_of(sim, tol=0.05), bounds_of(sim, tol=0.05, method="fixed")
        assert b.method == "fixed" and MODEL_ERROR_NOTE in b.notes
        assert (b.p_plus, b.p_minus) == pytest.approx((fixed.p_plus, fixed.p_minus), abs=1e-12)
    nominal = bounds_of(Simulator(MODEL, Q_SSE, "atr", Settings(horizon=2.0)), tol=0.05)
    assert nominal.method == "continuous" and MODEL_ERROR_NOTE not in nominal.notes
