#!/usr/bin/env bash
# Table I at the evaluation's default since pgf_mjx/xla_flags.py (no GPU autotuning: the same episodes in every
# process, README.md here), so the README's GPU rows can come from one reproducible setting. Ran once per SET, one
# H100 each (README.md here): table1 520 s (its files are results/eval/), ft20 369 s, chunk2 189 s
# (gpu/{ft20,chunk2}_all_level0/).
# One GPU call per SET (run from the repository root, carrying .whl), each with only its checkpoints in the tree:
#   SET=table1  bash results/screens/gpu_carry.sh out checkpoints/pgf_mappo checkpoints/euclidean \
#                 checkpoints/vanilla_mappo checkpoints/mappo_rnd          # every method, Table I's policies
#   SET=ft20    bash results/screens/gpu_carry.sh out checkpoints/ft20/{pgf_mappo,euclidean,vanilla_mappo,mappo_rnd}
#               # every method, the 20x20 fine-tunes (checkpoints/ft20 whole, ft20/los with it, is 63 of the 64 MiB)
#   SET=chunk2  bash results/screens/gpu_carry.sh out checkpoints/ft20/los checkpoints/chunk2
#               # the line-of-sight fine-tune (chunk 1) and the two chunk-2 policies
# (and `gpu_carry.sh in` after). Each set is 3 sizes x 200 episodes; results/eval's run of every method took 400 s
# on an H200 with autotuning (258 s of it compilation), so give a call 600 s. Results: $OUT/SET_all_level0.tgz (extract into gpu/), with
# the paired table against the set's PGF-MAPPO row; SET=table1's timing re-measures the <= 5-minute bar without autotuning.
set -uo pipefail
source results/screens/line_of_sight/gpu_preamble.sh
E=(--sizes 20 15 10 --episodes 200)
case ${SET:-} in
  table1) ev table1_all_level0 pgf_mappo --methods all "${E[@]}" ;;
  ft20) ev ft20_all_level0 pgf_mappo --methods all --checkpoints checkpoints/ft20 "${E[@]}" ;;
  chunk2) ev chunk2_all_level0 los_c2 --methods los_s0 los_c2 euclid_c2 --policy los_s0=checkpoints/ft20/los/pgf_mappo \
            --policy los_c2=checkpoints/chunk2/los/pgf_mappo --policy euclid_c2=checkpoints/chunk2/euclidean "${E[@]}" ;;
  *) echo "SET must be table1, ft20 or chunk2, got '${SET:-}'"; exit 2 ;;
esac
echo "done at $((SECONDS-T0)) s"
