#!/usr/bin/env bash
# Dev screen, 2-core CPU: does an evaluation-time search setting let the chunk-2 PGF-MAPPO + line_of_sight
# policy find the 20x20 target more often (never seen is every fine-tune's largest failure class, README
# "Failure anatomy")? The policy is not retrained; only the PGF layer's search switches change. Declared before
# it ran: a setting is a lead only at paired McNemar p < 0.05 against `base` on these 200 episodes, and a lead
# is confirmed on --seed 12 (400 episodes) before anything else uses it. Dev layouts only (not Table I).
#   bash results/screens/search_switches/run_cpu.sh     # ~25 min on 2 cores
set -euo pipefail
P=checkpoints/chunk2/los/pgf_mappo
OUT=results/screens/search_switches/dev_cpu_s11
python -m pgf_mjx.evaluate --methods base mem30 mem120 stale08 observed \
  --policy base=$P --policy mem30=$P --policy mem120=$P --policy stale08=$P --policy observed=$P \
  --switch mem30:search_memory=30 --switch mem120:search_memory=120 --switch stale08:stale_confidence=0.8 \
  --switch observed:frontier_map=observed \
  --sizes 20 --layout-set dev --episodes 200 --seed 11 --out $OUT
python -m pgf_mjx.evaluate --paired $OUT --reference base
# Ran although the rule above did not call for it (mem30 +7.5 points, p = 0.115 on seed 11): mem30 against base on
# other starts, seed 12, 400 episodes (~16 min). Exploratory, reported whatever it shows.
OUT12=results/screens/search_switches/dev_cpu_s12
python -m pgf_mjx.evaluate --methods base mem30 --policy base=$P --policy mem30=$P --switch mem30:search_memory=30 \
  --sizes 20 --layout-set dev --episodes 400 --seed 12 --out $OUT12
python -m pgf_mjx.evaluate --paired $OUT12 --reference base
