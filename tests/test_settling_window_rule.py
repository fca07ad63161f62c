"""The settling window of ``success="window"`` must be shorter than the horizon (the documented
rule of balance_opt.sim.simulator.consistency, shared by the CLI and a study's YAML): the
boundary itself, window == horizon, is refused with a message naming the window, and a window
one step shorter is accepted. The same rule through a study file, in process."""

from __future__ import annotations

import pytest

from balance_opt.errors import ConfigError
from balance_opt.options import Criteria, Settings
from balance_opt.sim.simulator import consistency
from balance_opt.study.load import load_config

HORIZON = 2.0  # [s]
DT = 1e-3  # [s]


def test_a_settling_window_as_long_as_the_horizon_is_refused():
    errors, _ = consistency(Settings(horizon=HORIZON, dt=DT), Criteria(success="window", window=HORIZON))
    assert len(errors) == 1, errors
    assert "settling window (2 s) must be shorter than the horizon (2 s)" in errors[0]


def test_a_settling_window_one_step_shorter_than_the_horizon_is_accepted():
    errors, warns = consistency(Settings(horizon=HORIZON, dt=DT), Criteria(success="window", window=HORIZON - DT))
    assert errors == [] and warns == []


def test_a_settling_window_longer_than_the_horizon_is_refused():
    errors, _ = consistency(Settings(horizon=HORIZON, dt=DT), Criteria(success="window", window=2 * HORIZON))
    assert len(errors) == 1 and "settling window (4 s)" in errors[0]


def test_the_window_length_is_not_checked_when_success_is_judged_at_the_horizon():
    errors, _ = consistency(Settings(horizon=HORIZON, dt=DT), Criteria(success="final", window=HORIZON))
    assert errors == []


@pytest.mark.parametrize("window, refused", [(0.5, True), (0.499, False)])
def test_a_study_refuses_a_settling_window_as_long_as_its_horizon(tmp_path, window, refused):
    cfg = tmp_path / "s.yaml"
    cfg.write_text(f"study: s\nheights: [0.76]\nposes: [effort]\nsimulation: {{horizon: 0.5}}\n"
                   f"criteria: {{success: window, window: {window}}}\nfigures: []\n")
    if refused:
        with pytest.raises(ConfigError, match=None) as err:
            load_config(cfg)
        msg = str(err.value)
        assert "criteria.window" in msg and "settling window (0.5 s) must be shorter than the horizon (0.5 s)" in msg
    else:
        assert load_config(cfg).studies[0].config.criteria.window == pytest.approx(window, abs=1e-12)
