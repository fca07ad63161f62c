"""The study figures and the headline numbers, drawn from small hand-made tables (no simulation):
every figure is written as PDF and PNG with labelled axes and units, and the gains the paper
quotes are computed as the paper defines them."""

from __future__ import annotations

import math

import pytest

from balance_opt.report import figures, plots
from balance_opt.report.comparison import comparison_rows, headline_numbers, write_comparison

HEIGHTS = (0.66, 0.76, 0.86)
LQR = {"effort": (25.0, -12.0), "robust-lqr": (20.0, -20.0), "robust-atr": (22.0, -21.0), "robust-utr": (18.0, -19.0)}
FACTOR = {"lqr": 1.0, "atr": 1.5, "utr": 1.2}
Q_REF = (0.35, 1.25, 1.6)  # [rad] every hand-made pose's angles


def _pose(label: str, y: float) -> dict:
    crit, _, strategy = label.partition("-")
    x = {"effort": 0.02, "robust-lqr": 0.065, "robust-atr": 0.066, "robust-utr": 0.08}[label]
    # a three-link stick figure ending above the CoM, in the layout of tables/poses.csv
    joints = [(0.0, 0.0), (0.1, 0.4), (-0.1, 0.75), (x + 0.05, 2 * y)]
    row = {"pose": label, "criterion": crit, "strategy": strategy or None, "y_target": y, "x_com": x, "y_com": y,
           "effort": 3e4 * (1 - y) + (5e3 if crit == "robust" else 0.0), "task_status": "ok", "task_reason": None,
           "q1": Q_REF[0], "q2": Q_REF[1], "q3": Q_REF[2]}
    for j, (jx, jy) in enumerate(joints):
        row |= {f"joint{j}_x": jx, f"joint{j}_y": jy}
    return row


def _bound(label: str, y: float, strategy: str, locked: bool = False) -> dict:
    p, m = LQR[label]
    f = FACTOR[strategy] * (1.6 if locked and strategy == "atr" else 1.0) * (1 + (y - 0.76))
    pose = _pose(label, y)
    return {"pose": label, "y_target": y, "x_com": pose["x_com"], "y_com": y, "effort": pose["effort"],
            "strategy": strategy, "locked": locked, "p_plus": p * f, "p_minus": m * f, "smaller": min(p, -m) * f,
            "task_status": "ok", "task_reason": None}


def _samples(strategy: str, push: float, survived: bool) -> list[dict]:
    rows = []
    for k in range(41):
        t = 0.05 * k
        decay = math.exp(-3 * t)
        rows.append({"pose": "effort", "y_target": 0.76, "strategy": strategy, "locked": False, "push": push,
                     "t": t, "tau1": -20 - 100 * decay, "tau2": -98 + 50 * decay, "tau3": -130 + 10 * decay,
                     "cop": 0.026 + (0.3 if not survived else 0.15) * decay, "x_com": 0.026 + 0.04 * t * decay,
                     "y_com": 0.76})
    return rows


@pytest.fixture
def tables() -> dict:
    labels = list(LQR)
    poses = [_pose(lb, y) for lb in labels for y in HEIGHTS]
    bounds = [_bound(lb, y, s) for lb in labels for y in HEIGHTS for s in ("lqr", "atr", "utr")]
    bounds += [_bound("effort", y, s, True) for y in HEIGHTS for s in ("lqr", "atr")]
    outcomes, trajectories = [], []
    for s, ok in (("lqr", False), ("atr", True), ("utr", True)):
        outcomes.append({"pose": "effort", "y_target": 0.76, "strategy": s, "locked": False, "push_from": None,
                         "push": 45.0, "survived": ok, "reason": "survived" if ok else "cop_left_rot",
                         "t_fail": None if ok else 0.0, "last_switch_s": 0.1, "peak_cop": 0.18,
                         "task_status": "ok"})
        trajectories += _samples(s, 45.0, ok)
    for y in HEIGHTS:
        for s, locked, effort in (("lqr", False, 9e4), ("atr", True, 5e3)):
            outcomes.append({"pose": "effort", "y_target": y, "strategy": s, "locked": locked,
                             "push_from": "unlocked LQR bound p+", "push": 25.0, "survived": True,
                             "reason": "survived", "effort": effort, "effort_rel": effort / 20, "task_status": "ok"})
    viability = []
    for lb in ("effort", "robust-atr"):
        for y in HEIGHTS:
            vp, vm = 2.0 * _bound(lb, y, "atr")["p_plus"], 1.8 * _bound(lb, y, "atr")["p_minus"]
            base = {"viability": "free", "pose": lb, "y_target": y}
            viability.append(base | {"law": "viability", "p_plus": vp, "p_minus": vm, "share_plus": 1.0,
                                     "share_minus": 1.0, "task_status": "ok"})
            viability.append(base | {"law": "optimum", "p_plus": 1.02 * vp, "p_minus": 1.01 * vm,
                                     "share_plus": 1.02, "share_minus": 1.01})
            for st in ("lqr", "atr", "utr"):
                b = _bound(lb, y, st)
                viability.append(base | {"law": st, "p_plus": b["p_plus"], "p_minus": b["p_minus"],
                                         "share_plus": b["p_plus"] / vp, "share_minus": b["p_minus"] / vm})
    recoveries = []
    for side, sign in (("plus", 1.0), ("minus", -1.0)):
        push = next(r for r in viability if r["law"] == "viability" and r["pose"] == "effort"
                    and r["y_target"] == 0.76)[f"p_{side}"]
        for k in range(26):
            t = 0.1 * k
            bump = math.sin(math.pi * t / 2.5)
            recoveries.append({"viability": "free", "pose": "effort", "y_target": 0.76, "side": side, "push": push,
                               "t": t, "q1": Q_REF[0] + 0.1 * sign * bump, "q2": Q_REF[1],
                               "q3": Q_REF[2] - 0.4 * sign * bump, "tau1": -20.0, "tau2": -98.0, "tau3": -130.0,
                               "cop": 0.026 + 0.15 * sign * bump})
        b = _bound("effort", 0.76, "atr")[f"p_{side}"]  # ATR's run at its own bound
        trajectories += [r | {"push": b, "q1": Q_REF[0] + 0.05 * sign * r["t"], "q2": Q_REF[1], "q3": Q_REF[2]}
                         for r in _samples("atr", b, True)]
    return {"poses": poses, "bounds": bounds, "outcomes": outcomes, "trajectories": trajectories, "tasks": [],
            "viability": viability, "recoveries": recoveries}


def test_the_bound_figures_draw_the_viability_bound_as_a_reference(tables, tmp_path, monkeypatch):
    drawn = []
    monkeypatch.setattr(figures, "save", lambda fig, path: drawn.append(fig) or [])
    figures.draw("fig4d", tables, MANIFEST, tmp_path)
    lines = {ln.get_label(): ln for ln in drawn[0].axes[0].lines}
    plus = next(ln for label, ln in lines.items() if label.startswith("viability (free)") and "+" in label)
    expected = [r["p_plus"] for r in tables["viability"] if r["law"] == "viability" and r["pose"] == "effort"]
    assert list(plus.get_ydata()) == pytest.approx(expected)
    tables["viability"] = []
    drawn.clear()
    figures.draw("fig4d", tables, MANIFEST, tmp_path)
    assert not any(ln.get_label().startswith("viability") for ln in drawn[0].axes[0].lines)


MANIFEST = {"name": "synthetic", "robot": {"foot": [-0.05, 0.2], "rot": [-0.04, 0.18]}}


@pytest.mark.parametrize("name", list(figures.FIGURES))
def test_every_figure_is_pdf_and_png_with_labelled_axes_and_units(tables, tmp_path, monkeypatch, name):
    drawn = []
    real_save = figures.save

    def keep(fig, path):
        drawn.append(fig)
        return real_save(fig, path)

    monkeypatch.setattr(figures, "save", keep)
    monkeypatch.setattr(plots, "save", keep)  # Fig. 5 is drawn by plots.plot_trajectory
    paths = figures.draw(name, tables, MANIFEST, tmp_path)
    assert {p.suffix for p in paths} == {".pdf", ".png"}
    for p in paths:
        head = p.read_bytes()[:8]
        assert head.startswith(b"%PDF") if p.suffix == ".pdf" else head.startswith(b"\x89PNG")
    assert drawn
    for fig in drawn:
        plotted = [ax for ax in fig.axes if ax.lines or ax.patches or ax.collections]
        assert plotted
        for ax in plotted:
            if ax.get_label() == "<colorbar>":
                assert "[m]" in ax.get_ylabel()
                continue
            xlabel = " ".join(a.get_xlabel() for a in ax.get_shared_x_axes().get_siblings(ax))  # sharex panels
            assert "[" in xlabel and "]" in xlabel, (name, ax.get_xlabel())
            ylabel = " ".join(a.get_ylabel() for a in ax.get_shared_y_axes().get_siblings(ax))  # sharey panels
            assert "[" in ylabel and "]" in ylabel, (name, ax.get_ylabel())


def test_the_bounds_figures_draw_p_minus_below_zero(tables, tmp_path, monkeypatch):
    drawn = []
    monkeypatch.setattr(figures, "save", lambda fig, path: drawn.append(fig) or [])
    figures.draw("fig4d", tables, MANIFEST, tmp_path)
    ax = drawn[0].axes[0]
    lines = {line.get_label(): line for line in ax.lines}
    assert set(lines) >= {f"{s}: {p}" for s in ("LQR", "ATR", "UTR") for p in ("$p^+$", "$p^-$")}
    assert all(v > 0 for v in lines["ATR: $p^+$"].get_ydata()) and all(v < 0 for v in lines["ATR: $p^-$"].get_ydata())
    assert list(lines["LQR: $p^+$"].get_xdata()) == list(HEIGHTS)


def test_stick_figures_are_drawn_from_the_stored_joint_positions(tables, tmp_path, monkeypatch):
    drawn = []
    monkeypatch.setattr(figures, "save", lambda fig, path: drawn.append(fig) or [])
    figures.draw("fig4b", tables, MANIFEST, tmp_path)
    panels = [ax for ax in drawn[0].axes if ax.get_label() != "<colorbar>"]
    assert len(panels) == 4  # one per pose criterion
    chain = panels[0].lines[0]
    assert list(chain.get_xdata()) == [0.0, 0.1, -0.1, 0.07]
    foot = [ln for ln in panels[0].lines if list(ln.get_xdata()) == [-0.05, 0.2]]
    assert foot, "the support polygon is drawn"


def test_a_failing_strategy_is_shown_with_its_failure_in_fig5(tables, tmp_path, monkeypatch):
    drawn = []
    monkeypatch.setattr(plots, "save", lambda fig, path: drawn.append(fig) or [path])
    figures.draw("fig5", tables, MANIFEST, tmp_path)
    labels = [t.get_text() for ax in drawn[0].axes for t in ax.get_legend().get_texts()]
    assert "LQR: fails at 0.00 s: CoP left the RoT" in labels  # the reason in the words of the reasons table
    assert any(lb.startswith("ATR: recovers") for lb in labels)


def test_relative_gains_are_magnitude_ratios_minus_one(tables):
    numbers = headline_numbers(tables, MANIFEST)
    g = numbers["gains_over_lqr"]["effort"]
    assert g["atr"]["plus"]["min"] == pytest.approx(0.5) and g["atr"]["minus"]["max"] == pytest.approx(0.5)
    assert g["utr"]["all"]["min"] == pytest.approx(0.2)
    own = numbers["own_pose_gains"]  # each strategy at its own robust pose against LQR at its own
    assert own["atr"]["smaller"]["min"] == pytest.approx(1.5 * 21.0 / 20.0 - 1)
    assert own["utr"]["smaller"]["max"] == pytest.approx(1.2 * 18.0 / 20.0 - 1)
    locked = numbers["locked_gains"]["atr_locked_vs_lqr_unlocked@effort"]
    assert locked["min"] == pytest.approx(1.5 * 1.6 - 1)
    rec = numbers["recovery_effort_vs_lqr_unlocked"]["atr_locked"]
    assert rec["effort_ratio"]["max"] == pytest.approx(5e3 / 9e4)
    assert numbers["com_x_robust_atr_minus_lqr"]["max"] == pytest.approx(0.001)


def test_the_comparison_puts_the_papers_numbers_beside_ours(tables, tmp_path):
    rows = comparison_rows({"s": headline_numbers(tables, MANIFEST)})
    claims = {claim: (paper, ours) for claim, paper, ours in rows}
    assert claims["Figs. 4d-f: range of all relative gains of ATR and UTR"][0] == "10 % to 149 %"
    fig5 = [v for k, v in claims.items() if k.startswith("Fig. 5: push 45")]
    assert fig5 == [("LQR fails, ATR and UTR recover", "LQR fails (cop_left_rot), ATR recovers, UTR recovers")]
    text = write_comparison(tmp_path, {"s": headline_numbers(tables, MANIFEST)}).read_text()
    assert text.count("\n| ") == len(rows) + 2  # header, separator, one line per claim: no stray "|" in cells
    assert all(line.count("|") == 4 for line in text.splitlines() if line.startswith("| "))


def test_the_share_figure_keeps_an_optimum_above_the_certified_bound_in_view(tables, tmp_path, monkeypatch):
    drawn = []
    monkeypatch.setattr(figures, "save", lambda fig, path: drawn.append(fig) or [])
    for r in tables["viability"]:
        if r["law"] == "optimum":
            r["share_plus"] = 1.5
    figures.draw("viability_share", tables, MANIFEST, tmp_path)
    for ax in drawn[0].axes:
        assert ax.get_ylim()[1] >= 1.5
        optimum = [ln for ln in ax.lines if ln.get_label().startswith("NLP optimum") and "+" in ln.get_label()]
        assert optimum and max(optimum[0].get_ydata()) == pytest.approx(1.5)


def test_the_runs_at_bounds_are_each_strategys_own_bound_on_that_side(tables):
    from balance_opt.report.rows import runs_at_bounds

    atr = _bound("effort", 0.76, "atr")
    # decoys: UTR pushed with ATR's p+ (not UTR's own bound), the 45 kg m/s runs of every strategy, and ATR's
    # p- run, which belongs to the other side
    tables["trajectories"] += [r | {"push": atr["p_plus"]} for r in _samples("utr", atr["p_plus"], True)]
    plus = runs_at_bounds(tables, "effort", 0.76, "plus")
    minus = runs_at_bounds(tables, "effort", 0.76, "minus")
    assert list(plus) == ["atr"] and plus["atr"].push == atr["p_plus"]
    assert list(minus) == ["atr"] and minus["atr"].push == atr["p_minus"]
    assert runs_at_bounds(tables, "effort", 0.86, "plus") == {}
