#!/bin/bash
# T20_z10 with latent_box 1.5 (the campaign's is 1.0), 2k iterations, seeds 0 then 1; code: /work/wt-c4 (e50e067)
cd /work/wt-c4
for k in 0 1; do
  echo "=== $(date) seed $k"
  OMP_WAIT_POLICY=PASSIVE OMP_NUM_THREADS=1 PYTHONPATH=/work/wt-c4 .venv/bin/python stages/ablation.py --horizon 20 --latent 10 --params /work/t20box-probe/params_box1.5_seed$k.yaml --data /work/t20box-probe/seed$k
  echo "=== $(date) seed $k rc $?"
done
