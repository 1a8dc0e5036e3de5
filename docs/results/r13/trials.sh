#!/bin/bash
# Round 13 trials on seed 0 of collision+offroad+stuck, one change each against the twelfth round's
# recipe, otherwise the matrix's command, from a frozen worktree at 08c674d:
#   yaw1:     --loss-weight yaw_change=1 (the new yaw change term)
#   alpha10:  --loss-weight reward_alpha=10 (a graded reward target instead of TNT's one-hot 0.01 m^2)
# Waits for the matrix's seed-1 pair.
until grep -q matrix-done /work/main/runs/matrix.log; do sleep 30; done
rm -rf /work/main/runs/train/collision-s1 /work/main/runs/train/collision+offroad-s1  # the markers that skipped them
cd /work/wt-y
export PYTHONPATH=/work/wt-y
one() {
  name=$1; extra=$2; dir=/work/main/runs/trial/$name; resume=
  [ -f $dir/finished ] && return 0
  [ -f $dir/last.pt ] && resume="--resume $dir/last.pt"
  /work/main/.venv/bin/conplan train --variant collision+offroad+stuck --seed 0 --data ind,trafficjams \
    --epochs 8 --threads 1 --samples-cache /work/main/runs/train/samples --out $dir --quiet \
    --closed-loop ind:val:30,trafficjams:val:30 --closed-loop-every-epochs 2 --closed-loop-workers 1 \
    --loss-weight end_heading=1 --loss-weight $extra $resume > /work/main/runs/log-trial-$name.txt 2>&1
}
export -f one
printf '%s\n' "yaw1 yaw_change=1" "alpha10 reward_alpha=10" | xargs -P2 -L1 bash -c 'one $0 $1'
echo trial-done
