#!/usr/bin/env bash
# Screen of the herding allocator (`allocator="ring"`: the team's goals on a circle around one focus, closing a
# region from several sides) with PID (Rule) on the 200 dev starts of 20x20 (seed 11), against the default
# Directional Frontier Allocation on the same starts. The rule, declared before it ran: a setting is a lead
# only at paired p < 0.05 against dfa. Run from the repository root on the 2-core CPU (one process at a time,
# ~5 min a run), then `python results/screens/ring/summarize.py`.
set -euo pipefail
D=results/screens/ring
run() {  # name anatomy-args...
  local name=$1; shift
  python -m pgf_mjx.anatomy "$@" --size 20 --episodes 200 --layout-set dev --seed 11 \
    --out $D/${name}_20_dev_s11_e200.json > $D/${name}.txt 2>&1
}
run pid_dfa --method pid
run pid_ring3 --method pid --pgf allocator=ring --pgf ring_radius=3.0
run pid_ring2 --method pid --pgf allocator=ring --pgf ring_radius=2.0
run pid_ring4 --method pid --pgf allocator=ring --pgf ring_radius=4.0
