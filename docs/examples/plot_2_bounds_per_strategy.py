"""
The bounds of every strategy at a least-effort pose
===================================================

The largest pushes toward the toes (p+) and the heel (p-) that Atlas survives at its least-effort pose
at y_CoM = 0.76 m, under each built-in strategy and, for ATR, on the joint-locked one-link model too
(the paper's Fig. 7a). Each bound records what limits it: the failure of the first failing push just
beyond it (the markers, in the style of the study figures).
"""

import matplotlib.pyplot as plt
import numpy as np

from balance_opt import BoundSearch, Model, Robot, optimise_pose, perturbation_bounds
from balance_opt.reasons import label, marker

model = Model(Robot.atlas())
q = optimise_pose(model, 0.76).q
search = BoundSearch(tol=0.05)  # [kg m/s]; the default 0.01 takes a few more bisection steps

cases = [("lqr", False), ("atr", False), ("utr", False), ("mnp", False), ("atr", True)]
bounds = {}
for strategy, locked in cases:
    name = strategy.upper() + (" (locked)" if locked else "")
    bounds[name] = b = perturbation_bounds(model, q, strategy, search, locked=locked)
    print(f"{name:13s} p+ = {b.p_plus:6.2f} kg m/s ({b.limit_plus.reason}), "
          f"p- = {b.p_minus:6.2f} kg m/s ({b.limit_minus.reason}), {b.simulations} simulations")

# %%
# The bounds as bars, with the reason that limits each side.

fig, ax = plt.subplots(figsize=(7.2, 3.8), layout="constrained")
y = np.arange(len(bounds))
names = list(bounds)
ax.barh(y, [b.p_plus for b in bounds.values()], color="tab:blue", alpha=0.6, label="p+")
ax.barh(y, [b.p_minus for b in bounds.values()], color="tab:orange", alpha=0.6, label="p-")
seen = set()
for i, b in enumerate(bounds.values()):
    for value, limit in ((b.p_plus, b.limit_plus), (b.p_minus, b.limit_minus)):
        ax.plot(value, i, marker(limit.reason), color="k", ls="none",
                label=None if limit.reason in seen else label(limit.reason))
        seen.add(limit.reason)
ax.axvline(0, color="k", lw=0.8)
ax.set_yticks(y, names)
ax.set_xlabel("push at the CoM [kg m/s]")
fig.legend(fontsize=8, loc="outside right center")
plt.show()
