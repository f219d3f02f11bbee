#!/bin/bash
# The squash probe: campaign-c4's intersection TaEc-RL with vae.latent_squash: tanh and nothing else
# (code: /work/wt-squash, branch squash-probe = e50e067 + the option). VAE T10_z5 once, then seeds 0 and 1 at once.
cd /work/wt-squash
export OMP_WAIT_POLICY=PASSIVE OMP_NUM_THREADS=1 PYTHONPATH=/work/wt-squash
R=/work/squash-probe
echo "=== $(date) vae"
[ -f $R/shared/vae/T10_z5/model.pt ] || .venv/bin/python stages/vae.py --horizon 10 --latent 5 --params $R/params_squash_seed0.yaml --data $R/shared > $R/vae.log 2>&1
echo "=== $(date) vae rc $?"
for k in 0 1; do
  .venv/bin/python stages/train.py --scenario intersection --method taec --params $R/params_squash_seed$k.yaml --data $R/seed$k > $R/train_seed$k.log 2>&1 &
done
wait
echo "=== $(date) runs done"
