"""Reading a URDF into the planar chain's raw material: the Pinocchio model at the reference
configuration, the chain's joints and their signs, and the per-link inertias, joint points and
sole extent that :func:`balance_opt.urdf.convert.robot_from_urdf` turns into a :class:`~balance_opt.robot.model.Robot`.
"""

from __future__ import annotations

import math
import xml.parsers.expat
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from balance_opt._util.textfiles import MAX_URDF_BYTES, read_bytes
from balance_opt.errors import UrdfError

_AXIS_TOL = 1e-3  # |axis x e_y| [rad] above which a joint is not a pitch joint (URDFs round their rpy)


def pinocchio_module():
    try:
        import pinocchio
    except ImportError:  # pragma: no cover - exercised where pin is missing
        raise UrdfError(
            "reading a URDF needs Pinocchio: pip install 'balance-opt[urdf]' (the PyPI package 'pin')"
        ) from None
    return pinocchio


def joint_groups(chain: Sequence[str | Sequence[str]]) -> list[tuple[str, ...]]:
    out = []
    for entry in chain:
        group = (entry,) if isinstance(entry, str) else tuple(entry)
        if not group or not all(isinstance(name, str) and name for name in group):
            raise UrdfError(f"chain entry {entry!r}: give a joint name or a list of joint names that move together")
        out.append(group)
    if not out:
        raise UrdfError("chain is empty: name the sagittal joints from the ankle upward, e.g. ankle, knee, hip pitch")
    return out


@dataclass
class BuiltChain:
    """The Pinocchio model at the reference configuration and what the conversion derived from it."""

    pin: Any
    model: Any
    data: Any
    q_ref: np.ndarray
    groups: list[tuple[str, ...]]
    ids: list[list[int]]  # joint ids per group
    c: list[list[int]]  # relative-rotation sign per member
    segment: dict[int, int]  # pinocchio joint id -> planar link (0: foot, 1..n)
    tilt: float  # largest angle [rad] between a chain joint's axis and the pitch axis
    ankle_world: np.ndarray  # 3D position of the primary ankle
    world: Any  # SE3 placement of the root
    xml: str = ""  # the URDF's text, as read and checked once (:func:`read_urdf`)


class _Refused(Exception):
    """A URDF that declares a DTD (entities are never expanded)."""


def _no_dtd(*_args) -> None:
    raise _Refused


def read_urdf(path: Path) -> str:
    """The text of a URDF, read once: at most 50 MB of a regular file, well-formed XML without a DTD.

    A ``<!DOCTYPE ...>`` or ``<!ENTITY ...>`` declaration is refused before anything of it is used
    (an entity bomb or an external entity: a URDF needs neither), so that no entity is expanded.

    Parameters
    ----------
    path : Path
        The URDF file.

    Returns
    -------
    str
        Its text (UTF-8), the one that is then parsed.

    Raises
    ------
    UrdfError
        One line naming the file: no such file, not a regular file, too large, not XML, or a DTD.
    """
    if not path.exists():
        raise UrdfError(f"URDF file {str(path)!r} does not exist")
    data = read_bytes(path, MAX_URDF_BYTES, "URDF file", UrdfError)
    parser = xml.parsers.expat.ParserCreate()
    parser.StartDoctypeDeclHandler = _no_dtd
    parser.EntityDeclHandler = _no_dtd
    parser.ExternalEntityRefHandler = _no_dtd  # type: ignore[assignment]
    try:
        parser.Parse(data, True)
    except _Refused:
        raise UrdfError(f"{path}: declares a DTD (<!DOCTYPE ...> or <!ENTITY ...>); a URDF needs none and its "
                        f"entities are never expanded: remove the declaration") from None
    except xml.parsers.expat.ExpatError as exc:
        raise UrdfError(f"{path}: not well-formed XML at line {exc.lineno}, column {exc.offset + 1}: "
                        f"{xml.parsers.expat.errors.messages.get(exc.code, 'unreadable')}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise UrdfError(f"{path}: not UTF-8 text; a URDF is read as UTF-8") from None


def _read(pin, path: Path, groups, pose: Mapping[str, float], forward: str, text: str):
    """The Pinocchio model of the URDF's ``text`` (free-flyer root), after checking the names the caller gave."""
    try:
        model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer())
    except Exception as exc:  # Pinocchio raises plain RuntimeError/ValueError
        first = str(exc).splitlines()[0] if str(exc) else exc
        raise UrdfError(f"{path}: Pinocchio cannot read this URDF: {first}") from None
    names = list(model.names)
    movable = [n for j, n in enumerate(names) if j > 1]
    for group in groups:
        for name in group:
            if name not in names:
                raise UrdfError(f"{path.name}: no joint {name!r}; its movable joints are: {', '.join(movable)}")
    for name in pose:
        if name not in names or names.index(name) <= 1:
            raise UrdfError(f"{path.name}: pose names {name!r}, not a movable joint; its movable joints are: "
                            f"{', '.join(movable)}")
    flat = [n for g in groups for n in g]
    if len(set(flat)) != len(flat):
        raise UrdfError(f"chain names a joint twice: {flat}")
    if forward not in ("x", "+x", "-x"):
        raise UrdfError(f"forward must be 'x' or '-x' (the root frame's axis that points to the toes), got {forward!r}")
    if sum(inertia.mass for inertia in model.inertias) <= 0:
        raise UrdfError(f"{path.name}: no link has an <inertial> with a mass; the conversion needs the URDF's "
                        "masses and inertias")
    return model


def load_chain(path: Path, groups, pose: Mapping[str, float], forward: str) -> BuiltChain:
    pin = pinocchio_module()
    text = read_urdf(path)
    model = _read(pin, path, groups, pose, forward, text)
    world = pin.SE3(pin.utils.rotate("z", math.pi) if forward == "-x" else np.eye(3), np.zeros(3))
    q = pin.neutral(model)
    q[:7] = pin.SE3ToXYZQUAT(world)
    for name, value in pose.items():
        j = model.getJointId(name)
        if model.joints[j].nq != 1:
            raise UrdfError(f"{path.name}: pose gives one angle for joint {name!r}, which has "
                            f"{model.joints[j].nq} coordinates")
        q[model.joints[j].idx_q] = float(value)
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.computeJointJacobians(model, data, q)

    ids = [[model.getJointId(name) for name in group] for group in groups]
    # the legs: one per ankle joint of the first group
    ankles = ids[0]
    leg_type = [[any(j in model.supports[a] for a in ankles) for j in g] for g in ids]
    c, tilt = _relative_signs(pin, path, model, data, world, groups, ids, leg_type)
    _check_order(path, groups, ids, leg_type, model)

    # planar link of every body: the least number of chain joints between a foot and the body
    segment: dict[int, int] = {}
    for b in range(1, model.njoints):
        best: int | None = None
        for leg, a in enumerate(ankles):
            count = 0
            for gids, legs in zip(ids, leg_type):
                member = gids[leg] if len(gids) == len(ankles) else gids[0]
                is_leg = legs[leg] if len(gids) == len(ankles) else legs[0]
                inside = member in model.supports[b]  # body in the subtree of the joint
                count += (not inside) if is_leg else inside
            best = count if best is None else min(best, count)
        assert best is not None  # the ankles: the chain's first group, never empty (joint_groups)
        segment[b] = best
    ankle_world = data.oMi[ankles[0]].translation.copy()
    return BuiltChain(pin, model, data, q, groups, ids, c, segment, tilt, ankle_world, world, text)


def _relative_signs(pin, path: Path, model, data, world, groups, ids, leg_type) -> tuple[list[list[int]], float]:
    """Per chain joint, the sign of its rotation relative to the planar link (legs mirrored), and the
    largest tilt [rad] of a chain joint's axis from the pitch axis; refuses joints that are not pitch
    joints."""
    c: list[list[int]] = []
    tilt = 0.0
    for group, gids, legs in zip(groups, ids, leg_type):
        signs = []
        for name, j, leg in zip(group, gids, legs):
            if model.joints[j].nv != 1:
                raise UrdfError(f"{path.name}: joint {name!r} is not a revolute joint (it has "
                                f"{model.joints[j].nv} DoF); name a pitch joint")
            col = pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:, model.joints[j].idx_v]
            axis = world.rotation.T @ col[3:]  # in the sagittal frame (x forward, y lateral, z up)
            if np.linalg.norm(col[:3]) > 1e-9 or abs(np.linalg.norm(axis) - 1) > 1e-9:
                raise UrdfError(f"{path.name}: joint {name!r} is not a revolute joint; name a pitch joint")
            if np.linalg.norm(np.cross(axis, [0.0, 1.0, 0.0])) > _AXIS_TOL:
                pitch = _pitch_joints(pin, model, data, world)
                raise UrdfError(
                    f"{path.name}: joint {name!r} rotates about ({axis[0]:.3f}, {axis[1]:.3f}, {axis[2]:.3f}) in the "
                    f"root frame at the reference configuration, not about the pitch axis y; name pitch joints "
                    f"(here: {', '.join(pitch)}) or change the pose of the joints above it"
                )
            tilt = max(tilt, float(np.linalg.norm(np.cross(axis, [0.0, 1.0, 0.0]))))
            signs.append(int(round(axis[1])) * (-1 if leg else 1))
        c.append(signs)
    return c, tilt


def _pitch_joints(pin, model, data, world) -> list[str]:
    out = []
    for j in range(2, model.njoints):
        if model.joints[j].nv != 1:
            continue
        col = pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:, model.joints[j].idx_v]
        if np.linalg.norm(np.cross(world.rotation.T @ col[3:], [0.0, 1.0, 0.0])) <= _AXIS_TOL:
            out.append(model.names[j])
    return out


def _check_order(path, groups, ids, leg_type, model) -> None:
    """Leg joints must go up the tree from the ankle; joints above the legs must go down it."""
    lanes = len(ids[0])
    for k in range(1, len(ids)):
        for lane in range(lanes):
            prev = ids[k - 1][lane if len(ids[k - 1]) == lanes else 0]
            cur = ids[k][lane if len(ids[k]) == lanes else 0]
            prev_leg = leg_type[k - 1][lane if len(ids[k - 1]) == lanes else 0]
            cur_leg = leg_type[k][lane if len(ids[k]) == lanes else 0]
            ok = (cur in model.supports[prev]) if cur_leg else (
                (prev in model.supports[cur]) if not prev_leg else not any(cur in model.supports[a] for a in ids[0]))
            if not ok or (prev_leg is False and cur_leg is True):
                raise UrdfError(
                    f"{path.name}: chain must list joints from the ankle upward, each on the way from the one before "
                    f"to the robot's top; {groups[k]} does not follow {groups[k - 1]}"
                )
        if len(ids[k]) not in (1, lanes):
            raise UrdfError(f"{path.name}: chain entry {groups[k]} lumps {len(ids[k])} joints; give 1 or {lanes} "
                            f"(as many as ankle joints)")


def planar(v3: np.ndarray, built: BuiltChain) -> np.ndarray:
    """Sagittal (x forward, y up) coordinates of a world point, relative to the ankle."""
    local = built.world.rotation.T @ (np.asarray(v3) - built.ankle_world)
    return np.array([local[0], local[2]])


def segment_inertias(built: BuiltChain, n: int):
    pin, model, data = built.pin, built.model, built.data
    total = [pin.Inertia.Zero() for _ in range(n + 1)]
    for b, k in built.segment.items():
        total[min(k, n)] += data.oMi[b].act(model.inertias[b])
    return total


def joint_points(built: BuiltChain) -> tuple[list[np.ndarray], float]:
    """Sagittal position of each chain joint (mean over a group) and the largest spread within a group [m]."""
    points, spread = [], 0.0
    for gids in built.ids:
        pts = [planar(built.data.oMi[j].translation, built) for j in gids]
        mean = np.mean(pts, axis=0)
        spread = max(spread, max(float(np.linalg.norm(p - mean)) for p in pts))
        points.append(mean)
    return points, spread


def sole_extent(built: BuiltChain, path: Path, sole: str, package_dirs) -> tuple[float, float, float]:
    """(x_heel, x_toe, z_sole) of a link's collision geometry, sagittal frame, relative to the ankle [m]."""
    pin, model = built.pin, built.model
    dirs = [str(p) for p in (package_dirs or [])] + [str(p) for p in list(path.resolve().parents)[:6]]
    try:
        if built.xml:  # the text read and checked once (read_urdf), not the file again
            geom = pin.buildGeomFromUrdfString(model, built.xml, pin.GeometryType.COLLISION, package_dirs=dirs)
        else:
            geom = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.COLLISION, package_dirs=dirs)
    except Exception as exc:
        raise UrdfError(f"{path.name}: cannot load the collision geometry ({exc}); give the foot as "
                        "foot=(x_heel, x_toe)") from None
    gdata = pin.GeometryData(geom)
    pin.updateGeometryPlacements(model, built.data, geom, gdata)
    points: list[np.ndarray] = []  # the geometry's points, world frame
    for k, obj in enumerate(geom.geometryObjects):
        if model.frames[obj.parentFrame].name != sole:
            continue
        M = gdata.oMg[k]
        g = obj.geometry
        kind = type(g).__name__
        if hasattr(g, "vertices") and callable(g.vertices):
            local = np.asarray(g.vertices())
        elif kind == "Box":
            h = np.asarray(g.halfSide)
            local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
        elif kind == "Sphere":
            r = g.radius
            local = np.array([[r, 0, 0], [-r, 0, 0], [0, 0, r], [0, 0, -r], [0, r, 0], [0, -r, 0]])
        elif kind == "Cylinder":
            r, h = g.radius, g.halfLength
            ang = np.linspace(0, 2 * np.pi, 73)
            local = np.array([[r * math.cos(a), r * math.sin(a), s * h] for a in ang for s in (-1, 1)])
        else:
            raise UrdfError(f"{path.name}: the collision geometry {kind} of {sole!r} is not supported; "
                            f"give the foot as foot=(x_heel, x_toe)")
        points.extend(M.act(np.asarray(p, float)) for p in local)
    if not points:
        frames = sorted({model.frames[o.parentFrame].name for o in geom.geometryObjects})
        raise UrdfError(f"{path.name}: link {sole!r} has no collision geometry; links with one: {', '.join(frames)}")
    pl = np.array([built.world.rotation.T @ (p - built.ankle_world) for p in points])
    return float(pl[:, 0].min()), float(pl[:, 0].max()), float(pl[:, 2].min())
