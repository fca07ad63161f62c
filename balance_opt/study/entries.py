"""The study entries that run single pushes, survival maps and animations at the study's poses."""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import Field, TypeAdapter, ValidationError, ValidationInfo, field_validator, model_validator

from balance_opt.options import describe_error
from balance_opt.study.base import NAME, HeightRange, Section, Strategy, builtin_strategies, positive_int


class PushFrom(Section):
    """A push equal to ``fraction`` times a bound found in the same study (Fig. 7b)."""

    strategy: Strategy = "lqr"
    side: Literal["plus", "minus"] = "plus"
    locked: bool = False
    fraction: float = 1.0

    @field_validator("fraction")
    @classmethod
    def _fraction(cls, v: float) -> float:
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"must be > 0, got {v}")
        return v


class TrajectorySpec(Section):
    """Single pushes simulated at the poses of one criterion: either fixed ``pushes`` [kg m/s]
    or ``push_from`` a bound; ``samples`` keeps the trajectory (every ``sample_every`` steps)."""

    pose: str = "effort"
    heights: list[float] | None = None
    strategies: list[Strategy] = Field(default_factory=builtin_strategies)
    locked: bool = False
    pushes: list[float] | None = None
    push_from: PushFrom | None = None
    samples: bool = True
    sample_every: int = 5

    _sample_every = positive_int("sample_every")

    @model_validator(mode="after")
    def _one_push(self) -> "TrajectorySpec":
        if (self.pushes is None) == (self.push_from is None):
            raise ValueError("give exactly one of 'pushes' (a list of impulses in kg m/s) or 'push_from' "
                             "(a bound of this study)")
        if self.pushes is not None and (not self.pushes or not all(math.isfinite(p) for p in self.pushes)):
            raise ValueError(f"pushes must be a non-empty list of finite impulses [kg m/s], got {self.pushes}")
        if self.pushes is not None:
            first: dict[float, int] = {}
            for i, p in enumerate(self.pushes):
                if float(p) in first:
                    raise ValueError(f"pushes lists the impulse {p!r} kg m/s twice (entries {first[float(p)]} "
                                     f"and {i})")
                first[float(p)] = i
        if self.heights is not None:
            if not all(math.isfinite(h) and h > 0 for h in self.heights):
                raise ValueError("heights must be positive finite CoM heights [m]")
            rounded = [round(float(h), 10) for h in self.heights]
            if len(set(rounded)) != len(rounded):
                twice = next(h for h, r in zip(self.heights, rounded) if rounded.count(r) > 1)
                raise ValueError(f"heights lists {twice!r} m twice (the same to 1e-10 m)")
        return self


class MapSpec(Section):
    """A survival map (:mod:`balance_opt.analysis.maps`) at the poses of one criterion: push magnitudes
    ``pushes`` [kg m/s] x ``values`` of ``axis`` (``height``: the push point height [m], or a
    number field of the failure criteria), per strategy; each (height, strategy, value) row is a task."""

    name: str
    pose: str = "effort"
    heights: list[float] | None = None
    strategies: list[Strategy] = Field(default_factory=builtin_strategies)
    axis: str = "height"
    values: list[float]
    pushes: list[float]

    @field_validator("values", "pushes", mode="before")
    @classmethod
    def _ranges(cls, v: Any) -> Any:
        return HeightRange.model_validate(v).values() if isinstance(v, dict) else v

    @model_validator(mode="after")
    def _check(self) -> "MapSpec":
        from balance_opt.analysis.maps import map_axes

        if self.axis not in map_axes(study=True):
            raise ValueError(f"axis {self.axis!r} is not a map axis; choose one of {', '.join(map_axes(study=True))}")
        for key in ("values", "pushes"):
            v = getattr(self, key)
            if len(v) < 1 or not all(math.isfinite(x) for x in v):
                raise ValueError(f"{key} must be a non-empty list (or {{start, stop, step}}) of finite numbers")
        if len(self.pushes) < 2:
            raise ValueError("pushes needs at least two impulses [kg m/s]")
        if not NAME.match(self.name):
            raise ValueError(f"name {self.name!r}: use letters, digits, '_', '-', '.' (it names files)")
        return self


class AnimationSpec(Section):
    """An animation (GIF/MP4) of one push per strategy at the poses of one criterion, drawn from the
    sampled trajectories (planned here like a trajectories entry), and an optional filmstrip."""

    name: str
    pose: str = "effort"
    heights: list[float] | None = None
    strategies: list[Strategy] = Field(default_factory=builtin_strategies)
    push: float
    format: Literal["gif", "mp4"] = "gif"
    fps: float = 20.0
    duration: float | None = None
    filmstrip: list[float] | None = None
    sample_every: int = 5

    _sample_every = positive_int("sample_every")

    @model_validator(mode="after")
    def _check(self) -> "AnimationSpec":
        if not math.isfinite(self.push):
            raise ValueError(f"push must be a finite impulse [kg m/s], got {self.push}")
        if not (math.isfinite(self.fps) and self.fps > 0):
            raise ValueError(f"fps must be > 0, got {self.fps}")
        if self.duration is not None and not (math.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"duration must be > 0 s, got {self.duration}")
        if not NAME.match(self.name):
            raise ValueError(f"name {self.name!r}: use letters, digits, '_', '-', '.' (it names files)")
        return self

    def trajectory(self) -> "TrajectorySpec":
        return TrajectorySpec(pose=self.pose, heights=self.heights, strategies=self.strategies, pushes=[self.push],
                              samples=True, sample_every=self.sample_every)


class ViabilitySpec(Section):
    """Certified viability bounds (:func:`balance_opt.viability.search.viability_bounds`) at the poses of
    the criteria ``poses`` (default: every pose of the study) and ``heights`` (default: the study's), one
    task per pose and height. ``criteria`` replaces keys of the study's failure criteria for this entry
    alone (e.g. ``{torque_limit: [300, 300, 300], torque_limit_action: saturate}``): the entry's bounds,
    and the strategies' bounds it is compared with, are found under them. ``search`` holds keys of
    :class:`~balance_opt.viability.options.ViabilitySearch` (``recovery``, ``mesh``, ``starts``, ...)."""

    name: str
    poses: list[str] | None = None
    heights: list[float] | None = None
    criteria: dict[str, Any] = {}
    search: dict[str, Any] = {}

    @field_validator("heights", mode="before")
    @classmethod
    def _ranges(cls, v: Any) -> Any:
        return HeightRange.model_validate(v).values() if isinstance(v, dict) else v

    @field_validator("search")
    @classmethod
    def _strategies_known(cls, v: dict[str, Any], info: ValidationInfo) -> dict[str, Any]:
        """``search.strategies`` name strategies as every strategy key does (a user strategy through
        user_strategies; left unchecked where those files were not loaded)."""
        names = v.get("strategies")
        if isinstance(names, (list, tuple)):
            try:
                TypeAdapter(list[Strategy]).validate_python(list(names), context=info.context)
            except ValidationError as exc:
                raise ValueError(f"strategies: {describe_error(exc)}") from None
        return v

    @model_validator(mode="after")
    def _check(self) -> "ViabilitySpec":
        from balance_opt.options import option_fields
        from balance_opt.viability.options import ViabilitySearch

        if not NAME.match(self.name):
            raise ValueError(f"name {self.name!r}: use letters, digits, '_', '-', '.' (it names rows and files)")
        if self.heights is not None and (not self.heights or not all(math.isfinite(h) and h > 0
                                                                     for h in self.heights)):
            raise ValueError("heights must be a non-empty list of positive finite CoM heights [m]")
        unknown = sorted(set(self.search) - set(option_fields(ViabilitySearch)))
        if unknown:
            raise ValueError(f"search: {', '.join(map(str, unknown))}: not a key of the viability search; the keys are "
                             f"{', '.join(option_fields(ViabilitySearch))}")
        try:
            ViabilitySearch(**self.search)
        except ValidationError as exc:
            raise ValueError(f"search: {describe_error(exc)}") from None
        return self

    def options(self) -> Any:
        """The entry's search options.

        Returns
        -------
        balance_opt.viability.options.ViabilitySearch
        """
        from balance_opt.viability.options import ViabilitySearch

        return ViabilitySearch(**self.search)
