"""The figures as a reader of a paper sees them: reproducible bytes, no overlapping poses, distinct
line styles for any number of joints, legends and labels where they belong, bars on their ticks,
and the reason that limits each bound drawn as a marker. Drawn from hand-made tables."""

from __future__ import annotations

from types import SimpleNamespace

import matplotlib
import numpy as np
import pytest
from test_figures import HEIGHTS, MANIFEST, tables  # noqa: F401  (the fixture)

from balance_opt import reasons
from balance_opt.report import figures, plots, words


def _keep(monkeypatch):
    drawn = []
    monkeypatch.setattr(figures, "save", lambda fig, path: drawn.append(fig) or [])
    monkeypatch.setattr(plots, "save", lambda fig, path: drawn.append(fig) or [])
    return drawn


@pytest.mark.parametrize("name", list(figures.FIGURES))
def test_drawing_a_figure_twice_writes_identical_bytes(tables, tmp_path, name):  # noqa: F811
    first = figures.draw(name, tables, MANIFEST, tmp_path / "a")
    second = figures.draw(name, tables, MANIFEST, tmp_path / "b")
    assert [p.name for p in first] == [p.name for p in second] and first
    for p, q in zip(first, second):
        assert p.read_bytes() == q.read_bytes(), p.name
    pdf = first[0].read_bytes() if first[0].suffix == ".pdf" else first[1].read_bytes()
    assert b"/CreationDate" not in pdf


def test_a_suffix_names_the_one_format_written_and_no_folder_is_made_beyond_the_parent(tmp_path):
    assert plots.figure_paths(tmp_path / "x.png") == [tmp_path / "x.png"]
    assert plots.figure_paths(tmp_path / "x.png", ["png", "pdf"]) == [tmp_path / "x.png", tmp_path / "x.pdf"]
    assert plots.figure_paths(tmp_path / "fig5_y0.76") == [tmp_path / "fig5_y0.76.pdf", tmp_path / "fig5_y0.76.png"]
    fig = matplotlib.figure.Figure()
    with pytest.raises(ValueError, match="does not exist"):
        plots.save(fig, tmp_path / "no" / "such" / "x.png")
    assert not (tmp_path / "no").exists()


def test_fig4b_puts_each_height_beside_the_others(tables, tmp_path, monkeypatch):  # noqa: F811
    drawn = _keep(monkeypatch)
    figures.draw("fig4b", tables, MANIFEST, tmp_path)
    ax = drawn[0].axes[0]
    chains = [ln for ln in ax.lines if len(ln.get_xdata()) == 4]  # the 3-link stick figures (4 joints)
    ankles = sorted(ln.get_xdata()[0] for ln in chains)
    assert len(ankles) == len(HEIGHTS) and min(np.diff(ankles)) > 0.3  # apart by more than the foot
    assert sorted(t.get_text() for t in ax.texts) == sorted(f"{y:g} m" for y in HEIGHTS)
    assert not [a for a in drawn[0].axes if a.get_label() == "<colorbar>"]  # heights are labelled, no colour bar


def _five_link(survived: bool, strategy: str):
    t = np.linspace(0, 1, 101)
    tau = np.stack([np.cos(t + k) for k in range(5)], axis=1)
    cop = np.full_like(t, 0.18)  # held on the RoT's toe edge
    return SimpleNamespace(t=t, tau=tau, cop=cop, com=np.stack([0.02 + 0 * t, 0.8 + 0 * t], axis=1),
                           strategy=strategy,
                           outcome=SimpleNamespace(survived=survived, reason="survived" if survived else "fall",
                                                   t_fail=None if survived else 0.5, last_switch_s=None))


def test_fig5_five_joints_have_distinct_styles_and_the_edge_cop_is_visible(monkeypatch, tmp_path):
    drawn = _keep(monkeypatch)
    plots.plot_trajectory([_five_link(True, "atr"), _five_link(False, "utr")], tmp_path / "f", rot=(-0.04, 0.18),
                          foot=(-0.05, 0.20))
    ax_tau, ax_cop = drawn[0].axes
    blue = matplotlib.colors.to_rgba(plots.strategy_color("atr"))
    atr = [ln for ln in ax_tau.lines if matplotlib.colors.to_rgba(ln.get_color()) == blue and len(ln.get_xdata()) > 1
           and ln.get_gid() != "clipped"]
    styles = [(ln.get_linestyle(), tuple(ln._dash_pattern[1] or ())) for ln in atr]
    assert len(atr) == 5 and len(set(styles)) == 5  # tau_1 .. tau_5 all different
    after = [ln for ln in ax_tau.lines if ln.get_alpha() == 0.3]
    assert after and all(ln.get_linewidth() < 1 for ln in after)  # after a failure: faint, not a line style
    # the RoT is a shaded band, not a line on which a CoP held at its edge would vanish
    assert not [ln for ln in ax_cop.lines if set(np.round(ln.get_ydata(), 9)) == {0.18} and ln.get_label() == "_nolegend_"]
    assert any("Region of Trust" in t.get_text() for t in ax_cop.get_legend().get_texts())
    lo, hi = ax_cop.get_ylim()
    assert lo < -0.05 and hi > 0.2
    assert not ax_tau.texts and not ax_cop.texts  # no free labels that can land in the other panel
    for ax in (ax_tau, ax_cop):  # legends outside the axes (to the right)
        assert ax.get_legend().get_bbox_to_anchor().x0 >= ax.get_window_extent().x1


def test_fig6_labels_every_point_with_its_height_without_piling_labels(tables, tmp_path, monkeypatch):  # noqa: F811
    drawn = _keep(monkeypatch)
    figures.draw("fig6", tables, MANIFEST, tmp_path)
    fig = drawn[0]
    panels = [ax for ax in fig.axes if ax.lines]
    assert [ax.get_title() for ax in panels] == ["ATR strategy", "UTR strategy"]  # one panel per adapting strategy
    renderer = fig.canvas.get_renderer()
    for ax in panels:
        points = sum(len(ln.get_xdata()) for ln in ax.lines)
        assert len(ax.texts) == points and {t.get_text() for t in ax.texts} == {f"{y:g}" for y in HEIGHTS}
        boxes = [t.get_window_extent(renderer) for t in ax.texts]
        assert not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:]), "labels pile up"


def test_fig7b_leads_with_the_effort_above_steady_state_and_centres_bars_on_their_ticks(tables, tmp_path,  # noqa: F811
                                                                                      monkeypatch):
    drawn = _keep(monkeypatch)
    figures.draw("fig7b", tables, MANIFEST, tmp_path)
    ax1, ax2 = drawn[0].axes
    assert "above steady state" in ax1.get_title() and r"(\tau - \Phi)" in ax1.get_ylabel()
    ticks = list(ax1.get_xticks())
    assert [t.get_text() for t in ax1.get_xticklabels()] == [f"{y:g}" for y in HEIGHTS]
    centres = sorted(b.get_x() + b.get_width() / 2 for b in ax1.patches)
    for k, tick in enumerate(ticks):  # each group of bars is centred on its tick
        group = [c for c in centres if abs(c - tick) < 0.5]
        assert len(group) == 2 and np.mean(group) == pytest.approx(tick)


@pytest.mark.slow
def test_a_single_height_draws_every_figure(tables, tmp_path):  # noqa: F811
    one = {k: [r for r in v if r.get("y_target", 0.76) == 0.76] for k, v in tables.items()}
    for name in figures.FIGURES:
        assert figures.draw(name, one, MANIFEST, tmp_path)


def test_the_bound_figures_mark_what_limits_each_bound(tables, tmp_path, monkeypatch):  # noqa: F811
    for r in tables["bounds"]:
        r["limit_plus_reason"] = "cop_left_rot" if r["strategy"] == "lqr" else "lift_off"
        r["limit_minus_reason"] = "not_recovered"
    drawn = _keep(monkeypatch)
    figures.draw("fig4d", tables, MANIFEST, tmp_path)
    ax = drawn[0].axes[0]
    markers = {ln.get_marker() for ln in ax.lines if len(ln.get_xdata()) == 1}
    used = ("cop_left_rot", "lift_off", "not_recovered")
    assert markers == {reasons.marker(r) for r in used}
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert {words.mathtext(reasons.label(r)) for r in used} <= set(texts)
