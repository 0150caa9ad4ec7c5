#!/usr/bin/env bash
# One self-contained GPU call (run from the repository root, carrying .whl; ~500 s on an H200): a second 12M-step
# chunk of the 20x20 fine-tune for PGF-MAPPO with line_of_sight and for Euclidean Guidance, so the two are compared
# at one env-step budget. Both follow train/ft20.sh's second-chunk recipe (FT_FROM, FT_SEED=1): PGF-MAPPO from
# checkpoints/ft20/los/pgf_mappo (+ line_of_sight=true), Euclidean from checkpoints/ft20/euclidean. Then all four
# policies on Table I's 200 episodes of 20x20, 15x15 and 10x10, and, if time is left, on the 1000 dev 20x20
# episodes. The training folders come back first, so the policies can be evaluated elsewhere if the call is cut.
set -uo pipefail
source results/screens/line_of_sight/gpu_preamble.sh
TL=260 ft los_c2 1 line_of_sight=true init_policy=checkpoints/ft20/los/pgf_mappo
TL=200 FT_METHOD=euclidean ft euclid_c2 1 init_policy=checkpoints/ft20/euclidean
P=(--policy los_s0=checkpoints/ft20/los/pgf_mappo --policy los_c2=/tmp/run/los_c2
   --policy euclid_ft20=checkpoints/ft20/euclidean --policy euclid_c2=/tmp/run/euclid_c2)
M=(los_s0 los_c2 euclid_ft20 euclid_c2)
ev table1_chunk2 los_c2 --methods "${M[@]}" "${P[@]}" --sizes 20 15 10 --episodes 200
if [ $((SECONDS-T0)) -lt 480 ]; then
  ev dev_chunk2 los_c2 --methods "${M[@]}" "${P[@]}" --sizes 20 --layout-set dev --episodes 1000
fi
echo "done at $((SECONDS-T0)) s"
