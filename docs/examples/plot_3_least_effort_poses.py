"""
Least-effort poses and their torques
====================================

The pose that holds Atlas at rest with the least steady-state effort Phi(q)^T Phi(q) (the paper's
Eq. 15) at each CoM height from 0.56 to 0.96 m, found by IPOPT from a few seeded starts, drawn as stick
figures, with the torques that hold each pose at rest. The lower the CoM, the deeper the knees bend and
the larger the knee and hip torques, down to about 0.63 m; below it the least-effort pose changes branch:
the shank stands upright on its joint limit (theta_1 = 0) and the torso bends far forward.
"""

import matplotlib.pyplot as plt
import numpy as np

from balance_opt import Model, Robot, optimise_pose

model = Model(Robot.atlas())
heights = np.round(np.arange(0.56, 0.97, 0.05), 2)  # y_CoM [m]
poses = [optimise_pose(model, y, starts=4) for y in heights]
for y, pose in zip(heights, poses):
    print(f"y_CoM = {y:.2f} m: q = {np.round(pose.q, 3)} rad, effort {pose.effort:8.0f} N^2 m^2, {pose.status}")

# %%
# Stick figures (the foot and its Region of Trust in red) and the steady torques tau = Phi(q).

fig, (ax_pose, ax_tau) = plt.subplots(1, 2, figsize=(8.0, 3.8), layout="constrained", width_ratios=(1, 1.3))
colors = plt.cm.viridis(np.linspace(0, 0.9, len(heights)))
for y, pose, c in zip(heights, poses, colors):
    joints = model.joint_positions(pose.q)  # ankle, knee, hip, top of the torso [m]
    ax_pose.plot(joints[:, 0], joints[:, 1], "-o", color=c, ms=3, lw=1.5)
    x_com, y_com = model.com(pose.q)
    ax_pose.plot(x_com, y_com, "x", color=c)
heel, toe = model.robot.foot
ax_pose.plot([heel, toe], [0, 0], "k-", lw=3)
ax_pose.plot(model.robot.rot, [0, 0], "r-", lw=3)
ax_pose.set_aspect("equal")
ax_pose.set_xlabel("x [m]")
ax_pose.set_ylabel("y [m]")
ax_pose.set_title("least-effort poses (x: the CoM)", fontsize=9)

tau = np.array([model.steady_torque(pose.q) for pose in poses])
for i, link in enumerate(model.robot.links):
    ax_tau.plot(heights, tau[:, i], "-o", ms=3, label=f"tau_{i + 1} ({link.name})")
ax_tau.set_xlabel("CoM height y_CoM [m]")
ax_tau.set_ylabel("steady torque Phi(q) [N m]")
ax_tau.legend(fontsize=8)
plt.show()
