#!/usr/bin/env bash
# Screen of the herding allocator (`allocator="ring"`: the team's goals on a circle around one focus, closing a
# region from several sides) with PID (Rule) on the 200 dev starts of 20x20 of seeds 11 and 12 (then 13 and 14 for 3 m), against the
# default Directional Frontier Allocation on the same starts. The rule, declared before it ran: a setting is a lead
# only at paired p < 0.05 against dfa. Run from the repository root on the 2-core CPU (one process at a time,
# ~3 min a run), then `python results/screens/ring/summarize.py`.
set -euo pipefail
D=results/screens/ring
run() {  # name seed anatomy-args...
  local name=$1 seed=$2; shift 2
  python -m pgf_mjx.anatomy "$@" --size 20 --episodes 200 --layout-set dev --seed $seed \
    --out $D/${name}_20_dev_s${seed}_e200.json > $D/${name}_s$seed.txt 2>&1
}
for seed in 11 12; do
  run pid_dfa $seed --method pid
  run pid_ring3 $seed --method pid --pgf allocator=ring --pgf ring_radius=3.0
  run pid_ring2 $seed --method pid --pgf allocator=ring --pgf ring_radius=2.0
  run pid_ring4 $seed --method pid --pgf allocator=ring --pgf ring_radius=4.0
done
for seed in 13 14; do  # added after seeds 11 and 12, for the radius of 3 m alone
  run pid_dfa $seed --method pid
  run pid_ring3 $seed --method pid --pgf allocator=ring --pgf ring_radius=3.0
done
# coverage of 20x20 (evader ignored) with each allocator: 64 episodes on 16 dev layouts, the README's coverage command
for a in dfa ring; do
  python -m pgf_mjx.rule_eval --sizes --coverage-sizes 20 --coverage-episodes 64 --coverage-layouts 16 --layout-set dev \
    --coverage-methods pgf --pgf allocator=$a --out $D/coverage_$a > $D/coverage_$a.txt 2>&1
done
