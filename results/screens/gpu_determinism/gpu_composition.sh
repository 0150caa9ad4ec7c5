#!/usr/bin/env bash
# One self-contained GPU call (run from the repository root, carrying .whl; ~4 min): do a command's other methods
# move the episodes of its first row? The same policy (chunk-2 PGF-MAPPO + line_of_sight) on the same 1000 dev
# starts of 20x20 gave `f078de3b` beside Euclidean's chunk 2 (`gpu/machine_check/new_dev`) and `637c4872` beside
# itself with ring switches (`gpu/machine_check/ring_cmd_dev_los`), both on one H200. first_row.py sets up every
# method of a variant as `evaluate` does and runs only the first; it sets the XLA flags before anything else, so
# the variants differ only in their methods. Two variants run at a time (each process may hold 45% of the card).
# Ran once on an H100 (README.md here, "Today's machines"): before the memory fraction was set, A and C ran out of
# GPU memory; B, E, J and K all gave `f078de3b`. The other methods do not move a row; what did was the flags
# (`evaluate --switch` started JAX before setting them).
# Needs checkpoints/chunk2 and no other checkpoint:
#   bash results/screens/gpu_carry.sh out checkpoints/chunk2
set -uo pipefail
source results/screens/line_of_sight/gpu_preamble.sh
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.45
L=checkpoints/chunk2/los/pgf_mappo E=checkpoints/chunk2/euclidean
R="--switch X:allocator=ring --switch X:ring_radius=3.0"
v() { python3 results/screens/gpu_determinism/first_row.py "$@" 2>$OUT/stderr_$1.log | tail -1 | tee -a $OUT/first_rows.jsonl; }
( v A --policy los_c2=$L --policy euclid_c2=$E los_c2 euclid_c2
  v C --policy los_c2=$L los_c2
  v J --policy los_c2=$L --policy euclid_c2=$E ${R//X/euclid_c2} los_c2 euclid_c2 ) &
( v B --policy los_c2=$L --policy los_c2_ring3=$L ${R//X/los_c2_ring3} los_c2 los_c2_ring3
  v E --policy los_c2=$L --policy los_c2b=$L los_c2 los_c2b
  v K --policy los_c2=$L --policy los_c2b=$L --switch los_c2b:suppression=False los_c2 los_c2b ) &
wait
echo "done at $((SECONDS-T0)) s"
python3 -c "
import json
print('| variant | methods | first row | SR | episodes digest |'); print('|---|---|---|---|---|')
for l in open('$OUT/first_rows.jsonl'):
    r = json.loads(l); print(f\"| {r['variant']} | {' '.join(r['methods'])} | {r['method']} | {r['sr']:.3f} | {r['episodes_digest']} |\")
"
