"""
A strategy of your own
======================

A strategy says how to adapt the default torques while their CoP is outside the Region of Trust; the
switching itself is shared. This one moves the ankle and the hip torque by the same amount so that the
CoP sits on the violated edge. ``adapt`` gets a :class:`~balance_opt.sim.strategies.Situation` of CasADi
symbols, including the CoP condition ``cop_row @ tau = cop_rhs``, and returns the torques; its expression
is compiled into the closed loop like the built-in laws.
"""

import casadi as ca
import matplotlib.pyplot as plt

from balance_opt import BoundSearch, Model, Robot, Simulator, Strategy, optimise_pose, perturbation_bounds


class AnkleHip(Strategy):
    """Move tau_1 and tau_n by the same amount so that the CoP sits on the violated edge."""

    name = "ankle_hip"  # how tables and figures call it

    def adapt(self, s):
        d = ca.DM.zeros(s.n, 1)
        d[0] = d[-1] = 1.0  # the direction in which the torques change
        a = s.cop_row  # CoP on the edge  <=>  a @ tau = cop_rhs
        step = (s.cop_rhs - a @ s.tau_default) / (a @ d)
        return s.tau_default + step * d  # continuous: step = 0 when the default CoP is on the edge


model = Model(Robot.atlas())
q = optimise_pose(model, 0.76).q
for strategy in ("atr", "mnp", AnkleHip()):
    b = perturbation_bounds(model, q, strategy, BoundSearch(tol=0.05))
    print(f"{b.strategy:9s} p+ = {b.p_plus:6.2f} kg m/s ({b.limit_plus.reason}), "
          f"p- = {b.p_minus:6.2f} kg m/s ({b.limit_minus.reason})")

# %%
# The torques of one push of 40 kg m/s under ATR and under the new strategy: ATR changes only the
# ankle torque, ``ankle_hip`` the ankle and the hip torque alike.

fig, axes = plt.subplots(1, 2, figsize=(8.0, 3.4), sharey=True, layout="constrained")
for ax, strategy in zip(axes, ("atr", AnkleHip())):
    tr = Simulator(model, q, strategy).trajectory(40.0)
    for i, style in enumerate(("-", "--", ":")):
        ax.plot(tr.t, tr.tau[:, i], style, label=f"tau_{i + 1}")
    ax.set_xlim(0, 1.0)
    ax.set_title(f"{tr.strategy} ({tr.outcome.reason})", fontsize=9)
    ax.set_xlabel("time after the push [s]")
axes[0].set_ylabel("torque [N m]")
axes[0].legend(fontsize=8)
plt.show()
