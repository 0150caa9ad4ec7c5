#!/usr/bin/env bash
# One self-contained GPU call, after gpu_alloc.sh (whose min_gain 0.5 and gain_radius 3 were far lower): the
# informative frontier the other way, min_gain 0.9 / 0.95 and gain_radius 1.5, under the same chunk-2 policy on the
# same 1000 dev episodes (--seed 0), and the same settings plus suppression=false on another 1000 dev starts
# (--seed 1), each half with the default row first in its process. Rule declared before it ran: a setting leads
# only at paired p < 0.05 on seed 0 and again, the same way, on seed 1. (suppression=false already missed it on
# seed 0, p = 0.084: its seed-1 row is for the record only.)
# Needs checkpoints/chunk2 and no other checkpoint:   bash results/screens/gpu_carry.sh out checkpoints/chunk2
set -uo pipefail
source results/screens/line_of_sight/gpu_preamble.sh
source results/screens/alloc_params/settings_row.sh
NEW="gain09:min_gain=0.9 gain095:min_gain=0.95 gainr15:gain_radius=1.5"
settings_row dev_gain_s0 0 $NEW
[ "$(left)" -gt 200 ] && settings_row dev_gain_s1 1 $NEW nosup:suppression=false
echo "done at $((SECONDS-T0)) s"
