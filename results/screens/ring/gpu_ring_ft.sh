#!/usr/bin/env bash
# One self-contained GPU call (run from the repository root, carrying .whl): the second 20x20 chunk of PGF-MAPPO +
# line_of_sight (train/ft20.sh's second-chunk recipe: seed 1, 12,582,912 steps from checkpoints/ft20/los, as the
# committed checkpoints/chunk2/los) trained on the herding allocator (allocator=ring, ring_radius 3 m, the default),
# then beside the committed chunk 2 on the 1000 dev 20x20 episodes without GPU autotuning, with the allocator each
# was trained on. Rule declared before it ran: a lead only at paired p < 0.05 against the committed chunk 2; one
# training is one draw of a recipe whose draws spread by 5 points (../sighting/).
# Needs checkpoints/ft20/los and checkpoints/chunk2/los and no other checkpoint in the tree:
#   bash results/screens/gpu_carry.sh out checkpoints/ft20/los checkpoints/chunk2/los
set -uo pipefail
source results/screens/line_of_sight/gpu_preamble.sh
TL=${TL:-270} ft ring 1 line_of_sight=true init_policy=checkpoints/ft20/los/pgf_mappo allocator=ring
P=(--policy los_c2=checkpoints/chunk2/los/pgf_mappo) M=(los_c2)
[ -f /tmp/run/ring/policy.msgpack ] && { P+=(--policy ring_ft=/tmp/run/ring); M+=(ring_ft); }
[ $(left) -gt 80 ] && ev dev_ring_ft los_c2 --methods "${M[@]}" "${P[@]}" --sizes 20 --layout-set dev --episodes 1000
echo "done at $((SECONDS-T0)) s"
