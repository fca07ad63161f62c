"""A sagittal n-link :class:`~balance_opt.robot.model.Robot` from a URDF (Pinocchio, ``pip install balance-opt[urdf]``).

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
  and the (primary) foot fixed (:func:`balance_opt.urdf.check.check_against_pinocchio`; the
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
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from balance_opt.errors import UrdfError
from balance_opt.robot.model import LinearConstraint, Link, Robot
from balance_opt.urdf.read import (
    BuiltChain,
    joint_groups,
    joint_points,
    load_chain,
    planar,
    segment_inertias,
    sole_extent,
)

__all__ = ["robot_from_urdf", "urdf_joint_angles"]

def _planar_links(built: BuiltChain, path: Path, groups, inertias, points, top: str | None):
    """Per planar link: mass [kg], pitch inertia [kg m^2], length [m], CoM along and across the link [m];
    and the link's direction beta [rad] from the vertical (positive toward +x) at the reference."""
    pin, model = built.pin, built.model
    n = len(groups)
    links, betas = [], []
    for i in range(n):
        Y = inertias[i + 1]
        com = planar(Y.lever, built)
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
                length = float((planar(built.data.oMf[fid].translation, built) - points[i]) @ u)
            if length is None or length < lc:
                length = 2.0 * lc
        pitch = built.world.rotation @ np.array([0.0, 1.0, 0.0])  # the pitch axis in the world
        J = float(pitch @ Y.inertia @ pitch)
        betas.append(beta)
        links.append(dict(mass=float(Y.mass), inertia=J, length=length, com=lc, com_perp=lp))
    return links, betas


def _joint_ranges(built: BuiltChain, groups, betas, signs) -> tuple[list[tuple[float, float]], list[list[dict]]]:
    """Per model joint, the (lower, upper) range [rad] that keeps every lumped URDF joint in its limits,
    and the map q_urdf = zero + direction * theta of each member."""
    model = built.model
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
    return lower_upper, entries


def _support(built: BuiltChain, path: Path, foot, sole, rot_margin,
             package_dirs) -> tuple[tuple[float, float], tuple[float, float], float | None]:
    """The support polygon and the Region of Trust (x_heel, x_toe) [m] relative to the ankle, and the
    ankle's height [m] above the sole when it was measured from the sole's geometry (else None)."""
    ankle_height: float | None = None
    if foot is None:
        if sole is None:
            raise UrdfError("give the support polygon: foot=(x_heel, x_toe) [m], "
                            "or sole=<the foot link with collision geometry>")
        heel, toe, z_sole = sole_extent(built, path, sole, package_dirs)
        ankle_height = -z_sole
        foot = (heel, toe)
    foot = (round(float(foot[0]), 6), round(float(foot[1]), 6))
    margins = (rot_margin, rot_margin) if np.ndim(rot_margin) == 0 else tuple(rot_margin)
    rot = (round(foot[0] + float(margins[0]), 6), round(foot[1] - float(margins[1]), 6))
    return foot, rot, ankle_height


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
    groups = joint_groups(chain)
    pose = dict(pose or {})
    built = load_chain(path, groups, pose, forward)
    pin, model = built.pin, built.model
    n = len(groups)
    inertias = segment_inertias(built, n)
    points, spread = joint_points(built)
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

    links, betas = _planar_links(built, path, groups, inertias, points, top)
    lower_upper, entries = _joint_ranges(built, groups, betas, signs)

    # support polygon and Region of Trust
    foot, rot, ankle_height = _support(built, path, foot, sole, rot_margin, package_dirs)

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
            f"the feet ({feet_mass:.3f} kg of the URDF's {urdf_mass:.3f} kg) are fixed to the ground and not "
            "modelled",
            "the model's CoP is on the plane of the ankle" + (
                f", {ankle_height:.4f} m above the sole" if ankle_height is not None else "")
            + ": the CoP on the sole is xi - h f_x / f_y (equal at rest)",
            f"lumped joints lie up to {spread:.2e} m apart in the sagittal plane (0: mirroring is exact)",
            f"the chain's joint axes are up to {built.tilt:.2e} rad off the pitch axis (0: the chain is exactly "
            "planar)",
        ],
    })
    robot = Robot(
        links=tuple(
            Link(sign=signs[i], lower=lower_upper[i][0], upper=lower_upper[i][1],
                 name=names[i] if names else _link_name(groups[i], i, n), **links[i])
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
    """The URDF's path, relative to its package when it is a file of ``example-robot-data``, and that
    package's version."""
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
