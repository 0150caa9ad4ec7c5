"""Scripted-pursuer demo: roll out episodes of the reactive searcher and print capture and coverage.

    python -m pgf_mjx.demo                       # 16 episodes on the 10x10 training map
    python -m pgf_mjx.demo --arena 20 --episodes 32 --write-xml arena20.xml
    python -m pgf_mjx.demo --arena 20 --family boulders --write-xml boulders20.xml   # open it in MuJoCo's viewer

Coverage here is the fraction of free 0.5 m cells whose centre came within R_fov of a pursuer at
some step (occlusion ignored); the belief-map coverage of the guidance layer is stricter.
"""

from __future__ import annotations

import argparse
import time

from pgf_mjx import xla_flags
from pgf_mjx.sim.layout import FAMILIES


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--arena", type=int, default=10, choices=[10, 15, 20])
    p.add_argument("--family", default="dense", choices=list(FAMILIES),
                   help="layout family of the 15/20 m evaluation layouts (pgf_mjx.sim.layout.FAMILIES)")
    p.add_argument("--episodes", type=int, default=16)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--r-fov", type=float, default=2.0)
    p.add_argument("--evader-speed", type=float, default=1.3)
    p.add_argument("--write-xml", default=None, help="also write the first layout as a standalone MJCF")
    args = p.parse_args(argv)
    xla_flags.set_defaults()  # before JAX starts

    import jax
    import jax.numpy as jp
    import numpy as np

    from pgf_mjx.sim import arena, layout, scripted, wrappers
    from pgf_mjx.sim.rollout import rollout
    from pgf_mjx.sim.config import arena_config
    from pgf_mjx.sim.env import EnvParams, PursuitEnv

    if args.arena == 10 and args.family != "dense":
        raise SystemExit(f"demo: --arena 10 is the fixed training map: --family {args.family} needs --arena 15 or 20")
    cfg = arena_config(args.arena, n_layouts=args.episodes, layout_family=args.family)
    env = PursuitEnv(cfg)
    if args.write_xml:
        print(f"wrote {arena.write_xml(env.bank.layout(0), args.write_xml, cfg.n_pursuers)}")
    params = EnvParams(r_fov=jp.float32(args.r_fov), evader_v_max=jp.float32(args.evader_speed))
    venv = wrappers.VmapWrapper(env)
    n = cfg.n_pursuers

    def act(carry, state):
        return carry, jax.vmap(lambda s: scripted.search_action(env, s))(state)

    @jax.jit
    def run(key):
        state = venv.reset(jax.random.split(key, args.episodes), params)
        last, _, trace = rollout(venv.step, act, state, cfg.max_steps,
                                 record=lambda s, a, nxt: (nxt.pose[:, :n, :2], nxt.done, nxt.terminated))
        return last, trace

    t0 = time.perf_counter()
    last, (xy, done, terminated) = run(jax.random.PRNGKey(args.seed))
    jax.block_until_ready(last)
    elapsed = time.perf_counter() - t0
    captured = np.asarray(last.terminated)
    steps = np.asarray(last.step)
    xy, done = np.asarray(xy), np.asarray(done)
    coverage = []
    for b in range(args.episodes):
        lay = env.bank.layout(int(last.layout[b]))
        free = layout.free_space_grid(lay, clearance=layout.ROBOT_RADIUS, resolution=0.5)
        ij = np.argwhere(free)
        cells = (ij[:, ::-1] + 0.5) * 0.5
        t_end = int(steps[b])
        visits = xy[:t_end, b].reshape(-1, 2)
        seen = np.zeros(len(cells), bool)
        for chunk in np.array_split(visits, max(1, len(visits) // 256)):
            seen |= (np.linalg.norm(cells[:, None] - chunk[None], axis=-1) < args.r_fov).any(1)
        coverage.append(seen.mean())
    print(f"arena {args.arena} m, {env.n_layouts} layout(s), {args.episodes} episodes, "
          f"R_fov {args.r_fov} m, evader {args.evader_speed} m/s (rollout incl. compile {elapsed:.1f} s)")
    print(f"captured: {captured.sum()}/{args.episodes} ({100 * captured.mean():.0f}%)")
    if captured.any():
        print(f"mean capture steps: {steps[captured].mean():.1f}")
    print(f"mean coverage at episode end: {100 * np.mean(coverage):.1f}% of free cells")
    print(f"collisions per episode: {np.asarray(last.metrics.episode_collisions).mean():.1f}")


if __name__ == "__main__":
    main()
