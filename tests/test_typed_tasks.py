"""Typed tasks: a misspelt or impossible input fails where the task is built, naming its field, and
a task's key hashes one canonical form of its inputs."""

from __future__ import annotations

import pickle

import pytest

from balance_opt.batch.tasks import BoundTask, MapRowTask, PoseTask, TrajectoryTask
from balance_opt.errors import ConfigError
from balance_opt.options import BoundSearch, Criteria, PoseSearch, Settings
from balance_opt.robot.model import Robot

ATLAS = Robot.builtin("atlas")
Q = (0.05, -0.1, 0.1)


def at_pose(**change):
    return {"robot": ATLAS, "q": Q, "strategy": "atr"} | change


@pytest.mark.parametrize("change, message", [
    ({"robot": {"nme": "x"}}, "BoundTask.robot:"),
    ({"robot": "atlas"}, "BoundTask.robot must be a Robot"),
    ({"strategy": "atrr"}, "BoundTask.strategy: unknown strategy 'atrr'"),
    ({"settings": {"horizn": 4}}, "BoundTask.settings: horizn"),
    ({"settings": {"horizon": -1}}, "BoundTask.settings: horizon: must be > 0"),
    ({"criteria": {"cop_in_rot": ["lqr", "mpc"]}}, "BoundTask.criteria.cop_in_rot: unknown strategy 'mpc'"),
    ({"search": {"tol": 0}}, "BoundTask.search: tol: must be > 0"),
    ({"search": {"tolerance": 0.1}}, "BoundTask.search: tolerance"),
    ({"perturbation": {"kind": "pulse"}}, "BoundTask.perturbation: a pulse needs its duration"),
    ({"lqr": {"coordinates": "polar"}}, "BoundTask.lqr: coordinates"),
    ({"q": (0.1, 0.2)}, "BoundTask.q has 2 angles; robot 'atlas' has 3 joints"),
    ({"q": (0.1, float("nan"), 0.2)}, "BoundTask.q must be joint angles"),
])
def test_a_misspelt_or_impossible_bound_input_fails_where_the_task_is_built(change, message):
    with pytest.raises(ConfigError) as err:
        BoundTask(**at_pose(**change))
    assert message in str(err.value)


def test_the_example_of_a_task_that_used_to_build_and_fail_in_a_worker_fails_at_once():
    with pytest.raises(ConfigError, match="BoundTask.robot"):
        BoundTask(robot={"nme": "x"}, q=Q, strategy="atrr", settings={"horizn": 4})


@pytest.mark.parametrize("build, message", [
    (lambda: PoseTask(ATLAS, 0.76, "robustt", "atr"), "PoseTask.criterion: 'robustt' is not one of"),
    (lambda: PoseTask(ATLAS, 0.76, "robust", None), "needs a strategy"),
    (lambda: PoseTask(ATLAS, 0.76, "effort", "atr"), "the effort criterion takes none"),
    (lambda: PoseTask(ATLAS, float("inf"), "effort"), "PoseTask.y_com: must be a finite number"),
    (lambda: PoseTask(ATLAS, 0.76, "effort", search={"starts": 0}), "PoseTask.search: starts: must be a whole"),
    (lambda: PoseTask(ATLAS, 0.76, "robust", "atr", search={"sym_tol": -1}), "PoseTask.search: sym_tol"),
    (lambda: TrajectoryTask(**at_pose(push=float("nan"))), "TrajectoryTask.push: must be a finite number"),
    (lambda: TrajectoryTask(**at_pose(sample_every=0)), "TrajectoryTask.sample_every"),
    (lambda: MapRowTask(**at_pose(pushes=())), "MapRowTask.pushes"),
])
def test_pose_trajectory_and_map_inputs_are_checked_where_built(build, message):
    with pytest.raises(ConfigError) as err:
        build()
    assert message in str(err.value)


def test_one_canonical_form_one_key():
    typed = BoundTask(**at_pose(settings=Settings(horizon=2.0), criteria=Criteria(), search=BoundSearch(tol=0.02)))
    mapped = BoundTask(**at_pose(settings={"horizon": 2.0, "dt": 0.001}, search={"tol": 0.02, "p_max": 2000}))
    assert typed.key() == mapped.key()
    assert typed.key() != BoundTask(**at_pose(settings={"horizon": 2.0}, search={"tol": 0.03})).key()
    # the inputs a record stores name every option, defaults included
    assert typed.inputs()["search"] == {"tol": 0.02, "check": True, "method": "continuous",
                                        "guess": 40.0, "spread": 1.0,
                                        "p_max": 2000.0}
    assert typed.inputs()["robot"] == ATLAS.to_dict()


def test_a_least_effort_pose_keys_on_its_starts_alone():
    """The least-effort pose depends on neither the simulation options nor the robust search's: tasks
    that differ only there share one key (and one stored result)."""
    a = PoseTask(ATLAS, 0.76, "effort", search=PoseSearch(starts=8, seed=1))
    b = PoseTask(ATLAS, 0.76, "effort", search=PoseSearch(starts=8, seed=1, sym_tol=0.2, scan=100),
                 settings=Settings(horizon=2.0), criteria={"fall_angle": 1.0})
    assert a.key() == b.key() and b.settings is None and b.search == PoseSearch(starts=8, seed=1)
    assert a.key() != PoseTask(ATLAS, 0.76, "effort", search=PoseSearch(starts=8, seed=2)).key()
    robust = PoseTask(ATLAS, 0.76, "robust", "atr", search=PoseSearch(starts=8, seed=1))
    assert robust.key() != PoseTask(ATLAS, 0.76, "robust", "atr", search=PoseSearch(starts=8, seed=1,
                                                                                    sym_tol=0.2)).key()
    assert robust.settings == Settings() and robust.criteria == Criteria()  # defaults written out


def test_a_task_survives_the_trip_to_a_worker_unchanged():
    task = BoundTask(**at_pose(criteria={"cop_in_rot": ["lqr", "atr"]}, search={"tol": 0.05}))
    back = pickle.loads(pickle.dumps(task))
    assert back == task and back.key() == task.key() and back.criteria.cop_in_rot == ("lqr", "atr")
