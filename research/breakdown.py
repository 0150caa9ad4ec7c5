"""Where the PGF env step's time goes: each stage of `PGFEnv.step` timed alone, batched.

    python -m research.breakdown --arena 20 --batch 4096 --out results/breakdown.json
    python -m research.breakdown --fields 12288          # the distance-field kernels alone (A/B)

Every stage runs vmapped over `--batch` envs, jitted, on the same realistic batch (the state after
`--warmup` auto-resetting PGF steps with random actions): the physics-only floor
(`PursuitEnv.physics_step`), the simulator step (advance + sensors), the 32-ray belief scan, the
belief update (scan included), the allocator (every agent requesting: an upper bound of one step's
allocation), the Local Sweep target, planning on a replanning tick (distance fields) and off it
(cached field: path, waypoint), the observation, the coverage metric, and the whole step averaged
over k consecutive steps (one replanning tick among them). Each stage is one jitted call (best of
--repeats, compilation excluded), so the parts add up to more than the fused step: the table is
for finding the expensive stage, not for adding up.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pgf_mjx import xla_flags


def stages(pe) -> dict:
    """Stage name -> jitted, vmapped fn of (batched PGF state, batched actions)."""
    import jax
    import jax.numpy as jp

    n = pe.n_pursuers

    def physics(s, a):
        return pe.env.physics_step(s.env)

    def sim(s, a):
        return pe.env.observe(pe.env.advance(s.env, a))

    def rays(s, a):
        return pe._map_rays(s.env)

    def bel_update(s, a):
        return pe._sense(s.layer.belief, s.env)

    def allocate(s, a):
        es, h = s.env, s.layer.hfsm
        locked = jp.zeros((n,), bool)
        return pe._allocate(s.layer.belief, s.layer.search_age, es.pose[:n, :2], es.pose[:n, 2], jp.ones((n,), bool), h.explore_goal, locked)

    def sweep(s, a):
        h = s.layer.hfsm
        return pe._sweep_target(s.layer.belief, s.layer.search_age, s.env.pose[:n, :2], h.explore_goal, h)

    def plan_tick(s, a):
        return pe._plan(s.layer, s.env.pose[:n, :2], s.env.pose[:n, 2], jp.int32(0))

    def plan_cached(s, a):
        return pe._plan(s.layer, s.env.pose[:n, :2], s.env.pose[:n, 2], jp.int32(1))

    def observe(s, a):
        return pe._observe(s.layer, s.env)

    def coverage(s, a):
        return pe._coverage(s.layer, s.env)

    fns = dict(physics=physics, sim=sim, map_rays=rays, belief_update=bel_update, allocate_all=allocate, sweep_target=sweep,
               plan_tick=plan_tick, plan_cached=plan_cached, observe=observe, coverage=coverage)
    return {k: jax.jit(jax.vmap(f)) for k, f in fns.items()}


def run(arena: int, batch: int, warmup: int, repeats: int, n_layouts: int, overrides: dict | None = None) -> list[dict]:
    import jax
    import jax.numpy as jp

    from pgf_mjx.eval.bench import _env_for, _time, random_action_scan
    from pgf_mjx.guidance.pgf import PGFEnv, make_pgf_config

    env = _env_for(arena, n_layouts)
    pe = PGFEnv(env, make_pgf_config(auto_reset=True, **(overrides or {})))
    warm = random_action_scan(pe.step, env, batch, warmup)
    state = warm(jax.jit(jax.vmap(pe.reset))(jax.random.split(jax.random.PRNGKey(0), batch)), jax.random.PRNGKey(2))
    limits = jp.array([env.cfg.max_turn, env.cfg.max_accel])
    actions = jax.random.uniform(jax.random.PRNGKey(3), (batch, env.n_pursuers, 2), minval=-1.0, maxval=1.0) * limits
    k = pe.cfg.replan_every
    full = random_action_scan(pe.step, env, batch, k)  # k steps: one replanning tick among them
    rows = [dict(stage=f"full step (mean of {k})", ms=1e3 * _time(full, state, jax.random.PRNGKey(1), repeats=repeats) / k)]
    for name, fn in stages(pe).items():
        rows.append(dict(stage=name, ms=1e3 * _time(fn, state, actions, repeats=repeats)))
    for r in rows:
        r.update(arena=arena, batch=batch, device=str(jax.devices()[0].device_kind), pgf=dict(overrides or {}))
        print(f"{r['stage']:<24} {r['ms']:9.3f} ms per batched call", flush=True)
    return rows


FIELD_VARIANTS = (  # (kernel, relaxation steps per convergence check, jump lengths 1..2^(n-1), compaction)
    ("bits", 2, 4, True), ("bits", 2, 4, False), ("runs", 2, 4, False), ("bits", 4, 4, True), ("bits", 2, 3, True),
)


def fields(grids: int, n_layouts: int = 50, repeats: int = 3, seed: int = 0) -> list[dict]:
    """`astar.distance_field` alone on `grids` 80x80 grids (the true occupancy of the 20x20
    evaluation layouts at 0.25 m, a random free goal each; 12288 = 4096 envs x 3 agents): each
    kernel of `astar.KERNELS` and step setting of `FIELD_VARIANTS`, checked equal to the first."""
    import jax
    import jax.numpy as jp
    import numpy as np

    from pgf_mjx.guidance import astar
    from pgf_mjx.sim import layout
    from pgf_mjx.eval.bench import _env_for, _time

    res = 0.25
    env = _env_for(20, n_layouts)
    occupied = np.stack([~layout.free_space_grid(env.bank.layout(i), 0.0, res) for i in range(n_layouts)])
    rng = np.random.default_rng(seed)
    blocked = occupied[rng.integers(0, n_layouts, grids)]
    goals = np.array([free[rng.integers(len(free))] for free in (np.argwhere(~b) for b in blocked)])
    blocked, goals = jp.asarray(blocked), jp.asarray(goals, jp.int32)
    saved = astar._CHECK_EVERY, astar._N_JUMPS, astar._MAX_JUMP
    rows, ref = [], None
    try:
        for kernel, check, jumps, compact in FIELD_VARIANTS:
            # module constants read at trace time: each variant is its own compile
            astar._CHECK_EVERY, astar._N_JUMPS, astar._MAX_JUMP = check, jumps, 1 << (jumps - 1)
            astar._field_solver.cache_clear()
            fn = jax.jit(jax.vmap(lambda b, g: astar._solve(b, g, res, None, kernel, compact)))
            d, n = fn(blocked, goals)
            ref = d if ref is None else ref
            row = dict(kernel=kernel, check_every=check, jumps=jumps, compact=compact, grids=grids,
                       ms=1e3 * _time(fn, blocked, goals, repeats=repeats), steps_max=int(n.max()),
                       steps_mean=float(n.mean()), equal=bool(jp.all(d == ref)),
                       device=str(jax.devices()[0].device_kind))
            rows.append(row)
            print(f"kernel {kernel} check {check} jumps {jumps} compact {compact!s:5}: {row['ms']:8.2f} ms  steps max {row['steps_max']} "
                  f"mean {row['steps_mean']:.1f}  equal {row['equal']}", flush=True)
    finally:
        astar._CHECK_EVERY, astar._N_JUMPS, astar._MAX_JUMP = saved
        astar._field_solver.cache_clear()
    return rows


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--arena", type=int, default=20, choices=[10, 15, 20])
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--warmup", type=int, default=20, help="PGF steps before timing (a realistic state)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--layouts", type=int, default=64)
    p.add_argument("--pgf", nargs="*", default=[], metavar="KEY=VALUE", help="PGFConfig overrides")
    p.add_argument("--fields", type=int, default=0, metavar="GRIDS",
                   help="time only the distance-field kernels on this many grids")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    xla_flags.set_defaults(autotune=True)  # before JAX starts; timings keep XLA's GPU autotuning (pgf_mjx/xla_flags.py)
    from pgf_mjx.cli import pgf_overrides

    overrides = pgf_overrides(p, args.pgf, {"auto_reset": True})  # as `run` builds it
    if args.fields:
        rows = fields(args.fields, min(args.layouts, 50), args.repeats)
    else:
        rows = run(args.arena, args.batch, args.warmup, args.repeats, args.layouts, overrides)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
