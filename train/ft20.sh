#!/usr/bin/env bash
# Fine-tune the committed Table I policies on 20x20 dense dev layouts (seeds 1000-1063, disjoint
# from `evaluate --layout-set dev`'s 0-49 and from the evaluation seeds), stage 5 only, 12M env
# steps each (96 updates of the table1 preset), one after another.
#
#   train/ft20.sh RUN_ROOT [METHOD ...]     # default: pgf_mappo euclidean vanilla_mappo mappo_rnd
#   FT_FROM=RUNS_OF_CHUNK_1 FT_SEED=1 train/ft20.sh RUN_ROOT [METHOD ...]   # a second chunk of 12M
#   FT_STEPS=4e6 ...                                # a chunk of another length (the same for every method)
#   FT_EXTRA="layer.line_of_sight=true" ...         # more KEY=VALUE overrides, space-separated, for every run
#
# Starts from FT_FROM/METHOD (default checkpoints/METHOD) with seed FT_SEED (default 0, the seed of
# the first chunk; a second chunk takes another so that it plays other episodes); each run folder
# is RUN_ROOT/METHOD. Evaluate with `python -m pgf_mjx.evaluate --checkpoints RUN_ROOT
# --methods pid METHOD ... --out DIR` (docs/training.md).
set -euo pipefail
exec "$(dirname "$0")/table1.sh" "${@:?usage: train/ft20.sh RUN_ROOT [METHOD ...]}" -- env.arena_size=20 \
  env.layout_seed=1000 "init_policy=${FT_FROM:-checkpoints}/{method}" "seed=${FT_SEED:-0}" first_stage=4 \
  "stage_steps=0,0,0,0,${FT_STEPS:-12e6}" ${FT_EXTRA:-}
