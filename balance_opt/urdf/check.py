"""The planar model of a URDF robot checked against the full model in Pinocchio.

:func:`check_against_pinocchio` samples joint angles and compares the planar chain's mass
matrix, gravity torques and CoM (from :func:`balance_opt.urdf.convert.robot_from_urdf`) with those of
the full URDF model with one foot fixed: an independent route to the conversion's exactness.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from balance_opt.dynamics.model import Model
from balance_opt.errors import UrdfError
from balance_opt.robot.model import Robot
from balance_opt.urdf.convert import urdf_joint_angles
from balance_opt.urdf.read import pinocchio_module

__all__ = ["PinocchioCheck", "check_against_pinocchio"]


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
    pin = pinocchio_module()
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
