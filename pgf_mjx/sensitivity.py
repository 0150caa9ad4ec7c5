"""How far one method's evaluation outcomes move when its starts change by rounding-sized amounts.

    python -m pgf_mjx.sensitivity --method pid --size 20 --nudge 1e-6 1e-3 --out results/screens/heading_nudge_pid_20
    python -m pgf_mjx.sensitivity --method pgf_mappo --checkpoints checkpoints/ft20 --size 20 --nudge 1e-6

Runs the method on `evaluate`'s starts (same layouts, spawns, evader keys and --seed; the same
--layout-set and --family choices) once as they are and once per NUDGE with every pursuer's start
heading turned by NUDGE radians, and pairs each nudged run with the un-nudged one episode by
episode (`evaluate.pair_counts`). On one device this is the spread that changes of the size of a
float32 rounding give: read differences between devices (other rounding, same starts) against it.
Not Table I: writes nudge.{json,md} under --out, never a table1.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from jaxtyping import Array, Float


def nudge_headings(pose: Float[Array, "e r 3"], radians: float) -> Float[Array, "e r 3"]:
    """`pose` (x, y, heading per episode and robot) with every heading turned by `radians`."""
    return pose.at[..., 2].add(radians)


def nudged_runs(evaluator, setup: tuple, nudges: list[float]) -> list[dict]:
    """One row per nudge (0 first, the starts as they are): Table I statistics of the method
    (`setup`: its PGF switches and policy, as `evaluate.method_setup` gives them) on
    `evaluator`'s starts with the headings turned, paired with the un-nudged run."""
    from pgf_mjx import evaluate, rule_eval

    switches, policy = setup
    pose = evaluator.pose
    rows, base = [], None
    try:
        for radians in [0.0] + [n for n in nudges if n != 0.0]:
            evaluator.pose = nudge_headings(pose, radians)
            res = evaluator.run(switches, policy)
            base = res["captured"] if base is None else base
            rows.append({"nudge_rad": radians, "starts": evaluator.starts,
                         **rule_eval.summarise(res["captured"], res["steps"], res["collisions"]),
                         "paired_with_unnudged": evaluate.pair_counts(base, res["captured"]),
                         "compile_s": res["compile_s"], "run_s": res["run_s"]})
    finally:
        evaluator.pose = pose
    return rows


def markdown(rows: list[dict], title: str) -> str:
    lines = [title, "", "| heading nudge (rad) | SR (95% CI) | mean / median steps | both / un-nudged only / nudged only / neither | McNemar p |",
             "|---|---|---|---|---|"]
    for r in rows:
        p, (lo, hi) = r["paired_with_unnudged"], r["sr_ci95"]
        steps = "-" if r["mean_steps"] is None else f"{r['mean_steps']:.0f} / {r['median_steps']:.0f}"
        lines.append(f"| {r['nudge_rad']:g} | {100 * r['sr']:.1f}% ({100 * lo:.0f}-{100 * hi:.0f}) | {steps} "
                     f"| {p['both']} / {p['only_reference']} / {p['only_method']} / {p['neither']} | {p['mcnemar_p']:.3g} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    from pgf_mjx import evaluate
    from pgf_mjx.layout import FAMILIES

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--method", default="pid", help=f"one of: {', '.join(evaluate.METHODS)} (or a --policy NAME)")
    p.add_argument("--size", type=int, default=20, choices=[10, 15, 20])
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--layouts", type=int, default=50)
    p.add_argument("--steps", type=int, default=512, help="T_max")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--layout-set", default="eval", choices=["eval", "dev"])
    p.add_argument("--family", default="dense", choices=list(FAMILIES))
    p.add_argument("--checkpoints", default="checkpoints")
    p.add_argument("--policy", action="append", default=[], metavar="NAME=DIR")
    p.add_argument("--nudge", type=float, nargs="+", required=True, metavar="RAD",
                   help="heading turns in radians, each run beside the un-nudged starts (e.g. 1e-6 1e-3)")
    p.add_argument("--out", required=True, help="folder for nudge.json and nudge.md")
    args = p.parse_args(argv)
    if any(not abs(n) < 3.2 for n in args.nudge):  # also refuses nan and inf
        p.error(f"--nudge takes small heading turns in radians (|RAD| < 3.2), got {args.nudge}")
    policies = evaluate.parse_policies(p, args.policy)
    if args.method == "all":
        p.error("--method takes one method (not all)")
    try:
        (method,) = evaluate.resolve([args.method], policies)
        evaluate.check_family(args.family, [args.size])
        setup = evaluate.method_setup(method, args.checkpoints, policies)
    except (ValueError, FileNotFoundError) as e:
        p.error(str(e))
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_cpu_enable_concurrency_optimized_scheduler=false").strip()
    import jax

    device = f"{jax.devices()[0].platform}:{jax.devices()[0].device_kind}"
    t0 = time.perf_counter()
    ev = evaluate.Evaluator(args.size, args.episodes, args.layouts, args.steps, args.seed, args.layout_set, args.family)
    rows = nudged_runs(ev, setup, args.nudge)
    title = (f"{method} on {args.size}x{args.size} ({args.family}, {args.layout_set} layouts), {args.episodes} episodes, "
             f"seed {args.seed}, start headings turned ({device})")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "nudge.json").write_text(json.dumps({"device": device, "args": vars(args), "rows": rows}, indent=1))
    (out / "nudge.md").write_text(markdown(rows, title))
    print(markdown(rows, title))
    print(f"total {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
