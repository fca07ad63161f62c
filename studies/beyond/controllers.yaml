# The balance controllers the field runs beside the paper's switching laws, on the same robots, pushes and
# criteria (the CoP test counting for every law): LQR, ATR, UTR and MNP on the LQR default law, and the QP, capture-point (DCM) and hip/CMP
# controllers (each also under ATR/UTR/MNP: a strategy composes with any controller), at least-effort
# poses, for impulses and 20 ms pulses at the CoM, with and without a 10 % mass and CoM error of the
# plant and a 5 ms delay.   balance-opt study studies/beyond/controllers.yaml   (about 12 min on 2 cores, 8 with
# its simulation libraries already compiled)
suite: controllers
description: Switching laws against the QP, DCM and hip/CMP balance controllers, with pushes, model error and delay.
studies: [controllers/atlas.yaml, controllers/talos.yaml, controllers/human.yaml]
out: results/beyond/controllers
