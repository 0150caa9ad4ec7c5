"""Per-step compute time of each method: single-env latency (policy + env step, one arena) on this
machine's first device, and the figure beside the batched GPU throughput of an evaluation run.

    python -m research.compute_time --methods all --sizes 10 15 20 --out results/eval       # latency_<platform>.csv
    python -m research.compute_time --plot results/eval                                     # compute_time.png

One control step = the method's action (the recurrent policy's forward pass, or the PID rule) and
`PGFEnv.step` (physics, sensing, belief, HFSM, allocation, A* on the replanning ticks, reward,
observation), jitted for one arena and timed over --steps steps after a warm-up, each waited for.
The PGF layer's replanning runs on one step in k = 3, so the steps' times differ: mean and
median are both reported. The batched throughput is the evaluation's own (timing.csv of
`pgf_mjx.eval.evaluate`: episodes x T_max / rollout seconds, finished episodes still stepped, on the
device that run used).
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

from pgf_mjx import cli, xla_flags


def latency(size: int, method: str, steps: int, checkpoints: str = "checkpoints", seed: int = 0,
            layer: str | None = None) -> dict:
    """Per-step wall times (ms) of one arena driven by `method`."""
    import jax
    import numpy as np

    from pgf_mjx.eval import evaluate, rule_eval
    from pgf_mjx.learn import checkpoint
    from pgf_mjx.guidance import pid

    switches, policy = evaluate.method_setup(method, checkpoints, {}, layer)
    pe = rule_eval.make_envs(size, 4, switches)
    lay, pose = rule_eval.starts(pe, 1, seed)
    s = jax.jit(pe.reset_to)(lay[0], pose[0], jax.random.PRNGKey(seed + 1))
    if policy is None:
        step = jax.jit(lambda w, s, h: (pe.step(s, pid.pid_action(pe, s)), h))
        w, h = {}, jax.numpy.zeros((1,))
    else:
        w = policy.weights()
        h = policy.nets.initial_hidden(pe.n_pursuers)

        def one(w, s, h):
            h, action = checkpoint.apply_policy(policy.nets, w, h, s.obs)
            return pe.step(s, action), h

        step = jax.jit(one)
    t0 = time.perf_counter()
    s, h = jax.block_until_ready(step(w, s, h))
    compile_s = time.perf_counter() - t0
    for _ in range(9):  # warm-up
        s, h = jax.block_until_ready(step(w, s, h))
    times = []
    for _ in range(steps):
        t0 = time.perf_counter()
        s, h = jax.block_until_ready(step(w, s, h))
        times.append(time.perf_counter() - t0)
    ms = 1e3 * np.asarray(times)
    return {"method": method, "size": size, "mean_ms": float(ms.mean()), "median_ms": float(np.median(ms)),
            "p90_ms": float(np.percentile(ms, 90)), "steps": steps, "compile_s": compile_s,
            "device": f"{jax.devices()[0].platform}:{jax.devices()[0].device_kind}"}


def plot(folder: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pgf_mjx.eval.evaluate import METHODS

    lat = list(csv.DictReader(open(folder / "latency_cpu.csv"))) if (folder / "latency_cpu.csv").exists() else []
    thr = list(csv.DictReader(open(folder / "timing.csv"))) if (folder / "timing.csv").exists() else []
    if not lat and not thr:
        raise FileNotFoundError(f"neither latency_cpu.csv nor timing.csv in {folder}")
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    devices = ", ".join(sorted({r["device"].split(":", 1)[-1] for r in thr})) if thr else ""
    for ax, rows, key, title in ((axes[0], lat, "mean_ms", "single-env latency per step, CPU (ms)"),
                                 (axes[1], thr, "env_steps_per_s", f"batched evaluation, 200 arenas, env-steps/s\n{devices}")):
        methods = [m for m in METHODS if any(r["method"] == m for r in rows)]
        sizes = sorted({int(r["size"]) for r in rows})
        width = 0.8 / max(1, len(methods))
        for i, m in enumerate(methods):
            vals = [next((float(r[key]) for r in rows if r["method"] == m and int(r["size"]) == s), 0.0) for s in sizes]
            ax.bar([j + i * width for j in range(len(sizes))], vals, width, label=METHODS[m].label,
                   color=f"C{list(METHODS).index(m)}")  # one colour per method in both panels
        ax.set_xticks([j + 0.4 - width / 2 for j in range(len(sizes))], [f"{s}x{s}" for s in sizes])
        ax.set_title(title, fontsize=10)
    for ax in axes:
        ax.legend(fontsize=7)
    fig.tight_layout()
    out = folder / "compute_time.png"
    fig.savefig(out, dpi=120)
    return out


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--methods", nargs="+", default=["all"])
    p.add_argument("--sizes", type=int, nargs="+", default=[10, 15, 20], choices=[10, 15, 20])
    p.add_argument("--steps", type=int, default=60, help="timed steps per method and size")
    cli.add_policy_flags(p)
    p.add_argument("--out", default="results/eval")
    p.add_argument("--plot", metavar="FOLDER", default=None, help="only draw compute_time.png from FOLDER's CSVs")
    args = p.parse_args(argv)
    if args.plot:
        print(plot(Path(args.plot)))
        return
    xla_flags.set_defaults(autotune=True)  # before JAX starts; timings keep XLA's GPU autotuning (pgf_mjx/xla_flags.py)
    import jax

    from pgf_mjx.eval import evaluate

    try:
        methods = evaluate.resolve(args.methods)
    except ValueError as e:
        p.error(str(e))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"latency_{jax.devices()[0].platform}.csv"
    rows = []
    for size in args.sizes:
        for m in methods:
            rows.append(latency(size, m, args.steps, args.checkpoints, layer=args.layer))
            with open(path, "w", newline="") as f:
                w = csv.DictWriter(f, list(rows[0]))
                w.writeheader()
                w.writerows(rows)
            r = rows[-1]
            print(f"{m:>16} {size}x{size}: mean {r['mean_ms']:.2f} ms, median {r['median_ms']:.2f} ms (compile {r['compile_s']:.0f} s)",
                  flush=True)
    print(path)


if __name__ == "__main__":
    main()
