"""Reference outcomes and bounds from the code before the limits (run with the old package on PYTHONPATH):

    git archive 2bdca75 balance_opt | tar -x -C /tmp/old   # the code just before the limits
    PYTHONPATH=/tmp/old python tests/data/make_limits_off_reference.py tests/data/limits_off_reference.json
"""
import json, sys
import numpy as np
import balance_opt
from balance_opt import Model, Robot
from balance_opt.sim.simulator import Simulator
from balance_opt.options import Settings, Criteria
from balance_opt.bounds.search import bounds_of
print(balance_opt.__file__, file=sys.stderr)
model = Model(Robot.atlas())
poses = {"sse_076": [0.3546, 1.2473, 1.6096], "crouch": [0.5, 1.4, 1.5]}
out = {"poses": poses, "outcomes": {}, "bounds": {}}
for pname, q in poses.items():
    for strat in ("lqr", "atr", "utr", "mnp"):
        for hold in (None, 0.004):
            s = Settings(horizon=2.0, control_period=hold)
            sim = Simulator(model, q, strat, s, Criteria())
            key = f"{pname}/{strat}/{hold}"
            out["outcomes"][key] = [o.to_dict() for o in sim.outcomes([-30.0, -10.0, 5.0, 20.0, 40.0])]
        sim = Simulator(model, q, strat, Settings(), Criteria())
        for method in ("fast", "reference"):
            b = bounds_of(sim, tol=0.01, method=method)
            out["bounds"][f"{pname}/{strat}/{method}"] = [repr(b.p_plus), repr(b.p_minus),
                                                          b.limit_plus.reason, b.limit_minus.reason,
                                                          b.limit_plus.t_fail, b.limit_minus.t_fail]
# the joint-locked lump and impulses at a height of the chain (PointPushSimulator)
from balance_opt.sim.perturbations import PointPushSimulator
out["locked"], out["point"] = {}, {}
for pname, q in poses.items():
    for strat in ("lqr", "atr", "utr"):
        sim = Simulator(model, q, strat, Settings(horizon=2.0), Criteria(), locked=True)
        out["locked"][f"{pname}/{strat}"] = [o.to_dict() for o in sim.outcomes([-10.0, 5.0, 20.0])]
        sim = PointPushSimulator(model, q, strat, Settings(horizon=2.0), Criteria(), height=1.0)
        out["point"][f"{pname}/{strat}"] = [o.to_dict() for o in sim.outcomes([-10.0, 5.0, 20.0])]
json.dump(out, open(sys.argv[1], "w"), indent=1)
