"""The option sets defined once (balance_opt.options): the same fields, defaults and checks from Python,
a study's YAML and the command line; the named parameters of the compiled rollout; the error hierarchy."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest

from balance_opt import LQR, Model, Robot
from balance_opt.cli.flags import OPTION_SETS, flag, options_from_args
from balance_opt.cli.main import build_parser
from balance_opt.errors import BalanceOptError, ConfigError, ModelError, SolverError, UsageError
from balance_opt.options import Criteria, Settings, option_fields
from balance_opt.sim.rollout import SUMMARY, Fields, Layout, pack_theta, theta_fields, unpack_theta
from balance_opt.study.schema import StudyConfig

COMMANDS_WITH_OPTIONS = ("simulate", "bounds", "pose", "map", "basin", "animate")


def _parse(*argv):
    return build_parser().parse_args(list(argv))


# ------------------------------------------------------------------ one definition
def test_python_api_keeps_dataclass_behaviour():
    s = Settings(horizon=2, dt=np.float64(2e-3))
    assert s == Settings(horizon=2.0, dt=0.002) and hash(s) == hash(Settings(horizon=2.0, dt=0.002))
    assert dataclasses.asdict(s) == {"horizon": 2.0, "dt": 0.002, "control_period": None, "delay": 0.0}
    assert dataclasses.replace(s, dt=1e-3).steps == 2000
    with pytest.raises(ValueError, match="whole number of steps"):
        dataclasses.replace(s, dt=3e-3)  # replace validates too
    c = Criteria(cop_in_rot=["lqr", "atr"])
    assert c.cop_in_rot == ("lqr", "atr") and hash(c) == hash(Criteria(cop_in_rot=("lqr", "atr")))
    assert Criteria().fall_angle == math.pi / 2
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.q_tol = 1.0  # type: ignore[misc]
    for bad in (dict(q_tol=True), dict(q_tol="0.1"), dict(window=float("inf")), dict(lift_off=1), dict(x=1)):
        with pytest.raises(ValueError):
            Criteria(**bad)


@pytest.mark.parametrize("command", COMMANDS_WITH_OPTIONS)
def test_every_option_has_a_flag_with_the_definitions_default(command):
    extra = {"simulate": ["--push", "1"], "animate": ["--push", "1"], "pose": ["--y-com", "0.76"]}.get(command, [])
    args = _parse(command, *extra)
    settings, criteria = options_from_args(args)
    assert settings == Settings() and criteria == Criteria()
    help_text = build_parser()._subparsers._group_actions[0].choices[command].format_help()
    for cls in OPTION_SETS:
        for name, info in option_fields(cls).items():
            assert flag(name) in help_text, (command, name)
            assert info.description, name
            if info.annotation is float:  # a number states its unit
                assert "[" in info.description, name


def test_flags_reach_every_field():
    args = _parse("bounds", "--horizon", "2", "--dt", "0.002", "--control-period", "0.004", "--cop-in-rot", "lqr,utr",
                  "--fall-angle", "0.5", "--no-lift-off", "--no-alpha-range", "--success", "window", "--q-tol", "0.02",
                  "--dq-tol", "0.1", "--window", "0.5", "--cop-tol", "1e-6", "--delay", "0.004",
                  "--torque-limit", "300,inf,250", "--torque-limit-action", "saturate", "--mu", "0.7",
                  "--joint-limits", "--settle-at", "setpoint")
    settings, criteria = options_from_args(args)
    assert settings == Settings(horizon=2.0, dt=0.002, control_period=0.004, delay=0.004)
    assert criteria == Criteria(cop_in_rot=("lqr", "utr"), fall_angle=0.5, lift_off=False, alpha_range=False,
                                success="window", q_tol=0.02, dq_tol=0.1, window=0.5, cop_tol=1e-6,
                                torque_limit=(300.0, math.inf, 250.0), torque_limit_action="saturate", mu=0.7,
                                joint_limits=True, settle_at="setpoint")


def test_a_bad_flag_value_names_the_flag():
    with pytest.raises(UsageError, match="^--fall-angle: must be > 0"):
        options_from_args(_parse("bounds", "--fall-angle", "-1"))
    with pytest.raises(UsageError, match="whole number of steps"):
        options_from_args(_parse("bounds", "--horizon", "1", "--dt", "0.003"))
    with pytest.raises(UsageError, match="^--cop-in-rot: unknown strategy 'mpc'"):  # before any simulation is built
        options_from_args(_parse("bounds", "--cop-in-rot", "lqr,mpc"))


def test_yaml_takes_every_field_including_cop_tol():
    values = {"cop_in_rot": ["lqr", "atr"], "fall_angle": 0.5, "lift_off": False, "alpha_range": False,
              "success": "window", "q_tol": 0.02, "dq_tol": 0.1, "window": 0.5, "cop_tol": 1e-6,
              "torque_limit": [300.0, math.inf, 250.0], "torque_limit_action": "saturate", "mu": 0.7,
              "joint_limits": True, "settle_at": "setpoint"}
    cfg = StudyConfig.model_validate({"study": "s", "heights": [0.7], "criteria": values,
                                      "simulation": {"horizon": 2.0, "dt": 0.002, "control_period": 0.004}})
    assert cfg.criteria == Criteria(**values)
    assert cfg.simulation == Settings(horizon=2.0, dt=0.002, control_period=0.004)
    assert set(values) == set(option_fields(Criteria))  # every criterion was set above


# ------------------------------------------------------------ named rollout parameters
def _theta_values(n: int = 3):
    model = Model(Robot.atlas())
    q = np.array([0.3546, 1.2473, 1.6096])
    lqr = LQR(model, q)
    return model, {"q_ref": q, "K": lqr.K, "tau_ref": lqr.tau_ref, "rot": model.robot.rot, "P": model.P,
                   "dt": 1e-3, "fall": 0.7, "window_start": 3.0, "cop_tol": 1e-9}


def test_theta_round_trips_by_name():
    model, values = _theta_values()
    theta = pack_theta(**values)
    assert theta.size == Layout(3, False).theta_size == theta_fields(3).size
    back = unpack_theta(theta, 3)
    np.testing.assert_array_equal(back["K"], values["K"])
    np.testing.assert_array_equal(back["P"], values["P"])
    assert (float(back["lo"][0]), float(back["hi"][0])) == tuple(values["rot"])
    for name in ("dt", "fall", "window_start", "cop_tol"):
        assert float(back[name][0]) == values[name]


def test_packing_with_a_missing_or_unknown_name_fails():
    _, values = _theta_values()
    with pytest.raises(TypeError, match="missing: fall"):
        pack_theta(**{k: v for k, v in values.items() if k != "fall"})
    with pytest.raises(TypeError, match="unknown: fall_angle"):
        pack_theta(**{k: v for k, v in values.items() if k != "fall"}, fall_angle=0.7)
    with pytest.raises(ValueError, match="'tau_ref' has 2 values, declared 3"):
        pack_theta(**values | {"tau_ref": [1.0, 2.0]})


def test_augmented_state_layout_is_declared_once():
    for hold in (False, True):
        L = Layout(3, hold)
        spans = [L.fields.slice(name) for name, _ in L.fields.items]
        assert spans[0].start == 0 and all(a.stop == b.start for a, b in zip(spans, spans[1:]))
        assert spans[-1].stop == L.size == 6 + len(SUMMARY) + 3 * (2 if hold else 1)
        assert [L.index(name) for name in SUMMARY] == list(range(6, 6 + len(SUMMARY)))
    with pytest.raises(KeyError, match="no field 't_nothing'"):
        Layout(3, False).index("t_nothing")
    f = Fields((("a", 2), ("b", 1)))
    assert f.unpack(f.pack({"b": 3.0, "a": [1.0, 2.0]}))["b"].tolist() == [3.0]


# ------------------------------------------------------------------ errors
def test_deliberate_errors_are_balance_opt_errors_and_value_errors():
    from balance_opt.errors import ConfigError as StudyConfigError
    from balance_opt.errors import (
        ControlError,
        InfeasibleSetpoint,
        MapError,
        PoseError,
        PushPointError,
        RobotError,
        StrategyError,
    )

    assert StudyConfigError is ConfigError
    for cls, base in ((RobotError, ModelError), (InfeasibleSetpoint, ModelError), (PushPointError, ModelError),
                      (ControlError, SolverError), (PoseError, SolverError), (StrategyError, ConfigError),
                      (MapError, ConfigError)):
        assert issubclass(cls, base) and issubclass(cls, BalanceOptError) and issubclass(cls, ValueError)
    with pytest.raises(BalanceOptError):
        Robot.load("no-such-robot")


def test_the_cli_shows_a_traceback_for_an_error_that_is_not_deliberate(monkeypatch):
    """A numpy shape error inside a command is a bug: it must not become a one-line 'error:'."""
    from balance_opt.cli import main as cli

    def broken(args):
        raise ValueError("operands could not be broadcast together")

    parser = cli.build_parser()
    args = parser.parse_args(["strategies"])
    args.func = broken
    monkeypatch.setattr(cli, "build_parser", lambda: _Fixed(parser, args))
    with pytest.raises(ValueError, match="broadcast"):
        cli.main(["strategies"])


class _Fixed:
    def __init__(self, parser, args):
        self.parser, self.args = parser, args

    def parse_args(self, argv):
        return self.args

    def print_help(self):
        self.parser.print_help()


@pytest.mark.slow
def test_the_cli_reports_a_deliberate_error_in_one_line():
    res = subprocess.run([sys.executable, "-m", "balance_opt", "bounds", "--y-com", "0.76", "--fall-angle", "0"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert res.stderr.strip().splitlines() == ["balance-opt bounds: error: --fall-angle: must be > 0, got 0"]
