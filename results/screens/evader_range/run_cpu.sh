#!/usr/bin/env bash
# What-if, not an evaluation: the best 20x20 policy (chunk 2 of PGF-MAPPO + line_of_sight), PID (Rule) and
# Euclidean's chunk 2 (the equal-budget baseline) on the 200 dev 20x20 starts of ../line_of_sight/anatomy_cpu/
# (seed 11), against evaders that perceive pursuers at 4 m (the frozen evader, as the same code reproduces it),
# 3 m and 2 m (= R_fov). How much of the gap to 70%, and of the never-seen failures, is the evader's perception
# advantage? Run from the repository root on the 2-core CPU (one process at a time, ~38 min), then
# `python results/screens/evader_range/summarize.py` for the paired counts of README.md here.
set -euo pipefail
D=results/screens/evader_range
what_if() {  # name anatomy-args...: one anatomy run per evader range
  local name=$1; shift
  for m in 4 3 2; do
    python -m pgf_mjx.anatomy "$@" --size 20 --episodes 200 --layout-set dev --seed 11 --evader-range $m \
      --out $D/${name}_20_dev_s11_e200_range$m.json > $D/${name}_range$m.txt 2>&1
  done
}
what_if pgf_mappo_chunk2_los --method pgf_mappo --checkpoints checkpoints/chunk2/los
what_if pid --method pid
what_if euclidean_chunk2 --method euclidean --checkpoints checkpoints/chunk2
