"""The building blocks of the study schema: strict sections, strategy names, names, ranges."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Annotated

from pydantic import AfterValidator, BaseModel, ConfigDict, ValidationInfo, field_validator

MAX_TASKS = 100_000  # tasks one study or suite may plan
FIGURE_NAMES = ("fig4a", "fig4b", "fig4c", "fig4d", "fig4e", "fig4f", "fig5", "fig6", "fig7a", "fig7b",
                "viability_share", "viability_recovery")
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


UNCHECKED = "unchecked_strategies"  # validation context: the set that collects names accepted unchecked
UNCHECKED_CONTROLLERS = "unchecked_controllers"  # the same for controller names (user_controllers not loaded)


def unchecked_names(info: ValidationInfo, key: str = UNCHECKED) -> set[str] | None:
    """The set that collects the strategy names (``key`` :data:`UNCHECKED`) or controller names
    (:data:`UNCHECKED_CONTROLLERS`) a validation accepts without checking them (a study whose
    user_strategies or user_controllers files were not loaded: ``balance-opt study --check`` runs no
    code), or None."""
    context = info.context if isinstance(info.context, dict) else {}
    found = context.get(key)
    return found if isinstance(found, set) else None


def _known_strategy(name: str, info: ValidationInfo) -> str:
    """A registered strategy name (built-in, or loaded through the study's user_strategies); with the
    validation context of :func:`unchecked_names`, any other name too (collected there)."""
    from balance_opt.sim import strategies

    if ":" in name:
        raise ValueError(f"{name!r}: load a user strategy with user_strategies: [{name}] and use its name here")
    if name not in strategies.names() and (unchecked := unchecked_names(info)) is not None:
        unchecked.add(name)
        return name
    if name not in strategies.names():
        raise ValueError(f"unknown strategy {name!r}; choose one of {', '.join(strategies.names())} "
                         "(a user strategy: list its file in user_strategies)")
    return name


def known_controller(name: str, info: ValidationInfo) -> str:
    """A registered controller name (built-in, or loaded through the study's user_controllers); with the
    validation context of :func:`unchecked_names` (key :data:`UNCHECKED_CONTROLLERS`), any other name too
    (collected there)."""
    from balance_opt.sim import controllers

    if ":" in name:
        raise ValueError(f"{name!r}: load a user controller with user_controllers: [{name}] and use its name here")
    if name not in controllers.names() and (unchecked := unchecked_names(info, UNCHECKED_CONTROLLERS)) is not None:
        unchecked.add(name)
        return name
    if name not in controllers.names():
        raise ValueError(f"{name!r} is not a controller; choose one of {', '.join(controllers.names())} "
                         "(a user controller: list its file in user_controllers)")
    return name


def builtin_strategies() -> list[str]:
    from balance_opt.sim import strategies

    return list(strategies.builtin_names())


Strategy = Annotated[str, AfterValidator(_known_strategy)]


def confined_out(v: str | None) -> str | None:
    """An ``out`` key of a file: a relative path inside the working directory (no '..', not absolute);
    a folder elsewhere is chosen only by typing --out."""
    if v is None:
        return v
    if "\0" in v:
        raise ValueError(f"{v!r} holds a NUL character (\\0), which no folder name can hold; remove it")
    p = Path(v)
    if p.is_absolute() or ".." in p.parts or not v.strip():
        raise ValueError(f"{v!r} must be a relative folder inside the working directory (no '..', not "
                         f"absolute); to write elsewhere, give --out on the command line")
    return v


class Section(BaseModel):
    """A mapping with a fixed set of keys; unknown keys are reported with the allowed ones."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


def positive_int(name: str, minimum: int = 1):
    def check(cls, v: int) -> int:
        if v < minimum:
            raise ValueError(f"must be a whole number >= {minimum}, got {v}")
        return v

    return field_validator(name)(classmethod(check))



class HeightRange(Section):
    """A range of values {start, stop, step} (stop included), rounded to 1e-10."""

    start: float
    stop: float
    step: float

    def values(self) -> list[float]:
        if not self.step > 0:
            raise ValueError(f"step must be > 0 m, got {self.step}")
        if self.stop < self.start:
            raise ValueError(f"stop ({self.stop}) must be >= start ({self.start})")
        count = math.floor((self.stop - self.start) / self.step + 1e-9) + 1
        if count > MAX_TASKS:
            raise ValueError(f"the range from {self.start:g} to {self.stop:g} m in steps of {self.step:g} m has "
                             f"{count:.3g} heights; at most {MAX_TASKS} are allowed (a larger step)")
        return [round(self.start + i * self.step, 10) for i in range(count)]


