"""Survival maps, basin slices, point impulses and animations against independent routes.

* A point impulse obeys the impulse-momentum law M dq+ = J_r^T p, with J_r the derivative
  of the point's position, here by finite differences of the joint positions; its kinetic
  energy is p v_r / 2 (Kelvin) and at the CoM it is the CoM push.
* A map's boundary along each row lies within one grid step of the row's bisected bound.
* A basin slice's state at the push line equals a push; the LIPM capture region is checked
  against its closed form.
* An animation is read back and has the frames asked for.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from balance_opt import Model
from balance_opt.analysis.maps import basin_slice, survival_map
from balance_opt.reasons import REASONS
from balance_opt.reasons import index as reason_index
from balance_opt.errors import MapError, PushPointError
from balance_opt.sim.perturbations import PointPushSimulator, point_impulse
from balance_opt.sim.pushes import push_point
from balance_opt.options import Criteria, Settings
from balance_opt.sim.simulator import Simulator

def _point_x(model: Model, q, k: int, d: float) -> float:
    joints = model.joint_positions(q)
    a, b = joints[k], joints[k + 1]
    return float(a[0] + d / model.robot.links[k].length * (b[0] - a[0]))


@pytest.mark.parametrize("height", [0.2, 0.5, 0.9, 1.2])
def test_a_point_impulse_obeys_impulse_momentum_and_kelvins_energy(atlas, height, q_sse):
    k, d = push_point(atlas, q_sse, height)
    y = atlas.joint_positions(q_sse)[k, 1] + d / atlas.robot.links[k].length * np.diff(atlas.joint_positions(q_sse)[k:k + 2, 1])[0]
    assert y == pytest.approx(height, abs=1e-12)
    eps = 1e-6
    J = np.array([(_point_x(atlas, q_sse + eps * e, k, d) - _point_x(atlas, q_sse - eps * e, k, d)) / (2 * eps)
                  for e in np.eye(3)])
    p = 7.0
    dq = point_impulse(atlas, q_sse, [p], height)[0]
    assert np.allclose(atlas.M(q_sse) @ dq, J * p, rtol=1e-7, atol=1e-7)
    T = 0.5 * dq @ atlas.M(q_sse) @ dq
    assert T == pytest.approx(0.5 * p * (J @ dq), rel=1e-7)


def test_points_off_the_chain_are_refused(atlas, q_sse):
    with pytest.raises(PushPointError, match="not on the chain"):
        push_point(atlas, q_sse, 3.0)
    with pytest.raises(PushPointError, match="not on the chain"):
        push_point(atlas, q_sse, float("nan"))  # nan is not a height


def test_a_point_push_simulator_survives_small_pushes_and_its_bounds_shrink_with_height(atlas, q_sse):
    from balance_opt.bounds.search import bounds_of

    low = PointPushSimulator(atlas, q_sse, "atr", height=0.4)
    high = PointPushSimulator(atlas, q_sse, "atr", height=1.1)
    assert low.survives([2.0, -2.0]).all()
    b_low = bounds_of(low, tol=0.05, check=False, method="reference")
    b_high = bounds_of(high, tol=0.05, check=False, method="reference")
    assert b_low.p_plus > b_high.p_plus > 0 and b_low.p_minus < b_high.p_minus < 0


def test_the_map_boundary_agrees_with_the_bisected_bounds(atlas, q_sse):
    """Along every row, the last survived cell before the first failure lies within one push step
    (plus the bisection tolerance) of the row's bisected bound, wherever the bound is in the grid."""
    pushes = np.linspace(-50, 50, 51)
    step = pushes[1] - pushes[0]
    for strategy in ("lqr", "atr"):
        m = survival_map(atlas, q_sse, strategy, axis="height", values=[0.4, 0.76, 1.1], pushes=pushes,
                         settings=Settings(horizon=2.0), workers=0)
        assert m.reasons.shape == (3, 51) and set(np.unique(m.reasons)) <= set(range(len(REASONS)))
        checked = 0
        for (bp, bm), (cp, cm) in zip(m.bounds, m.boundary()):
            for b, c in ((bp, cp), (bm, cm)):
                if abs(b) < pushes.max() - step:
                    assert c - m.tol <= b + 1e-9 if c >= 0 else b <= c + m.tol + 1e-9
                    assert abs(b - c) <= step + m.tol, (strategy, b, c)
                    checked += 1
        assert checked >= 4


def test_continuous_cells_agree_with_the_fixed_step_cells_away_from_the_bounds(atlas, q_sse):
    """The default cells (the continuous-time model) against RK4 at 1 ms, run by the simulator itself:
    every cell farther than the two methods' bounds differ (plus tol) from either bound has the same
    verdict, and the failures name the same reason but where two failures fall within a step."""
    from balance_opt.analysis.maps import map_cells
    from balance_opt.bounds.search import bounds_of
    from balance_opt.options import Push

    pushes = np.linspace(-60, 60, 61)
    same = total = 0
    for strategy in ("lqr", "atr", "utr", "mnp"):
        m = survival_map(atlas, q_sse, strategy, axis="height", values=[0.4, 0.76, 1.1], pushes=pushes,
                         settings=Settings(horizon=2.0), workers=0)
        assert m.meta["method"] == "continuous"
        for i, h in enumerate(m.values):
            sim = Simulator(atlas, q_sse, strategy, Settings(horizon=2.0), push=Push(height=float(h)))
            assert map_cells(sim, "fixed") is sim
            fixed = sim.outcomes(pushes)
            b = bounds_of(sim, tol=m.tol, check=False, method="fixed", limits=False)
            for side, (bc, bf) in enumerate(((m.bounds[i, 0], b.p_plus), (m.bounds[i, 1], b.p_minus))):
                band = abs(bc - bf) + 2 * m.tol
                for j, p in enumerate(pushes):
                    if p * (1 - 2 * side) > 0 and min(abs(p - bc), abs(p - bf)) > band:
                        assert (m.reasons[i, j] == 0) == fixed[j].survived, (strategy, h, p)
            reasons = [reason_index(o.reason) for o in fixed]
            same += int(np.sum(m.reasons[i] == reasons))
            total += len(pushes)
    assert same >= 0.99 * total, (same, total)  # 731 of 732 when written


def test_a_map_by_the_fixed_step_and_a_delayed_map(atlas, q_sse):
    pushes = np.linspace(-30, 30, 7)
    m = survival_map(atlas, q_sse, "lqr", axis="height", values=[0.76], pushes=pushes,
                     settings=Settings(horizon=1.0), workers=0, method="fixed")
    sim = Simulator(atlas, q_sse, "lqr", Settings(horizon=1.0))
    assert m.meta["method"] == "fixed"
    assert m.reasons[0].tolist() == [reason_index(o.reason) for o in sim.outcomes(pushes)]
    delayed = survival_map(atlas, q_sse, "lqr", axis="height", values=[0.76], pushes=pushes,
                           settings=Settings(horizon=1.0, delay=0.005), workers=0)
    assert delayed.meta["method"] == "fixed"  # the continuous-time model has no delayed law
    with pytest.raises(MapError, match="method must be one of continuous, fixed"):
        survival_map(atlas, q_sse, "lqr", axis="height", values=[0.76], pushes=pushes, workers=0, method="rk4")


def test_a_map_over_a_criteria_field_and_bad_axes(atlas, q_sse):
    m = survival_map(atlas, q_sse, "lqr", axis="fall_angle", values=[0.5, 1.5], pushes=np.linspace(-30, 30, 7),
                     settings=Settings(horizon=1.0), workers=0)
    assert m.reasons.shape == (2, 7)
    with pytest.raises(MapError, match="unknown map axis 'colour'"):
        survival_map(atlas, q_sse, "lqr", axis="colour", values=[1.0], workers=0)


def test_a_basin_slice_contains_the_push_states_and_the_lipm_capture_region(atlas, q_sse):
    angles, rates = np.linspace(-0.1, 0.1, 5), np.linspace(-0.6, 0.6, 7)
    b = basin_slice(atlas, q_sse, "lqr", angles=angles, rates=rates, settings=Settings(horizon=2.0))
    assert b.reasons.shape == (7, 5)
    # the slice state (0, rate) with rate = dtheta_1 of a push is not that push (the other rates differ),
    # but the push line's rates are the push's dtheta_1
    p = 10.0
    assert np.interp(p, np.linspace(-80, 80, 161), b.push_line[:, 1]) == pytest.approx(atlas.push(q_sse, p)[0], rel=1e-9)
    # capture region by its closed form at one cell
    i, j = 2, 3
    q = q_sse.copy()
    q[0] += angles[j]
    dq = np.zeros(3)
    dq[0] = rates[i]
    x, y = atlas.com(q)
    v = atlas.com_jacobian(q)[0] @ dq
    cp = x + v / np.sqrt(atlas.robot.gravity / y)
    assert b.capture[i, j] == (atlas.robot.rot[0] <= cp <= atlas.robot.rot[1])
    # the slice's centre is the setpoint at rest: survived
    assert b.reasons[3, 2] == 0


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "balance_opt", *args], capture_output=True, text=True)


@pytest.mark.slow
def test_cli_map_and_animate_write_their_files(tmp_path, q_sse):
    r = _cli("map", "--pose", ",".join(map(str, q_sse)), "--strategy", "lqr,atr", "--values", "0.5,0.9",
             "--pushes=-30:30:10", "--horizon", "1", "--workers", "0", "--out", str(tmp_path / "m.pdf"), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert [m["strategy"] for m in out["maps"]] == ["lqr", "atr"] and out["cells"] == 2 * 2 * 7
    assert (tmp_path / "m.pdf").exists()  # the format its suffix names
    gif = tmp_path / "a.gif"
    r = _cli("animate", "--pose", ",".join(map(str, q_sse)), "--push", "30", "--strategy", "lqr,atr", "--horizon", "1",
             "--fps", "10", "--out", str(gif), "--filmstrip", str(tmp_path / "f.pdf"), "--times", "0,0.5")
    assert r.returncode == 0, r.stderr
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames == 11  # 0, 0.1, ..., 1.0 s
        first = np.asarray(im.convert("RGB"), dtype=int)
        im.seek(5)
        middle = np.asarray(im.convert("RGB"), dtype=int)
    moved = np.any(first != middle, axis=2)
    assert 0 < moved.mean() < 0.2  # the stick figures move over the still axes, foot and titles
    assert (tmp_path / "f.pdf").exists()


@pytest.mark.parametrize("args, message", [
    (["animate", "--y-com", "0.76", "--push", "3", "--out", "x.avi"], "unknown animation format '.avi'"),
    (["map", "--y-com", "0.76", "--values", "1:0:0.1"], "--values must be START:STOP:STEP"),
    (["map", "--y-com", "0.76", "--values", "3.0"], "push height 3 m is not on the chain"),
    (["animate", "--y-com", "0.76", "--push", "3", "--push-kind", "pulse", "--push-duration", "5"],
     "the pulse lasts 5 s, longer than the horizon 4 s"),
])
@pytest.mark.slow
def test_cli_map_and_animate_refuse_bad_input_in_one_line(args, message):
    r = _cli(*args)
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr, r.stderr


@pytest.mark.slow
def test_cli_animate_takes_the_perturbation(tmp_path, q_sse):
    """A pulse animated from the CLI is the pulse the simulator runs (its outcome in the JSON)."""
    from balance_opt import Model, Robot
    from balance_opt.options import Push
    from balance_opt.options import Settings
    from balance_opt.sim.simulator import Simulator

    r = _cli("animate", "--pose", ",".join(map(str, q_sse)), "--push", "30", "--strategy", "atr", "--horizon", "1",
             "--fps", "5", "--push-kind", "pulse", "--push-duration", "0.1", "--out", str(tmp_path / "a.gif"),
             "--json")
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)["outcomes"]["atr"]
    pulse = Push(kind="pulse", duration=0.1)
    want = Simulator(Model(Robot.atlas()), q_sse, "atr", Settings(horizon=1.0), push=pulse).outcomes([30.0])[0]
    impulse = Simulator(Model(Robot.atlas()), q_sse, "atr", Settings(horizon=1.0)).outcomes([30.0])[0]
    assert got["peak_tau"] == pytest.approx(list(want.peak_tau), rel=1e-12)
    assert got["peak_tau"] != pytest.approx(list(impulse.peak_tau), rel=1e-3)


def test_mp4_without_ffmpeg_says_what_to_do(atlas, tmp_path, monkeypatch, q_sse):
    import shutil

    from balance_opt.errors import AnimationError
    from balance_opt.report.animate import animate

    monkeypatch.setattr(shutil, "which", lambda name: None)
    tr = Simulator(atlas, q_sse, "lqr", Settings(horizon=0.2)).trajectory(1.0)
    with pytest.raises(AnimationError, match="needs ffmpeg"):
        animate(atlas, [tr], tmp_path / "a.mp4")


@pytest.mark.slow
def test_a_study_with_maps_and_animations_runs_resumes_and_draws(tmp_path, atlas):
    from PIL import Image

    from balance_opt.study.load import load_config
    from balance_opt.study.tables import read_study
    from balance_opt.study.run import run_config

    cfg = tmp_path / "s.yaml"
    cfg.write_text(
        "study: s\nheights: [0.76]\nposes: [effort]\nbounds: {strategies: [lqr], tol: 0.05, check: false}\n"
        "simulation: {horizon: 1.0}\noptimiser: {starts: 2}\n"
        "maps:\n  - {name: m, strategies: [lqr, atr], axis: height, values: {start: 0.4, stop: 1.0, step: 0.3},\n"
        "     pushes: {start: -30, stop: 30, step: 10}}\n"
        "animations:\n  - {name: a, strategies: [lqr, atr], push: 30, fps: 10, filmstrip: [0, 0.5]}\n")
    log = []
    run_config(load_config(cfg), out=tmp_path / "out", workers=0, log=log.append)
    _, tables = read_study(tmp_path / "out")
    cells = tables["maps"]
    assert len(cells) == 2 * 3 * 7 and {c["strategy"] for c in cells} == {"lqr", "atr"}
    figures = tmp_path / "out" / "figures"
    assert (figures / "m.pdf").exists() and (figures / "a_filmstrip.pdf").exists()
    with Image.open(figures / "a.gif") as im:
        assert im.n_frames == 11
    # the map's cells are the API's
    m = survival_map(atlas, _pose_of(tables), "atr", axis="height",
                     values=[0.4, 0.7, 1.0], pushes=np.arange(-30, 31, 10.0), settings=Settings(horizon=1.0), workers=0)
    api = {(v, p): REASONS[m.reasons[i, j]].name for i, v in enumerate(m.values) for j, p in enumerate(m.pushes)}
    assert all(api[(c["value"], c["push"])] == c["reason"] for c in cells if c["strategy"] == "atr")
    # a rerun reuses every task
    log.clear()
    run_config(load_config(cfg), out=tmp_path / "out", workers=0, log=log.append)
    assert any("6 reused" in line for line in log if "map_row" in line), log


def _pose_of(tables) -> np.ndarray:
    (row,) = [r for r in tables["poses"] if r["pose"] == "effort"]
    return np.array([row["q1"], row["q2"], row["q3"]])


def test_study_maps_refuse_bad_axes_and_unknown_poses(tmp_path):
    from balance_opt.errors import ConfigError
    from balance_opt.study.load import load_config

    cfg = tmp_path / "s.yaml"
    cfg.write_text("study: s\nheights: [0.76]\nmaps:\n  - {name: m, axis: colour, values: [1], pushes: [1, 2]}\n")
    with pytest.raises(ConfigError, match="axis 'colour' is not a map axis"):
        load_config(cfg)
    cfg.write_text("study: s\nheights: [0.76]\nanimations:\n  - {name: a, pose: robust-atr, push: 30}\n")
    with pytest.raises(ConfigError, match=r"animations\[0\].pose: 'robust-atr' is not among this study's poses"):
        load_config(cfg)


def test_a_map_row_and_a_basin_take_the_lqr_weights_and_the_push(atlas, q_sse):
    """map_row and basin_slice simulate under the given LQR design and push: a row's outcomes and bounds
    are those of a Simulator built with them (and differ from the paper's weights'), and a basin's push
    line is the states right after that push."""
    from balance_opt.bounds.search import bounds_of
    from balance_opt.analysis.maps import map_row
    from balance_opt.options import LQRDesign, Push

    short, lqr = Settings(horizon=1.5), LQRDesign(coordinates="absolute")
    pushes = np.arange(-30.0, 30.1, 5.0)
    robot = atlas.robot.to_dict()
    reasons, (pp, pm) = map_row(robot, q_sse, "lqr", short, Criteria(), "height", 0.9, pushes, lqr=lqr)
    sim = Simulator(atlas, q_sse, "lqr", short, push=Push(height=0.9), lqr=lqr)
    assert reasons == [o.reason for o in sim.outcomes(pushes)]
    b = bounds_of(sim, tol=0.5, check=False)
    assert abs(pp - b.p_plus) < 0.5 and abs(pm - b.p_minus) < 0.5
    _, paper = map_row(robot, q_sse, "lqr", short, Criteria(), "height", 0.9, pushes)
    assert abs(paper[0] - pp) > 1.0  # the weights change the bound
    push = Push(direction=0.3)
    sl = basin_slice(atlas, q_sse, "lqr", angles=[0.0], rates=[0.0], settings=short, push=push, lqr=lqr)
    unit = Simulator(atlas, q_sse, "lqr", short, push=push).initial_states([1.0])[0, atlas.n]
    assert sl.push_line[-1, 1] == pytest.approx(80.0 * unit)
    with pytest.raises(MapError, match="a pulse has none"):
        basin_slice(atlas, q_sse, "lqr", angles=[0.0], rates=[0.0], push=Push(kind="pulse", duration=0.1))
    with pytest.raises(MapError, match="the map's axis is the push point's height"):
        survival_map(atlas, q_sse, "lqr", axis="height", values=[0.5], pushes=[-1.0, 1.0], push=Push(height=0.5))


@pytest.mark.slow
def test_cli_map_and_basin_take_the_push_and_lqr_flags(tmp_path, q_sse):
    pose = ",".join(map(str, q_sse))
    r = _cli("map", "--pose", pose, "--strategy", "lqr", "--values", "0.9", "--pushes=-20:20:10", "--horizon", "1",
             "--workers", "0", "--lqr-coordinates", "absolute", "--out", str(tmp_path / "m.png"), "--json")
    assert r.returncode == 0, r.stderr
    r = _cli("map", "--pose", pose, "--strategy", "lqr", "--values", "0.9", "--pushes=-20:20:10", "--horizon", "1",
             "--push-height", "0.5", "--out", str(tmp_path / "m.png"))
    assert r.returncode == 2 and "the map's axis is the push point's height" in r.stderr and "Traceback" not in r.stderr
    r = _cli("basin", "--pose", pose, "--strategy", "lqr", "--angles", "0", "--rates", "0", "--horizon", "1",
             "--push-kind", "pulse", "--push-duration", "0.1", "--out", str(tmp_path / "b.png"))
    assert r.returncode == 2 and "a pulse has none" in r.stderr
