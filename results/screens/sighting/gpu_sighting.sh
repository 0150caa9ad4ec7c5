#!/usr/bin/env bash
# One self-contained GPU call (run from the repository root, carrying .whl): the second 20x20 chunk of PGF-MAPPO +
# line_of_sight (train/ft20.sh's second-chunk recipe: FT_SEED=1, 12,582,912 steps from checkpoints/ft20/los) with one
# reward term beyond the paper switched on, once per variant, then the variants beside the committed chunk 2
# (checkpoints/chunk2/los: the same recipe without the terms) on the 1000 dev 20x20 episodes and on Table I 20x20,
# both without GPU autotuning (the evaluation's default).
#   sight: sighting=1000  (a team bonus each time the team acquires the target: half an ordinary capture)
#   expo:  exposure=-2    (per step and pursuer the evader perceives unseen: as much again as the time penalty)
# Weights chosen before any run. The rule, declared before it ran: a variant is a lead only at paired p < 0.05
# against the committed chunk 2 on the dev episodes; Table I rows are reported whatever they show.
# Needs checkpoints/ft20/los and checkpoints/chunk2/los and no other checkpoint in the tree:
#   bash results/screens/gpu_carry.sh out checkpoints/ft20/los checkpoints/chunk2/los
# LIMIT (default 590) is the call's limit in seconds; each step starts only with time left for it. TL (default 250) is
# each training's --time-limit. EXTRA="NAME=FOLDER ..." adds policies to both evaluations.
# Call 1 (H100, 568 s): both variants, TL=250; sight stopped for the time limit at 48 of 96 updates (its first
# segment, with the compilation, counted in the trainer's estimate; fixed since): its folder is gpu/train_sight_half.
# Call 2 (H100, 350 s): VARIANTS="sight:sighting=1000" TL=330 EXTRA="sight_half=results/screens/sighting/gpu/train_sight_half".
# Call 3 (H200, 537 s): LIMIT=585 VARIANTS="sight_s2@2:sighting=1000 redraw:" TL=260: sighting at another training
# seed, and the committed chunk 2's own command again (seed 1, no term), for the spread of one recipe between trainings.
set -uo pipefail
source results/screens/line_of_sight/gpu_preamble.sh
VARIANTS=${VARIANTS:-"sight:sighting=1000 expo:exposure=-2"}
P=(--policy los_c2=checkpoints/chunk2/los/pgf_mappo) M=(los_c2)
for e in ${EXTRA:-}; do P+=(--policy $e); M+=(${e%%=*}); done
for v in $VARIANTS; do
  name=${v%%:*}; ov=${v#*:}; seed=1  # NAME[@SEED]:KEY=VALUE[,KEY=VALUE...]; SEED is the training seed (default 1)
  case $name in *@*) seed=${name#*@}; name=${name%@*};; esac
  if [ $(left) -gt 300 ]; then
    TL=${TL:-250} ft $name $seed line_of_sight=true init_policy=checkpoints/ft20/los/pgf_mappo ${ov//,/ }
    [ -f /tmp/run/$name/policy.msgpack ] && { P+=(--policy $name=/tmp/run/$name); M+=($name); }
  fi
done
[ $(left) -gt 80 ] && ev dev_sighting los_c2 --methods "${M[@]}" "${P[@]}" --sizes 20 --layout-set dev --episodes 1000
[ $(left) -gt 50 ] && ev table1_sighting los_c2 --methods "${M[@]}" "${P[@]}" --sizes 20 --episodes 200
echo "done at $((SECONDS-T0)) s"
