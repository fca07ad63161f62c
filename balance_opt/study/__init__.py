"""Studies from YAML: one job per module.

* :mod:`.schema`, :mod:`.entries`, :mod:`.base`: the pydantic schema of study and suite files;
* :mod:`.errors`: validation errors as key paths (``bounds.tol: must be > 0 kg m/s``);
* :mod:`.load`: reading a file safely, robot resolution, the checks across keys (:mod:`.checks`);
* :mod:`.sweep`: the swept points of a study with ``sweep:``;
* :mod:`.planning`: the task plan (:class:`balance_opt.runner.Spec` s);
* :mod:`.columns`, :mod:`.tables`: the declared columns of every result table, their writer and reader;
* :mod:`.manifest`, :mod:`.draw`, :mod:`.run`: manifests, figures and the orchestration of a run.

``balance-opt study FILE [--out DIR] [--workers N | --scheduler tcp://HOST:PORT]`` (see
:mod:`balance_opt.cli_study`) validates the whole file (and, for a suite, every member) before
any work starts, splits it into tasks, runs them, and writes under DIR ``tasks/<kind>/<key>.json``
(the resumable store) and, per study, ``tables/*.csv``, ``manifest.json``, ``numbers.json`` and
``figures/``. ``balance-opt plot DIR`` redraws every figure from the tables and manifest alone.
"""

from importlib import import_module

# Names exported lazily (PEP 562): importing balance_opt.study.columns (the figures do) loads no schema.
_EXPORTS = {
    "FIGURE_NAMES": "base", "MAX_TASKS": "base", "check_plan": "checks", "SCHEMAS": "columns", "TABLES": "columns",
    "ConfigError": "errors", "LoadedConfig": "load", "LoadedStudy": "load", "load_config": "load", "plan": "planning",
    "run_config": "run", "StudyConfig": "schema", "SuiteConfig": "schema", "read_csv": "tables",
    "read_study": "tables", "write_tables": "tables",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module 'balance_opt.study' has no attribute {name!r}")
