"""Every kind of figure, for robots of 1, 2, 3 and 5 links and for a swept study, read as a reviewer
reads it: symbols in mathtext and reasons in words (no code name, no underscore outside math), axes
labelled with their quantity and unit, titles that name the study (the paper's numbering only for the
paper's own studies) and a swept point's values, clipped traces marked, curves hidden under others
said, notes where a bound is set by the settling test, and a filmstrip that draws no body after the
run ends. Drawn from hand-made tables (no simulation)."""

from __future__ import annotations

import math
import re
from types import SimpleNamespace

import numpy as np
import pytest

from balance_opt import reasons
from balance_opt.report import animate, figures, mapplots, plots, sweepplots, words

LINKS = (1, 2, 3, 5)
HEIGHTS = (0.66, 0.76, 0.86)
LABELS = ("effort", "robust-lqr", "robust-atr", "robust-utr")
STRATEGIES = ("lqr", "atr", "utr", "mnp")
CODE_NAMES = [r for r in reasons.names() if "_" in r] + ["robot.rot", "criteria.", "[120,null"]


def _pose(label: str, y: float, n: int) -> dict:
    x = {"effort": 0.02, "robust-lqr": 0.065, "robust-atr": 0.066, "robust-utr": 0.08}[label]
    row = {"pose": label, "y_target": y, "x_com": x, "y_com": y, "effort": 3e4 * (1 - y) * (1 + LABELS.index(label)),
           "task_status": "ok"}
    for j in range(n + 1):  # a zig-zag chain from the ankle up to 2 y
        row |= {f"joint{j}_x": 0.05 * (-1) ** j * (j > 0) + x * j / n, f"joint{j}_y": 2 * y * j / n}
    return row | {f"q{j + 1}": 0.1 * (j + 1) for j in range(n)}


def _bound(label: str, y: float, s: str, locked: bool = False, **extra) -> dict:
    f = (1.0, 1.5, 1.2, 1.5)[STRATEGIES.index(s)] * (1 + (y - 0.76)) * (1 + 0.1 * LABELS.index(label))
    p, m = 25.0 * f, -12.0 * f
    reason = "not_recovered" if y == HEIGHTS[0] else ("cop_left_rot" if s == "lqr" else "lift_off")
    return {"pose": label, "y_target": y, "effort": _pose(label, y, 1)["effort"], "strategy": s, "locked": locked,
            "p_plus": p, "p_minus": m, "smaller": min(p, -m), "limit_plus_reason": reason,
            "limit_minus_reason": "fall", "task_status": "ok", **extra}


def _samples(s: str, n: int, survived: bool, push: float) -> list[dict]:
    rows = []
    for k in range(201):
        t = 0.02 * k
        decay = math.exp(-4 * t)
        blow = 0.0 if survived or t < 0.5 else 5e3 * (t - 0.5)  # after the failure the model runs away
        row = {"pose": "effort", "y_target": 0.76, "strategy": s, "locked": False, "push": push, "t": t,
               "cop": 0.026 + 0.15 * decay + blow * 1e-3, "x_com": 0.026 + 0.04 * t * decay, "y_com": 0.76,
               "fx": 0.0, "fy": 800.0, "mode": 0}
        for i in range(n):
            row[f"tau{i + 1}"] = -20 * (i + 1) - 100 * decay + blow
            row[f"q{i + 1}"] = 0.05 * decay + (3.0 * (t - 0.5) if blow else 0.0)  # falls through the floor later
        rows.append(row)
    return rows


def tables_for(n: int) -> dict:
    """The tables of a study of an n-link robot: poses, bounds, a Fig. 5 push and Fig. 7b outcomes."""
    poses = [_pose(lb, y, n) for lb in LABELS for y in HEIGHTS]
    bounds = [_bound(lb, y, s) for lb in LABELS for y in HEIGHTS for s in STRATEGIES]
    # MNP's p- exactly on ATR's at the least-effort poses: drawn under it (ATR is drawn first)
    for b in bounds:
        if b["pose"] == "effort" and b["strategy"] == "mnp":
            b["p_minus"] = next(a["p_minus"] for a in bounds if a["pose"] == "effort" and a["strategy"] == "atr"
                                and a["y_target"] == b["y_target"])
    bounds += [_bound("effort", y, s, True) for y in HEIGHTS for s in ("lqr", "atr")]
    outcomes, trajectories = [], []
    for s, ok in (("lqr", False), ("atr", False), ("utr", True), ("mnp", True)):
        outcomes.append({"pose": "effort", "y_target": 0.76, "strategy": s, "locked": False, "push_from": None,
                         "push": 45.0, "survived": ok, "reason": "survived" if ok else "lift_off",
                         "t_fail": None if ok else 0.5, "task_status": "ok"})
        trajectories += _samples(s, n, ok, 45.0)
    for y in HEIGHTS:
        for s, locked, effort in (("lqr", False, 9e4), ("atr", True, 5e3)):
            outcomes.append({"pose": "effort", "y_target": y, "strategy": s, "locked": locked,
                             "push_from": "unlocked LQR bound p+", "push": 25.0, "survived": True,
                             "reason": "survived", "effort": effort, "effort_rel": effort / 20, "task_status": "ok"})
    viability = []
    for lb in ("effort", "robust-atr"):
        for y in HEIGHTS:
            rows = {b["strategy"]: b for b in bounds if b["pose"] == lb and b["y_target"] == y and not b["locked"]}
            vp, vm = 1.9 * rows["mnp"]["p_plus"], 1.7 * rows["mnp"]["p_minus"]
            base = {"viability": "limited", "pose": lb, "y_target": y}
            viability.append(base | {"law": "viability", "p_plus": vp, "p_minus": vm, "share_plus": 1.0,
                                     "share_minus": 1.0, "task_status": "ok"})
            viability.append(base | {"law": "optimum", "p_plus": 1.3 * vp, "p_minus": vm, "share_plus": 1.3,
                                     "share_minus": 1.0})
            viability += [base | {"law": s, "p_plus": b["p_plus"], "p_minus": b["p_minus"],
                                  "share_plus": b["p_plus"] / vp, "share_minus": b["p_minus"] / vm}
                          for s, b in rows.items()]
    recoveries = []  # the optimal recoveries at the least-effort pose at 0.76 m, and MNP's run at its own p+
    for side, sign in (("plus", 1.0), ("minus", -1.0)):
        v = next(r for r in viability if r["law"] == "viability" and r["pose"] == "effort" and r["y_target"] == 0.76)
        for k in range(126):
            t, bump = 0.02 * k, math.sin(math.pi * k / 125)
            row = {"viability": "limited", "pose": "effort", "y_target": 0.76, "side": side, "push": v[f"p_{side}"],
                   "t": t, "cop": 0.026 + 0.15 * sign * bump, "fy": 800.0 * (1 - 0.9 * bump)}
            recoveries.append(row | {f"q{j + 1}": 0.1 * (j + 1) + 0.3 * sign * bump for j in range(n)}
                              | {f"tau{j + 1}": -20.0 * (j + 1) for j in range(n)})
    mnp = next(b for b in bounds if b["pose"] == "effort" and b["y_target"] == 0.76 and b["strategy"] == "mnp"
               and not b["locked"])
    trajectories += _samples("mnp", n, True, mnp["p_plus"])
    return {"poses": poses, "bounds": bounds, "outcomes": outcomes, "trajectories": trajectories, "tasks": [],
            "viability": viability, "recoveries": recoveries}


def manifest_for(n: int, name: str = "my-robot") -> dict:
    links = [{"name": f"link{i}", "mass": 10.0, "length": 0.8 / n, "com": 0.4 / n, "inertia": 0.1}
             for i in range(n)]
    return {"name": name, "robot": {"foot": [-0.05, 0.2], "rot": [-0.04, 0.18], "links": links},
            "config": {"criteria": {"q_tol": 0.01, "dq_tol": 0.05, "success": "final"},
                       "viability": [{"name": "limited", "criteria": {"torque_limit": [300.0] * n}}],
                       "simulation": {"horizon": 4.0}, "bounds": {"p_max": 2000.0}}}


def _keep(monkeypatch) -> list:
    drawn: list = []
    for module in (figures, plots, sweepplots, mapplots, animate):
        monkeypatch.setattr(module, "save", lambda fig, path, *a: drawn.append(fig) or [])
    return drawn


def _outside_math(text: str) -> str:
    return re.sub(r"\$[^$]*\$", "", text)


def _texts(fig) -> list[str]:
    """Every text a reader sees: titles, axis labels, legend entries and titles, free texts."""
    out = [t.get_text() for t in fig.texts]
    for ax in fig.axes:
        out += [ax.get_title(), ax.get_xlabel(), ax.get_ylabel()] + [t.get_text() for t in ax.texts]
        for legend in [ax.get_legend()] + [a for a in ax.artists if hasattr(a, "get_texts")]:
            if legend is not None:
                out += [t.get_text() for t in legend.get_texts()] + [legend.get_title().get_text()]
    if fig._suptitle is not None:
        out.append(fig._suptitle.get_text())
    return [t for t in out if t]


def _reads_as_words(fig, name: str, study: str = "my-robot", x_unit: bool = True) -> None:
    for text in _texts(fig):
        plain = _outside_math(text).replace(study, "")  # the study's own name is the user's
        assert "_" not in plain, (name, text)  # symbols in mathtext, names in words
        assert not any(code in plain for code in CODE_NAMES), (name, text)
        assert text.count("$") % 2 == 0, (name, text)
    for ax in fig.axes:
        if ax.lines or ax.patches or ax.collections:
            labels = " ".join(a.get_xlabel() for a in ax.get_shared_x_axes().get_siblings(ax))
            assert re.search(r"\[[^\]]+\]", labels) or not x_unit, (name, "x", labels)
            labels = " ".join(a.get_ylabel() for a in ax.get_shared_y_axes().get_siblings(ax))
            assert re.search(r"\[[^\]]+\]", labels), (name, "y", labels)


@pytest.mark.slow  # every paper figure drawn: about 3 s a robot
@pytest.mark.parametrize("n", LINKS)
def test_every_paper_figure_reads_as_words_with_units_for_any_number_of_links(n, tmp_path, monkeypatch):
    drawn = _keep(monkeypatch)
    for name in figures.FIGURES:
        before = len(drawn)
        figures.draw(name, tables_for(n), manifest_for(n), tmp_path)
        assert len(drawn) > before, name
        for fig in drawn[before:]:
            fig.canvas.draw()
            _reads_as_words(fig, name)


@pytest.mark.parametrize("study, head", [("fig4", "Fig. 4a:"), ("my-robot", "my-robot:")])
def test_a_users_study_is_titled_with_its_own_name_the_papers_with_its_numbering(study, head, tmp_path,
                                                                                monkeypatch):
    drawn = _keep(monkeypatch)
    figures.draw("fig4a", tables_for(3), manifest_for(3, study), tmp_path)
    title = drawn[0].axes[0].get_title()
    assert title.startswith(head) and ("(4a)" not in title)


def test_a_point_of_a_swept_study_states_its_swept_values(tmp_path, monkeypatch):
    tables = tables_for(3)
    for rows in tables.values():
        for r in rows:
            r["robot.rot[1]"] = 0.15
    manifest = manifest_for(3) | {"sweep": {"robot.rot[1]": [0.12, 0.15]}}
    drawn = _keep(monkeypatch)
    for name in ("fig4d", "fig6", "fig7b"):
        before = len(drawn)
        figures.draw(name, tables, manifest, tmp_path)
        assert any("Region of Trust, toe edge = 0.15 m" in t for t in _texts(drawn[before])), name


def test_fig5_marks_traces_that_leave_the_axes_and_keeps_to_where_things_happen(tmp_path, monkeypatch):
    drawn = _keep(monkeypatch)
    figures.draw("fig5", tables_for(3), manifest_for(3), tmp_path)
    ax_tau, ax_cop = drawn[0].axes
    lo, hi = ax_tau.get_ylim()
    faint_max = max(np.nanmax(ln.get_ydata()) for ln in ax_tau.lines if ln.get_gid() != "clipped")
    assert faint_max > hi  # the data run off the torque axis after the failure ...
    marks = [ln for ln in ax_tau.lines if ln.get_gid() == "clipped"]
    assert marks and all(ln.get_ydata()[0] == pytest.approx(hi) for ln in marks)  # ... and that is marked
    assert plots.CLIPPED in [t.get_text() for t in ax_tau.get_legend().get_texts()]
    assert ax_tau.get_xlim()[1] < 4.0  # not out to the horizon: everything settles within ~1.5 s
    legend = [t.get_text() for t in ax_tau.get_legend().get_texts()]
    assert len(legend) <= 4 + 3 + 3  # one entry per strategy, per joint and per mark, never per (strategy, joint)
    assert sum("fails at 0.50 s" in t for t in legend) == 2
    assert any("MNP: recovers" in t for t in legend)
    assert any("(drawn under MNP)" in t for t in legend)  # UTR and MNP recover along the same traces


def test_mark_clipped_marks_nothing_inside_the_axes():
    fig, ax = plots.subplots()
    ax.plot([0, 1, 2], [0.0, 1.0, 0.5])
    ax.set_ylim(-1, 2)
    assert plots.mark_clipped(ax) == 0
    ax.set_ylim(-1, 0.8)
    assert plots.mark_clipped(ax) == 1


def test_a_curve_drawn_exactly_under_another_says_so_in_the_legend(tmp_path, monkeypatch):
    drawn = _keep(monkeypatch)
    figures.draw("fig4d", tables_for(3), manifest_for(3), tmp_path)
    ax = drawn[0].axes[0]
    texts = [t.get_text() for legend in [ax.get_legend(), *ax.artists] for t in legend.get_texts()]
    assert "ATR: $p^-$ (under MNP: $p^-$)" in texts
    assert not any("(under" in t for t in texts if t.startswith(("LQR", "UTR")))


def test_bounds_set_by_the_settling_test_are_noted_on_the_figure(tmp_path, monkeypatch):
    drawn = _keep(monkeypatch)
    figures.draw("fig4d", tables_for(3), manifest_for(3), tmp_path)
    notes = re.sub(r"\s+", " ", " ".join(t.get_text() for t in drawn[0].texts))
    assert "settling test" in notes and "4 s horizon" in notes and "= 0.66 m" in notes
    tables = tables_for(3)
    for b in tables["bounds"]:
        b["limit_plus_reason"] = "lift_off"
    drawn.clear()
    figures.draw("fig4d", tables, manifest_for(3), tmp_path)
    assert "settling test" not in " ".join(t.get_text() for t in drawn[0].texts)


def test_fig4b_leaves_no_empty_band_under_its_title(tmp_path, monkeypatch):
    drawn = _keep(monkeypatch)
    figures.draw("fig4b", tables_for(3), manifest_for(3), tmp_path)
    fig = drawn[0]
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    title_bottom = fig._suptitle.get_window_extent(renderer).y0
    top_axes = max(ax.get_tightbbox(renderer).y1 for ax in fig.axes)
    assert 0 <= title_bottom - top_axes < 0.3 * fig.dpi  # less than 0.3 inch between title and the first row


def test_fig7b_says_what_its_effort_counts(tmp_path, monkeypatch):
    drawn = _keep(monkeypatch)
    figures.draw("fig7b", tables_for(3), manifest_for(3), tmp_path)
    notes = " ".join(t.get_text() for t in drawn[0].texts)
    assert "not counted" in notes and "locked" in notes


# ----------------------------------------------------------------------------------- sweeps
def sweep_tables() -> tuple[dict, dict]:
    limits = [[120, None, None], [200, None, None], [300, None, None]]
    rows = []
    for lim in limits:
        for action in ("fail", "saturate"):
            for s in STRATEGIES:
                b = _bound("effort", 0.76, s, **{"criteria.torque_limit": plots.json.dumps(lim, separators=(",", ":")),
                                                 "criteria.torque_limit_action": action})
                b["p_plus"] *= lim[0] / 200
                rows.append(b)
    manifest = manifest_for(3, "ankle_torque") | {"sweep": {"criteria.torque_limit_action": ["fail", "saturate"],
                                                            "criteria.torque_limit": limits}}
    return {"bounds": rows, "poses": [], "outcomes": [], "trajectories": []}, manifest


def test_a_sweep_figure_is_drawn_against_the_quantity_and_its_unit(tmp_path, monkeypatch):
    drawn = _keep(monkeypatch)
    tables, manifest = sweep_tables()
    sweepplots.draw_sweeps(tables, manifest, tmp_path / "figures")
    assert len(drawn) == 2  # one per swept key
    by_limit, by_action = drawn[1], drawn[0]
    ax = by_limit.axes[0]
    assert ax.get_xlabel().startswith("torque limit of joint 1 [N m]")
    assert [t.get_text() for t in ax.get_xticklabels() if t.get_text()] != []
    xs = sorted({float(x) for ln in ax.lines if not ln.get_label().startswith("_") for x in ln.get_xdata()})
    assert xs == [120.0, 200.0, 300.0]  # drawn against the entry that varies, not as text ticks
    assert "action at the torque limit: fail" in ax.get_title()
    assert by_limit._suptitle.get_text().startswith("ankle_torque:")
    ticks = [t.get_text() for t in by_action.axes[0].get_xticklabels()]
    assert ticks == ["fail", "saturate"]
    for fig in drawn:
        fig.canvas.draw()
        _reads_as_words(fig, "sweep", "ankle_torque", x_unit=fig is by_limit)  # a choice (fail, saturate) has none
        notes = " ".join(t.get_text() for t in fig.texts)
        assert "settling test" not in notes  # every bound here is limited by a failure event


def test_a_sweep_figure_of_too_many_panels_is_not_drawn_and_says_so(tmp_path, monkeypatch):
    """A key whose figure would need more panels than MAX_PANELS is skipped with a message, never cut."""
    drawn = _keep(monkeypatch)
    tables, manifest = sweep_tables()
    monkeypatch.setattr(sweepplots, "MAX_PANELS", 1)  # each key's figure here has two or three panels
    said: list[str] = []
    assert sweepplots.draw_sweeps(tables, manifest, tmp_path / "figures", log=said.append) == []
    assert drawn == [] and len(said) == 2
    assert said[0].startswith("the sweep figure of criteria.torque_limit_action is not drawn: it would need")
    assert "tables/bounds.csv" in said[0]


@pytest.mark.parametrize("key, words", [("robot.rot[1]", "Region of Trust, toe edge [m]"),
                                        ("criteria.mu", r"friction coefficient $\mu$ [-]"),
                                        ("perturbation.duration", "pulse duration [s]"),
                                        ("robot.links[2].mass", "link 2 mass [kg]")])
def test_swept_keys_are_named_by_their_quantity_and_unit(key, words):
    assert sweepplots.sweep_axis(key, [0.1, 0.2])[0] == words


# ----------------------------------------------------------------------------- filmstrips
def _fallen(n: int) -> SimpleNamespace:
    """A run that lifts off at 0.5 s and whose model then falls through the floor."""
    t = np.linspace(0.0, 2.0, 201)
    q = np.zeros((t.size, n))
    q[:, 0] = np.where(t < 0.5, 0.05, 0.05 + 4.0 * (t - 0.5))  # past pi/2 the shank is below the floor
    return SimpleNamespace(t=t, q=q, tau=np.zeros((t.size, n)), cop=np.full(t.size, 0.1),
                           com=np.c_[0.02 + 0 * t, 0.8 + 0 * t], grf=np.c_[0 * t, 800 + 0 * t], mode=np.zeros(t.size),
                           strategy="atr", outcome=SimpleNamespace(survived=False, reason="lift_off", t_fail=0.5))


@pytest.mark.parametrize("n", LINKS)
def test_the_filmstrip_draws_no_body_after_lift_off_and_says_why(n, tmp_path, monkeypatch):
    from balance_opt.dynamics.model import Model
    from balance_opt.robot.model import Robot

    robot = manifest_for(n)["robot"]
    try:
        model = Model(Robot.from_dict(robot, source="test"))
    except Exception as exc:  # noqa: BLE001 - a schema this test's hand-made robot does not meet
        pytest.skip(f"hand-made robot refused: {exc}")
    drawn = _keep(monkeypatch)
    animate.filmstrip(model, [_fallen(n)], tmp_path / "strip", times=[0.0, 0.4, 1.0, 1.5])
    fig = drawn[0]
    for ax in fig.axes:
        chain = [ln for ln in ax.lines if ln.get_marker() == "o"][0]
        assert min(chain.get_ydata()) >= -1e-9, ax.get_title()  # never below the floor
    late = fig.axes[2]
    text = " ".join(t.get_text() for t in late.texts)
    assert "ended at 0.50 s" in text and words.mathtext(reasons.label("lift_off")).split(" (")[0] in text
    early = " ".join(t.get_text() for t in fig.axes[1].texts)
    assert "ended" not in early
