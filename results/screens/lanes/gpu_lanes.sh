#!/usr/bin/env bash
# One self-contained GPU call (run from the repository root, carrying .whl): the sweep allocator (allocator=lanes)
# at evaluation on the 1000 dev episodes of 20x20 without GPU autotuning (the evaluation's default): PID (Rule), then
# the committed chunk-2 policies of PGF-MAPPO + line_of_sight and of Euclidean (trained with dfa; not retrained),
# each beside itself with the default allocator in the same process. Rule declared before it ran: a lead only at
# paired p < 0.05 against the same controller with dfa (PID against results/screens/ring/gpu/dev_pid_dfa, the same
# command without the switch; summarize.py pairs them).
# Needs checkpoints/chunk2 and no other checkpoint:   bash results/screens/gpu_carry.sh out checkpoints/chunk2
set -uo pipefail
source results/screens/line_of_sight/gpu_preamble.sh
C2=checkpoints/chunk2
DEV="--sizes 20 --layout-set dev --episodes 1000"
ev dev_pid_lanes pid --methods pid --switch pid:allocator=lanes $DEV
ev dev_los los_c2 --methods los_c2 los_c2_lanes --policy los_c2=$C2/los/pgf_mappo --policy los_c2_lanes=$C2/los/pgf_mappo \
  --switch los_c2_lanes:allocator=lanes $DEV
[ "$(left)" -gt 150 ] && ev dev_euclid euclid_c2 --methods euclid_c2 euclid_c2_lanes --policy euclid_c2=$C2/euclidean \
  --policy euclid_c2_lanes=$C2/euclidean --switch euclid_c2_lanes:allocator=lanes $DEV
echo "done at $((SECONDS-T0)) s"
