"""The schema of a study file and of a suite file (pydantic): every key, its type, default and check.

The user guide (docs/guide/studies.md) lists every key; the entries that simulate single pushes, maps and
animations are in :mod:`balance_opt.study.entries`.
"""

from __future__ import annotations

import math
import re
from typing import Any, Literal

from pydantic import Field, ValidationError, ValidationInfo, create_model, field_validator, model_validator

from balance_opt.errors import StrategyError
from balance_opt.options import (
    MAX_HEIGHT,
    BoundSearch,
    Criteria,
    LQRDesign,
    Noise,
    PoseSearch,
    Push,
    Settings,
    describe_error,
    option_fields,
)
from balance_opt.study.base import (
    FIGURE_NAMES,
    NAME,
    HeightRange,
    Section,
    Strategy,
    builtin_strategies,
    confined_out,
    known_controller,
    unchecked_names,
)
from balance_opt.study.entries import AnimationSpec, MapSpec, TrajectorySpec, ViabilitySpec


class PoseSpec(Section):
    """A pose criterion: ``effort`` (Eq. 15), or ``robust`` / ``maximin`` under a strategy.

    Written as a mapping or as the string ``effort``, ``robust-atr``, ``maximin-utr``, ...;
    ``x_com`` [m] fixes the CoM x of the least-effort pose too (:mod:`balance_opt.poses.effort`)."""

    criterion: Literal["effort", "robust", "maximin"]
    strategy: Strategy | None = None
    x_com: float | None = None

    @model_validator(mode="before")
    @classmethod
    def _from_string(cls, data: Any) -> Any:
        if isinstance(data, str):
            m = re.fullmatch(r"(effort)|(robust|maximin)-([a-z][a-z0-9_]*)", data.strip())
            if not m:
                raise ValueError(f"{data!r} is not a pose criterion; write effort, robust-STRATEGY or "
                                 f"maximin-STRATEGY with STRATEGY a strategy name such as atr "
                                 f"(or a mapping {{criterion: ..., strategy: ...}})")
            return {"criterion": "effort"} if m.group(1) else {"criterion": m.group(2), "strategy": m.group(3)}
        return data

    @model_validator(mode="after")
    def _strategy_fits(self) -> "PoseSpec":
        if self.criterion == "effort" and self.strategy is not None:
            raise ValueError("the effort criterion (min Phi^T Phi) takes no strategy; remove 'strategy'")
        if self.criterion != "effort" and self.strategy is None:
            raise ValueError(f"criterion {self.criterion!r} needs a strategy, e.g. {self.criterion}-atr")
        if self.x_com is not None and self.criterion != "effort":
            raise ValueError("x_com fixes the CoM x of the least-effort pose; a robust or maximin pose chooses its own")
        if self.x_com is not None and not math.isfinite(self.x_com):
            raise ValueError(f"x_com must be a finite number of metres, got {self.x_com}")
        return self

    @property
    def label(self) -> str:
        return "effort" if self.criterion == "effort" else f"{self.criterion}-{self.strategy}"


# The keys of the bound search in a study's ``bounds:`` are the fields of balance_opt.options.BoundSearch:
# one definition for the Python API, the CLI and a study (the same keys, defaults and checks).
_BoundSearchKeys: Any = create_model(  # type: ignore[call-overload]
    "BoundSearchKeys", __base__=Section,
    strategies=(list[Strategy], Field(default_factory=builtin_strategies)), locked=(list[Strategy], []),
    **{name: (info.annotation, info) for name, info in option_fields(BoundSearch).items()})


class BoundSettings(_BoundSearchKeys):
    """Perturbation bounds found at every pose of the study: the strategies (unlocked and joint-locked)
    and the keys of the bound search (:class:`~balance_opt.options.BoundSearch`)."""

    @field_validator("strategies", "locked")
    @classmethod
    def _unique(cls, v: list) -> list:
        if len(set(v)) != len(v):
            raise ValueError(f"lists a strategy twice: {v}")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> "BoundSettings":
        try:
            self.search
        except ValidationError as exc:
            raise ValueError(describe_error(exc)) from None
        return self

    @property
    def search(self) -> BoundSearch:
        """The section's :class:`~balance_opt.options.BoundSearch` (its keys other than the strategies)."""
        return BoundSearch(**{name: getattr(self, name) for name in option_fields(BoundSearch)})


# The integration settings, failure criteria and pose search of a study are the option sets of the
# Python API and the CLI (balance_opt.options), with the same keys, defaults and checks.
SimulationSettings = Settings
FailureCriteria = Criteria
OptimiserSettings = PoseSearch


def usable_name(v: str, why: str = "") -> str:
    """A study or suite name: letters, digits, '_', '-', '.' (ValueError otherwise; ``why`` is added to it)."""
    if not NAME.match(v):
        raise ValueError(f"{v!r} is not a usable name; use letters, digits, '_', '-', '.'{why}")
    return v


class PlantSpec(Section):
    """The plant the laws act on, where it is not the study's robot (model error, ``plant:``): ``robot`` (a
    robot name, file or mapping, as the study's ``robot``; default: the study's robot) with its fields scaled
    by factors [-] (:func:`balance_opt.robot.error.perturbed`): ``mass``, ``inertia``, ``length``, ``com``,
    ``com_perp`` (one for every link or one per link), ``foot``, ``rot``, ``gravity``. The poses, the
    default laws and the strategies are designed on the study's robot; bounds and pushes simulate the plant."""

    robot: str | dict | None = None
    mass: float | list[float] = 1.0
    inertia: float | list[float] = 1.0
    length: float | list[float] = 1.0
    com: float | list[float] = 1.0
    com_perp: float | list[float] = 1.0
    foot: float = 1.0
    rot: float = 1.0
    gravity: float = 1.0

    @property
    def factors(self) -> dict:
        """The scaling factors, as :func:`~balance_opt.robot.error.perturbed` takes them."""
        return {k: getattr(self, k) for k in ("mass", "inertia", "length", "com", "com_perp", "foot", "rot",
                                              "gravity")}


class TableSettings(Section):
    """How a study's result tables are written (``tables:``).

    ``parquet_rows``: a table of more rows than this is written as Parquet (``tables/<name>.parquet``, typed
    columns with their units; needs pyarrow, ``pip install 'balance-opt[parquet]'``), the others as CSV;
    null [default]: every table as CSV.
    """

    parquet_rows: int | None = None

    @field_validator("parquet_rows")
    @classmethod
    def _parquet_available(cls, v: int | None) -> int | None:
        if v is None:
            return v
        if v < 0:
            raise ValueError(f"must be a whole number >= 0 (rows), or null for CSV only; got {v}")
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise ValueError("Parquet tables need pyarrow: pip install 'balance-opt[parquet]' (or null: CSV only)"
                             ) from None
        return v


class StudyConfig(Section):
    """One study (every key: docs/guide/studies.md)."""

    study: str
    description: str = ""
    # a name (atlas, talos, ...: balance-opt robots), a robot YAML file relative to the study's folder, or the
    # mapping itself; resolved by Robot.load (balance_opt.robot.model) when the study is loaded
    robot: str | dict = "atlas"
    user_strategies: list[str] = []
    user_controllers: list[str] = []
    # the default law every strategy adapts (a built-in controller or one of user_controllers)
    controller: str = "lqr"
    heights: list[float]
    # default factories: built when a file is read, not at import (``balance-opt --help`` stays light)
    poses: list[PoseSpec] = Field(default_factory=lambda: [PoseSpec(criterion="effort")])
    bounds: BoundSettings = Field(default_factory=BoundSettings)
    simulation: SimulationSettings = Field(default_factory=SimulationSettings)
    criteria: FailureCriteria = Field(default_factory=FailureCriteria)
    optimiser: OptimiserSettings = Field(default_factory=OptimiserSettings)
    # what a push p is (default: the paper's impulse at the CoM) and the default law's LQR weights
    perturbation: Push = Field(default_factory=Push)
    lqr: LQRDesign = Field(default_factory=LQRDesign)
    # model error: the robot the laws act on (null: the study's robot) and noise on the state they see
    plant: PlantSpec | None = None
    noise: Noise = Field(default_factory=Noise)
    trajectories: list[TrajectorySpec] = []
    maps: list[MapSpec] = []
    animations: list[AnimationSpec] = []
    viability: list[ViabilitySpec] = []
    figures: list[Literal[FIGURE_NAMES]] = []  # type: ignore[valid-type]
    tables: TableSettings = Field(default_factory=TableSettings)
    # dotted key path -> values (a list or {start, stop, step}); several keys: every combination
    sweep: dict[str, Any] | None = None
    out: str | None = None

    _name = field_validator("study")(classmethod(lambda cls, v: usable_name(v, " (it names a folder)")))

    @field_validator("criteria")
    @classmethod
    def _cop_in_rot_names_strategies(cls, v: Criteria, info: ValidationInfo) -> Criteria:
        """Each ``cop_in_rot`` entry names a strategy (the option set checks only its form); a file
        reference is refused (a study loads code through user_strategies alone); a name left unchecked
        where the study's user_strategies were not loaded (:func:`~balance_opt.study.base.unchecked_names`)."""
        from balance_opt.sim.strategies import names, resolve_criteria

        refs = [s for s in v.cop_in_rot if ":" in s]
        if refs:
            raise ValueError(f"cop_in_rot: {refs[0]!r}: load a user strategy with user_strategies: [{refs[0]}] "
                             f"and use its name here")
        unchecked = unchecked_names(info)
        if unchecked is not None and (unknown := [s for s in v.cop_in_rot if s not in names()]):
            unchecked.update(unknown)
            return v
        try:
            return resolve_criteria(v)
        except StrategyError as exc:
            raise ValueError(str(exc)) from None

    _out = field_validator("out")(classmethod(lambda cls, v: confined_out(v)))

    @field_validator("controller")
    @classmethod
    def _known_controller(cls, v: str, info: ValidationInfo) -> str:
        """A built-in controller or one of user_controllers (a file reference is refused: a study loads code
        through user_controllers alone); left unchecked where they were not loaded (``--check``)."""
        return known_controller(v, info)

    @field_validator("heights", mode="before")
    @classmethod
    def _heights(cls, v: Any) -> Any:
        if isinstance(v, dict):
            return HeightRange.model_validate(v).values()
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return [v]
        return v

    @field_validator("heights")
    @classmethod
    def _heights_ok(cls, v: list[float]) -> list[float]:
        if not v:
            raise ValueError("needs at least one CoM height [m]")
        if not all(math.isfinite(h) and h > 0 for h in v):
            raise ValueError(f"CoM heights must be positive finite numbers of metres, got {v}")
        for i, h in enumerate(v):
            if h > MAX_HEIGHT:
                raise ValueError(f"entry [{i}] = {h:g} m is over {MAX_HEIGHT:g} m, higher than any humanoid's CoM; "
                                 f"CoM heights are in metres ({h:g} cm = {h / 100:g} m)")
        seen: dict[float, int] = {}
        for i, h in enumerate(v):
            r = round(float(h), 10)  # heights are kept to 1e-10 m
            if r in seen:
                raise ValueError(f"lists the height {h!r} m (entry {i}) twice: entry {seen[r]} is {v[seen[r]]!r} m, "
                                 f"the same to 1e-10 m")
            seen[r] = i
        return list(seen)

    @field_validator("poses")
    @classmethod
    def _poses(cls, v: list[PoseSpec]) -> list[PoseSpec]:
        labels = [p.label for p in v]
        if len(set(labels)) != len(labels):
            raise ValueError(f"lists a pose criterion twice: {labels}")
        return v

    @property
    def pose_labels(self) -> list[str]:
        return [p.label for p in self.poses]


class SuiteConfig(Section):
    """Several study files run together: ``studies`` are paths relative to the suite file."""

    suite: str
    description: str = ""
    studies: list[str]
    out: str | None = None

    _name = field_validator("suite")(classmethod(lambda cls, v: usable_name(v)))

    _out = field_validator("out")(classmethod(lambda cls, v: confined_out(v)))

    @field_validator("studies")
    @classmethod
    def _some(cls, v: list[str]) -> list[str]:
        if not v:
            raise ValueError("needs at least one study file")
        return v

