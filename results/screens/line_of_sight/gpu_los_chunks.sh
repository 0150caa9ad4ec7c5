#!/usr/bin/env bash
# One self-contained GPU call (run from the repository root, carrying .whl, and for CHUNK > 2 the previous chunk's
# run folder; ~400 s on an H200): one more 12M-step chunk of the line-of-sight 20x20 fine-tune, train/ft20.sh's
# "second chunk" recipe (FT_FROM, FT_SEED = chunk - 1) with line_of_sight=true. Chunk 1 is the committed
# checkpoints/ft20/los/pgf_mappo (from checkpoints/pgf_mappo, seed 0); CHUNK=2 starts from it, CHUNK=3 from
# FROM (chunk 2's carried run folder), and so on. The new policy is evaluated beside chunk 1 (and FROM) on the
# 1000 dev 20x20 episodes and on Table I's 200 episodes of 20x20, 15x15 and 10x10.
set -uo pipefail
source results/screens/line_of_sight/gpu_preamble.sh
C=${CHUNK:-2} L1=checkpoints/ft20/los/pgf_mappo
FROM=${FROM:-$L1}
N=los_c$C P=(--policy los_s0=$L1 --policy $N=/tmp/run/$N) M=(los_s0 $N)
if [ "$FROM" != "$L1" ]; then P+=(--policy los_c$((C - 1))=$FROM); M=(los_s0 los_c$((C - 1)) $N); fi
ft $N $((C - 1)) line_of_sight=true init_policy=$FROM
ev dev_$N los_s0 --methods "${M[@]}" "${P[@]}" --sizes 20 --layout-set dev --episodes 1000
ev table1_$N los_s0 --methods "${M[@]}" "${P[@]}" --sizes 20 15 10 --episodes 200
echo "done at $((SECONDS-T0)) s"
