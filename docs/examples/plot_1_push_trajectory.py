"""
Simulate a push and plot the trajectory
=======================================

The paper's Fig. 5 in a few lines: Atlas stands at its least-effort pose at a CoM height of
0.76 m, is pushed forward with 40 kg m/s at its CoM, and recovers (or not) under each built-in
strategy. The default LQR law alone wants a CoP beyond the toe edge of the Region of Trust and
fails at once; ATR, UTR and MNP hold the CoP on that edge until the default law's CoP is back
inside, then switch back.
"""

import matplotlib.pyplot as plt

from balance_opt import Model, Robot, Settings, Simulator, optimise_pose

model = Model(Robot.atlas())
pose = optimise_pose(model, 0.76)  # least steady-state effort (Eq. 15) at y_CoM = 0.76 m
print("pose q [rad]:", pose.q.round(4))

settings = Settings(horizon=2.5)  # [s] after the push; the default RK4 step dt = 1 ms
trajectories = {name: Simulator(model, pose.q, name, settings).trajectory(40.0)
                for name in ("lqr", "atr", "utr", "mnp")}
for name, tr in trajectories.items():
    o = tr.outcome
    print(f"{name:4s} {o.reason:14s} last switch {o.last_switch_s} s, peak CoP {o.peak_cop:.3f} m")

# %%
# The ankle torque and the CoP over time. A failed run (LQR, at once: its CoP right after the push lies
# beyond the toe edge) is drawn up to its failure (a cross) and, faint, for 0.3 s beyond it: what the
# model would do next, although the run has failed. The shaded band is the Region of Trust.

colors = {"lqr": "tab:blue", "atr": "tab:orange", "utr": "tab:green", "mnp": "tab:red"}
fig, (ax_tau, ax_cop) = plt.subplots(2, 1, sharex=True, figsize=(6.4, 5.6), layout="constrained")
for name, tr in trajectories.items():
    o, c = tr.outcome, colors[name]
    if o.t_fail is None:
        ax_tau.plot(tr.t, tr.tau[:, 0], color=c, label=f"{name.upper()} ({o.reason})")
        ax_cop.plot(tr.t, tr.cop, color=c)
        continue
    k = int(round(o.t_fail / settings.dt))  # the sample of the failure
    beyond = slice(k, k + int(0.3 / settings.dt))
    ax_tau.plot(tr.t[: k + 1], tr.tau[: k + 1, 0], color=c, label=f"{name.upper()} (fails: {o.reason})")
    for ax, y in ((ax_tau, tr.tau[:, 0]), (ax_cop, tr.cop)):
        ax.plot(tr.t[beyond], y[beyond], color=c, alpha=0.35, lw=0.8)
        ax.plot(tr.t[k], y[k], "x", color="red", ms=8)
lo, hi = model.robot.rot
ax_cop.axhspan(lo, hi, color="0.9", zorder=0)
ax_tau.set_ylabel("ankle torque tau_1 [N m]")
ax_cop.set_ylabel("CoP x [m]")
ax_cop.set_xlabel("time after the push [s]")
ax_tau.legend(fontsize=8)
ax_cop.set_xlim(0, 1.5)
plt.show()
