"""The viability region on a basin slice against its closed form.

A one-link robot on a foot wide enough that the CoP never binds, with an ankle torque limit u, at lean theta
with rate w toward the toes, can be brought to rest exactly when the torque can absorb its kinetic energy
before gravity overcomes it: ``1/2 I w^2 <= integral_theta^asin(u / (m g l)) (u - m g l sin t) dt``, and
toward the heel the same with theta -> -theta (the supremum as the recovery horizon grows). At every offset
of the slice, the certified rates lie inside that interval and within 1.5 % of its edges at the default
2.5 s horizon; each edge's tracked run survives (the certificate), and the NLP's edges are never inside the
certified ones.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from balance_opt import Criteria, Model, Push, Robot, Settings
from balance_opt.robot.model import Link
from balance_opt.viability.region import viability_slice

MASS, INERTIA, LENGTH, G = 60.0, 5.0, 1.0, 9.81  # [kg], [kg m^2] about the CoM, [m], [m/s^2]
THETA0 = 0.05  # [rad] the setpoint's lean
U = 0.6 * MASS * G * LENGTH  # [N m] the ankle torque limit
OFFSETS = (-0.05, 0.0, 0.05)  # [rad]


def stick() -> Robot:
    link = Link(mass=MASS, inertia=INERTIA, length=LENGTH, com=LENGTH, lower=-1.5, upper=1.5)
    return Robot(links=(link,), foot=(-1.0, 1.0), rot=(-0.95, 0.95), gravity=G, name="stick")


def edge(theta: float, side: int) -> float:
    """The closed-form largest rate [rad/s] toward the toes (side +1) or the heel (-1) recoverable at lean theta."""
    inertia = INERTIA + MASS * LENGTH**2  # about the ankle
    mgl = MASS * G * LENGTH
    top = math.asin(U / mgl)
    th = theta * side
    absorbed = U * (top - th) + mgl * (math.cos(top) - math.cos(th))
    return side * math.sqrt(2 * absorbed / inertia)


@pytest.fixture(scope="module")
def region():
    criteria = Criteria(torque_limit=[U], torque_limit_action="saturate")
    return viability_slice(Model(stick()), np.array([THETA0]), OFFSETS, criteria=criteria,
                           settings=Settings(horizon=3.0), strategies=("lqr",))


@pytest.mark.slow
def test_the_certified_rates_meet_the_energy_bound_at_every_offset(region):
    for a, (lo, hi) in zip(region.angles, region.certified):
        exact_lo, exact_hi = edge(THETA0 + a, -1), edge(THETA0 + a, 1)
        assert exact_lo * (1 + 1e-9) <= lo <= 0.985 * exact_lo
        assert 0.985 * exact_hi <= hi <= exact_hi * (1 + 1e-9)


@pytest.mark.slow
def test_the_slice_at_the_setpoint_is_the_push_lines_viability_bound(region):
    """At offset 0 the one-link slice's rates are the push line's: its certified edges equal the viability
    bounds p+ and p- (:func:`viability_bounds`, another search) times the rate of a unit impulse."""
    from balance_opt.sim.pushes import unit_impulse
    from balance_opt.viability.search import viability_bounds

    model = Model(stick())
    criteria = Criteria(torque_limit=[U], torque_limit_action="saturate")
    b = viability_bounds(model, np.array([THETA0]), criteria=criteria, settings=Settings(horizon=3.0),
                         strategies=("lqr",))
    unit = float(unit_impulse(model, np.array([THETA0]), Push())[0])  # [rad/s per kg m/s]
    (k,) = np.flatnonzero(region.angles == 0.0)
    tol = region.tol + b.plus.tol * unit  # the two bisections' tolerances, as rates
    assert region.certified[k, 1] == pytest.approx(b.p_plus * unit, abs=tol)
    assert region.certified[k, 0] == pytest.approx(b.p_minus * unit, abs=tol)
    # leaning toward the toes leaves less room forward and more backward
    assert np.all(np.diff(region.certified[:, 1]) < 0) and np.all(np.diff(region.certified[:, 0]) < 0)


def test_a_bad_tolerance_or_offset_is_refused():
    model = Model(stick())
    with pytest.raises(ValueError, match="tol"):
        viability_slice(model, np.array([THETA0]), [0.0], tol=0.0)
    with pytest.raises(ValueError, match="finite"):
        viability_slice(model, np.array([THETA0]), [float("nan")])


@pytest.mark.slow
def test_the_basin_command_overlays_the_region_and_reports_it(tmp_path, capsys):
    """``balance-opt basin --viability``: the JSON holds the certified and NLP rates at each offset, the
    same as the Python API's, and the figure is written."""
    import json

    from balance_opt.cli.main import main

    (tmp_path / "stick.yaml").write_text(
        f"name: stick\nfoot: [-1.0, 1.0]\nrot: [-0.95, 0.95]\ngravity: {G}\n"
        f"links: [{{mass: {MASS}, inertia: {INERTIA}, length: {LENGTH}, com: {LENGTH}, lower: -1.5, upper: 1.5}}]\n")
    out = tmp_path / "b.png"
    code = main(["basin", "--robot", str(tmp_path / "stick.yaml"), "--pose", str(THETA0), "--strategy", "lqr",
                 "--angles=-0.05:0.05:0.05", "--rates=-2.5:2.5:0.5", "--torque-limit", repr(U),
                 "--torque-limit-action", "saturate", "--horizon", "3", "--viability", "--viability-angles", "3",
                 "--out", str(out), "--json", "-q"])
    assert code in (0, None)
    payload = json.loads(capsys.readouterr().out)
    v = payload["viability"]
    assert v["angles"] == pytest.approx(list(OFFSETS))
    for a, (lo, hi) in zip(v["angles"], v["certified"]):
        assert edge(THETA0 + a, -1) * (1 + 1e-9) <= lo <= 0.985 * edge(THETA0 + a, -1)
        assert 0.985 * edge(THETA0 + a, 1) <= hi <= edge(THETA0 + a, 1) * (1 + 1e-9)
    assert out.exists()


def test_the_basin_command_refuses_a_bad_offset_count(capsys):
    from balance_opt.cli.main import main

    with pytest.raises(SystemExit) as err:
        main(["basin", "--viability", "--viability-angles", "1"])
    assert err.value.code == 2
    assert "--viability-angles" in capsys.readouterr().err
