# Fig. 5's claim: at y_CoM = 0.76 m the paper says ATR and UTR recover the 45 kg m/s push. In this model
# (the paper's stated choices) their bounds are 44.2 and 40.7 kg m/s. Each study of this suite changes ONE
# modelling choice the paper does not state and records the bounds and the 45 kg m/s outcome (peak ankle
# torque, last switch) of every strategy.  `balance-opt study studies/beyond/fig5_claim.yaml`
suite: fig5_claim
description: Which unstated modelling choices, alone, make ATR and UTR survive 45 kg m/s at y_CoM = 0.76 m
studies:
  - fig5_claim/lqr_weights.yaml
  - fig5_claim/com_x.yaml
  - fig5_claim/push_model.yaml
  - fig5_claim/gravity.yaml
  - fig5_claim/rot_edge.yaml
out: results/beyond/fig5_claim
