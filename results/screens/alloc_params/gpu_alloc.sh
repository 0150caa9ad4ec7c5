#!/usr/bin/env bash
# One self-contained GPU call (run from the repository root, carrying .whl): the allocation's own settings at
# evaluation, one at a time, under the committed chunk-2 policy of PGF-MAPPO + line_of_sight (trained with the
# defaults; not retrained), on the 1000 dev episodes of 20x20 without GPU autotuning. Each half runs the default
# row first in its process. Rule declared before it ran: a lead only at paired p < 0.05 against the default row,
# and then only once confirmed on another 1000 dev starts (--seed 1); 8 settings at 0.05 leave ~0.4 false leads.
# Needs checkpoints/chunk2 and no other checkpoint:   bash results/screens/gpu_carry.sh out checkpoints/chunk2
set -uo pipefail
source results/screens/line_of_sight/gpu_preamble.sh
SETTINGS_A="greedy:allocator=greedy nosup:suppression=false wangle0:w_angle=0.0 wangle6:w_angle=6.0"
SETTINGS_B="k12:n_candidates=12 lock3:lock_radius=3.0 gain05:min_gain=0.5 gainr3:gain_radius=3.0"
source results/screens/alloc_params/settings_row.sh
settings_row dev_a 0 $SETTINGS_A
[ "$(left)" -gt 200 ] && settings_row dev_b 0 $SETTINGS_B
echo "done at $((SECONDS-T0)) s"
