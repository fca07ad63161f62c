"""Studies from YAML: one job per module.

* :mod:`.schema`, :mod:`.entries`, :mod:`.base`: the pydantic schema of study and suite files;
* :mod:`.errors`: validation errors as key paths (``bounds.tol: must be > 0 kg m/s``);
* :mod:`.load`: reading a file safely, robot resolution, the checks across keys (:mod:`.checks`);
* :mod:`.sweep`: the swept points of a study with ``sweep:``;
* :mod:`.planning`: the task plan (:class:`balance_opt.batch.runner.Spec` s);
* :mod:`.tables`: the writer and reader of every result table (columns: :mod:`balance_opt.report.columns`);
* :mod:`.manifest`, :mod:`.draw`, :mod:`.run`: manifests, figures and the orchestration of a run.

``balance-opt study FILE [--out DIR] [--workers N | --scheduler tcp://HOST:PORT]`` (see
:mod:`balance_opt.cli.study`) validates the whole file (and, for a suite, every member) before
any work starts, splits it into tasks, runs them, and writes under DIR ``tasks/<kind>/<key>.json``
(the resumable store) and, per study, ``tables/*.csv``, ``manifest.json``, ``numbers.json`` and
``figures/``. ``balance-opt plot DIR`` redraws every figure from the tables and manifest alone.
"""
