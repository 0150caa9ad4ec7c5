#!/usr/bin/env bash
# One self-contained GPU call (run from the repository root, carrying .whl): the herding allocator (allocator=ring)
# at evaluation on the 1000 dev episodes of 20x20 without GPU autotuning (the evaluation's default): the committed
# chunk-2 policies of PGF-MAPPO + line_of_sight and of Euclidean (trained with dfa; not retrained) and PID (Rule),
# each with the default allocator and with ring at radius 3 m, then, while the call has time, 4 m. Rule declared
# before it ran: a lead only at paired p < 0.05 against the same controller with dfa (summarize.py pairs them).
# Needs checkpoints/chunk2 and no other checkpoint:   bash results/screens/gpu_carry.sh out checkpoints/chunk2
set -uo pipefail
source results/screens/line_of_sight/gpu_preamble.sh
C2=checkpoints/chunk2
DEV="--sizes 20 --layout-set dev --episodes 1000"
LOS="--policy los_c2=$C2/los/pgf_mappo --policy los_c2_ring3=$C2/los/pgf_mappo --policy los_c2_ring4=$C2/los/pgf_mappo"
EUC="--policy euclid_c2=$C2/euclidean --policy euclid_c2_ring3=$C2/euclidean --policy euclid_c2_ring4=$C2/euclidean"
ring() { echo "--switch $1:allocator=ring --switch $1:ring_radius=$2"; }
ev dev_los los_c2 --methods los_c2 los_c2_ring3 $LOS $(ring los_c2_ring3 3.0) $DEV
ev dev_euclid euclid_c2 --methods euclid_c2 euclid_c2_ring3 $EUC $(ring euclid_c2_ring3 3.0) $DEV
ev dev_pid_dfa pid --methods pid $DEV
ev dev_pid_ring3 pid --methods pid $(ring pid 3.0) $DEV
[ "$(left)" -gt 200 ] && ev dev_ring4 los_c2_ring4 --methods los_c2_ring4 euclid_c2_ring4 $LOS $EUC \
  $(ring los_c2_ring4 4.0) $(ring euclid_c2_ring4 4.0) $DEV
[ "$(left)" -gt 90 ] && ev dev_pid_ring4 pid --methods pid $(ring pid 4.0) $DEV
echo "done at $((SECONDS-T0)) s"
