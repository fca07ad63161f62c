"""
A small survival map
====================

Where, and why, a push is survived: every cell of a grid of push magnitudes and push-point heights is
simulated at the least-effort pose at y_CoM = 0.76 m, for LQR and ATR, and coloured by its outcome (the
colours of :data:`balance_opt.reasons.REASONS`); the black ticks are each row's bisected bounds. A push at
the CoM height (dashed) is the paper's.
"""

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.patches import Patch

from balance_opt import Model, Robot, optimise_pose
from balance_opt.analysis.maps import survival_map
from balance_opt.reasons import REASONS

model = Model(Robot.atlas())
q = optimise_pose(model, 0.76).q
heights = np.array([0.3, 0.5, 0.76, 1.0, 1.2])  # push point above the ankle [m]
pushes = np.linspace(-60.0, 60.0, 41)  # [kg m/s]
maps = [survival_map(model, q, s, axis="height", values=heights, pushes=pushes, workers=0) for s in ("lqr", "atr")]
for m in maps:
    print(f"{m.strategy}: {m.survived.sum()} of {m.survived.size} cells survived, {m.seconds:.1f} s")

# %%
# Each cell's value is its reason's position in the table, so the table's colours map it.

cmap = ListedColormap([r.colour for r in REASONS])
norm = BoundaryNorm(np.arange(len(REASONS) + 1) - 0.5, len(REASONS))
fig, axes = plt.subplots(1, 2, figsize=(8.0, 3.6), sharey=True, layout="constrained")
step = pushes[1] - pushes[0]
for ax, m in zip(axes, maps):
    ax.pcolormesh(np.r_[pushes - step / 2, pushes[-1] + step / 2], np.arange(len(heights) + 1) - 0.5,
                  m.reasons, cmap=cmap, norm=norm)
    for i, (p_plus, p_minus) in enumerate(m.bounds):
        ax.plot([p_plus, p_minus], [i, i], "|k", ms=12)
    ax.axhline(list(heights).index(0.76), color="k", ls="--", lw=0.8)
    ax.set_xlim(pushes[0] - step / 2, pushes[-1] + step / 2)  # a bound beyond the grid is not drawn
    ax.set_title(m.strategy.upper(), fontsize=9)
    ax.set_xlabel("push [kg m/s]")
axes[0].set_yticks(range(len(heights)), [f"{h:g}" for h in heights])
axes[0].set_ylabel("push point height [m]")
used = sorted({int(k) for m in maps for k in np.unique(m.reasons)})
fig.legend(handles=[Patch(color=REASONS[k].colour, label=REASONS[k].label) for k in used],
           loc="outside lower center", ncol=3, fontsize=8)
plt.show()
