#!/usr/bin/env bash
# One self-contained GPU call (run from the repository root, carrying .whl; ~500 s on an H200): a second 12M-step
# chunk of the 20x20 fine-tune for PGF-MAPPO with line_of_sight and for Euclidean Guidance, so the two are compared
# at one env-step budget. Both follow train/ft20.sh's second-chunk recipe (FT_FROM, FT_SEED=1): PGF-MAPPO from
# checkpoints/ft20/los/pgf_mappo (+ line_of_sight=true), Euclidean from checkpoints/ft20/euclidean. Then all four
# policies on Table I's 200 episodes of 20x20, then of 15x15 and 10x10, then on the 1000 dev 20x20 episodes, each
# as time allows. LIMIT (default 590) is the call's limit in seconds: Euclidean's time limit is what is left of it
# after PGF-MAPPO's training (at most 200 s; under 170 s it is skipped), and an evaluation starts only with time
# left for it. The training folders come back first, so the policies can be evaluated elsewhere if the call is cut.
# The call needs only checkpoints/ft20/{los/pgf_mappo,euclidean}: move the other policies out of the tree first,
# or the tree and the wheels pass the 64 MiB a call carries. Results: summarize_gpu.py section 9 (extract each
# train_NAME.tgz into gpu/train_NAME/, each evaluation's .tgz into gpu/).
# Ran once (H100, LIMIT=440): both trainings done at 216 s and 368 s, so no evaluation started; Table I 20x20
# for the four policies then took 72 s in a second call on the warm machine (its command is the first ev line).
set -uo pipefail
source results/screens/line_of_sight/gpu_preamble.sh
TL=260 ft los_c2 1 line_of_sight=true init_policy=checkpoints/ft20/los/pgf_mappo
P=(--policy los_s0=checkpoints/ft20/los/pgf_mappo --policy los_c2=/tmp/run/los_c2) M=(los_s0 los_c2)
E=$(($(left) - 25)); [ $E -gt 200 ] && E=200
if [ $E -ge 170 ]; then  # else too little for Euclidean's whole chunk: PGF-MAPPO's rows alone
  TL=$E FT_METHOD=euclidean ft euclid_c2 1 init_policy=checkpoints/ft20/euclidean
  P+=(--policy euclid_ft20=checkpoints/ft20/euclidean --policy euclid_c2=/tmp/run/euclid_c2) M+=(euclid_ft20 euclid_c2)
else echo "Euclidean skipped: $E s left for it"; fi
[ $(left) -gt 100 ] && ev table1_chunk2 los_c2 --methods "${M[@]}" "${P[@]}" --sizes 20 --episodes 200
[ $(left) -gt 120 ] && ev table1_chunk2_15_10 los_c2 --methods "${M[@]}" "${P[@]}" --sizes 15 10 --episodes 200
[ $(left) -gt 110 ] && ev dev_chunk2 los_c2 --methods "${M[@]}" "${P[@]}" --sizes 20 --layout-set dev --episodes 1000
echo "done at $((SECONDS-T0)) s"
