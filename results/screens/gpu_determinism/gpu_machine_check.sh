#!/usr/bin/env bash
# One self-contained GPU call (run from the repository root, carrying .whl and old_2322527): does a GPU machine of
# today play the episodes the earlier sessions' machines played, without autotuning, and if not, is it the code or
# the machine? Earlier references (README.md here): dev 20x20, 1000 episodes, starts bb07da34..., chunk-2 PGF-MAPPO +
# line_of_sight `f078de3b` and Euclidean's chunk 2 `df583520` (two H100s and an H200, commit 2322527); Table I
# 20x20, 200 episodes, starts c960c4f7..., los_c2 `2b664d13`, euclid_c2 `94de9cff`, PID `21485347`, PGF-MAPPO
# `d1d420af` (results/eval). A later H200 gave los_c2 `637c4872` on the dev set (../ring/gpu/dev_los).
#   1. env.txt: the card, driver, CUDA and the Python packages the call runs on;
#   2. the current code on both sets;
#   3. the code of 2322527 (the commit that wrote the dev reference), from old_2322527/, on the dev set;
#   4. while the call has time, ../ring/gpu_ring_ft.sh's fine-tune on ring goals and its dev evaluation.
# Prepare (on the development machine):
#   rm -rf old_2322527 && mkdir old_2322527 && git archive 2322527 pgf_mjx assets | tar x -C old_2322527
#   echo old_2322527 >> .git/info/exclude
#   bash results/screens/gpu_carry.sh out checkpoints/pgf_mappo checkpoints/ft20/los checkpoints/chunk2
# and carry [".whl", "old_2322527"]; `gpu_carry.sh in` after. Ran once (H200, 419 s; gpu/machine_check/): every
# digest above came out again, from both codes; the ring fine-tune did not fit the call (README.md here).
set -uo pipefail
source results/screens/line_of_sight/gpu_preamble.sh
{ nvidia-smi; python3 -c "import jax, jaxlib; print('jax', jax.__version__, 'jaxlib', jaxlib.__version__); \
print(jax.devices())"; python3 -m pip list 2>/dev/null | grep -i -E "jax|nvidia|cuda|mujoco|flax|numpy|scipy"; \
echo "XLA_FLAGS=${XLA_FLAGS:-}"; } > $OUT/env.txt 2>&1
grep -E "Driver Version|jax " $OUT/env.txt
C2=checkpoints/chunk2
P=(--policy los_c2=$C2/los/pgf_mappo --policy euclid_c2=$C2/euclidean)
DEV=(--sizes 20 --layout-set dev --episodes 1000)
ev new_dev los_c2 --methods los_c2 euclid_c2 "${P[@]}" "${DEV[@]}"
ev new_t1 pgf_mappo --methods pid pgf_mappo los_c2 euclid_c2 "${P[@]}" --sizes 20 --episodes 200
# the old package runs from its own folder, where checkpoints/ points at this tree's
ROOT=$PWD
ln -sfn $ROOT/checkpoints old_2322527/checkpoints
(cd old_2322527 && PYTHONPATH=/tmp/site:$PWD python3 -m pgf_mjx.evaluate --methods los_c2 "${P[@]}" "${DEV[@]}" \
  --out /tmp/old_dev > /tmp/old_dev.log 2>&1; echo "old_dev rc=$? at $((SECONDS-T0)) s")
cp /tmp/old_dev.log /tmp/old_dev/eval.log 2>/dev/null; tar czf $OUT/old_dev.tgz -C /tmp old_dev
python3 - <<'EOF'
import json
ref = {("dev", "los_c2"): "f078de3bef7b41e5", ("dev", "euclid_c2"): "df583520d4f863d6",
       ("t1", "los_c2"): "2b664d13", ("t1", "euclid_c2"): "94de9cff", ("t1", "pid"): "21485347ddc58c26",
       ("t1", "pgf_mappo"): "d1d420afdae2fcd9"}
print("| run | method | SR | starts | episodes digest | earlier sessions' digest | same |")
print("|---|---|---|---|---|---|---|")
for run, s in (("new_dev", "dev"), ("new_t1", "t1"), ("old_dev", "dev")):
    try:
        rows = json.load(open(f"/tmp/{run}/table1.json"))["rows"]
    except OSError:
        print(f"| {run} | (no results) | | | | | |"); continue
    for r in rows:
        e = ref.get((s, r["method"]), "")
        print(f"| {run} | {r['method']} | {r['sr']:.3f} | {r['starts']} | {r['episodes_digest']} | {e} | "
              f"{r['episodes_digest'].startswith(e) if e else ''} |")
EOF
if [ "$(left)" -gt 300 ]; then
  TL=$(( $(left) - 50 )) ft ring 1 line_of_sight=true init_policy=checkpoints/ft20/los/pgf_mappo allocator=ring
  [ -f /tmp/run/ring/policy.msgpack ] && [ "$(left)" -gt 45 ] && ev dev_ring_ft los_c2 --methods los_c2 ring_ft \
    --policy los_c2=$C2/los/pgf_mappo --policy ring_ft=/tmp/run/ring "${DEV[@]}"
fi
echo "done at $((SECONDS-T0)) s"
