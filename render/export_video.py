"""Headless video export of an episode (or a grid of episodes), or one frame as PNG.

    python render/export_video.py --size 20 --seed 0 --out episode.mp4
    python render/export_video.py --size 20 --seed 0 --camera both --out episode_both.mp4
    python render/export_video.py --size 10 --episodes 16 --steps 200 --out grid.mp4
    python render/export_video.py --size 20 --checkpoint checkpoints/pgf_mappo --layer current --width 512 --height 512 --stride 2 --fps 5 --out docs/media/capture.gif
    python render/export_video.py --size 20 --seed 0 --steps 32 --out frame.png   # frame only
    python render/export_video.py --size 20 --seed 0 --steps 32 --out egl.png --compare cpu.png

The episode runs jitted (`pgf_mjx.viz.render.record`) for `--steps` control steps or until capture;
its frames are rendered afterwards with MuJoCo's offscreen renderer (EGL, else OSMesa, or the
`MUJOCO_GL` you set) and encoded with imageio-ffmpeg. `--size 10` is the fixed training map;
15 and 20 use evaluation layout `--layout` (seed 1,000,000 + layout) of `--family` (dense, or
boulders: `pgf_mjx.sim.layout.FAMILIES`). `--seed` draws the spawn,
headings and the evader's noise.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from pgf_mjx import cli, xla_flags
from pgf_mjx.sim.layout import FAMILIES  # numpy and scipy only: safe before the GL backend is chosen


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", default=None, help="trained policy folder (e.g. checkpoints/pgf_mappo); replaces --controller")
    cli.add_layer_flag(p)
    p.add_argument("--controller", default="pid", choices=["search", "pid"],
                   help="scripted controller when no checkpoint is given (pid needs the guidance layer)")
    p.add_argument("--size", type=int, default=20, choices=[10, 15, 20], help="arena side, metres")
    p.add_argument("--layout", type=int, default=0, help="evaluation layout index (15/20 m arenas)")
    p.add_argument("--family", default="dense", choices=list(FAMILIES),
                   help="layout family of the 15/20 m evaluation layouts (pgf_mjx.sim.layout.FAMILIES)")
    p.add_argument("--seed", type=int, default=0, help="episode seed (spawn, headings, evader noise)")
    p.add_argument("--steps", type=int, default=512, help="control steps at most (stops at capture)")
    p.add_argument("--episodes", type=int, default=1,
                   help="> 1: seeds seed..seed+episodes-1 rendered into one grid video (top camera)")
    p.add_argument("--cols", type=int, default=None, help="grid columns (default: ceil(sqrt(episodes)))")
    p.add_argument("--width", type=int, default=640, help="frame (grid: tile) width, pixels")
    p.add_argument("--height", type=int, default=480, help="frame (grid: tile) height, pixels")
    p.add_argument("--camera", default="top", choices=["top", "chase", "both"])
    p.add_argument("--chase-agent", type=int, default=0, help="pursuer the chase camera follows")
    p.add_argument("--fps", type=float, default=10.0, help="frames per second (one frame per 0.2 s step)")
    p.add_argument("--stride", type=int, default=1, help="with a .gif --out: one frame every N steps (a smaller file)")
    p.add_argument("--frame", type=int, default=-1, help="with a .png --out: the step to draw (-1: last)")
    p.add_argument("--compare", default=None, help="with a .png --out: reference PNG to compare against")
    p.add_argument("--no-fov", action="store_true", help="hide the FOV discs")
    p.add_argument("--no-lidar", action="store_true", help="hide the lidar rays")
    p.add_argument("--no-trails", action="store_true", help="hide the trails")
    p.add_argument("--trail-steps", type=int, default=None, help="trail length in steps (default: all)")
    p.add_argument("--antialias", action="store_true", help="4x multisampling (slower in software GL)")
    p.add_argument("--shadows", action="store_true", help="MuJoCo shadows and reflections (slower)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--out", default="episode.mp4", help=".mp4 video, .gif (256 px, 32 colours), or .png for one frame")
    return p


def check_args(args: argparse.Namespace) -> None:
    """Bad input fails before anything compiles, saying what to change."""
    suffix = Path(args.out).suffix.lower()
    if suffix not in (".mp4", ".gif", ".png"):
        raise ValueError(f"--out must end in .mp4 (video), .gif (a 256 px, 32-colour clip) or .png (one frame), got {args.out}")
    if args.stride < 1 or (args.stride > 1 and suffix != ".gif"):
        raise ValueError(f"--stride takes N >= 1 and a .gif --out, got {args.stride} and {args.out}")
    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    if args.episodes > 1 and (suffix != ".mp4" or args.camera != "top"):
        raise ValueError("--episodes > 1 writes a grid video of the top camera: use an .mp4 --out and --camera top")
    if args.size == 10 and args.layout != 0:
        raise ValueError("--size 10 is the fixed training map: --layout must be 0")
    if args.size == 10 and args.family != "dense":
        raise ValueError(f"--size 10 is the fixed training map: --family {args.family} needs --size 15 or 20")
    if args.layout < 0:
        raise ValueError(f"--layout must be >= 0, got {args.layout}")
    if args.compare is not None and suffix != ".png":
        raise ValueError("--compare compares one frame: give a .png --out")


def main(argv: list[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    try:
        check_args(args)
    except ValueError as err:
        raise SystemExit(f"export_video: {err}")
    xla_flags.set_defaults()  # before JAX starts

    from pgf_mjx.viz import render

    try:
        render.select_backend()  # before pgf_mjx.sim.env imports mujoco
    except (ValueError, RuntimeError) as err:
        raise SystemExit(f"export_video: {err}")

    import jax
    import numpy as np

    env = render.episode_env(args.size, args.layout, args.family)
    try:
        rollout_env, policy = render.make_policy(env, args.controller, args.checkpoint, args.layer)
        overlays = render.Overlays(
            fov=not args.no_fov, lidar=not args.no_lidar, trails=not args.no_trails,
            trail_steps=args.trail_steps,
        )
        renderer = render.EpisodeRenderer(
            env, args.width, args.height, overlays, shadows=args.shadows, antialias=args.antialias,
            chase_agent=args.chase_agent,
        )
    except (ValueError, RuntimeError) as err:
        raise SystemExit(f"export_video: {err}")

    t0 = time.perf_counter()
    with renderer:
        if args.episodes > 1:
            keys = jax.vmap(jax.random.PRNGKey)(np.arange(args.seed, args.seed + args.episodes))
            traces = render.record_batch(rollout_env, policy, keys, args.steps)
            t1 = time.perf_counter()
            n = render.export_grid(renderer, traces, args.out, args.cols, args.fps, not args.no_progress)
            captured = sum(traces.episode(b).capture_step() is not None for b in range(args.episodes))
            summary = f"{args.episodes} episodes, {captured} captured"
        else:
            trace = render.record(rollout_env, policy, jax.random.PRNGKey(args.seed), args.steps)
            t1 = time.perf_counter()
            capture = trace.capture_step()
            summary = f"captured at step {capture}" if capture is not None else f"not captured in {trace.length()} steps"
            if Path(args.out).suffix.lower() == ".png":
                write_frame(render, renderer, trace, args)
                n = 1
            else:
                n = render.export_episode(renderer, trace, args.out, args.camera, args.fps, not args.no_progress,
                                          args.stride)
    t2 = time.perf_counter()
    print(f"{args.size} m arena ({args.family}), layout {args.layout}, seed {args.seed}, {args.controller if args.checkpoint is None else args.checkpoint}: "
          f"{summary}")
    print(f"wrote {args.out}: {n} frame(s); rollout {t1 - t0:.1f} s (incl. compile), "
          f"render+encode {t2 - t1:.1f} s, total {t2 - t0:.1f} s")


def write_frame(render, renderer, trace, args: argparse.Namespace) -> None:
    """Writes one frame as PNG; with --compare, prints its difference from a reference PNG."""
    import imageio.v2 as imageio
    import numpy as np

    t = trace.length() if args.frame == -1 else args.frame
    if not 0 <= t <= trace.length():
        raise SystemExit(f"export_video: --frame must be in [0, {trace.length()}] (or -1 for the last), got {t}")
    image = renderer.frame(trace, t, args.camera)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    imageio.imwrite(args.out, image)
    poses = [[round(float(v), 3) for v in row] for row in np.asarray(trace.pose[t])]
    print(f"frame t={t} {image.shape[1]}x{image.shape[0]}, mean RGB {np.round(image.reshape(-1, 3).mean(0), 2).tolist()}, "
          f"robot poses {poses}")
    if args.compare is not None:
        ref = np.asarray(imageio.imread(args.compare))[..., :3]
        if ref.shape != image.shape:
            raise SystemExit(f"export_video: reference {args.compare} is {ref.shape}, frame is {image.shape}")
        diff = np.abs(ref.astype(np.int16) - image.astype(np.int16))
        print(f"vs {args.compare}: mean |diff| {diff.mean():.2f} / 255, pixels differing by > 32 in any "
              f"channel: {100 * (diff.max(-1) > 32).mean():.2f}%")


if __name__ == "__main__":
    sys.exit(main())
