#!/usr/bin/env bash
# Train the learned methods of Table I with one budget (--preset table1: 16.8M env steps each, same
# seed and PPO settings; the methods' settings are pgf_mjx.methods.METHODS), one after another.
#
#   train/table1.sh RUN_ROOT [METHOD ...] [-- KEY=VALUE ...]   # default: pgf_mappo euclidean vanilla_mappo mappo_rnd
#
# Each method's run folder is RUN_ROOT/METHOD (policy.msgpack + policy.json, metrics.csv,
# summary.json, resume/). Copy a policy to checkpoints/METHOD for `python -m pgf_mjx.evaluate`.
# KEY=VALUE pairs after `--` go to every run, with `{method}` replaced by the method's name
# (train/ft20.sh uses them for the 20x20 fine-tunes).
set -euo pipefail
root=${1:?usage: train/table1.sh RUN_ROOT [METHOD ...] [-- KEY=VALUE ...]}
shift
methods=()
while [ $# -gt 0 ] && [ "$1" != "--" ]; do methods+=("$1"); shift; done
[ $# -gt 0 ] && shift
[ ${#methods[@]} -gt 0 ] || methods=(pgf_mappo euclidean vanilla_mappo mappo_rnd)
cd "$(dirname "$0")/.."
for m in "${methods[@]}"; do
  python3 train/mjx_train.py --preset table1 --method "$m" ${@+"${@//\{method\}/$m}"} --run-dir "$root/$m"
done
