"""A sagittal n-link :class:`~balance_opt.model.Robot` from a URDF (Pinocchio, ``pip install balance-opt[urdf]``).

The user names the planar joints from the ankle upward (ankle pitch, knee,
hip pitch, optionally a torso pitch joint), each either one joint or several
joints that move together (the two legs lumped by mirroring:
``("left_knee_joint", "right_knee_joint")``), and a reference configuration of
every other joint (default 0 rad). The other joints are locked there; the feet
(everything below the ankle pitch joints) are fixed to the ground.

What is computed, from the URDF's ``<inertial>`` elements through Pinocchio
(every body's spatial inertia placed in the world at the reference
configuration and summed per planar link, i.e. the composite rigid body of
each link):

* each planar link's mass [kg], its length l_i (joint to joint, in the
  sagittal plane) [m], its CoM offset along (``com``) and perpendicular to
  (``com_perp``, positive toward +x when upright) the joint-to-joint line [m],
  and its inertia about its CoM for rotation about the pitch axis [kg m^2];
* the top link (no distal joint) points from its joint to its CoM
  (``com_perp = 0``); its length only says where the chain's drawing ends:
  the distance to the frame ``top`` along the link when given, else 2 ``com``;
* the map from the model's relative angles to the URDF's joint angles,
  ``q_urdf = zero + direction * theta`` per joint (``direction`` = +-1), with
  ``theta = 0`` where every joint-to-joint line is vertical (the toolkit's
  upright pose), and the joint limits mapped through it;
* the support polygon: the x extent of the sole's collision geometry
  (boxes, spheres, cylinders, meshes) relative to the ankle, or a given
  ``foot = (x_heel, x_toe)``; the Region of Trust is the polygon shrunk by
  ``rot_margin`` [m] at each end.

Sagittal plane: x forward (the root frame's +x, or -x with ``forward="-x"``),
y up (the root frame's +z), the pitch axis is the root frame's y axis. A
positive rotation about +y leans a link toward +x, so the relative rotation of
link k on link k-1 is ``c_k dq_k`` with ``c_k = (axis . e_y)`` for a joint whose
child is the upper link and ``-(axis . e_y)`` for a leg joint (URDF trees hang
from the pelvis: there the child is the lower link).

What is exact and what is not (recorded per robot under ``source:``):

* exact: M(theta), the CoM and the gravity torques Phi(theta) of the planar
  chain equal those of the full Pinocchio model with the other joints locked
  and the (primary) foot fixed (:func:`check_against_pinocchio`; the
  perpendicular CoM offset ``com_perp`` is what makes this exact, since a real
  link's CoM is rarely on its joint-to-joint line);
* not modelled: the feet's mass (they do not move) and the ankle's height
  ``h`` above the sole: the model's CoP is on the ankle-height plane; the CoP on
  the sole is ``xi - h f_x / f_y``, the same at rest, different while
  the GRF has a horizontal part;
* mirroring is exact when the lumped joints coincide in the sagittal plane;
  the largest sagittal distance between them is reported (``mirror_mismatch``).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .model import Link, LinearConstraint, Robot, RobotError

__all__ = ["UrdfError", "robot_from_urdf", "check_against_pinocchio", "urdf_joint_angles", "PinocchioCheck"]

_AXIS_TOL = 1e-3  # |axis x e_y| [rad] above which a joint is not a pitch joint (URDFs round their rpy)


class UrdfError(RobotError):
    """A URDF or a joint selection that cannot be converted; the message says what to change."""


def _pinocchio():
    try:
        import pinocchio
    except ImportError:  # pragma: no cover - exercised where pin is missing
        raise UrdfError(
            "reading a URDF needs Pinocchio: pip install 'balance-opt[urdf]' (the PyPI package 'pin')"
        ) from None
    return pinocchio


def _groups(chain: Sequence[str | Sequence[str]]) -> list[tuple[str, ...]]:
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
class _Built:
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


def _load(path: Path, groups, pose: Mapping[str, float], forward: str) -> _Built:
    pin = _pinocchio()
    if not path.exists():
        raise UrdfError(f"URDF file {str(path)!r} does not exist")
    try:
        model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    except Exception as exc:  # Pinocchio raises plain RuntimeError/ValueError
        raise UrdfError(f"{path}: Pinocchio cannot read this URDF: {str(exc).splitlines()[0] if str(exc) else exc}") from None
    names = list(model.names)
    movable = [n for j, n in enumerate(names) if j > 1]
    for group in groups:
        for name in group:
            if name not in names:
                raise UrdfError(f"{path.name}: no joint {name!r}; its movable joints are: {', '.join(movable)}")
    for name in pose:
        if name not in names or names.index(name) <= 1:
            raise UrdfError(f"{path.name}: pose names {name!r}, not a movable joint; its movable joints are: {', '.join(movable)}")
    flat = [n for g in groups for n in g]
    if len(set(flat)) != len(flat):
        raise UrdfError(f"chain names a joint twice: {flat}")
    if forward not in ("x", "+x", "-x"):
        raise UrdfError(f"forward must be 'x' or '-x' (the root frame's axis that points to the toes), got {forward!r}")
    if sum(inertia.mass for inertia in model.inertias) <= 0:
        raise UrdfError(f"{path.name}: no link has an <inertial> with a mass; the conversion needs the URDF's masses and inertias")

    world = pin.SE3(pin.utils.rotate("z", math.pi) if forward == "-x" else np.eye(3), np.zeros(3))
    q = pin.neutral(model)
    q[:7] = pin.SE3ToXYZQUAT(world)
    for name, value in pose.items():
        j = model.getJointId(name)
        if model.joints[j].nq != 1:
            raise UrdfError(f"{path.name}: pose gives one angle for joint {name!r}, which has {model.joints[j].nq} coordinates")
        q[model.joints[j].idx_q] = float(value)
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.computeJointJacobians(model, data, q)

    ids = [[model.getJointId(name) for name in group] for group in groups]
    # the legs: one per ankle joint of the first group
    ankles = ids[0]
    leg_type = [[any(j in model.supports[a] for a in ankles) for j in g] for g in ids]
    c: list[list[int]] = []
    tilt = 0.0
    for group, gids, legs in zip(groups, ids, leg_type):
        signs = []
        for name, j, leg in zip(group, gids, legs):
            if model.joints[j].nv != 1:
                raise UrdfError(f"{path.name}: joint {name!r} is not a revolute joint (it has {model.joints[j].nv} DoF); "
                                f"name a pitch joint")
            col = pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:, model.joints[j].idx_v]
            axis = world.rotation.T @ col[3:]  # in the sagittal frame (x forward, y lateral, z up)
            if np.linalg.norm(col[:3]) > 1e-9 or abs(np.linalg.norm(axis) - 1) > 1e-9:
                raise UrdfError(f"{path.name}: joint {name!r} is not a revolute joint; name a pitch joint")
            if np.linalg.norm(np.cross(axis, [0.0, 1.0, 0.0])) > _AXIS_TOL:
                pitch = _pitch_joints(pin, model, data, world)
                raise UrdfError(
                    f"{path.name}: joint {name!r} rotates about ({axis[0]:.3f}, {axis[1]:.3f}, {axis[2]:.3f}) in the root frame "
                    f"at the reference configuration, not about the pitch axis y; name pitch joints "
                    f"(here: {', '.join(pitch)}) or change the pose of the joints above it"
                )
            tilt = max(tilt, float(np.linalg.norm(np.cross(axis, [0.0, 1.0, 0.0]))))
            signs.append(int(round(axis[1])) * (-1 if leg else 1))
        c.append(signs)
    _check_order(path, groups, ids, leg_type, model)

    # planar link of every body: the least number of chain joints between a foot and the body
    segment = {}
    for b in range(1, model.njoints):
        best = None
        for leg, a in enumerate(ankles):
            count = 0
            for gids, legs in zip(ids, leg_type):
                member = gids[leg] if len(gids) == len(ankles) else gids[0]
                is_leg = legs[leg] if len(gids) == len(ankles) else legs[0]
                inside = member in model.supports[b]  # body in the subtree of the joint
                count += (not inside) if is_leg else inside
            best = count if best is None else min(best, count)
        segment[b] = best
    ankle_world = data.oMi[ankles[0]].translation.copy()
    return _Built(pin, model, data, q, groups, ids, c, segment, tilt, ankle_world, world)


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


def _planar(v3: np.ndarray, built: _Built) -> np.ndarray:
    """Sagittal (x forward, y up) coordinates of a world point, relative to the ankle."""
    local = built.world.rotation.T @ (np.asarray(v3) - built.ankle_world)
    return np.array([local[0], local[2]])


def _segment_inertias(built: _Built, n: int):
    pin, model, data = built.pin, built.model, built.data
    total = [pin.Inertia.Zero() for _ in range(n + 1)]
    for b, k in built.segment.items():
        total[min(k, n)] += data.oMi[b].act(model.inertias[b])
    return total


def _joint_points(built: _Built) -> tuple[list[np.ndarray], float]:
    """Sagittal position of each chain joint (mean over a group) and the largest spread within a group [m]."""
    points, spread = [], 0.0
    for gids in built.ids:
        pts = [_planar(built.data.oMi[j].translation, built) for j in gids]
        mean = np.mean(pts, axis=0)
        spread = max(spread, max(float(np.linalg.norm(p - mean)) for p in pts))
        points.append(mean)
    return points, spread


def _sole_extent(built: _Built, path: Path, sole: str, package_dirs) -> tuple[float, float, float]:
    """(x_heel, x_toe, z_sole) of a link's collision geometry, sagittal frame, relative to the ankle [m]."""
    pin, model = built.pin, built.model
    dirs = [str(p) for p in (package_dirs or [])] + [str(p) for p in list(path.resolve().parents)[:6]]
    try:
        geom = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.COLLISION, package_dirs=dirs)
    except Exception as exc:
        raise UrdfError(f"{path.name}: cannot load the collision geometry ({exc}); give the foot as foot=(x_heel, x_toe)") from None
    gdata = pin.GeometryData(geom)
    pin.updateGeometryPlacements(model, built.data, geom, gdata)
    points = []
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


def robot_from_urdf(
    path: str | Path,
    chain: Sequence[str | Sequence[str]],
    pose: Mapping[str, float] | None = None,
    *,
    signs: Sequence[int] | None = None,
    name: str | None = None,
    foot: Sequence[float] | None = None,
    sole: str | None = None,
    rot_margin: float | Sequence[float] = 0.01,
    forward: str = "x",
    top: str | None = None,
    names: Sequence[str] | None = None,
    constraints: Sequence[LinearConstraint] = (),
    package_dirs: Sequence[str | Path] | None = None,
    source: Mapping[str, Any] | None = None,
) -> Robot:
    """The planar chain of a URDF humanoid (see the module docstring for the method and its exactness).

    Parameters
    ----------
    path : str or Path
        The URDF file.
    chain : sequence
        The sagittal joints from the ankle upward; each entry a joint name or a
        list of joint names that move together (the legs lumped by mirroring).
    pose : mapping joint name -> angle [rad], optional
        Reference configuration of the locked joints (joints not named: 0 rad).
        Chain joints may be named too: it changes nothing in the result.
    signs : sequence of +-1, optional
        The model's joint signs s_k (``phi_i = sum s_k theta_k``); default: the
        sign that makes ``theta_k`` grow with the URDF angle of the first joint of
        entry k. ``(1, -1, 1)`` gives the paper's meaning for a leg whose pitch
        axes are +y with positive knee flexion.
    name : str, optional
        Robot name (default: the URDF's robot name).
    foot : (x_heel, x_toe), optional
        Support polygon [m] relative to the ankle; else from ``sole``.
    sole : str, optional
        The link whose collision geometry's x extent (at the reference) is the
        support polygon; one of ``foot`` and ``sole`` is required.
    rot_margin : float or (float, float)
        Region of Trust = support polygon shrunk by this much at the heel and the toe [m].
    forward : "x" or "-x"
        The root frame's axis that points to the toes.
    top : str, optional
        A frame (e.g. the head) whose distance along the top link sets its length.
    names : sequence of str, optional
        Link names (default: "link k (above <joint>)", the top one "upper body").
    constraints : sequence of LinearConstraint
        Pose constraints of the model (``coeffs . theta >= min``).
    package_dirs : sequence of paths, optional
        Where ``package://`` mesh paths are found (the URDF's parent folders are tried too).
    source : mapping, optional
        Extra provenance stored with the model (e.g. the package version, the command).

    Raises
    ------
    UrdfError
        A missing joint (the message lists the available ones), a joint that is
        not a pitch joint, a URDF without inertials, a chain out of order.
    """
    path = Path(path)
    groups = _groups(chain)
    pose = dict(pose or {})
    built = _load(path, groups, pose, forward)
    pin, model = built.pin, built.model
    n = len(groups)
    inertias = _segment_inertias(built, n)
    points, spread = _joint_points(built)
    for k in range(1, n + 1):
        if inertias[k].mass <= 0:
            raise UrdfError(f"{path.name}: the planar link above {groups[k - 1]} has no mass; its URDF links need "
                            f"<inertial> elements with a mass")
    if signs is None:
        signs = [c[0] for c in built.c]
    signs = [int(s) for s in signs]
    if names is not None and len(names) != n:
        raise UrdfError(f"names must give {n} link names (one per chain entry), got {list(names)}")
    if len(signs) != n or any(s not in (1, -1) for s in signs):
        raise UrdfError(f"signs must be {n} values of +1 or -1 (one per chain entry), got {list(signs)}")

    links, betas, joint_map = [], [], []
    for i in range(n):
        Y = inertias[i + 1]
        com = _planar(Y.lever, built)
        d = com - points[i]
        if i < n - 1:
            r = points[i + 1] - points[i]
            length = float(np.linalg.norm(r))
            if length <= 1e-9:
                raise UrdfError(f"{path.name}: joints {groups[i]} and {groups[i + 1]} coincide in the sagittal plane; "
                                f"a planar link needs a length > 0")
        else:
            r = d
            length = None
        beta = math.atan2(r[0], r[1])  # from the vertical, positive toward +x
        u = np.array([math.sin(beta), math.cos(beta)])
        w = np.array([math.cos(beta), -math.sin(beta)])
        lc, lp = float(d @ u), float(d @ w)
        if length is None:
            lp = 0.0
            if top is not None:
                fid = model.getFrameId(top)
                if fid >= len(model.frames):
                    raise UrdfError(f"{path.name}: no frame {top!r} for the top of the chain")
                pin.updateFramePlacements(model, built.data)
                length = float((_planar(built.data.oMf[fid].translation, built) - points[i]) @ u)
            if length is None or length < lc:
                length = 2.0 * lc
        pitch = built.world.rotation @ np.array([0.0, 1.0, 0.0])  # the pitch axis in the world
        J = float(pitch @ Y.inertia @ pitch)
        betas.append(beta)
        links.append(dict(mass=float(Y.mass), inertia=J, length=length, com=lc, com_perp=lp))

    lower_upper, entries = [], []
    for i, (group, gids, cs) in enumerate(zip(groups, built.ids, built.c)):
        dbeta = betas[i] - (betas[i - 1] if i else 0.0)
        lo, hi = -math.inf, math.inf
        members = []
        for nm, j, c in zip(group, gids, cs):
            q_ref = float(built.q_ref[model.joints[j].idx_q])
            zero = q_ref - c * dbeta
            direction = c * signs[i]
            a = (model.lowerPositionLimit[model.joints[j].idx_q] - zero) / direction
            b = (model.upperPositionLimit[model.joints[j].idx_q] - zero) / direction
            lo, hi = max(lo, min(a, b)), min(hi, max(a, b))
            members.append({"joint": nm, "zero": round(zero, 12), "direction": direction})
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
            lo, hi = -math.pi, math.pi
        lower_upper.append((float(lo), float(hi)))
        entries.append(members)

    # support polygon and Region of Trust
    ankle_height = None
    if foot is None:
        if sole is None:
            raise UrdfError("give the support polygon: foot=(x_heel, x_toe) [m], or sole=<the foot link with collision geometry>")
        heel, toe, z_sole = _sole_extent(built, path, sole, package_dirs)
        ankle_height = -z_sole
        foot = (heel, toe)
    foot = (round(float(foot[0]), 6), round(float(foot[1]), 6))
    margins = (rot_margin, rot_margin) if np.ndim(rot_margin) == 0 else tuple(rot_margin)
    rot = (round(foot[0] + float(margins[0]), 6), round(foot[1] - float(margins[1]), 6))

    urdf_mass = float(sum(inertia.mass for inertia in model.inertias))
    feet_mass = float(inertias[0].mass)
    urdf_name = ET.parse(path).getroot().get("name") or path.stem
    info: dict[str, Any] = _provenance(path) | dict(source or {})
    info.update({
        "robot": urdf_name,
        "pinocchio": pin.__version__,
        "forward": "-x" if forward == "-x" else "x",
        "joints": entries,
        "joint_map": "q_urdf = zero + direction * theta [rad] for each joint of each link",
        "pose": {k: float(v) for k, v in sorted(pose.items())},
        "pose_note": "joints of the URDF not in the chain are locked at these angles [rad]; those not listed at 0",
        "urdf_mass": round(urdf_mass, 9),
        "feet_mass": round(feet_mass, 9),
        "mirror_mismatch": float(f"{spread:.3e}"),
        "pitch_axis_tilt": float(f"{built.tilt:.3e}"),
        "ankle_height": None if ankle_height is None else round(ankle_height, 6),
        "approximations": [
            f"the feet ({feet_mass:.3f} kg of the URDF's {urdf_mass:.3f} kg) are fixed to the ground and not modelled",
            "the model's CoP is on the plane of the ankle" + (
                f", {ankle_height:.4f} m above the sole" if ankle_height is not None else "")
            + ": the CoP on the sole is xi - h f_x / f_y (equal at rest)",
            f"lumped joints lie up to {spread:.2e} m apart in the sagittal plane (0: mirroring is exact)",
            f"the chain's joint axes are up to {built.tilt:.2e} rad off the pitch axis (0: the chain is exactly planar)",
        ],
    })
    robot = Robot(
        links=tuple(
            Link(sign=signs[i], lower=lower_upper[i][0], upper=lower_upper[i][1], name=names[i] if names else _link_name(groups[i], i, n),
                 **links[i])
            for i in range(n)
        ),
        foot=foot,
        rot=rot,
        gravity=9.81,
        constraints=tuple(constraints),
        name=name or urdf_name,
        source=info,
    )
    return robot


def _provenance(path: Path) -> dict[str, Any]:
    """The URDF's path, relative to its package when it is a file of ``example-robot-data``, and that package's version."""
    resolved = str(path.resolve())
    marker = "/share/example-robot-data/"
    if marker in resolved:
        from importlib.metadata import PackageNotFoundError, version

        try:
            package = f"example-robot-data {version('example-robot-data')}"
        except PackageNotFoundError:
            package = "example-robot-data (version unknown)"
        return {"urdf": "example-robot-data/" + resolved.split(marker, 1)[1], "package": package}
    return {"urdf": str(path)}


def _link_name(group: tuple[str, ...], i: int, n: int) -> str:
    return "upper body" if i == n - 1 else f"link {i + 1} (above {group[0]})"


def urdf_joint_angles(robot: Robot, theta) -> dict[str, float]:
    """The URDF joint angles [rad] of the chain joints for model angles ``theta`` (from ``robot.source``)."""
    theta = np.asarray(theta, float).reshape(robot.n)
    entries = (robot.source or {}).get("joints")
    if not entries or len(entries) != robot.n:
        raise UrdfError(f"robot {robot.name!r} has no URDF joint map in its source")
    return {m["joint"]: float(m["zero"] + m["direction"] * t) for members, t in zip(entries, theta) for m in members}


@dataclass(frozen=True)
class PinocchioCheck:
    """Largest deviations of the planar model from the full Pinocchio model at the sampled angles.

    ``M`` [kg m^2], ``Phi`` [N m], ``com`` [m] (the moving bodies' CoM, feet excluded), and
    ``other_foot`` [m/rad]: the largest velocity of a lumped (mirrored) foot per unit joint rate
    when the primary foot is fixed (0 when mirroring is exact)."""

    M: float
    Phi: float
    com: float
    other_foot: float
    samples: int


def check_against_pinocchio(robot: Robot, path: str | Path, pose: Mapping[str, float] | None = None, *,
                            samples: int = 20, spread: float = 0.5, seed: int = 0) -> PinocchioCheck:
    """Compare M(theta), the CoM and Phi(theta) of ``robot`` with the full URDF model in Pinocchio.

    The reference: the full model (free-flyer root, every joint), the locked joints at
    ``pose``, the chain joints at ``q_urdf(theta)`` (:func:`urdf_joint_angles`), the primary
    foot (child of the first ankle joint) fixed where it is at the reference. With
    ``S = d(base twist, joint rates)/d theta`` from the foot constraint ``J_foot v = 0``,
    ``M_ref = S^T M_full S`` (CRBA) and ``Phi_ref = S^T g_full`` (generalised gravity).
    """
    from .dynamics import Model

    pin = _pinocchio()
    path = Path(path)
    src = robot.source or {}
    pose = dict(src.get("pose", {}) if pose is None else pose)
    forward = src.get("forward", "x")
    entries = src.get("joints")
    if not entries:
        raise UrdfError(f"robot {robot.name!r} has no URDF joint map in its source")
    model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    data = model.createData()
    world = pin.SE3(pin.utils.rotate("z", math.pi) if forward == "-x" else np.eye(3), np.zeros(3))
    ankles = [model.getJointId(m["joint"]) for m in entries[0]]
    a0 = ankles[0]

    def configuration(theta):
        q = pin.neutral(model)
        for name, value in pose.items():
            q[model.joints[model.getJointId(name)].idx_q] = value
        for name, value in urdf_joint_angles(robot, theta).items():
            q[model.joints[model.getJointId(name)].idx_q] = value
        return q

    # the foot's placement at the reference (root at ``world``)
    ref_chain = {m["joint"]: 0.0 for members in entries for m in members}
    q_ref = pin.neutral(model)
    q_ref[:7] = pin.SE3ToXYZQUAT(world)
    for name, value in {**ref_chain, **pose}.items():
        q_ref[model.joints[model.getJointId(name)].idx_q] = value
    pin.forwardKinematics(model, data, q_ref)
    oMfoot = data.oMi[a0].copy()

    sim = Model(robot)
    rng = np.random.default_rng(seed)
    feet = sorted({j for a in ankles for j in model.subtrees[a]})
    dev = dict(M=0.0, Phi=0.0, com=0.0, other_foot=0.0)
    for _k in range(samples):
        theta = rng.uniform(-spread, spread, robot.n)
        q = configuration(theta)
        q[:7] = pin.SE3ToXYZQUAT(pin.SE3.Identity())
        pin.forwardKinematics(model, data, q)
        base = oMfoot * data.oMi[a0].inverse()  # root placement that keeps the foot where it was
        q[:7] = pin.SE3ToXYZQUAT(base)
        pin.computeJointJacobians(model, data, q)
        pin.crba(model, data, q)
        Mf = np.triu(data.M) + np.triu(data.M, 1).T
        g = pin.computeGeneralizedGravity(model, data, q)
        Jf = pin.getJointJacobian(model, data, a0, pin.ReferenceFrame.LOCAL)
        D = np.zeros((model.nv, robot.n))
        for k, members in enumerate(entries):
            for m in members:
                D[model.joints[model.getJointId(m["joint"])].idx_v, k] = m["direction"]
        S = D.copy()
        S[:6] = -np.linalg.solve(Jf[:, :6], Jf[:, 6:] @ D[6:])
        M_ref = S.T @ Mf @ S
        Phi_ref = S.T @ g
        pin.centerOfMass(model, data, q)
        m_all = sum(model.inertias[j].mass for j in range(model.njoints))
        moment = data.com[0] * m_all
        m_feet = 0.0
        for j in feet:
            moment = moment - model.inertias[j].mass * data.oMi[j].act(model.inertias[j].lever)
            m_feet += model.inertias[j].mass
        com_world = moment / (m_all - m_feet)
        local = world.rotation.T @ (com_world - oMfoot.translation)
        com_ref = np.array([local[0], local[2]])
        dev["M"] = max(dev["M"], float(np.max(np.abs(sim.M(theta) - M_ref))))
        dev["Phi"] = max(dev["Phi"], float(np.max(np.abs(sim.Phi(theta) - Phi_ref))))
        dev["com"] = max(dev["com"], float(np.max(np.abs(sim.com(theta) - com_ref))))
        for a in ankles[1:]:
            Jo = pin.getJointJacobian(model, data, a, pin.ReferenceFrame.LOCAL)
            dev["other_foot"] = max(dev["other_foot"], float(np.max(np.abs(Jo @ S))))
    return PinocchioCheck(samples=samples, **dev)
