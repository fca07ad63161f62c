"""The searches' options are defined once (:class:`BoundSearch`, :class:`PoseSearch`): the Python
keywords, the command-line flags and a study's keys come from those definitions and reach the search."""

from __future__ import annotations

import json

import pytest

from balance_opt.cli.main import main
from balance_opt.options import BoundSearch, PoseSearch, option_fields
from balance_opt.study.load import load_config
from balance_opt.study.run import plan_config


def flags(command: str, capsys) -> str:
    with pytest.raises(SystemExit):
        main([command, "--help"])
    return capsys.readouterr().out


@pytest.mark.parametrize("command, sets", [("bounds", (BoundSearch,)), ("pose", (BoundSearch, PoseSearch))])
def test_every_search_option_is_a_flag_with_its_description(command, sets, capsys):
    text = " ".join(flags(command, capsys).split())  # argparse wraps the help lines
    for cls in sets:
        for name, info in option_fields(cls).items():
            flag = "--" + name.replace("_", "-")
            assert flag in text, (command, flag)
            assert " ".join(info.description.split()[:4]) in text, (command, name)


@pytest.mark.parametrize("argv, message", [
    (["bounds", "--y-com", "0.76", "--tol", "0"], "--tol: must be > 0, got 0"),
    (["bounds", "--y-com", "0.76", "--p-max", "nan"], "--p-max: must be a finite number"),
    (["bounds", "--y-com", "0.76", "--tol", "1e-12"], "double precision"),
    (["bounds", "--y-com", "0.76", "--guess", "1,2,3"], "--guess: must be one magnitude or two"),
    (["bounds", "--y-com", "0.76", "--spread", "0.1,0"], "--spread: must be > 0, got 0"),
    (["bounds", "--y-com", "0.76", "--spread", "1,2,3"], "--spread: must be one multiple or two"),
    (["pose", "--y-com", "0.76", "--sym-tol", "-1"], "--sym-tol: must be > 0, got -1"),
    (["pose", "--y-com", "0.76", "--scan", "-5"], "--scan: must be a whole number >= 0, got -5"),
])
def test_a_bad_search_flag_exits_2_naming_the_flag(argv, message, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse refuses a value its type does not parse
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_the_bound_search_flags_reach_the_search(capsys):
    """--p-max caps both sides (and says so); --method and --tol are reported back."""
    code = main(["bounds", "--y-com", "0.76", "--strategy", "lqr", "--p-max", "5", "--tol", "0.05",
                 "--method", "reference", "--no-check", "--horizon", "1", "--json"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["search"] == {"tol": 0.05, "check": False, "method": "reference", "guess": 40.0, "spread": 1.0,
                             "p_max": 5.0}
    lqr = out["bounds"]["lqr"]  # LQR survives 10 kg m/s both ways at this pose: both sides capped
    assert lqr["method"] == "reference"
    assert (lqr["p_plus"], lqr["p_minus"]) == pytest.approx((5.0, -5.0))
    assert lqr["limit_plus"]["reason"] == lqr["limit_minus"]["reason"] == "p_max"


def test_a_study_sets_every_search_option_and_the_tasks_take_them(tmp_path):
    cfg = tmp_path / "s.yaml"
    cfg.write_text("study: s\nheights: [0.76]\nposes: [effort, robust-atr]\n"
                   "bounds: {strategies: [atr], tol: 0.05, check: false, method: reference, guess: [30, 15], "
                   "spread: 0.5, p_max: 500}\n"
                   "optimiser: {starts: 3, seed: 2, refine: 1, opt_tol: 0.01, sym_tol: 0.2, fd_step: 0.01, "
                   "max_iter: 5, scan: 7}\n")
    specs, _ = plan_config(load_config(cfg))
    q = (0.05, -0.1, 0.1)
    bound = next(s for s in specs if s.kind == "bound").build({s.id: {"q": q} for s in specs if s.kind == "pose"})
    assert bound.search == BoundSearch(tol=0.05, check=False, method="reference", guess=(30.0, 15.0), spread=0.5,
                                       p_max=500.0)
    robust = next(s for s in specs if s.kind == "pose" and "robust" in s.id).build({})
    assert robust.search == PoseSearch(starts=3, seed=2, refine=1, opt_tol=0.01, sym_tol=0.2, fd_step=0.01,
                                       max_iter=5, scan=7)
    effort = next(s for s in specs if s.kind == "pose" and "effort" in s.id).build({})
    assert effort.search == PoseSearch(starts=3, seed=2)  # the least-effort pose keys on its starts alone


@pytest.mark.parametrize("text, message", [
    ("bounds: {p_max: 0}", "bounds.p_max: must be > 0, got 0"),
    ("bounds: {method: quick}", "bounds.method"),
    ("bounds: {tol: 1.0e-12}", "double precision"),
    ("optimiser: {sym_tol: 0}", "optimiser.sym_tol: must be > 0, got 0"),
    ("optimiser: {fd_step: .nan}", "optimiser.fd_step: must be a finite number"),
    ("optimiser: {starts: 2.5}", "optimiser.starts: must be a whole number >= 1, got 2.5"),
])
def test_a_study_refuses_a_bad_search_key_naming_it(tmp_path, text, message):
    from balance_opt.errors import ConfigError

    cfg = tmp_path / "s.yaml"
    cfg.write_text(f"study: s\nheights: [0.76]\n{text}\n")
    with pytest.raises(ConfigError) as err:
        load_config(cfg)
    assert message in str(err.value)
