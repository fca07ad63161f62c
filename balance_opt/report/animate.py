"""Animations and filmstrips of simulated pushes: the stick figure of the chain, the foot and
its Region of Trust, the CoM, and the ground reaction force drawn at the CoP, per strategy
side by side, with the time and the mode (default law or adapting onto an edge).

GIF needs only Pillow (a matplotlib dependency); MP4 needs ``ffmpeg`` on the PATH.
"""

from __future__ import annotations

import shutil
import tempfile
import textwrap
from pathlib import Path
from types import SimpleNamespace
from typing import IO, Iterable, Sequence

import matplotlib
import numpy as np
from matplotlib import animation

from balance_opt._util.atomic import atomic_write
from balance_opt._util.confined import make_dirs
from balance_opt._util.limits import MAX_FRAMES, MAX_STILLS, animation_frames, refusal
from balance_opt._util.progress import bar
from balance_opt.dynamics.model import Model
from balance_opt.errors import AnimationError
from balance_opt.reasons import label as reason_label
from balance_opt.report.plots import STYLE, figure_title, save, strategy_color, subplots
from balance_opt.report.rows import pose_name, strategy_order
from balance_opt.report.rows import trajectories as table_trajectories
from balance_opt.report.words import mathtext
from balance_opt.sim.outcome import Trajectory

__all__ = ["animate", "filmstrip", "draw_animations", "check_animation"]

GRF_SCALE = 1e-3  # m per N of the drawn ground reaction force
# What is drawn: a simulated Trajectory, or one read back from a study's tables (balance_opt.report.rows.trajectories).
Drawn = Trajectory | SimpleNamespace


def check_animation(fps: float, duration: float | None, horizon: float, stills: int = 0, *,
                    fps_key: str = "fps", duration_key: str = "duration", times_key: str = "times") -> None:
    """Refuse an animation before anything is simulated: ``fps`` and ``duration`` must be finite and > 0,
    at most ``MAX_FRAMES`` frames, and a filmstrip of at most ``MAX_STILLS`` stick figures
    (:mod:`balance_opt._util.limits`).

    Parameters
    ----------
    fps, duration, horizon : float
        Frames per second, the animated time [s] (None: the horizon) and the simulated horizon [s].
    stills : int
        The filmstrip's stick figures (times x strategies; 0: none).
    fps_key, duration_key, times_key : str
        The option names (a flag or a study key) the message names.

    Raises
    ------
    AnimationError
        Naming the option and the limit.
    """
    if not (np.isfinite(fps) and fps > 0):
        raise AnimationError(f"{fps_key} must be > 0 frames per second, got {fps}")
    if duration is not None and not (np.isfinite(duration) and duration > 0):
        raise AnimationError(f"{duration_key} must be > 0 s, got {duration}")
    problem = (refusal(animation_frames(fps, duration, horizon), MAX_FRAMES, f"animation frames ({fps_key} {fps:g} x "
                       f"{horizon if duration is None else min(duration, horizon):g} s)",
                       f"a smaller {fps_key} or a shorter {duration_key}")
               or refusal(stills, MAX_STILLS, "stick figures in the filmstrip (times x strategies)",
                          f"fewer {times_key} or strategies"))
    if problem:
        raise AnimationError(problem)


def _frames(t: np.ndarray, fps: float, duration: float | None) -> np.ndarray:
    end = t[-1] if duration is None else min(duration, t[-1])
    if not (fps > 0) or not (end > 0):
        raise AnimationError(f"fps and duration must be > 0 (got fps={fps}, duration={duration})")
    check_animation(fps, duration, float(t[-1]))
    times = np.arange(0.0, end + 1e-12, 1.0 / fps)
    return np.searchsorted(t, times - 1e-12).clip(0, len(t) - 1)


class _Panel:
    """One strategy's stick figure on one axes, updated frame by frame."""

    def __init__(self, ax, model: Model, tr: Drawn, names: Sequence[str]):
        self.model, self.tr = model, tr
        robot = model.robot
        joints = model.joint_positions(tr.q)  # (N, n+1, 2)
        self.joints = joints
        reach = np.abs(joints).max() * 1.1
        ax.set_xlim(-0.6 * reach, 0.6 * reach)
        ax.set_ylim(-0.1, 1.05 * joints[..., 1].max())
        ax.set_aspect("equal")
        ax.grid(False)
        ax.plot(robot.foot, [0, 0], "k-", lw=4, solid_capstyle="butt")
        ax.plot(robot.rot, [-0.015, -0.015], "-", color="tab:red", lw=2)
        color = strategy_color(tr.strategy, names)
        (self.links,) = ax.plot([], [], "-o", color=color, lw=2.5, ms=3)
        (self.com,) = ax.plot([], [], "x", color="k", ms=7, mew=2)
        self.grf = ax.annotate("", xy=(0, 0), xytext=(0, 0),
                               arrowprops=dict(arrowstyle="->", color="tab:green", lw=1.5))
        self.text = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=6)
        o = tr.outcome
        self.why = mathtext(reason_label(str(o.reason)))
        self.ended = self._end(tr)
        verdict = "recovers" if o.survived else (f"fails at {o.t_fail:.2f} s" if o.t_fail is not None else "fails")
        ax.set_title(f"{tr.strategy.upper()} ({verdict})", fontsize=8)

    def _end(self, tr: Drawn) -> int | None:
        """The last sample of the run that is drawn: that of its failure (at lift-off, a fall or any
        other failure the body is not drawn on), or the last one a joint stays above the floor;
        None where the whole run is drawn."""
        o = tr.outcome
        last = len(tr.t)
        if o.t_fail is not None and not o.survived:
            last = min(max(int(np.searchsorted(tr.t, o.t_fail + 1e-12, side="right")) - 1, 0), len(tr.t) - 1) + 1
        below = np.flatnonzero(np.any(self.joints[:last, 1:, 1] < -1e-6, axis=1))
        if below.size:
            last = max(int(below[0]), 1)
        return None if last >= len(tr.t) else last - 1

    def draw(self, k: int):
        """Draw sample ``k``: the chain, its CoM, the GRF at the CoP and the time and mode; after
        the run's end (:meth:`_end`) the chain at its end, faint, and why the run ended."""
        tr = self.tr
        ended = self.ended is not None and k > self.ended
        at = self.ended if ended and self.ended is not None else k
        j = self.joints[at]
        self.links.set_data(j[:, 0], j[:, 1])
        self.com.set_data([tr.com[at, 0]], [tr.com[at, 1]])
        cop = float(np.clip(tr.cop[at], -10, 10)) if np.isfinite(tr.cop[at]) else 0.0
        fx, fy = tr.grf[at]
        self.grf.set_position((cop, 0.0))
        self.grf.xy = (cop + GRF_SCALE * fx, GRF_SCALE * fy)
        self.grf.set_visible(not ended)
        self.com.set_alpha(0.3 if ended else 1.0)
        mode = {0: "default law", 1: "adapting: toe edge", -1: "adapting: heel edge"}.get(int(tr.mode[k]), "")
        if ended:
            o = tr.outcome
            when = tr.t[self.ended] if o.t_fail is None or o.survived else o.t_fail
            mode = f"ended at {when:.2f} s:\n" + "\n".join(textwrap.wrap(self.why, 30)) + "\nfaint: its pose then"
        self.links.set_alpha(0.25 if ended else 1.0)
        self.text.set_text(f"t = {tr.t[k]:.2f} s\n{mode}")
        return self.links, self.com, self.grf, self.text


def _figure(model: Model, trajectories: Sequence[Drawn], title: str | None):
    names = [tr.strategy for tr in trajectories]
    fig, axes = subplots(1, len(trajectories), figsize=(2.6 * len(trajectories) + 0.4, 3.4), squeeze=False)
    panels = [_Panel(ax, model, tr, names) for ax, tr in zip(axes[0], trajectories)]
    if title:
        fig.suptitle(title, fontsize=8)
    fig.tight_layout()
    return fig, panels


def animate(model: Model, trajectories: Sequence[Drawn], path: str | Path, *, fps: float = 25.0,
            duration: float | None = None, title: str | None = None, dpi: int = 80) -> Path:
    """Write an animation of the trajectories (same push, one panel each) to ``path``: ``.gif``
    (Pillow) or ``.mp4`` (ffmpeg). ``duration`` [s] cuts the horizon; returns the path."""
    path = Path(path)
    if not trajectories:
        raise AnimationError("no trajectory to animate")
    suffix = path.suffix.lower()
    writer = None
    if suffix == ".mp4":
        if shutil.which("ffmpeg") is None:
            raise AnimationError("writing MP4 needs ffmpeg on the PATH (e.g. apt-get install ffmpeg); "
                                 "write a .gif instead")
        # matplotlib's stubs say fps: int; the writer passes any rate to ffmpeg's -framerate as text
        writer = animation.FFMpegWriter(fps=fps)  # type: ignore[arg-type]
    elif suffix != ".gif":
        raise AnimationError(f"unknown animation format {path.suffix!r}; name a .gif or .mp4 file")
    if not path.parent.exists():
        raise AnimationError(f"folder {path.parent} does not exist")
    frames = _frames(trajectories[0].t, fps, duration)
    with matplotlib.rc_context(STYLE):
        fig, panels = _figure(model, trajectories, title)
        if suffix == ".gif":
            with atomic_write(path, binary=True) as fh:  # a temporary file renamed onto path; no link followed
                _write_gif(fig, panels, frames, fh, fps, dpi)
            return path

        def update(i):
            return [a for p in panels for a in p.draw(int(frames[i]))]

        anim = animation.FuncAnimation(fig, update, frames=len(frames), blit=False)
        # ffmpeg writes a file by its name: into a private folder, then copied in without following a link
        with tempfile.TemporaryDirectory(prefix="balance_opt_mp4_") as tmp:
            movie = Path(tmp) / "movie.mp4"
            with bar(len(frames), "animation", "frame") as progress:
                anim.save(str(movie), writer=writer, dpi=dpi,
                          progress_callback=lambda i, total: progress.update(1))
            with atomic_write(path, binary=True) as fh, open(movie, "rb") as src:
                shutil.copyfileobj(src, fh)
    return path


def _write_gif(fig, panels: Sequence[_Panel], frames: np.ndarray, out: IO[bytes], fps: float, dpi: int) -> None:
    """The GIF frame by frame: the still parts (axes, foot, RoT, titles) are drawn once, and each
    frame redraws only the moving artists over a copy of them (a full redraw per frame costs
    about ten times as much)."""
    from PIL import Image

    fig.set_dpi(dpi)
    moving = [a for p in panels for a in p.draw(int(frames[0]))]
    for a in moving:
        a.set_animated(True)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    images = []
    with bar(len(frames), "animation", "frame") as progress:
        for k in frames:
            canvas.restore_region(background)
            for a in (a for p in panels for a in p.draw(int(k))):
                fig.draw_artist(a)
            images.append(Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3].copy()))
            progress.update(1)
    images[0].save(out, format="GIF", save_all=True, append_images=images[1:], duration=int(round(1000 / fps)),
                   loop=0)


def filmstrip(model: Model, trajectories: Sequence[Drawn], path: str | Path, *, times: Iterable[float],
              title: str | None = None) -> list[Path]:
    """A still for papers: one row per strategy, one stick figure per time in ``times`` [s]."""
    times = list(times)
    if not times:
        raise AnimationError("give at least one time for the filmstrip")
    problem = refusal(len(times) * len(trajectories), MAX_STILLS, "stick figures in the filmstrip (times x "
                      "strategies)", "fewer times or strategies")
    if problem:
        raise AnimationError(problem)
    with matplotlib.rc_context(STYLE):
        fig, axes = subplots(len(trajectories), len(times), figsize=(1.5 * len(times) + 0.4,
                                 1.9 * len(trajectories)), squeeze=False)
        names = [tr.strategy for tr in trajectories]
        for r, tr in enumerate(trajectories):
            for c, t in enumerate(times):
                p = _Panel(axes[r][c], model, tr, names)
                p.draw(int(np.searchsorted(tr.t, t - 1e-12).clip(0, len(tr.t) - 1)))
                o = tr.outcome
                verdict = "" if c or o.survived else (f" (fails at {o.t_fail:.2f} s)" if o.t_fail is not None
                                                      else " (fails)")
                axes[r][c].set_title(f"{tr.strategy.upper()}, {t:g} s{verdict}", fontsize=7)
                axes[r][c].set_xticks([])
                axes[r][c].set_yticks([])
        if title:
            fig.suptitle(title, fontsize=8)
        fig.tight_layout()
        return save(fig, path)


def draw_animations(tables: dict, manifest: dict, folder: Path) -> list[Path]:
    """The study's ``animations``: one GIF/MP4 (and filmstrip) per (animation, height) from the
    sampled trajectories; the robot from the manifest."""
    specs = manifest["config"].get("animations", [])
    if not specs:
        return []
    from balance_opt.robot.model import Robot

    model = Model(Robot.from_dict(manifest["robot"], source="manifest"))
    trajs = table_trajectories(tables)
    order = strategy_order({k[2] for k in trajs})
    written: list[Path] = []
    for a in specs:
        heights = sorted({k[1] for k in trajs if k[0] == a["pose"] and k[4] == a["push"] and not k[3]})
        for y in heights:
            items = [trajs[k] for k in sorted(trajs, key=lambda k: order.index(k[2]))
                     if k[0] == a["pose"] and k[1] == y and k[4] == a["push"] and not k[3] and k[2] in a["strategies"]]
            if not items:
                continue
            stem = a["name"] + (f"_y{y:g}" if len(heights) > 1 else "")
            title = figure_title(manifest, "", f"push {a['push']:g} kg m/s at the CoM, {pose_name(a['pose'])} pose at "
                                 f"$y_\\mathrm{{CoM}}$ = {y:g} m", tables)
            make_dirs(folder, folder.parent)  # no link followed
            written.append(animate(model, items, folder / f"{stem}.{a.get('format', 'gif')}", fps=a.get("fps", 20.0),
                                   duration=a.get("duration"), title=title))
            if a.get("filmstrip"):
                written += filmstrip(model, items, folder / f"{stem}_filmstrip", times=a["filmstrip"], title=title)
    return written
