"""Work limits: how much one command or study may ask for, checked before any work starts.

Every size a user chooses (map cells, animation frames, pose-search starts and scan poses, worker
processes, the links of a robot to compile) is estimated from the input alone and compared with
its limit here, by the command line and by ``balance-opt study FILE --check`` alike (the study
checks are those of a run). Beyond a limit the input is refused in one line that names the number
and the option to change (:func:`refusal`); a robot of more than ``LARGE_ROBOT_LINKS`` links gets a
notice (its equations take minutes to generate and compile the first time, see
:func:`balance_opt.dynamics.model.compile_notice`).

Limits
------
``MAX_MAP_CELLS``
    Simulated cells (pushes x axis values x strategies) of one ``map`` or ``basin`` command, and of
    the maps of one study (heights, swept points and strategies counted).
``MAX_FRAMES``
    Frames of one animation (fps x animated time).
``MAX_STILLS``
    Stick figures of one filmstrip (times x strategies).
``MAX_STARTS``
    Starts, and dense-scan poses, of one pose search.
``MAX_WORKERS_PER_CORE``, ``MAX_WORKERS``
    Worker processes: at most 4 per core this process may use, and never more than 256
    (:func:`max_workers`).
"""

from __future__ import annotations

import math

__all__ = ["MAX_MAP_CELLS", "MAX_FRAMES", "MAX_STILLS", "MAX_STARTS", "MAX_WORKERS_PER_CORE", "MAX_WORKERS",
           "LARGE_ROBOT_LINKS", "count_text", "refusal", "max_workers", "animation_frames"]

MAX_MAP_CELLS = 1_000_000
MAX_FRAMES = 10_000
MAX_STILLS = 200
MAX_STARTS = 100_000
MAX_WORKERS_PER_CORE = 4
MAX_WORKERS = 256
MAX_REPEATS = 1_000  # bench: repeats of each timed measurement
MAX_SAMPLES = 100_000  # robot from-urdf: random poses of the Pinocchio check
LARGE_ROBOT_LINKS = 12  # more links than this: generating and compiling the equations takes minutes


def count_text(count: float) -> str:
    """A count as people read it: ``1,000,000``; ``1.2e+15`` beyond what digits show well."""
    return f"{int(count):,}" if abs(count) < 1e15 else f"{count:.3g}"


def refusal(count: float, limit: int, what: str, change: str) -> str | None:
    """The one-line refusal of a size above its limit.

    Parameters
    ----------
    count : float
        The size asked for (e.g. the cells of a map).
    limit : int
        The most allowed.
    what : str
        What is counted and where it comes from, e.g. ``"map cells (3 values x 81 pushes)"``.
    change : str
        What to change, naming the option, e.g. ``"fewer --values or --pushes"``.

    Returns
    -------
    str or None
        ``"<count> <what>; at most <limit> are allowed (<change>)"``; None within the limit.
    """
    if count <= limit:
        return None
    return f"{count_text(count)} {what}; at most {count_text(limit)} are allowed ({change})"


def max_workers(cores: int) -> int:
    """The most worker processes allowed on ``cores`` cores: ``MAX_WORKERS_PER_CORE`` per core, at most
    ``MAX_WORKERS``."""
    return max(1, min(MAX_WORKERS_PER_CORE * cores, MAX_WORKERS))


def animation_frames(fps: float, duration: float | None, horizon: float) -> float:
    """The frames of an animation at ``fps`` of ``duration`` [s] (None: the ``horizon`` [s]; cut to it).

    Returns
    -------
    float
        ``floor(fps * animated time) + 1`` (a float: it may be astronomically large).
    """
    end = horizon if duration is None else min(duration, horizon)
    return float(math.floor(fps * end + 1e-9) + 1) if math.isfinite(fps * end) else math.inf
