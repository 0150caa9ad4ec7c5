"""Train the shared recurrent MAPPO policy (PGF-MAPPO) through the 5-stage curriculum.

    python train/mjx_train.py                       # embedded default: a few minutes on a CPU
    python train/mjx_train.py --preset paper        # the full run, on the GPU machine
    python train/mjx_train.py --preset paper --resume --time-limit 520   # continue a chunk
    python train/mjx_train.py --preset table1 --method euclidean  # a Table I baseline (train/table1.sh)
    python train/mjx_train.py num_envs=64 learning_rate=1e-4 stage_steps=2e4,2e4,2e4,2e4,4e4
    python train/mjx_train.py --preset table1 env.arena_size=20 env.layout_seed=1000 layer.line_of_sight=true \
        init_policy=checkpoints/pgf_mappo first_stage=4    # a fine-tune on 20x20 dev layouts (train/ft20.sh)
    python train/mjx_train.py --preset table1 --deterministic   # reproducible on a GPU, at about half the speed

On a GPU, training keeps XLA's kernel autotuning by default: the fastest kernels, picked anew by each process, so
two runs of one command and seed give different policies. --deterministic turns autotuning off
(`--xla_gpu_autotune_level=0`, as the evaluation does): repeated runs then write the same policy, at about half
the speed (docs/training.md, "Determinism"). Give it again with --resume, or the continued run compiles
autotuned kernels. The flag changes nothing on a CPU.

KEY=VALUE overrides set `pgf_mjx.learn.config.TrainConfig` fields; `env.KEY` sets a field of the training env's
`EnvConfig` and `layer.KEY` one of its `PGFConfig` (`layer.reward.sighting=500`); unknown keys are an error. The run
folder (--run-dir, default runs/<preset>) receives metrics.csv, tb/ (TensorBoard), resume/ (the
full training state), policy.msgpack + policy.json (the inference checkpoint,
`pgf_mjx.learn.checkpoint.load_policy`) and summary.json.
"""

from __future__ import annotations

import argparse
import json
import os
import sys


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("overrides", nargs="*", metavar="KEY=VALUE", help="TrainConfig field overrides")
    p.add_argument("--preset", default="default", help="default (CPU, minutes), paper (GPU), smoke (tiny env)")
    p.add_argument("--method", default=None,
                   help="a learned method of Table I (pgf_mjx.methods: pgf_mappo, euclidean, vanilla_mappo, mappo_rnd)")
    p.add_argument("--run-dir", default=None, help="output folder (default runs/<preset> or runs/<preset>_<method>)")
    p.add_argument("--resume", action="store_true", help="continue the run in --run-dir from its last checkpoint")
    p.add_argument("--time-limit", type=float, default=None,
                   help="seconds: stop at the last checkpoint boundary reachable in time (then --resume)")
    p.add_argument("--max-updates", type=int, default=None, help="stop at the first checkpoint at or after this many updates")
    p.add_argument("--deterministic", action="store_true",
                   help="GPU: no XLA kernel autotuning, so repeated runs train the same policy (about half the speed; repeat it with --resume)")
    args = p.parse_args(argv)

    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    from pgf_mjx import xla_flags

    # before JAX starts: the CPU scheduler flag (pgf_mjx/xla_flags.py); unless --deterministic, training keeps XLA's GPU
    # autotuning, faster than the evaluation's fixed kernels (pgf_mjx/xla_flags.py)
    xla_flags.set_defaults(autotune=not args.deterministic)
    from pgf_mjx import cli
    from pgf_mjx.learn import mappo

    try:
        env, cfg = mappo.make_training(args.preset, cli.parse_overrides(args.overrides, "an override"), method=args.method)
    except (TypeError, ValueError) as e:
        p.error(str(e))
    run_dir = args.run_dir or os.path.join("runs", args.preset + (f"_{args.method}" if args.method else ""))
    summary = mappo.train(env, cfg, run_dir, resume=args.resume, time_limit=args.time_limit,
                            max_updates=args.max_updates)
    short = {k: summary[k] for k in ("finished", "updates", "env_steps", "stage", "wall_s", "env_steps_per_s", "sgd_steps_per_s")}
    print(json.dumps(short))
    print(f"{'stage':>5} {'updates':>7} {'env steps':>11} {'capture (mean)':>14} {'capture (last)':>14} {'return (mean)':>13}")
    for s in summary["stages"]:
        fmt = lambda v, f: format(v, f) if v is not None else "-"  # noqa: E731
        print(f"{s['stage']:>5} {s['updates']:>7} {s['env_steps']:>11,} {fmt(s['capture_rate_mean'], '14.2f')} "
              f"{fmt(s['capture_rate_last'], '14.2f')} {fmt(s['episode_return_mean'], '13.1f')}")
    print(f"run folder: {run_dir}")
    return summary


if __name__ == "__main__":
    main()
