"""Benchmark: env-steps/s of the full simulator step next to the physics-only floor.

One env-step = one environment (all its robots) advancing one 0.2 s control step. For each arena
and batch size the same model runs (a) `physics`: its MJX substeps alone, every robot keeping its
heading and speed (sensors off, no actions, evader or env logic), (b) `sim`: the full auto-resetting
env step with random pursuer actions, (c) `pgf` (unless --no-pgf): the auto-resetting PGF env step
(`pgf.PGFEnv`: sim step + 32-ray belief scan + belief maps + HFSM + allocation + A* fields every 3
steps or on a new goal cell + reward + observation) with the same random actions. All start from
the state after one warm-up scan of their own step, with the robots in motion.
Compilation is excluded: each scan of `--steps` control steps is compiled, run once to warm up,
then timed `--repeats` times (best kept).

    python -m pgf_mjx.bench --arenas 10 15 20 --batch 1024 8192 --out results/bench.json
    python -m pgf_mjx.bench --single   # one environment, jitted, ms per step (CPU figure)
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

from pgf_mjx.eval import rule_eval
from pgf_mjx import xla_flags
from pgf_mjx.cli import pgf_overrides


def _env_for(arena: int, n_layouts: int):
    from pgf_mjx.sim.config import arena_config
    from pgf_mjx.sim.env import PursuitEnv

    return PursuitEnv(arena_config(arena, n_layouts))


def _time(fn, *args, repeats: int) -> float:
    import jax

    jax.block_until_ready(fn(*args))  # compile + warm-up
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return best


def random_action_scan(step, env, batch: int, steps: int):
    """Jitted `(state, key) -> state` running `steps` batched `step`s with uniform random pursuer
    actions within the limits (the actions of the sim and pgf rows)."""
    import jax
    import jax.numpy as jp

    n = env.n_pursuers
    limits = jp.array([env.cfg.max_turn, env.cfg.max_accel])

    def body(carry, _):
        state, key = carry
        key, k = jax.random.split(key)
        action = jax.random.uniform(k, (batch, n, 2), minval=-1.0, maxval=1.0) * limits
        return (jax.vmap(step)(state, action), key), None

    return jax.jit(lambda s, k: jax.lax.scan(body, (s, k), None, steps)[0][0])


def rollout_fns(env, batch: int, steps: int):
    """Jitted scans of `steps` control steps for the physics floor and the full sim step."""
    import jax

    from pgf_mjx.sim import wrappers

    def phys_body(state, _):
        return jax.vmap(env.physics_step)(state), None

    sim = random_action_scan(wrappers.AutoResetWrapper(env).step, env, batch, steps)
    phys = jax.jit(lambda s: jax.lax.scan(phys_body, s, None, steps)[0])
    reset = jax.jit(jax.vmap(env.reset))
    return reset, sim, phys


def pgf_fns(env, batch: int, steps: int, overrides: dict | None = None):
    """Jitted reset and scan of `steps` auto-resetting PGF env steps with random actions."""
    import jax

    from pgf_mjx.guidance.pgf import PGFEnv, make_pgf_config

    pe = PGFEnv(env, make_pgf_config(auto_reset=True, **(overrides or {})))
    return jax.jit(jax.vmap(pe.reset)), random_action_scan(pe.step, env, batch, steps)


def bench_batched(
    arenas, batches, steps: int, repeats: int, n_layouts: int, pgf: bool = True, overrides: dict | None = None
) -> list[dict]:
    import jax

    rows = []
    for arena in arenas:
        env = _env_for(arena, n_layouts)
        for batch in batches:
            reset, sim, phys = rollout_fns(env, batch, steps)
            state = reset(jax.random.split(jax.random.PRNGKey(0), batch))
            # both start from robots in motion (after one warm-up scan of the sim): MJX's solver
            # exits early when nothing moves, so a floor stepped at rest would be too cheap
            state = sim(state, jax.random.PRNGKey(2))
            t_phys = _time(phys, state, repeats=repeats)
            t_sim = _time(sim, state, jax.random.PRNGKey(1), repeats=repeats)
            row = dict(
                arena=arena, layouts=env.n_layouts, obstacle_slots=int(len(env.ids.obstacle_geom)),
                batch=batch, physics_steps_per_s=batch * steps / t_phys, sim_steps_per_s=batch * steps / t_sim,
            )
            row["ratio"] = row["sim_steps_per_s"] / row["physics_steps_per_s"]
            if pgf:
                preset, prun = pgf_fns(env, batch, steps, overrides)
                pstate = prun(preset(jax.random.split(jax.random.PRNGKey(0), batch)), jax.random.PRNGKey(2))
                t_pgf = _time(prun, pstate, jax.random.PRNGKey(1), repeats=repeats)
                row["pgf_steps_per_s"] = batch * steps / t_pgf
                row["pgf_ratio"] = row["pgf_steps_per_s"] / row["physics_steps_per_s"]
            rows.append(row)
            extra = f"  pgf {row['pgf_steps_per_s']:>12,.0f}/s  ratio {row['pgf_ratio']:.2f}" if pgf else ""
            print(
                f"arena {arena:>2} batch {batch:>6}: physics {row['physics_steps_per_s']:>12,.0f}/s  "
                f"sim {row['sim_steps_per_s']:>12,.0f}/s  ratio {row['ratio']:.2f}{extra}", flush=True,
            )
    return rows


def bench_single(arenas, steps: int, repeats: int, n_layouts: int, pgf: bool = True) -> list[dict]:
    """One environment (no vmap), jitted scan: milliseconds per control step."""
    import jax
    import jax.numpy as jp

    from pgf_mjx.guidance import pid
    from pgf_mjx.sim import wrappers
    from pgf_mjx.guidance.pgf import PGFConfig, PGFEnv

    rows = []
    for arena in arenas:
        env = _env_for(arena, n_layouts)
        auto = wrappers.AutoResetWrapper(env)
        action = jp.zeros((env.n_pursuers, 2)).at[:, 1].set(0.2)
        sim = jax.jit(lambda s: jax.lax.scan(lambda s, _: (auto.step(s, action), None), s, None, steps)[0])
        phys = jax.jit(lambda s: jax.lax.scan(lambda s, _: (env.physics_step(s), None), s, None, steps)[0])
        state = sim(jax.jit(env.reset)(jax.random.PRNGKey(0)))  # robots in motion, as above
        row = dict(
            arena=arena, sim_ms=1e3 * _time(sim, state, repeats=repeats) / steps,
            physics_ms=1e3 * _time(phys, state, repeats=repeats) / steps,
        )
        if pgf:
            # the PID (Rule) controller on top: controller + full PGF step, as the paper's figure
            pe = PGFEnv(env, PGFConfig(auto_reset=True))
            prun = jax.jit(lambda s: jax.lax.scan(lambda s, _: (pe.step(s, pid.pid_action(pe, s)), None), s, None, steps)[0])
            pstate = prun(jax.jit(pe.reset)(jax.random.PRNGKey(0)))
            row["pgf_pid_ms"] = 1e3 * _time(prun, pstate, repeats=repeats) / steps
        rows.append(row)
        extra = f"  pgf+pid {row['pgf_pid_ms']:.3f} ms/step" if pgf else ""
        print(f"arena {arena:>2} single env: sim {row['sim_ms']:.3f} ms/step  physics {row['physics_ms']:.3f} ms/step{extra}", flush=True)
    return rows


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--arenas", type=int, nargs="+", default=[10, 15, 20], choices=[10, 15, 20])
    p.add_argument("--batch", type=int, nargs="+", default=[64, 256])
    p.add_argument("--steps", type=int, default=50, help="control steps per timed scan")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--layouts", type=int, default=64, help="evaluation layouts in the bank (15/20 m)")
    p.add_argument("--single", action="store_true", help="also time one unbatched environment")
    p.add_argument("--no-batched", action="store_true", help="skip the batched table")
    p.add_argument("--no-pgf", action="store_true", help="skip the PGF-layer step")
    p.add_argument("--pgf", nargs="*", default=[], metavar="KEY=VALUE",
                   help="PGFConfig overrides for the batched PGF row, e.g. tick_allocation=True")
    p.add_argument("--out", type=Path, default=None, help="write the results as JSON here")
    args = p.parse_args(argv)
    xla_flags.set_defaults(autotune=True)  # before JAX starts; timings keep XLA's GPU autotuning (pgf_mjx/xla_flags.py)
    import jax

    overrides = pgf_overrides(p, args.pgf, {"auto_reset": True})  # as pgf_fns builds it
    device = jax.devices()[0]
    info = dict(device=str(device), device_kind=getattr(device, "device_kind", ""), jax=jax.__version__,
                host=platform.node(), steps=args.steps, pgf_overrides=overrides,
                matmul_precision=rule_eval.device_meta()["matmul_precision"])
    print(f"device: {info['device_kind'] or info['device']}  jax {jax.__version__}", flush=True)
    result = dict(info=info, batched=[], single=[])
    if not args.no_batched:
        result["batched"] = bench_batched(
            args.arenas, args.batch, args.steps, args.repeats, args.layouts, not args.no_pgf, overrides
        )
    if args.single:
        result["single"] = bench_single(args.arenas, args.steps, args.repeats, args.layouts, not args.no_pgf)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=2))
    print("\n| arena | batch | physics-only env-steps/s | sim env-steps/s | sim / physics | PGF env-steps/s | PGF / physics |")
    print("|---|---|---|---|---|---|---|")
    for r in result["batched"]:
        pg = f"{r['pgf_steps_per_s']:,.0f} | {r['pgf_ratio']:.2f}" if "pgf_ratio" in r else "- | -"
        print(f"| {r['arena']} | {r['batch']} | {r['physics_steps_per_s']:,.0f} | {r['sim_steps_per_s']:,.0f} | {r['ratio']:.2f} | {pg} |")
    for r in result["single"]:
        pg = f"{r['pgf_pid_ms']:.3f} (with PID)" if "pgf_pid_ms" in r else "-"
        print(f"| {r['arena']} | 1 (ms/step) | {r['physics_ms']:.3f} | {r['sim_ms']:.3f} | | {pg} | |")


if __name__ == "__main__":
    main()
