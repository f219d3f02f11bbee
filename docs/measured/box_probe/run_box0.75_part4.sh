#!/bin/bash
# Box 0.75, part 4: roundabout seed 2, then highway seed 0 (same code and inputs as run.sh); resumes from its checkpoints when run again
cd /work/wt-c4
export OMP_WAIT_POLICY=PASSIVE OMP_NUM_THREADS=1 PYTHONPATH=/work/wt-c4
R=/work/box075-probe
echo "=== $(date) start part 4"
.venv/bin/python stages/train.py --scenario roundabout --method taec --params $R/params_box0.75_seed2.yaml --data $R/seed2 >> $R/train_roundabout_seed2.log 2>&1
echo "=== $(date) part 4 roundabout seed 2 rc $?"
.venv/bin/python stages/train.py --scenario highway --method taec --params $R/params_box0.75_seed0.yaml --data $R/seed0 >> $R/train_highway_seed0.log 2>&1
echo "=== $(date) part 4 rc $?"
