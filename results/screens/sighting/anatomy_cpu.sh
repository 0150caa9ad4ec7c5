#!/usr/bin/env bash
# The failure split of the five trainings of gpu_sighting.sh on the 200 dev 20x20 starts (seed 11) of
# ../line_of_sight/anatomy_cpu/, where the committed chunk 2 (checkpoints/chunk2/los) gave 109 / 24 / 67
# (captured / seen and lost / never seen). 2-core CPU, one process at a time (~4.5 min a policy). Needs the policy
# folders gpu/train_NAME (gpu_sighting.sh's trainings; their policy.msgpack files are not committed). A policy
# whose JSON exists is skipped: delete anatomy_cpu/ to run all again.
set -euo pipefail
D=results/screens/sighting
mkdir -p $D/anatomy_cpu
for n in sight_half sight expo sight_s2 redraw; do
  [ -f $D/anatomy_cpu/${n}_20_dev_s11.json ] && continue
  python -m pgf_mjx.anatomy --method $n --policy $n=$D/gpu/train_$n --size 20 --episodes 200 --layout-set dev \
    --seed 11 --out $D/anatomy_cpu/${n}_20_dev_s11.json > $D/anatomy_cpu/$n.txt 2>&1
done
