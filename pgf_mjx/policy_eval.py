"""Evaluate a trained policy checkpoint on the same starts as the PID (Rule) rows (`rule_eval`).

    python -m pgf_mjx.policy_eval --policy checkpoints/pgf_mappo --sizes 10 15 20 --episodes 200 --out results

Stage-5 settings (R_fov 2.0 m, evader 1.3 m/s), T_max 512, episodes and starts exactly as
`rule_eval` builds them; the policy acts deterministically (tanh of its Gaussian mean). The PGF layer
runs with the switches the policy was trained with (guidance, allocator, suppression; from its
policy.json). Writes `<name>_table.json` / `.md` under --out.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path


def run_policy(pe, policy, n: int, seed: int, steps: int) -> dict:
    """Rolls out `n` episodes of `policy` at once (finished episodes frozen); per-episode outcomes."""
    import jax
    import numpy as np

    from pgf_mjx import mappo, rule_eval, wrappers

    lay, pose = rule_eval.starts(pe, n, seed)
    keys = jax.random.split(jax.random.PRNGKey(seed + 1), n)
    a = pe.n_pursuers

    def body(carry, _):
        s, h = carry
        h2, action = policy.step(h, mappo.batchify(s.obs))
        nxt = wrappers.freeze_done(s, jax.vmap(pe.step)(s, mappo.unbatchify(action, a)))
        h2 = jax.numpy.where(mappo.per_agent(s.done, a)[:, None], h, h2)  # frozen episodes keep theirs
        return (nxt, h2), None

    @jax.jit
    def rollout(lay, pose, keys):
        s0 = jax.vmap(pe.reset_to)(lay, pose, keys)
        (last, _), _ = jax.lax.scan(body, (s0, policy.init(n * a)), None, steps)
        return last

    t0 = time.perf_counter()
    last = jax.block_until_ready(rollout(lay, pose, keys))
    return {
        "captured": np.asarray(last.env.terminated), "steps": np.asarray(last.env.metrics.steps),
        "collisions": np.asarray(last.env.metrics.episode_collisions), "wall_s": time.perf_counter() - t0,
    }


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", required=True, help="folder with policy.msgpack and policy.json")
    p.add_argument("--name", default=None, help="method name in the table (default: the folder's name)")
    p.add_argument("--sizes", type=int, nargs="+", default=[10], choices=[10, 15, 20])
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--layouts", type=int, default=100, help="evaluation layouts per dense size")
    p.add_argument("--steps", type=int, default=512)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--obs-clip", type=float, default=None,
                   help="clip normalised observations to +-this at inference (default: as trained)")
    p.add_argument("--out", default="results")
    args = p.parse_args(argv)
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_cpu_enable_concurrency_optimized_scheduler=false").strip()
    import jax

    from pgf_mjx import checkpoint, rule_eval

    policy = checkpoint.load_policy(args.policy, "trained" if args.obs_clip is None else args.obs_clip)
    switches = policy.pgf_switches
    name = args.name or Path(args.policy).name
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    device = f"{jax.devices()[0].platform}:{jax.devices()[0].device_kind}"
    rows = []
    for size in args.sizes:
        t0 = time.perf_counter()
        pe = rule_eval.make_envs(size, args.layouts, switches)
        if pe.observation_size != policy.mean.shape[0]:
            raise ValueError(f"policy takes {policy.mean.shape[0]} observations, the env gives {pe.observation_size}")
        res = run_policy(pe, policy, args.episodes, args.seed, args.steps)
        row = {"method": name, "size": size, **rule_eval.summarise(res["captured"], res["steps"], res["collisions"]),
               "rollout_s": res["wall_s"], "total_s": time.perf_counter() - t0}
        rows.append(row)
        print(json.dumps(row), flush=True)
    meta = {"device": device, "policy": args.policy, "switches": switches, "obs_clip": policy.obs_clip, "args": vars(args)}
    (out / f"{name}_table.json").write_text(json.dumps({**meta, "rows": rows}, indent=1))
    lines = [
        f"{name}, {args.episodes} episodes per size, R_fov 2.0 m, evader 1.3 m/s, T_max {args.steps} ({device}).",
        "", "| size | SR (95% CI) | mean / median steps | collision rate | clean capture |", "|---|---|---|---|---|",
    ]
    lines += [rule_eval.table_cells(r) for r in rows]
    (out / f"{name}_table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
