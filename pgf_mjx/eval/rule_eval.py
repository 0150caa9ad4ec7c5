"""Rule-based evaluation of the PGF layer: the PID (Rule) rows of Table I and the coverage
comparison (PGF allocation, w/o Angle Suppression, Greedy, Random), no learning involved.

    python -m pgf_mjx.eval.rule_eval --sizes 10 15 20 --episodes 200 --layouts 50 --coverage-episodes 64 --out results
    python -m pgf_mjx.eval.rule_eval --sizes --coverage-sizes 10 15 20 --coverage-episodes 64 --out results   # coverage only
    python -m pgf_mjx.eval.rule_eval --sizes 20 --episodes 32 --layouts 16 --layout-set dev --seed 7 \
        --coverage-episodes 0 --pgf search_memory=0 --out /tmp/screen   # a screen on dev layouts

Episodes: on 15x15 and 20x20, episode i uses evaluation layout i mod L (L = --layouts, seeds
`layout.EVAL_SEED_OFFSET + j`) and its precomputed spawn configuration (i div L); on 10x10 the
fixed training map with spawn configuration i mod 64; headings from the seed. Evaluation settings:
curriculum stage 5 (R_fov 2.0 m, evader 1.3 m/s), T_max 512. Every method sees the same starts.
`--layout-set dev` draws the 15/20 m layouts from the training (dev) seeds instead, for choosing
settings without touching the evaluation layouts; `--pgf KEY=VALUE` overrides `PGFConfig` fields
for every run of the call. Coverage runs ignore the evader (`PGFConfig.search_only`, capture off)
for the full 512 steps and report the team's observed fraction of free cells per step.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import platform
import time
from pathlib import Path

from pgf_mjx import xla_flags
from pgf_mjx.methods import METHODS

COVERAGE_METHODS = ("pgf", "no_suppression", "greedy", "random")


def wilson(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def summarise(captured, steps, collisions) -> dict:
    """Table I statistics of per-episode outcomes (captured bool, steps int, collisions int)."""
    import numpy as np

    captured = np.asarray(captured, bool)
    steps = np.asarray(steps)
    collisions = np.asarray(collisions)
    n = int(captured.size)
    k = int(captured.sum())
    lo, hi = wilson(k, n)
    won = steps[captured]
    return {
        "episodes": n,
        "sr": k / n if n else 0.0,
        "sr_ci95": [lo, hi],
        "mean_steps": float(won.mean()) if k else None,
        "median_steps": float(np.median(won)) if k else None,
        "collision_rate": float(np.mean(collisions > 0)) if n else 0.0,
        "clean_capture_rate": float(np.mean(captured & (collisions == 0))) if n else 0.0,
    }


def sr_steps_cells(r: dict) -> str:
    """The Markdown cells "SR (CI) | mean / median steps" of one `summarise` row (no outer bars)."""
    ms = "-" if r["mean_steps"] is None else f"{r['mean_steps']:.0f} / {r['median_steps']:.0f}"
    return f"{100 * r['sr']:.1f}% ({100 * r['sr_ci95'][0]:.0f}-{100 * r['sr_ci95'][1]:.0f}) | {ms}"


def table_cells(r: dict) -> str:
    """The Markdown cells of one `summarise` row (size, SR with CI, steps, collision, clean capture)."""
    return (f"| {r['size']}x{r['size']} | {sr_steps_cells(r)} "
            f"| {100 * r['collision_rate']:.0f}% | {100 * r['clean_capture_rate']:.0f}% |")


def device_meta() -> dict:
    """What a results file records of the device and what compiles for it, since both move the
    episodes: "platform:kind"; JAX's default float32 matmul precision (`JAX_DEFAULT_MATMUL_PRECISION`;
    "default" is the backend's own: reduced (TF32) on recent NVIDIA GPUs, full on CPUs); the JAX
    version; and the `XLA_FLAGS` in force (GPU autotuning flags among them)."""
    import os

    import jax

    d = jax.devices()[0]
    return {"device": f"{d.platform}:{d.device_kind}", "matmul_precision": str(jax.config.jax_default_matmul_precision or "default"),
            "jax": jax.__version__, "xla_flags": os.environ.get("XLA_FLAGS", "")}


def make_envs(size: int, layouts: int, pgf_overrides: dict, env_overrides: dict | None = None):
    from pgf_mjx.sim.config import arena_config
    from pgf_mjx.sim.env import PursuitEnv
    from pgf_mjx.guidance.pgf import PGFEnv, make_pgf_config

    env = PursuitEnv(arena_config(size, layouts, **(env_overrides or {})))
    return PGFEnv(env, make_pgf_config(**pgf_overrides))


def starts(pe, n: int, seed: int):
    """(layout index, pose) of episode i = 0..n-1 (see the module docstring)."""
    import jax
    import jax.numpy as jp
    import numpy as np

    bank = pe.env.bank
    n_layouts, n_configs = len(bank), bank.spawns.shape[1]
    i = np.arange(n)
    lay = i % n_layouts
    conf = (i // n_layouts) % n_configs
    xy = bank.spawns[lay, conf]  # (n, r, 2)
    heading = jax.random.uniform(jax.random.PRNGKey(seed), xy.shape[:2], minval=-math.pi, maxval=math.pi)
    pose = jp.concatenate([jp.asarray(xy, jp.float32), heading[..., None]], axis=-1)
    return jp.asarray(lay, jp.int32), pose


def run(pe, method: str, n: int, seed: int, steps: int):
    """Rolls out `n` episodes at once; returns per-episode outcomes and the coverage curve."""
    import jax
    import numpy as np

    from pgf_mjx.guidance import pid
    from pgf_mjx.sim.rollout import rollout as run_episodes

    lay, pose = starts(pe, n, seed)
    keys = jax.random.split(jax.random.PRNGKey(seed + 1), n)

    def policy(s, key):
        if method == "random":
            return pid.random_action(pe, key)
        return pid.pid_action(pe, s)

    def act(key, s):  # the controller's carry: its PRNG key
        key, k = jax.random.split(key)
        return key, jax.vmap(policy)(s, jax.random.split(k, n))

    @jax.jit
    def rollout(lay, pose, keys):
        s0 = jax.vmap(pe.reset_to)(lay, pose, keys)
        last, _, cov = run_episodes(jax.vmap(pe.step), act, s0, steps, jax.random.PRNGKey(seed + 2),
                                    lambda s, a, nxt: nxt.info["coverage"])
        return last, cov

    t0 = time.perf_counter()
    last, cov = rollout(lay, pose, keys)
    jax.block_until_ready(last)
    wall = time.perf_counter() - t0
    out = {
        "captured": np.asarray(last.env.terminated),
        "steps": np.asarray(last.env.metrics.steps),
        "collisions": np.asarray(last.env.metrics.episode_collisions),
        "coverage": np.asarray(cov).T,  # (n, steps)
        "wall_s": wall,
    }
    return out


def coverage_config(method: str) -> dict:
    return {
        "pgf": {},
        "no_suppression": {"suppression": False},
        "greedy": {"allocator": "greedy"},
        "random": {},
    }[method]


def main(argv=None) -> None:
    xla_flags.set_defaults()  # first: JAX reads XLA_FLAGS once, when a check below may already start it
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    from pgf_mjx import cli

    cli.add_episode_flags(p, layouts=100, family=False, sizes_nargs="*")
    p.add_argument("--coverage-episodes", type=int, default=64, help="0 skips the coverage comparison")
    p.add_argument("--coverage-sizes", type=int, nargs="+", default=[20], choices=[10, 15, 20])
    p.add_argument("--coverage-layouts", type=int, default=16)
    p.add_argument("--coverage-methods", nargs="+", default=list(COVERAGE_METHODS), choices=COVERAGE_METHODS)
    p.add_argument("--pgf", nargs="*", default=[], metavar="KEY=VALUE", help="PGFConfig overrides for every run")
    p.add_argument("--out", default="results")
    args = p.parse_args(argv)
    args.pgf = cli.pgf_overrides(p, args.pgf)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    meta = {**device_meta(), "host": platform.node(), "args": vars(args)}
    device = meta["device"]
    rows = []
    for size in args.sizes:
        t0 = time.perf_counter()
        pe = make_envs(size, args.layouts, args.pgf, {"layout_set": args.layout_set})
        res = run(pe, "pid", args.episodes, args.seed, args.steps)
        row = {"method": "PID (Rule)", "size": size, **summarise(res["captured"], res["steps"], res["collisions"]),
               "paper_sr": METHODS["pid"].paper[size][0], "paper_steps": METHODS["pid"].paper[size][1],
               "rollout_s": res["wall_s"], "total_s": time.perf_counter() - t0}
        rows.append(row)
        print(json.dumps(row), flush=True)
        (out / "pid_table.json").write_text(json.dumps({**meta, "rows": rows}, indent=1))

    if rows:
        lines = [
            f"PID (Rule), {args.episodes} episodes per size, R_fov 2.0 m, evader 1.3 m/s, T_max {args.steps} ({device}).",
            "",
            "| size | SR (95% CI) | mean / median steps | collision rate | clean capture | paper SR / steps |",
            "|---|---|---|---|---|---|",
        ]
        for r in rows:
            lines.append(f"{table_cells(r)} {100 * r['paper_sr']:.0f}% / {r['paper_steps']} |")
        (out / "pid_table.md").write_text("\n".join(lines) + "\n")
        print("\n".join(lines))

    if args.coverage_episodes > 0:
        for size in args.coverage_sizes:
            coverage(size, args, out, meta)
        print(coverage_figure(out))


def coverage(size: int, args, out: Path, meta: dict) -> None:
    """The coverage comparison on one size: coverage_<size>.csv / .json / .png under `out`."""
    import numpy as np

    curves = {}
    for method in args.coverage_methods:
        pe = make_envs(size, args.coverage_layouts, {**args.pgf, **coverage_config(method), "search_only": True},
                       {"capture_radius": 0.0, "layout_set": args.layout_set})
        res = run(pe, method, args.coverage_episodes, args.seed, args.steps)
        curves[method] = res["coverage"].mean(axis=0)
        with open(out / f"coverage_{size}.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["step", *curves])
            for t in range(args.steps):
                w.writerow([t + 1, *(f"{curves[m][t]:.4f}" for m in curves)])
        print(f"coverage {size}x{size} {method}: final {curves[method][-1]:.3f}", flush=True)
    summary = {}
    for m, c in curves.items():
        hit = np.nonzero(c >= 0.8)[0]
        summary[m] = {"steps_to_80": int(hit[0]) + 1 if hit.size else None, "final": float(c[-1]),
                      "at_200": float(c[min(199, len(c) - 1)])}
    (out / f"coverage_{size}.json").write_text(json.dumps({**meta, "size": size, "summary": summary}, indent=1))
    print(f"| {size}x{size} method | steps to 80% (mean curve) | coverage at 200 | at {args.steps} |")
    print("|---|---|---|---|")
    for m, s in summary.items():
        print(f"| {m} | {s['steps_to_80'] or 'never'} | {100 * s['at_200']:.1f}% | {100 * s['final']:.1f}% |")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.5))
    for m, c in curves.items():
        ax.plot(np.arange(1, len(c) + 1), 100 * c, label=m)
    ax.axhline(80, color="grey", lw=0.8, ls="--")
    ax.set_xlabel("step")
    ax.set_ylabel("team coverage of free cells (%)")
    ax.set_title(f"{size}x{size}, {args.coverage_episodes} episodes")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / f"coverage_{size}.png", dpi=120)
    plt.close(fig)


def coverage_figure(folder: Path, sizes=(10, 15, 20)) -> Path:
    """coverage.png: the coverage_<size>.csv curves of `folder` side by side."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    sizes = [s for s in sizes if (folder / f"coverage_{s}.csv").exists()]
    if not sizes:
        raise FileNotFoundError(f"no coverage_<size>.csv in {folder}: run `python -m pgf_mjx.eval.rule_eval --coverage-sizes ...` first")
    fig, axes = plt.subplots(1, len(sizes), figsize=(4.2 * len(sizes), 3.4), squeeze=False)
    for ax, size in zip(axes[0], sizes):
        with open(folder / f"coverage_{size}.csv") as f:
            rows = list(csv.reader(f))
        names, data = rows[0][1:], np.array(rows[1:], float)
        for i, m in enumerate(names):
            ax.plot(data[:, 0], 100 * data[:, i + 1], label=m)
        ax.axhline(80, color="grey", lw=0.8, ls="--")
        ax.set_title(f"{size}x{size}")
        ax.set_xlabel("step")
    axes[0][0].set_ylabel("team coverage of free cells (%)")
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(folder / "coverage.png", dpi=110)
    plt.close(fig)
    return folder / "coverage.png"


if __name__ == "__main__":
    main()
