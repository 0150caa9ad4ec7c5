#!/usr/bin/env bash
# One self-contained GPU call (run from the repository root, carrying .whl; about 400 s). Ran once, on an H100 (317 s):
#   R=2 D=1 EVAL="--methods los_s0 los_c2 euclid_c2 --policy los_s0=checkpoints/ft20/los/pgf_mappo
#     --policy los_c2=checkpoints/chunk2/los/pgf_mappo --policy euclid_c2=checkpoints/chunk2/euclidean --sizes 20 --episodes 200"
# (results in README.md here). Since then the commands default to --xla_gpu_autotune_level=0 (pgf_mjx/xla_flags.py),
# so the runs "as shipped" name XLA's own level 4.
# Is XLA's GPU autotuning why the same policy, starts and code give different episodes from one process to the
# next (line_of_sight/gpu/summary.md, section 8: 26 of 1000 dev episodes in one of four calls on one warm H200;
# section 6: 4 of 200 Table I episodes on an H100)? The same 1000-episode dev evaluation of ft20 PGF-MAPPO runs in
# separate processes: R times as shipped (each dumping its autotuning picks), R times with autotuning off
# (--xla_gpu_autotune_level=0) and D times with --xla_gpu_deterministic_ops=true (R=2 D=0: ~200 s). The table gives each run's SR,
# its episodes digest (outcome and steps of every episode), a hash of its autotuning picks, and its speed.
# EVAL replaces the evaluation's arguments (default: ft20 PGF-MAPPO on the 1000 dev 20x20 episodes); every method
# of it gets a row per run.
set -uo pipefail
source results/screens/line_of_sight/gpu_preamble.sh
R=${R:-3} D=${D:-2}  # R runs as shipped and R with autotuning off; D with deterministic ops
EVAL=${EVAL:-"--methods pgf_ft20 --policy pgf_ft20=checkpoints/ft20/pgf_mappo --sizes 20 --layout-set dev --episodes 1000"}
run() {  # name extra-xla-flags
  XLA_FLAGS="$2" python3 -m pgf_mjx.evaluate $EVAL --out /tmp/det/$1 > /tmp/det/$1.log 2>&1
  echo "$1 rc=$? at $((SECONDS-T0)) s"
  cp /tmp/det/$1.log /tmp/det/$1/eval.log
  { echo "== $1"; grep -i "digest\|starts" /tmp/det/$1.log; } >> $OUT/progress.log  # comes back if the call is cut
}
mkdir -p /tmp/det
for r in $(seq $R); do run default_$r "--xla_gpu_autotune_level=4 --xla_gpu_dump_autotune_results_to=/tmp/det/autotune_$r.txt"; done
for r in $(seq $R); do run autotune0_$r "--xla_gpu_autotune_level=0"; done
for r in $(seq $D); do run deterministic_$r "--xla_gpu_autotune_level=4 --xla_gpu_deterministic_ops=true"; done
tar czf $OUT/det.tgz -C /tmp det
python3 - <<'PY'
import hashlib, json, pathlib
D = pathlib.Path("/tmp/det")
print("| run | method | SR | episodes hash | autotune picks hash | run s | env-steps/s |\n|---|---|---|---|---|---|---|")
for f in sorted(p for p in D.iterdir() if p.is_dir()):
    try:
        rows = json.loads((f / "table1.json").read_text())["rows"]
    except (OSError, ValueError) as e:
        print(f"| {f.name} | failed: {type(e).__name__} | | | | | |"); continue
    at = D / f"autotune_{f.name.rsplit('_', 1)[1]}.txt" if f.name.startswith("default") else None
    ah = hashlib.sha1(at.read_bytes()).hexdigest()[:10] if at and at.exists() else "-"
    for row in rows:  # episodes_digest (evaluate.episodes_digest): captured and steps of every episode
        print(f"| {f.name} | {row['method']} {row['size']} | {100 * row['sr']:.1f}% | {row['episodes_digest']} | {ah} "
              f"| {row['run_s']:.1f} | {row['env_steps_per_s']:,.0f} |")
PY
echo "done at $((SECONDS-T0)) s"
