"""The compiled viability NLP (balance_opt.dynamics.compiled.compile_nlp, the default where a C compiler
exists) against CasADi's virtual machine (what the other tests run, see conftest.py): on random cases of
one, two and three links, impulses and pulses, with friction, joint constraints and torque limits, the
certified bounds and the NLP optima agree to 1e-6 kg m/s, and the compiled problem is one library per
problem shape (every robot, setpoint and push of a chain layout): a second robot loads it, compiles nothing.
"""

from __future__ import annotations

import newton_euler as ne
import numpy as np
import pytest

from balance_opt import Criteria, Model, Push, Robot, Settings
from balance_opt.dynamics import compiled
from balance_opt.robot.model import Link
from balance_opt.viability.problem import Transcription
from balance_opt.viability.search import viability_bounds

pytestmark = [pytest.mark.slow, pytest.mark.skipif(compiled.compiler() is None, reason="needs a C compiler")]

SHORT = {"recovery": 1.5, "mesh": 0.02}  # a short recovery on a coarse mesh: the virtual machine's solves are slow


def _pose(rng, model):
    lo, hi = model.robot.rot
    for _ in range(500):
        q = rng.uniform(-0.3, 0.3, model.n) if model.n < 3 else np.array([0.3546, 1.2473, 1.6096]) + rng.uniform(
            -0.05, 0.05, 3)
        if lo + 0.3 * (hi - lo) < model.com(q)[0] < hi - 0.3 * (hi - lo):
            return q
    raise AssertionError("no pose with its CoM inside the RoT")


def _cases():
    rng = np.random.default_rng(11)
    stick = Robot(links=(Link(mass=60.0, inertia=5.0, length=1.0, com=1.0, lower=-1.5, upper=1.5),),
                  foot=(-1.0, 1.0), rot=(-0.95, 0.95), name="stick")
    out = [pytest.param(Model(stick), np.array([0.05]), {"criteria": Criteria(torque_limit=[0.6 * 60 * 9.81],
                                                                               torque_limit_action="saturate")},
                        id="stick-limited")]
    for k in range(2):  # two random 2-link robots of one layout: one library
        model = Model(ne.random_robot(rng, 2, signs=(1, -1)))
        out.append(pytest.param(model, _pose(rng, model), {"push": Push(kind="pulse", duration=0.1),
                                                           "criteria": Criteria(mu=0.8)}, id=f"pulse-mu-{k}"))
    atlas = Model(Robot.atlas())
    for k in range(2):
        out.append(pytest.param(atlas, _pose(rng, atlas), {"robot_limits": True}, id=f"atlas-{k}"))
    return out


@pytest.mark.parametrize("model, q, extra", _cases())
def test_the_compiled_problem_gives_the_virtual_machines_bounds(model, q, extra, monkeypatch):
    options = dict(SHORT, settings=Settings(horizon=2.0), strategies=("lqr", "atr"), **extra)
    monkeypatch.setenv("BALANCE_OPT_COMPILE_NLP", "0")
    vm = viability_bounds(model, q, **options)
    monkeypatch.setenv("BALANCE_OPT_COMPILE_NLP", "1")
    fast = viability_bounds(model, q, **options)
    for a, b in ((vm.plus, fast.plus), (vm.minus, fast.minus)):
        assert a.bound == pytest.approx(b.bound, abs=1e-6)
        assert a.certified_by == b.certified_by
        assert (a.nlp is None) == (b.nlp is None)
        if a.nlp is not None:
            assert a.nlp == pytest.approx(b.nlp, abs=1e-6)


def test_a_problem_shape_is_compiled_once_for_every_robot_of_its_layout(monkeypatch):
    monkeypatch.setenv("BALANCE_OPT_COMPILE_NLP", "1")
    rng = np.random.default_rng(5)
    models = [Model(ne.random_robot(rng, 2, signs=(1, 1))) for _ in range(2)]
    first = Transcription(models[0], _pose(rng, models[0]), options=None)
    before = len(compiled.compiles())
    second = Transcription(models[1], _pose(rng, models[1]))
    assert first.solver.library is not None and second.solver.library == first.solver.library
    assert len(compiled.compiles()) == before  # loaded, not compiled again
    monkeypatch.setenv("BALANCE_OPT_COMPILE_NLP", "0")
    assert Transcription(models[1], _pose(rng, models[1])).solver.library is None
