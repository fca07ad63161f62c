"""Every certified viability bound survives the reference simulation.

Over 20 random poses of each of two random robots (one and two links; p+ at even poses, p- at odd ones),
the certificate's closed loop at the certified push is simulated again by the plain numpy route of
``tests/closed_loop_reference.py``: Newton-Euler dynamics and its own MNP switching law (no CasADi),
integrated by a numpy RK4 at twice the simulation step, with the tracking law's default torques taken from
the certificate's reference (its state and torque interpolated at each RK4 stage's time, and its gain).
The run must keep ``f_y > 0`` and the CoP in the Region of Trust (to 1e-6 m: the switching law holds it
on the edge), stay inside the fall angle, and end at rest at the setpoint within the settling test's
tolerances.
"""

from __future__ import annotations

import newton_euler as ne
import numpy as np
import pytest
from closed_loop_reference import ReferenceLoop

from balance_opt import Criteria, Model, Settings
from balance_opt.options import build
from balance_opt.viability.options import ViabilitySearch
from balance_opt.viability.search import Certifier, viability_bounds

POSES = 20
SETTINGS = Settings(horizon=1.5)
STEP = 2  # the reference's RK4 step, in simulation steps
COARSE = dict(recovery=1.0, mesh=0.05, strategies=("lqr",), certify_tol=0.5)


def _cases():
    rng = np.random.default_rng(2026)
    out = []
    for n in (1, 2):
        model = Model(ne.random_robot(rng, n))
        lo, hi = model.robot.rot
        found = 0
        while found < POSES:
            q = rng.uniform(-0.3, 0.3, n)
            if lo + 0.25 * (hi - lo) < model.com(q)[0] < hi - 0.25 * (hi - lo):
                out.append(pytest.param(model, q, 1 if found % 2 == 0 else -1, id=f"n{n}-{found}"))
                found += 1
    return out


def _reference_run(cert: Certifier, side, model: Model) -> tuple[np.ndarray, list]:
    """The certificate's law at the side's certified push, by Newton-Euler and numpy RK4 at the step."""
    o = cert.options
    ref = cert.tracker.recovery_reference(cert.transcription, side.recovery, (o.track_q, o.track_dq, o.track_r))
    loop = ReferenceLoop(model.robot, cert.q_ref, cert.tracker.default.K, "mnp")
    n, dt = model.n, cert.settings.dt
    steps = cert.settings.steps
    x = np.r_[cert.q_ref, loop.push(side.tracked)]
    laws = []

    def stage(t, z):
        k = min(int(np.floor(t / dt + 1e-9)), steps - 1)
        s = t / dt - k  # within step k (1 at its end)
        xr = ref.x[k, 0] + s * (ref.x[k, 1] - ref.x[k, 0])
        tau_d = ref.tau[k, 0] + s * (ref.tau[k, 1] - ref.tau[k, 0]) - ref.K[k] @ (z - xr)
        law = loop.law(z, tau_d)
        return law, np.r_[z[n:], law.ddq]

    h = STEP * dt
    states = [x]
    for j in range(steps // STEP):
        t = j * h
        law, k1 = stage(t, x)
        laws.append(law)
        _, k2 = stage(t + h / 2, x + h / 2 * k1)
        _, k3 = stage(t + h / 2, x + h / 2 * k2)
        _, k4 = stage(t + h - 1e-12, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        states.append(x)
    return np.array(states), laws


@pytest.mark.slow
@pytest.mark.parametrize("model, q, sign", _cases())
def test_a_certified_bound_survives_the_reference_simulation(model, q, sign):
    criteria = Criteria()
    b = viability_bounds(model, q, settings=SETTINGS, criteria=criteria, sides=(sign,), **COARSE)
    cert = Certifier(model, q, build(ViabilitySearch, None, **COARSE), settings=SETTINGS, criteria=criteria)
    lo, hi = model.robot.rot
    side = b.plus if sign > 0 else b.minus
    assert side.certified_by == "tracking", side  # the optimum lies above the default law's bound here
    states, laws = _reference_run(cert, side, model)
    cop = np.array([w.cop for w in laws])
    fy = np.array([w.grf[1] for w in laws])
    assert np.all(fy > 0), side
    assert np.all((cop >= lo - 1e-6) & (cop <= hi + 1e-6)), (side, cop.min(), cop.max())
    assert np.all(np.abs(states[:, : model.n] - cert.q_ref) < criteria.fall_angle)
    final = states[-1]
    assert np.all(np.abs(final[: model.n] - cert.q_ref) < criteria.q_tol), (side, final)
    assert np.all(np.abs(final[model.n :]) < criteria.dq_tol), (side, final)
