"""Why a run or a bound ends: every reason name with its meaning, legend label, marker and colour.

A simulation's :class:`~balance_opt.sim.outcome.Outcome` reports ``survived`` or its earliest
failure; a bound's :class:`~balance_opt.bounds.result.Limit` reports the failure of the first
failing push just beyond it, or ``p_max`` where no push up to the cap fails. Outcomes, bounds,
survival maps and their CSV tables store the reason's name; the bound figures draw it with its
marker, the survival maps with its colour, and both name it in their legends by its label.

:data:`REASONS` is the table, in drawing order (a survival map's cell value is a position in
it, ``survived`` first). A strategy whose adaptation is not meaningful somewhere reports its
:attr:`~balance_opt.sim.strategies.Strategy.invalid_reason`: ``invalid_adaptation`` unless the
strategy names its own (UTR: ``alpha_out_of_range``). A name the table does not hold, such as a
user strategy's own ``invalid_reason`` or a name from a table written by another version, is
drawn as :data:`OTHER` (its marker and colour) with its name in words as the label.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Iterable, Literal

__all__ = ["Reason", "Kind", "KINDS", "REASONS", "OTHER", "reason", "label", "marker", "colour", "names", "index",
           "ordered"]

Kind = Literal["survived", "failure", "adaptation", "cap", "other"]
#: what produces a reason: ``survived`` and ``failure`` (a failure event of the simulator) end a run,
#: ``adaptation`` is a strategy's invalid adaptation (also ending a run), ``cap`` ends a bound search
#: without a failing push, ``other`` stands for every name not in the table
KINDS: tuple[Kind, ...] = ("survived", "failure", "adaptation", "cap", "other")


@dataclass(frozen=True)
class Reason:
    """One reason a run or a bound ends.

    Attributes
    ----------
    name : str
        The name outcomes, bounds and tables use (``Outcome.reason``, ``Limit.reason``, the CSV columns).
    meaning : str
        One line saying when it is reported (for documentation and help texts).
    label : str
        The figure legends' words for it (symbols in matplotlib mathtext, e.g. ``$f_y$``).
    marker : str
        The matplotlib marker of a bound limited by it (bound figures); distinct per reason.
    colour : str
        The matplotlib colour of a survival-map cell with this outcome.
    kind : {"survived", "failure", "adaptation", "cap", "other"}
        What produces it (:data:`KINDS`).
    """

    name: str
    meaning: str
    label: str
    marker: str
    colour: str
    kind: Kind


#: the name drawn for every reason the table does not hold
OTHER = Reason("other", "a reason this table does not list (a user strategy's own invalid_reason, or a table "
               "written by another version)", "other reason", "h", "#bababa", "other")

REASONS: tuple[Reason, ...] = (
    Reason("survived", "no failure event, and the success test held at the horizon", "balance recovered", "p",
           "#a6dba0", "survived"),
    Reason("cop_left_rot", "the CoP left the Region of Trust (a strategy listed in Criteria.cop_in_rot, LQR by "
           "default)", "CoP left the RoT", "o", "#fdb863", "failure"),
    Reason("lift_off", "the vertical ground reaction force f_y reached 0 N (the whole foot would leave the ground; "
           "Criteria.lift_off)", "foot lifted off ($f_y$ = 0)", "^", "#b2abd2", "failure"),
    Reason("alpha_out_of_range", "UTR's torque scale alpha left [0, 1] (its invalid adaptation; "
           "Criteria.alpha_range)", "torque scale $\\alpha$ outside [0, 1]", "D", "#f4a582", "adaptation"),
    Reason("invalid_adaptation", "a strategy's adaptation was not valid (Adaptation.valid false; a strategy "
           "without its own invalid_reason; Criteria.alpha_range)", "strategy's adaptation invalid", "d",
           "#fddbc7", "adaptation"),
    Reason("fall", "a joint left q_ref by more than Criteria.fall_angle [rad] (or the state diverged)",
           "fell (joint past the fall angle)", "v", "#d6604d", "failure"),
    Reason("not_recovered", "no failure event, but the success test failed at the horizon (residual given)",
           "not recovered at the horizon", "X", "#92c5de", "failure"),
    Reason("torque_limit", "a strategy's torque exceeded Criteria.torque_limit (torque_limit_action: fail)",
           "torque over its limit", "s", "#8073ac", "failure"),
    Reason("slip", "the foot slipped: |f_x| > Criteria.mu f_y", "foot slipped ($|f_x| > \\mu f_y$)", "P", "#e08214",
           "failure"),
    Reason("joint_limit", "a joint left the robot's [lower, upper] (Criteria.joint_limits)",
           "joint outside its range", "<", "#4393c3", "failure"),
    Reason("p_max", "no failing push: the side of the bound survived p_max [kg m/s]", "no failure up to $p_\\max$", "*",
           "#1b7837", "cap"),
    OTHER,
)

_BY_NAME = {r.name: r for r in REASONS}


def reason(name: str) -> Reason:
    """The table's entry of a reason, or for a name it does not hold one drawn as :data:`OTHER`.

    Parameters
    ----------
    name : str
        A reason's name, as an outcome, a bound or a table gives it.

    Returns
    -------
    Reason
        The entry of ``name``; for an unknown name, :data:`OTHER` under that name, labelled with
        the name's words (``"knee_overflow"``: ``"knee overflow"``), so that it is still drawn.
    """
    known = _BY_NAME.get(name)
    if known is not None:
        return known
    words = str(name).replace("_", " ").strip() or OTHER.label
    return replace(OTHER, name=str(name), label=words)


def label(name: str) -> str:
    """The legend label of a reason.

    Parameters
    ----------
    name : str
        A reason's name.

    Returns
    -------
    str
        Its table label; an unknown name in words (:func:`reason`).
    """
    return reason(name).label


def marker(name: str) -> str:
    """The matplotlib marker of a bound limited by a reason.

    Parameters
    ----------
    name : str
        A reason's name.

    Returns
    -------
    str
        Its table marker; :data:`OTHER`'s for an unknown name.
    """
    return reason(name).marker


def colour(name: str) -> str:
    """The matplotlib colour of a survival-map cell with a reason.

    Parameters
    ----------
    name : str
        A reason's name.

    Returns
    -------
    str
        Its table colour; :data:`OTHER`'s for an unknown name.
    """
    return reason(name).colour


def names(*kinds: Kind) -> tuple[str, ...]:
    """The names of the table, in its order.

    Parameters
    ----------
    *kinds : str
        Only the reasons of these kinds (:data:`KINDS`); every reason when none is given.

    Returns
    -------
    tuple of str
        E.g. ``names("failure", "adaptation")``: every reason a failed run can give.

    Raises
    ------
    ValueError
        For a kind not in :data:`KINDS`.
    """
    bad = [k for k in kinds if k not in KINDS]
    if bad:
        raise ValueError(f"unknown reason kind(s) {bad}; choose from {', '.join(KINDS)}")
    return tuple(r.name for r in REASONS if not kinds or r.kind in kinds)


def index(name: str) -> int:
    """The position of a reason in :data:`REASONS`, a survival map's cell value.

    Parameters
    ----------
    name : str
        A reason's name.

    Returns
    -------
    int
        Its position (0 for ``survived``); that of :data:`OTHER` for a name the table does not hold.
    """
    return REASONS.index(_BY_NAME.get(name, OTHER))


def ordered(found: Iterable[str]) -> list[str]:
    """Distinct reason names in drawing order: the table's order, then unknown names alphabetically.

    Parameters
    ----------
    found : iterable of str
        Reason names, e.g. those drawn on one figure (repeats allowed).

    Returns
    -------
    list of str
        Each name once, in the order a legend lists them.
    """
    found = set(found)
    return [n for n in names() if n in found] + sorted(found - set(_BY_NAME))
