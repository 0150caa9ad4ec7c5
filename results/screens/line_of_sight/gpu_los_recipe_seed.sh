#!/usr/bin/env bash
# One self-contained GPU call (run from the repository root, carrying .whl; ~330 s on an H200, ~400 s on an H100),
# run for seeds 1 and 2 of each mode (four H200 calls; gpu/summary.md section 8): does the full ft20 recipe's gain with line_of_sight (checkpoints/ft20/los/pgf_mappo, seed 0:
# 59.9% vs 54.7% on 1000 dev 20x20 episodes) hold for other training seeds? One training a call:
# MODE=los (line_of_sight=true) or MODE=cell (without), training seed SEED (default 1), evaluated on the same dev
# episodes beside the two committed ft20 PGF-MAPPO policies (dev rows pair across calls and cards by starts hash).
set -uo pipefail
source results/screens/line_of_sight/gpu_preamble.sh
S=${SEED:-1} M=${MODE:-los}
case $M in los) X=line_of_sight=true;; cell) X=line_of_sight=false;; *) echo "MODE is los or cell, not $M"; exit 2;; esac
ft ${M}_s$S $S $X
ev dev_recipe_${M}_s$S pgf_ft20 --methods pgf_ft20 los_s0 ${M}_s$S --policy ${M}_s$S=/tmp/run/${M}_s$S \
  --policy pgf_ft20=checkpoints/ft20/pgf_mappo --policy los_s0=checkpoints/ft20/los/pgf_mappo \
  --sizes 20 --layout-set dev --episodes 1000
echo "done at $((SECONDS-T0)) s"
