"""Studies from YAML: one job per module.

* :mod:`.schema`, :mod:`.entries`, :mod:`.base`: the pydantic schema of study and suite files;
* :mod:`.errors`: validation errors as key paths (``bounds.tol: must be > 0 kg m/s``);
* :mod:`.load`: reading a file safely, robot resolution, the checks across keys (:mod:`.checks`);
* :mod:`.sweep`: the swept points of a study with ``sweep:``;
* :mod:`.plan`: the task plan (:class:`balance_opt.runner.Spec` s);
* :mod:`.columns`, :mod:`.tables`: the declared columns of every result table, their writer and reader;
* :mod:`.manifest`, :mod:`.draw`, :mod:`.run`: manifests, figures and the orchestration of a run.

``balance-opt study FILE [--out DIR] [--workers N | --scheduler tcp://HOST:PORT]`` (see
:mod:`balance_opt.cli_study`) validates the whole file (and, for a suite, every member) before
any work starts, splits it into tasks, runs them, and writes under DIR ``tasks/<kind>/<key>.json``
(the resumable store) and, per study, ``tables/*.csv``, ``manifest.json``, ``numbers.json`` and
``figures/``. ``balance-opt plot DIR`` redraws every figure from the tables and manifest alone.
"""

from .base import FIGURE_NAMES, MAX_TASKS
from .checks import check_plan
from .columns import SCHEMAS, TABLES
from .errors import ConfigError
from .load import LoadedConfig, LoadedStudy, load_config
from .plan import plan
from .run import run_config
from .schema import StudyConfig, SuiteConfig
from .tables import read_csv, read_study, write_tables

__all__ = ["FIGURE_NAMES", "MAX_TASKS", "SCHEMAS", "TABLES", "ConfigError", "LoadedConfig", "LoadedStudy",
           "StudyConfig", "SuiteConfig", "check_plan", "load_config", "plan", "read_csv", "read_study", "run_config",
           "write_tables"]
