"""Default-law controllers as plug-ins (balance_opt.sim.controllers) against independent routes.

* The PD law's torques equal a plain numpy evaluation (Newton-Euler statics for Phi(q_ref), the gains
  written out) on random states, and its default gains equal their definition from Newton-Euler's
  mass matrix and finite differences of its gravity torques.
* The PD closed loop, alone and under ATR, equals the Newton-Euler closed loop of
  ``tests/closed_loop_reference.py`` (the same tolerances as the LQR loop in test_simulate.py).
* LQR through the new interface (by name, and as a Controller subclass that takes the generic path and
  compiles its own rollout) gives bit-identical runs and bounds to the default.
* The capture-point (DCM) law's torques equal a numpy implementation of its equations (Newton-Euler CoM,
  CoM Jacobian and CoP), its CoP never leaves the RoT, and its closed loop equals the Newton-Euler loop.
* A user controller file (the one of the user guide) loads and runs through the API and the CLI; bad
  names give one-line errors naming the flag.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import newton_euler as ne
from balance_opt import LQR, Controller
from balance_opt.bounds.search import perturbation_bounds
from balance_opt.errors import ControllerError
from balance_opt.options import LQRDesign, Settings
from balance_opt.sim import controllers, strategies, switching
from balance_opt.sim.controllers import CapturePoint, JointPD
from balance_opt.sim.simulator import Simulator
from closed_loop_reference import ReferenceLoop, ne_cop
from test_simulate import CASES, compare, model

GUIDE = Path(__file__).resolve().parents[1] / "docs" / "guide" / "strategies.md"
KP, KD = (2000.0, 1100.0, 500.0), (600.0, 250.0, 120.0)  # [N m/rad], [N m s/rad]: stabilise Atlas at Q_SSE


def guide_controller_source() -> str:
    """The user-controller file printed in the user guide (the Python block that starts with '# my_controller.py')."""
    blocks = re.findall(r"```python\n(.*?)```", GUIDE.read_text(), flags=re.S)
    mine = [b for b in blocks if b.startswith("# my_controller.py")]
    assert mine, "the user guide shows a user controller file"
    return mine[0]


@pytest.fixture(scope="module")
def controller_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("user") / "my_controller.py"
    path.write_text(guide_controller_source())
    return path


def _law(controller, case: str, strategy: str = "lqr"):
    """The switching law under ``controller`` at states of ``case``'s setpoint, numerically, with its design."""
    robot, q_ref, _, _ = CASES[case]
    m = model(case)
    design = controller.design(m, q_ref, LQRDesign())
    f = switching.law_function(strategies.get(strategy), m.n, m.signs, controller)

    def at(x):
        out = f(x[: m.n], x[m.n :], q_ref, design.K, design.tau_ref, np.asarray(robot.rot), m.P)
        return [np.asarray(v).ravel() for v in out]

    return at, design


def _random_states(rng, q_ref, count: int, spread: float = 0.05, rate: float = 0.5) -> np.ndarray:
    n = len(q_ref)
    return np.hstack([q_ref + rng.uniform(-spread, spread, (count, n)), rng.uniform(-rate, rate, (count, n))])


# ------------------------------------------------------------------------ PD
@pytest.mark.parametrize("case", list(CASES))
def test_pd_torques_equal_a_numpy_evaluation_on_random_states(case):
    """tau = Phi(q_ref) - Kp (q - q_ref) - Kd dq with Phi from Newton-Euler statics, on 50 random states."""
    robot, q_ref, _, _ = CASES[case]
    n = len(q_ref)
    pd = JointPD(kp=KP[:n], kd=KD[:n], name=f"pd_test_{n}")
    at, _ = _law(pd, case)
    phi_ref = ne.gravity_terms(ne.Chain.from_robot(robot), q_ref)
    rng = np.random.default_rng(26)
    for x in _random_states(rng, q_ref, 50):
        expected = phi_ref - np.array(KP[:n]) * (x[:n] - q_ref) - np.array(KD[:n]) * x[n:]
        tau_default = at(x)[1]
        np.testing.assert_allclose(tau_default, expected, rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize("case", list(CASES))
def test_pd_default_gains_are_the_gravity_stiffness_times_five_critically_damped(case):
    """Kp_i = 5 |d Phi_i / d q_i| (central differences of Newton-Euler statics), Kd_i = 2 sqrt(Kp_i M_ii)
    (Newton-Euler's mass matrix), at the setpoint."""
    robot, q_ref, _, _ = CASES[case]
    chain = ne.Chain.from_robot(robot)
    n, h = len(q_ref), 1e-6
    G = np.array([(ne.gravity_terms(chain, q_ref + h * e) - ne.gravity_terms(chain, q_ref - h * e)) / (2 * h)
                  for e in np.eye(n)]).T
    kp_ref = 5.0 * np.abs(np.diag(G))
    kd_ref = 2.0 * np.sqrt(kp_ref * np.diag(ne.mass_matrix(chain, q_ref)))
    kp, kd = JointPD().gains(model(case), q_ref)
    np.testing.assert_allclose(kp, kp_ref, rtol=1e-7)
    np.testing.assert_allclose(kd, kd_ref, rtol=1e-7)
    design = JointPD().design(model(case), q_ref, LQRDesign())
    assert np.all(design.poles.real < 0)
    np.testing.assert_array_equal(design.K, np.hstack([np.diag(kp), np.diag(kd)]))


def test_pd_parameters_are_checked():
    with pytest.raises(ControllerError, match="pd kp must be finite gains >= 0"):
        JointPD(kp=(-1.0, 1.0, 1.0))
    with pytest.raises(ControllerError, match="pd stiffness must be > 0"):
        JointPD(stiffness=0.0)
    with pytest.raises(ControllerError, match="pd kd has 2 values but the robot has 3 joints"):
        JointPD(kd=(1.0, 2.0), name="pd_two").design(model("atlas"), CASES["atlas"][1], LQRDesign())
    with pytest.raises(Exception, match="PD closed loop .* is not stable"):
        JointPD(stiffness=0.2, name="pd_weak").design(model("atlas"), CASES["atlas"][1], LQRDesign())


def _pd_reference(case: str, strategy: str, push: float, span: float):
    robot, q_ref, _, _ = CASES[case]
    design = JointPD().design(model(case), q_ref, LQRDesign())
    return ReferenceLoop(robot, q_ref, design.K, strategy).run(push, span)


@pytest.mark.parametrize("strategy, push", [("lqr", 6.0), ("atr", 25.0), ("atr", -12.0)])
def test_pd_closed_loop_matches_the_newton_euler_reference_one_link(strategy, push, record_deviation):
    """The compiled PD loop (alone, and with ATR on top) equals the Newton-Euler loop with K = [Kp, Kd]."""
    robot, q_ref, _, _ = CASES["one-link"]
    tr = Simulator(model("one-link"), q_ref, strategy, controller="pd").trajectory(push)
    ref = _pd_reference("one-link", strategy, push, 1.0)
    compare(tr, ref, robot, record_deviation, f"one-link pd {strategy} {push:+g}")
    if strategy == "atr":
        assert np.count_nonzero(tr.mode) > 50  # ATR really adapts the PD torques


@pytest.mark.slow
@pytest.mark.parametrize("strategy, push, dt", [("lqr", 8.0, 1e-3), ("atr", 30.0, 1e-3), ("utr", -10.0, 2.5e-4)])
def test_pd_closed_loop_matches_the_newton_euler_reference_atlas(strategy, push, dt, record_deviation):
    """As for one link. The default PD gains give Atlas a fast pole (about -240 1/s, LQR's fastest is slower),
    so the RK4 error across a UTR switch (O(dt^2) times the slope jump) exceeds test_simulate's bounds at
    1 ms (dq 7e-4 rad/s); at 0.25 ms it is within them (the error falls as dt^2: measured 6.8e-4, 1.7e-4,
    6.6e-5 rad/s at 1, 0.5, 0.25 ms)."""
    robot, q_ref, _, _ = CASES["atlas"]
    tr = Simulator(model("atlas"), q_ref, strategy, Settings(dt=dt, horizon=1.0), controller="pd").trajectory(push)
    design = JointPD().design(model("atlas"), q_ref, LQRDesign())
    ref = ReferenceLoop(robot, q_ref, design.K, strategy).run(push, 1.0, dt_sample=dt)
    compare(tr, ref, robot, record_deviation, f"atlas pd {strategy} {push:+g}")
    if strategy != "lqr":
        assert np.count_nonzero(tr.mode) * dt >= 0.02  # the strategy really adapts the PD torques


# ---------------------------------------------------- LQR: the same as before
@dataclass(frozen=True)
class LQRByInterface(Controller):
    """LQR designed and applied through the generic Controller path (not the built-in object)."""

    name = "lqr_by_interface"

    def design(self, model, q_ref, lqr):
        Q, R = lqr.matrices()
        return LQR(model, q_ref, Q, R, lqr.coordinates)


@pytest.mark.parametrize("strategy", ["lqr", "atr", "utr", "mnp"])
def test_lqr_through_the_interface_is_bit_identical_to_the_default(strategy):
    """On 40 random pushes the final augmented states (every summary and failure time) are equal bit
    for bit: default, controller="lqr", a designed LQR, and an LQR Controller subclass (own compiled rollout)."""
    m, q = model("atlas"), CASES["atlas"][1]
    pushes = np.random.default_rng(7).uniform(-30, 50, 40)
    settings = Settings(horizon=1.0)
    base = Simulator(m, q, strategy, settings).run(pushes)
    for controller in ("lqr", LQR(m, q), controllers.get("lqr"), LQRByInterface()):
        sim = Simulator(m, q, strategy, settings, controller=controller)
        assert np.array_equal(sim.run(pushes), base, equal_nan=True), controller
    assert Simulator(m, q, strategy, settings, controller=LQRByInterface()).control_law.name == "lqr_by_interface"


@pytest.mark.slow
@pytest.mark.parametrize("strategy", ["lqr", "atr"])
def test_lqr_through_the_interface_gives_the_same_bounds(strategy):
    m, q = model("atlas"), CASES["atlas"][1]
    a = perturbation_bounds(m, q, strategy)
    b = perturbation_bounds(m, q, strategy, controller=LQRByInterface())
    assert (a.p_plus, a.p_minus, a.limit_plus.reason, a.limit_minus.reason) == \
        (b.p_plus, b.p_minus, b.limit_plus.reason, b.limit_minus.reason)


@pytest.mark.slow
@pytest.mark.parametrize("controller, strategy", [("pd", "lqr"), ("pd", "atr"), ("dcm", "lqr")])
def test_fast_bounds_under_another_controller_equal_the_reference_search(controller, strategy):
    """The fast path (for a linear law the closed-form CoP right after the push, K of the design) and the
    plain bisection at the reference step give the same bounds to within tol."""
    from balance_opt.bounds.fast import t0_applies

    m, q = model("atlas"), CASES["atlas"][1]
    sim = Simulator(m, q, strategy, controller=controller)
    assert t0_applies(sim) == (strategy == "lqr" and controller == "pd")
    fast = perturbation_bounds(m, q, strategy, controller=controller, tol=0.05)
    ref = perturbation_bounds(m, q, strategy, controller=controller, tol=0.05, method="reference")
    assert abs(fast.p_plus - ref.p_plus) < 0.05 and abs(fast.p_minus - ref.p_minus) < 0.05


# ----------------------------------------------------------------- DCM
def dcm_numpy(chain: ne.Chain, q_ref, K, rot, gain: float, x) -> np.ndarray:
    """The capture-point law from its equations, by Newton-Euler kinematics and CoP."""
    n = chain.n
    q, dq = x[:n], x[n:]
    posture = ne.gravity_terms(chain, q_ref) - K @ (x - np.r_[q_ref, np.zeros(n)])
    c = ne.com(chain, q)
    v = ne.com_jacobian(chain, q) @ dq
    omega = np.sqrt(chain.g / c[1])
    xi, xi_ref = c[0] + v[0] / omega, ne.com(chain, q_ref)[0]
    target = min(max(xi_ref + gain * (xi - xi_ref), rot[0]), rot[1])
    # u_1 = cop f_y and f_y are affine in tau_1: two NE passes give both lines
    pts = []
    for t1 in (0.0, 1.0):
        cop, fy = ne_cop(chain, q, dq, np.r_[t1, posture[1:]])
        pts.append((cop * fy, fy))
    (u0, f0), (u1, f1) = pts
    tau1 = (target * f0 - u0) / ((u1 - u0) - target * (f1 - f0))
    return np.r_[tau1, posture[1:]]


@pytest.mark.parametrize("case", list(CASES))
def test_dcm_torques_equal_a_numpy_implementation_on_random_states(case):
    robot, q_ref, _, _ = CASES[case]
    chain = ne.Chain.from_robot(robot)
    at, design = _law(CapturePoint(), case)
    rng = np.random.default_rng(2006)
    worst = 0.0
    for x in _random_states(rng, q_ref, 40):
        tau = at(x)[1]
        expected = dcm_numpy(chain, q_ref, design.K, robot.rot, 3.0, x)
        worst = max(worst, np.abs(tau - expected).max() / np.abs(expected).max())
    assert worst < 1e-9


def test_dcm_keeps_the_cop_in_the_rot_and_recovers_moderate_pushes():
    """Its CoP is saturated to the RoT by construction: in every sample with f_y > 0 it is inside (to 1e-9 m)
    and the strategy never adapts (mode 0); moderate pushes both ways are survived."""
    robot, q_ref, _, _ = CASES["atlas"]
    sim = Simulator(model("atlas"), q_ref, "lqr", controller="dcm")
    lo, hi = robot.rot
    for push in (20.0, -15.0):
        tr = sim.trajectory(push)
        ok = tr.grf[:, 1] > 0
        assert np.all(tr.cop[ok] >= lo - 1e-9) and np.all(tr.cop[ok] <= hi + 1e-9)
        assert np.all(tr.mode == 0)
        assert tr.outcome.survived, tr.outcome


class DCMReference(ReferenceLoop):
    """The Newton-Euler closed loop with the capture-point law as its default law."""

    def __init__(self, robot, q_ref, K, strategy, gain=3.0):
        super().__init__(robot, q_ref, K, strategy)
        self.gain, self.rot = gain, robot.rot

    def default(self, x):
        return dcm_numpy(self.chain, self.q_ref, self.K, self.rot, self.gain, np.asarray(x, float))


@pytest.mark.slow
@pytest.mark.parametrize("case, push", [("one-link", 20.0), ("atlas", 25.0), ("atlas", -12.0)])
def test_dcm_closed_loop_matches_the_newton_euler_reference(case, push, record_deviation):
    robot, q_ref, _, _ = CASES[case]
    sim = Simulator(model(case), q_ref, "lqr", controller="dcm")
    tr = sim.trajectory(push)
    ref = DCMReference(robot, q_ref, sim.controller.K, "lqr").run(push, 1.0)
    compare(tr, ref, robot, record_deviation, f"{case} dcm {push:+g}")


# ----------------------------------------------------- user files, names
def test_a_user_controller_file_loads_runs_and_composes_with_atr(controller_file):
    c = controllers.get(f"{controller_file}:SoftAnkle")
    assert c.name == "soft_ankle" and c.source == f"{controller_file.resolve()}:SoftAnkle"
    assert controllers.get("soft_ankle") is c and "soft_ankle" in controllers.names()
    m, q = model("atlas"), CASES["atlas"][1]
    sim = Simulator(m, q, "atr", controller=f"{controller_file}:SoftAnkle")
    assert sim.control_law is c
    base = JointPD().gains(m, q)
    np.testing.assert_allclose(np.diag(sim.controller.K[:, :3]), base[0] * np.r_[0.5, 1, 1], rtol=1e-12)
    assert sim.outcomes([15.0])[0].survived


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "balance_opt", *args], capture_output=True, text=True, timeout=300)


@pytest.mark.slow
def test_cli_simulate_and_bounds_take_a_controller(controller_file):
    r = _cli("simulate", "--y-com", "0.76", "--push", "20", "--strategy", "atr", "--controller", "pd", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["controller"] == "pd" and out["strategy"] == "atr" and out["survived"]
    r = _cli("bounds", "--y-com", "0.76", "--strategy", "atr", "--controller", f"{controller_file}:SoftAnkle",
             "--tol", "0.5", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["controller"] == "soft_ankle" and out["bounds"]["atr"]["p_plus"] > 0


def test_cli_lists_the_controllers():
    r = _cli("controllers", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert list(out)[:3] == ["lqr", "pd", "dcm"] and out["dcm"]["linear"] is False


@pytest.mark.parametrize("spec, message", [
    ("pid", "unknown controller 'pid'; choose one of lqr, pd, dcm"),
    ("missing.py:X", "controller file missing.py does not exist"),
])
def test_bad_controller_names_say_what_to_change(spec, message):
    with pytest.raises(ControllerError, match=re.escape(message)):
        controllers.get(spec)
    with pytest.raises(ControllerError, match=re.escape(message)):
        Simulator(model("one-link"), CASES["one-link"][1], "atr", controller=spec)


def test_bad_user_controller_files_say_what_to_change(tmp_path):
    f = tmp_path / "ctl.py"
    f.write_text("from balance_opt import Controller\nNOT_ONE = 3\n")
    with pytest.raises(ControllerError, match="defines no 'Missing'; controllers there: none"):
        controllers.get(f"{f}:Missing")
    with pytest.raises(ControllerError, match="NOT_ONE in .* is not a Controller"):
        controllers.get(f"{f}:NOT_ONE")
    with pytest.raises(ControllerError, match="different controller named 'pd' is already registered"):
        controllers.register(JointPD(kp=1.0))


def test_the_controller_flag_names_itself_in_its_error():
    from balance_opt.cli.common import parse_controller
    from balance_opt.errors import UsageError

    assert parse_controller("pd").name == "pd" and parse_controller(None).name == "lqr"
    with pytest.raises(UsageError, match="^--controller: unknown controller 'pid'; choose one of lqr, pd, dcm"):
        parse_controller("pid")


@pytest.mark.slow
@pytest.mark.parametrize("command", ["simulate", "bounds"])
def test_cli_refuses_a_bad_controller_in_one_line(command):
    r = _cli(command, "--y-com", "0.76", *(["--push", "3"] if command == "simulate" else []), "--controller", "pid")
    assert r.returncode == 2
    assert "--controller: unknown controller 'pid'" in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
