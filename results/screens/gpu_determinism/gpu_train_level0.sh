#!/usr/bin/env bash
# One self-contained GPU call (run from the repository root, carrying .whl; ~350 s on an H100): the training half of
# gpu_level0.sh, which the device budget cut off before its hash table: three short trainings (16 updates,
# 2,097,152 env steps) from chunk 2's PGF-MAPPO + line_of_sight policy, the same seed and command, two without GPU
# autotuning (--xla_gpu_autotune_level=0, the evaluation's default) and one at XLA's level 4 (the trainer's default,
# xla_flags.set_defaults(autotune=True)). Is training deterministic at level 0, and what does level 0 cost it?
# Needs checkpoints/chunk2/los/pgf_mappo and no other checkpoint in the tree:
#   bash results/screens/gpu_carry.sh out checkpoints/chunk2/los/pgf_mappo
# Ran once (one H100, 325 s; gpu/train_level0.txt): level 0 wrote the same policy twice at ~39k env-steps/s, level 4
# another at ~81k. That run's tar kept the resume/ and tb/ folders and came back too large; they are excluded now.
set -uo pipefail
source results/screens/line_of_sight/gpu_preamble.sh
tr() {  # name xla-flags
  XLA_FLAGS="$2" python3 train/mjx_train.py --preset table1 --method pgf_mappo train_arena=20 train_layout_seed=1000 \
    init_policy=checkpoints/chunk2/los/pgf_mappo line_of_sight=true seed=3 first_stage=4 stage_steps=0,0,0,0,2097152 \
    --run-dir /tmp/tr/$1 > /tmp/tr/$1.log 2>&1
  echo "train $1 rc=$? at $((SECONDS-T0)) s"; cp /tmp/tr/$1.log /tmp/tr/$1/train.log; rm -f /tmp/tr/$1/policy.msgpack.tmp
  (cd /tmp/tr && sha1sum */policy.msgpack > hashes.txt; tar czf $OUT/train_level0.tgz --exclude='*.msgpack' --exclude=resume --exclude=tb .)
}
mkdir -p /tmp/tr
tr level0_1 "--xla_gpu_autotune_level=0"
tr level0_2 "--xla_gpu_autotune_level=0"
tr level4 "--xla_gpu_autotune_level=4"
python3 results/screens/gpu_determinism/train_table.py /tmp/tr  # (was an inline copy of this script when it ran)
echo "done at $((SECONDS-T0)) s"
