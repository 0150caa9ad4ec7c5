#!/usr/bin/env bash
# What-if, not an evaluation: the best 20x20 policy (chunk 2 of PGF-MAPPO + line_of_sight) on the 200 dev 20x20
# starts of ../line_of_sight/anatomy_cpu/ (seed 11), against evaders that perceive pursuers at 3 m and at 2 m
# instead of the frozen evader's 4 m (twice R_fov). How much of the gap to 70%, and of the never-seen failures,
# is the evader's perception advantage? Run from the repository root on the 2-core CPU (one process at a time).
set -euo pipefail
D=results/screens/evader_range
for m in 3 2 4; do  # 4: the frozen evader again, as the same code reproduces it
  python -m pgf_mjx.anatomy --method pgf_mappo --checkpoints checkpoints/chunk2/los --size 20 \
    --episodes 200 --layout-set dev --seed 11 --evader-range $m --out $D/pgf_mappo_chunk2_los_20_dev_s11_e200_range$m.json \
    > $D/pgf_mappo_chunk2_los_range$m.txt 2>&1
done
# PID (Rule) on the same starts at the same three ranges: does the learned policy's margin over the rule survive a
# weaker evader?
for m in 4 3 2; do
  python -m pgf_mjx.anatomy --method pid --size 20 --episodes 200 --layout-set dev --seed 11 --evader-range $m \
    --out $D/pid_20_dev_s11_e200_range$m.json > $D/pid_range$m.txt 2>&1
done
# Euclidean's chunk 2 (the equal-budget baseline) at the same three ranges: do the two fine-tunes separate against a
# weaker evader?
for m in 4 3 2; do
  python -m pgf_mjx.anatomy --method euclidean --checkpoints checkpoints/chunk2 --size 20 --episodes 200 --layout-set dev \
    --seed 11 --evader-range $m --out $D/euclidean_chunk2_20_dev_s11_e200_range$m.json > $D/euclidean_chunk2_range$m.txt 2>&1
done
