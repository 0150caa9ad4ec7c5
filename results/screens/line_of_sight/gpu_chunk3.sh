#!/usr/bin/env bash
# One self-contained GPU call (run from the repository root, carrying .whl): the rest of chunk 2's evaluations
# and a third 12M-step chunk of the 20x20 fine-tune for PGF-MAPPO + line_of_sight. Needs the four policies
# checkpoints/ft20/{los/pgf_mappo,euclidean} (chunk 1) and checkpoints/chunk2/{los/pgf_mappo,euclidean} (chunk 2,
# gpu_chunk2.sh's train_los_c2 and train_euclid_c2); move the other checkpoints out of the tree first, and leave
# the wheel of mujoco_studio (not imported here) out of .whl, or the call passes the 64 MiB it carries.
#   1. the four policies on the 1000 dev 20x20 episodes (dev_chunk2);
#   2. chunk 3: train/ft20.sh's recipe with FT_SEED=2 from chunk 2's PGF-MAPPO policy (train_los_c3);
#   3. chunk 3 beside chunks 2 on Table I 20x20 (table1_chunk3) and beside chunk 2 on the dev episodes (dev_chunk3);
#   4. the five policies on Table I 15x15 and 10x10 (table1_chunk2_15_10).
# LIMIT (default 590) is the call's limit in seconds; each step starts only with time left for it.
# Ran once, on an H100, LIMIT=575 (528 s): every step; the chunk-3 policy file did not reach the repository.
# Results: summarize_gpu.py, section 10 (extract train_NAME.tgz into gpu/train_NAME/, each evaluation's .tgz into gpu/).
set -uo pipefail
source results/screens/line_of_sight/gpu_preamble.sh
C2=checkpoints/chunk2
P=(--policy los_s0=checkpoints/ft20/los/pgf_mappo --policy los_c2=$C2/los/pgf_mappo
   --policy euclid_ft20=checkpoints/ft20/euclidean --policy euclid_c2=$C2/euclidean)
M=(los_s0 los_c2 euclid_ft20 euclid_c2)
DEV=(--sizes 20 --layout-set dev --episodes 1000)
[ $(left) -gt 120 ] && ev dev_chunk2 los_c2 --methods "${M[@]}" "${P[@]}" "${DEV[@]}"
if [ $(left) -gt 300 ]; then
  TL=$(($(left) - 60)); [ $TL -gt 260 ] && TL=260
  TL=$TL ft los_c3 2 line_of_sight=true init_policy=$C2/los/pgf_mappo
  P+=(--policy los_c3=/tmp/run/los_c3) M+=(los_c3)
  [ $(left) -gt 60 ] && ev table1_chunk3 los_c3 --methods los_c2 los_c3 euclid_c2 "${P[@]}" --sizes 20 --episodes 200
  [ $(left) -gt 60 ] && ev dev_chunk3 los_c3 --methods los_c2 los_c3 "${P[@]}" "${DEV[@]}"
fi
[ $(left) -gt 100 ] && ev table1_chunk2_15_10 los_c2 --methods "${M[@]}" "${P[@]}" --sizes 15 10 --episodes 200
echo "done at $((SECONDS-T0)) s"
