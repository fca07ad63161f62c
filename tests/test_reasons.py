"""The table of reasons (balance_opt.reasons): every reason a run or a bound gives has one entry,
each entry can be told apart on a figure and is named in words, and the bound figures and the
survival maps draw every reason (also one the table does not hold) from it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.colors import is_color_like, to_rgba
from matplotlib.markers import MarkerStyle

from balance_opt import Robot
from balance_opt import reasons as table
from balance_opt.bounds.search import bounds_of
from balance_opt.dynamics.model import Model
from balance_opt.errors import StrategyError
from balance_opt.options import Criteria, Settings
from balance_opt.report import figures, mapplots
from balance_opt.sim import strategies
from balance_opt.sim.plant import EVENTS
from balance_opt.sim.simulator import Simulator
from balance_opt.sim.strategies import Adaptation, Strategy
from test_figures import MANIFEST, tables  # noqa: F401  (the fixture)

Q_SSE = np.array([0.3546, 1.2473, 1.6096])  # the least-effort pose of Atlas at y_CoM = 0.76 m [rad]


class NeverValid(Strategy):
    """A user's strategy whose adaptation is never meaningful: the default invalid reason."""

    name = "test_reasons_never_valid"

    def adapt(self, s):
        return Adaptation(s.tau_default, 1.0, 0.0)


class OwnReason(NeverValid):
    """The same with a reason of its own, which the table does not hold."""

    name = "test_reasons_own_reason"
    invalid_reason = "knee_overflow"


def _stiff_atlas() -> Robot:
    """Atlas whose torso may bend no further than 0.05 rad beyond the setpoint."""
    atlas = Robot.atlas()
    torso = atlas.links[2].__class__(**{**atlas.links[2].__dict__, "upper": float(Q_SSE[2]) + 0.05})
    return Robot(links=(*atlas.links[:2], torso), foot=atlas.foot, rot=atlas.rot, gravity=atlas.gravity,
                 name="atlas-stiff")


@pytest.fixture
def interpreted(monkeypatch):
    """CasADi's virtual machine instead of compiled code: the same outcomes, without a compiler run
    on a cold cache."""
    monkeypatch.setenv("BALANCE_OPT_COMPILE", "0")


def test_every_reason_a_run_or_a_bound_gives_is_in_the_table_and_every_entry_is_given(atlas, one_link, interpreted):
    """Cheap real cases that end in each way; together they give exactly the table's names but ``other``."""
    short = Settings(horizon=1.0)
    cases = [  # (model, setpoint, strategy, settings, criteria, pushes [kg m/s])
        (atlas, Q_SSE, "lqr", short, Criteria(), [1.0, 30.0]),  # survived; cop_left_rot
        (atlas, Q_SSE, "atr", short, Criteria(), [40.0, 80.0]),  # not_recovered in 1 s; lift_off
        (atlas, Q_SSE, "atr", short, Criteria(lift_off=False), [80.0]),  # fall
        (atlas, Q_SSE, "utr", short, Criteria(lift_off=False), [80.0]),  # alpha_out_of_range
        (atlas, Q_SSE, "atr", short, Criteria(torque_limit=(60.0, math.inf, math.inf)), [40.0]),  # torque_limit
        (atlas, Q_SSE, "atr", short, Criteria(mu=0.05), [40.0]),  # slip
        (Model(_stiff_atlas()), Q_SSE, "atr", short, Criteria(joint_limits=True), [30.0]),  # joint_limit
        (atlas, Q_SSE, NeverValid(), short, Criteria(), [30.0]),  # invalid_adaptation
    ]
    given: dict[str, str] = {}
    for model, q, strategy, settings, criteria, pushes in cases:
        for o in Simulator(model, q, strategy, settings, criteria).outcomes(pushes):
            given[o.reason] = "survived" if o.survived else "run failure"
    b = bounds_of(Simulator(one_link, [0.0], "atr", Settings(horizon=0.5)), tol=0.1, p_max=1.0, check=False)
    given[b.limit_plus.reason] = "bound cap"
    assert set(given) == set(table.names()) - {table.OTHER.name}, given
    kinds = {n: table.reason(n).kind for n in given}
    assert {n for n, k in kinds.items() if k == "survived"} == {n for n, g in given.items() if g == "survived"}
    assert {n for n, k in kinds.items() if k == "cap"} == {n for n, g in given.items() if g == "bound cap"}
    # what the code can report beyond these cases: every limit event and every built-in strategy's invalid reason
    assert {reason for _, _, reason in EVENTS} <= set(table.names("failure"))
    for name in strategies.builtin_names():
        assert table.reason(strategies.get(name).invalid_reason).kind == "adaptation"


def test_a_strategy_with_its_own_invalid_reason_reports_it_and_it_is_drawn_as_other(atlas, interpreted):
    o = Simulator(atlas, Q_SSE, OwnReason(), Settings(horizon=1.0), Criteria()).outcomes([30.0])[0]
    assert o.reason == "knee_overflow" and o.reason not in table.names()
    entry = table.reason(o.reason)
    assert (entry.name, entry.label) == ("knee_overflow", "knee overflow")
    assert (entry.marker, entry.colour) == (table.OTHER.marker, table.OTHER.colour)
    assert table.index(o.reason) == table.index(table.OTHER.name) == len(table.REASONS) - 1


@pytest.mark.parametrize("taken", ["fall", "survived", "p_max", "other", "cop_left_rot"])
def test_a_strategy_may_not_report_its_invalid_adaptation_under_another_reasons_name(taken):
    class Impostor(NeverValid):
        name = f"test_reasons_impostor_{taken}"
        invalid_reason = taken

    with pytest.raises(StrategyError, match=f"invalid_reason '{taken}' already names another failure"):
        strategies.register(Impostor())
    assert Impostor.name not in strategies.names()


def test_an_invalid_reason_must_be_a_name():
    class Spaced(NeverValid):
        name = "test_reasons_spaced"
        invalid_reason = "knee overflow"

    with pytest.raises(StrategyError, match="must be lower-case letters"):
        strategies.register(Spaced())


def test_every_entry_is_told_apart_on_a_figure_and_named_in_words():
    rows = table.REASONS
    assert len({r.name for r in rows}) == len(rows)
    assert len({r.marker for r in rows}) == len(rows)  # the bound figures tell reasons apart by marker
    assert len({to_rgba(r.colour) for r in rows}) == len(rows)  # the survival maps by colour
    for r in rows:
        MarkerStyle(r.marker)  # a marker matplotlib draws
        assert is_color_like(r.colour), r
        assert r.label.strip() and r.label not in (r.name, r.name.replace("_", " ")), r
        assert r.meaning.strip() and r.kind in table.KINDS, r
    assert rows[0].name == "survived"  # a survival map's survived cells are those of value 0
    assert rows[-1] is table.OTHER
    assert set(table.KINDS) == {r.kind for r in rows}


def test_the_lookups_follow_the_table_and_fall_back_for_unknown_names():
    for k, r in enumerate(table.REASONS):
        assert table.reason(r.name) is r and table.index(r.name) == k
        assert (table.label(r.name), table.marker(r.name), table.colour(r.name)) == (r.label, r.marker, r.colour)
    assert table.names("cap") == ("p_max",)
    assert table.names("failure", "adaptation") == tuple(r.name for r in table.REASONS
                                                         if r.kind in ("failure", "adaptation"))
    assert table.ordered(["zz_new", "p_max", "cop_left_rot", "p_max", "aa_new"]) == [
        "cop_left_rot", "p_max", "aa_new", "zz_new"]
    assert table.label("") == table.OTHER.label
    with pytest.raises(ValueError, match="unknown reason kind"):
        table.names("failures")  # type: ignore[arg-type]


def _drawn(monkeypatch, module):
    figs = []
    monkeypatch.setattr(module, "save", lambda fig, path: figs.append(fig) or [])
    return figs


def test_the_bound_figures_draw_and_name_every_reason_from_the_table(tables, tmp_path, monkeypatch):  # noqa: F811
    """Each limited bound is drawn with its reason's marker and the legend lists the table's labels,
    in the table's order; a reason the table does not hold gets the fallback marker and its words, and
    a bound without its limit keeps the curve's marker and no legend entry."""
    given = {"lqr": "invalid_adaptation", "atr": "p_max", "utr": "knee_overflow"}
    for r in tables["bounds"]:
        r["limit_plus_reason"] = given[r["strategy"]]
        r["limit_minus_reason"] = None if r["strategy"] == "utr" else "fall"
    figs = _drawn(monkeypatch, figures)
    figures.draw("fig4d", tables, MANIFEST, tmp_path)
    ax = figs[0].axes[0]
    markers = {ln.get_marker() for ln in ax.lines if len(ln.get_xdata()) == 1}
    used = ["invalid_adaptation", "fall", "p_max", "knee_overflow"]
    assert markers == {table.marker(r) for r in used} | {"o"}  # "o": utr's p- without a limit
    legend = ax.get_legend()
    assert [t.get_text() for t in legend.get_texts()] == [table.label(r) for r in table.ordered(used)]
    assert [h.get_marker() for h in legend.legend_handles] == [table.marker(r) for r in table.ordered(used)]
    assert "knee overflow" in [t.get_text() for t in legend.get_texts()]


def test_the_survival_maps_colour_and_name_cells_from_the_table(tmp_path, monkeypatch):
    """A map's cells take the table's colours and its legend the table's labels; a reason the table
    does not hold (from an older table) is drawn as other."""
    given = ["survived", "cop_left_rot", "invalid_adaptation", "knee_overflow"]
    cells = [{"map": "m", "pose": "effort", "y_target": 0.76, "strategy": "atr", "axis": "height", "value": v,
              "push": float(j), "reason": reason, "p_plus": 2.5, "p_minus": -1.5}
             for v in (0.4, 0.8) for j, reason in enumerate(given)]
    figs = _drawn(monkeypatch, mapplots)
    mapplots.draw_maps({"maps": cells, "poses": []}, {"config": {}}, tmp_path)
    (fig,) = figs
    shown = ["survived", "cop_left_rot", "invalid_adaptation", table.OTHER.name]
    patches = fig.legends[0].get_patches()
    assert [t.get_text() for t in fig.legends[0].get_texts()][: len(shown)] == [table.label(r) for r in shown]
    assert [p.get_facecolor() for p in patches] == [to_rgba(table.colour(r)) for r in shown]
    mesh = fig.axes[0].collections[0]
    first_row = np.asarray(mesh.get_array())[0]  # the cells of the first value, by push
    assert [tuple(c) for c in mesh.to_rgba(first_row)] == [to_rgba(table.colour(r)) for r in shown]
