#!/usr/bin/env bash
# One self-contained GPU call (run from the repository root, carrying .whl; ~300 s on an H100), after gpu_autotune.sh
# showed that autotuning changes episodes from one process to the next: with the evaluation's new default
# (pgf_mjx/xla_flags.py: --xla_gpu_autotune_level=0),
#   1. gpu_autotune.sh's Table I 20x20 evaluation again (three policies), for whether another machine plays the
#      same episodes as autotune0_* there (table1_level0);
#   2. three short trainings (16 updates, 2,097,152 env steps) from chunk 2's PGF-MAPPO policy: two without
#      autotuning (the evaluation's default) and one with autotuning as XLA ships it (level 4); a hash of each final policy
#      and its speed (each training's summary line goes to $OUT/progress.log as it ends). DEV=1 adds the four policies on the 1000 dev 20x20 episodes (dev_level0, ~150 s more).
# Ran once, on a fresh H100, cut at 372 s by the session's device time: table1_level0 (README.md here), and
# level0_1 / level4 ended (116 s / 98 s per process); the hash table was never printed and level0_2 did not end.
# Needs checkpoints/ft20/{los/pgf_mappo,euclidean} and checkpoints/chunk2/{los/pgf_mappo,euclidean}, and no other
# checkpoint in the tree: bash results/screens/gpu_carry.sh out checkpoints/ft20/los checkpoints/ft20/euclidean checkpoints/chunk2
set -uo pipefail
source results/screens/line_of_sight/gpu_preamble.sh
C2=checkpoints/chunk2
P=(--policy los_s0=checkpoints/ft20/los/pgf_mappo --policy los_c2=$C2/los/pgf_mappo
   --policy euclid_ft20=checkpoints/ft20/euclidean --policy euclid_c2=$C2/euclidean)
ev table1_level0 los_c2 --methods los_s0 los_c2 euclid_c2 "${P[@]}" --sizes 20 --episodes 200
[ "${DEV:-0}" = 1 ] && ev dev_level0 los_c2 --methods los_s0 los_c2 euclid_ft20 euclid_c2 "${P[@]}" --sizes 20 --layout-set dev --episodes 1000
tr() {  # name xla-flags
  XLA_FLAGS="$2" python3 train/mjx_train.py --preset table1 --method pgf_mappo train_arena=20 train_layout_seed=1000 \
    init_policy=$C2/los/pgf_mappo line_of_sight=true seed=3 first_stage=4 stage_steps=0,0,0,0,2097152 \
    --run-dir /tmp/tr/$1 > /tmp/tr/$1.log 2>&1
  echo "train $1 rc=$? at $((SECONDS-T0)) s"; cp /tmp/tr/$1.log /tmp/tr/$1/train.log; rm -f /tmp/tr/$1/policy.msgpack.tmp
  { echo "== $1 $(sha1sum /tmp/tr/$1/policy.msgpack | cut -c1-12)"; tail -1 /tmp/tr/$1.log; } >> $OUT/progress.log
}
mkdir -p /tmp/tr
tr level0_1 "--xla_gpu_autotune_level=0"  # the trainer's own default is XLA's level 4 (xla_flags.set_defaults)
tr level4 "--xla_gpu_autotune_level=4"
tr level0_2 "--xla_gpu_autotune_level=0"
(cd /tmp/tr && sha1sum */policy.msgpack > hashes.txt; tar czf $OUT/train_level0.tgz --exclude=policy.msgpack --exclude='*.msgpack' . )
python3 results/screens/gpu_determinism/train_table.py /tmp/tr  # (was an inline copy of this script when it ran)
echo "done at $((SECONDS-T0)) s"
