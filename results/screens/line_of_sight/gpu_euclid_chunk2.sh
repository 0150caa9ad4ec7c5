#!/usr/bin/env bash
# One self-contained GPU call (run from the repository root, carrying .whl and runs/los_c2, gpu_los_chunks.sh's
# CHUNK=2 run folder; ~350 s on an H200): the same second 12M-step chunk for Euclidean Guidance, so that the two
# are compared at one env-step budget (train/ft20.sh with FT_FROM=checkpoints/ft20 FT_SEED=1: from
# checkpoints/ft20/euclidean, seed 1), then both chunk-2 policies beside their chunk-1 policies on Table I's 200
# episodes of 20x20, 15x15 and 10x10 and on the 1000 dev 20x20 episodes.
set -uo pipefail
source results/screens/line_of_sight/gpu_preamble.sh
FT_METHOD=euclidean ft euclid_c2 1 init_policy=checkpoints/ft20/euclidean
P=(--policy euclid_ft20=checkpoints/ft20/euclidean --policy euclid_c2=/tmp/run/euclid_c2
   --policy los_s0=checkpoints/ft20/los/pgf_mappo --policy los_c2=runs/los_c2)
ev table1_euclid_c2 euclid_c2 --methods euclid_ft20 euclid_c2 los_s0 los_c2 "${P[@]}" --sizes 20 15 10 --episodes 200
ev dev_euclid_c2 euclid_c2 --methods euclid_ft20 euclid_c2 los_c2 "${P[@]}" --sizes 20 --layout-set dev --episodes 1000
echo "done at $((SECONDS-T0)) s"
