#!/bin/bash
# Box 0.75, part 3: roundabout seed 1 (same code and inputs as run.sh); resumes from its checkpoint when run again
cd /work/wt-c4
export OMP_WAIT_POLICY=PASSIVE OMP_NUM_THREADS=1 PYTHONPATH=/work/wt-c4
R=/work/box075-probe
echo "=== $(date) start part 3"
.venv/bin/python stages/train.py --scenario roundabout --method taec --params $R/params_box0.75_seed1.yaml --data $R/seed1 >> $R/train_roundabout_seed1.log 2>&1
echo "=== $(date) part 3 rc $?"
