#!/usr/bin/env bash
# One self-contained GPU call (run from the repository root, carrying .whl; ~200 s on an H100): gpu_level0.sh's DEV=1
# block alone. The four 20x20 fine-tune policies (chunk 1 and chunk 2 of PGF-MAPPO + line_of_sight and of
# Euclidean) on the 1000 dev 20x20 episodes without GPU autotuning, the evaluation's default, so the dev rows of
# ../line_of_sight/gpu/summary.md (autotuned processes) get a reproducible draw beside them.
# Needs checkpoints/ft20/{los/pgf_mappo,euclidean} and checkpoints/chunk2 and no other checkpoint in the tree:
#   bash results/screens/gpu_carry.sh out checkpoints/ft20/los checkpoints/ft20/euclidean checkpoints/chunk2
set -uo pipefail
source results/screens/line_of_sight/gpu_preamble.sh
C2=checkpoints/chunk2
ev dev_level0 los_c2 --methods los_s0 los_c2 euclid_ft20 euclid_c2 --policy los_s0=checkpoints/ft20/los/pgf_mappo \
  --policy los_c2=$C2/los/pgf_mappo --policy euclid_ft20=checkpoints/ft20/euclidean --policy euclid_c2=$C2/euclidean \
  --sizes 20 --layout-set dev --episodes 1000
echo "done at $((SECONDS-T0)) s"
