#!/bin/bash
# Box 0.75, second part: intersection seed 2 and roundabout seed 0 at once (same code and inputs as run.sh)
cd /work/wt-c4
export OMP_WAIT_POLICY=PASSIVE OMP_NUM_THREADS=1 PYTHONPATH=/work/wt-c4
R=/work/box075-probe
echo "=== $(date) start part 2"
.venv/bin/python stages/train.py --scenario intersection --method taec --params $R/params_box0.75_seed2.yaml --data $R/seed2 > $R/train_intersection_seed2.log 2>&1 &
.venv/bin/python stages/train.py --scenario roundabout --method taec --params $R/params_box0.75_seed0.yaml --data $R/seed0 > $R/train_roundabout_seed0.log 2>&1 &
wait
echo "=== $(date) part 2 done"
