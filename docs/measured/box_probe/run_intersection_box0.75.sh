#!/bin/bash
# Box 0.75 probe: campaign-c4's intersection TaEc-RL with methods.latent_box 0.75 and nothing else
# (code: /work/wt-c4 = e50e067, campaign-c4's runner; its shared library and VAE). Seeds 0 and 1 at once.
cd /work/wt-c4
export OMP_WAIT_POLICY=PASSIVE OMP_NUM_THREADS=1 PYTHONPATH=/work/wt-c4
R=/work/box075-probe
echo "=== $(date) start"
for k in 0 1; do
  .venv/bin/python stages/train.py --scenario intersection --method taec --params $R/params_box0.75_seed$k.yaml --data $R/seed$k > $R/train_seed$k.log 2>&1 &
done
wait
echo "=== $(date) runs done"
