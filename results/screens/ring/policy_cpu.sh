#!/usr/bin/env bash
# The committed chunk-2 policy of PGF-MAPPO + line_of_sight (trained with dfa; not retrained) with allocator=ring
# (3 m) at evaluation, on the 200 dev 20x20 starts of seed 11 (its dfa run is
# ../line_of_sight/anatomy_cpu/pgf_mappo_chunk2_los_20_dev_s11_e200.json, the same starts, reproduced on this
# machine type by the earlier sessions) and of seed 12 (both allocators). 2-core CPU, ~5 min a run.
set -euo pipefail
D=results/screens/ring
run() {  # name seed anatomy-args...
  local name=$1 seed=$2; shift 2
  python -m pgf_mjx.anatomy --method pgf_mappo --checkpoints checkpoints/chunk2/los "$@" --size 20 --episodes 200 \
    --layout-set dev --seed $seed --out $D/${name}_20_dev_s${seed}_e200.json > $D/${name}_s$seed.txt 2>&1
}
ring3="--pgf allocator=ring --pgf ring_radius=3.0"
run los_c2_ring3 11 $ring3
run los_c2 12
run los_c2_ring3 12 $ring3
