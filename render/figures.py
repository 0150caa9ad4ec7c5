"""Figures of one episode as PNG: trajectories, and the confidence map at capture.

    python render/figures.py --size 20 --seed 0 --out-dir figures/
    python render/figures.py --size 20 --seed 3 --controller pid --out-dir figures/

Writes `<out-dir>/trajectory_s<size>_l<layout>_seed<seed>.png` (`trajectory_boulders_s...` with
`--family boulders`; obstacles, pursuer paths with
start circles and end triangles, the evader's path ending in a star) and, when the rollout carries
a confidence map (the guidance layer: `--controller pid`, or `--checkpoint checkpoints/pgf_mappo`),
`confidence_...png` of the map at capture. Without one it says so and writes no confidence figure.
The episode is the one `render/export_video.py` renders for the same arguments.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pgf_mjx import cli, xla_flags
from pgf_mjx.sim.layout import FAMILIES  # numpy and scipy only: safe before the GL backend is chosen


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", default=None, help="trained policy folder (e.g. checkpoints/pgf_mappo); replaces --controller")
    cli.add_layer_flag(p)
    p.add_argument("--controller", default="pid", choices=["search", "pid"])
    p.add_argument("--size", type=int, default=20, choices=[10, 15, 20], help="arena side, metres")
    p.add_argument("--layout", type=int, default=0, help="evaluation layout index (15/20 m arenas)")
    p.add_argument("--family", default="dense", choices=list(FAMILIES),
                   help="layout family of the 15/20 m evaluation layouts (pgf_mjx.sim.layout.FAMILIES)")
    p.add_argument("--seed", type=int, default=0, help="episode seed (spawn, headings, evader noise)")
    p.add_argument("--steps", type=int, default=512, help="control steps at most (stops at capture)")
    p.add_argument("--out-dir", default="figures", help="folder for the PNGs")
    args = p.parse_args(argv)
    if args.size == 10 and args.layout != 0:
        raise SystemExit("figures: --size 10 is the fixed training map: --layout must be 0")
    if args.size == 10 and args.family != "dense":
        raise SystemExit(f"figures: --size 10 is the fixed training map: --family {args.family} needs --size 15 or 20")
    if args.layout < 0:
        raise SystemExit(f"figures: --layout must be >= 0, got {args.layout}")
    xla_flags.set_defaults()  # before JAX starts

    import jax

    from pgf_mjx.viz import render

    env = render.episode_env(args.size, args.layout, args.family)
    try:
        rollout_env, policy = render.make_policy(env, args.controller, args.checkpoint, args.layer)
        trace = render.record(rollout_env, policy, jax.random.PRNGKey(args.seed), args.steps)
    except (ValueError, RuntimeError) as err:
        raise SystemExit(f"figures: {err}")
    tag = "" if args.family == "dense" else f"{args.family}_"
    stem = f"{tag}s{args.size}_l{args.layout}_seed{args.seed}"
    who = args.controller if args.checkpoint is None else Path(args.checkpoint).name
    capture = trace.capture_step()
    outcome = f"captured at step {capture}" if capture is not None else f"not captured in {trace.length()} steps"
    where = f"{args.size}x{args.size} m" + ("" if args.family == "dense" else f" {args.family}")
    title = f"{where}, layout {args.layout}, seed {args.seed}, {who}: {outcome}"
    out = Path(args.out_dir)
    print(f"wrote {render.save_figure(render.trajectory_figure(env, trace, title), out / f'trajectory_{stem}.png')}")
    if trace.confidence is None:
        print(f"no confidence figure: the {who} rollout carries no confidence map (it comes from the "
              "guidance layer; use --controller pid once pgf_mjx.guidance.pgf exists)")
    else:
        fig = render.confidence_figure(env, trace)
        print(f"wrote {render.save_figure(fig, out / f'confidence_{stem}.png')}")


if __name__ == "__main__":
    sys.exit(main())
