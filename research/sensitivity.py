"""How far one method's evaluation outcomes move when its starts change by rounding-sized amounts.

    python -m research.sensitivity --method pid --size 20 --nudge 1e-6 1e-3 --out /tmp/nudge_pid_20
    python -m research.sensitivity --method pid --size 20 --tf32 --out /tmp/tf32_pid_20   # TF32-rounded products
    python -m research.sensitivity --method pgf_mappo --checkpoints checkpoints/chunk2/los --layer current --size 20 --nudge 1e-6 --out /tmp/nudge

Runs the method on `evaluate`'s starts (same layouts, spawns, evader keys and --seed; the same
--layout-set and --family choices) once as they are and once per NUDGE with every pursuer's start
heading turned by NUDGE radians, and pairs each nudged run with the un-nudged one episode by
episode (`evaluate.pair_counts`). On one device this is the spread that changes of the size of a
float32 rounding give: read differences between devices (other rounding, same starts) against it.
With two nudges or more, the table ends with the spread of SR over the runs (`spread`) beside the
binomial standard deviation of one run.
`--tf32` runs everything with the inputs of every float32 dot product rounded to TF32's 10-bit
mantissa (`tf32_dots`; `--tf32 physics` only those of the MJX substeps, `--tf32 rays` only those of
the ray casts, `--tf32 other` all but the MJX substeps': ray casts, the layer, the policy): a CPU emulation of the reduced precision JAX uses by default for float32
matrix products on recent NVIDIA GPUs (H100 / H200), to see whether that precision alone moves the
outcomes. It may over-state the GPU's rounding: there only the products XLA runs as matrix
multiplications on tensor cores are rounded (which ones is not measured here). Not Table I: writes nudge.{json,md} under --out, never a table1.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import time
from pathlib import Path

from jaxtyping import Array, Float

from pgf_mjx import cli, xla_flags


def nudge_headings(pose: Float[Array, "e r 3"], radians: float) -> Float[Array, "e r 3"]:
    """`pose` (x, y, heading per episode and robot) with every heading turned by `radians`."""
    return pose.at[..., 2].add(radians)


def round_to_tf32(x: Array) -> Array:
    """float32 `x` rounded to nearest on TF32's 10-bit mantissa (other dtypes unchanged)."""
    import jax
    import jax.numpy as jp

    if x.dtype != jp.float32:
        return x
    bits = jax.lax.bitcast_convert_type(x, jp.uint32)
    bits = (bits + jp.uint32(1 << 12)) & jp.uint32(0xFFFFE000)  # drop 13 of the 23 mantissa bits, rounding
    return jax.lax.bitcast_convert_type(bits, jp.float32)


# `--tf32 SCOPE`: which float32 products are rounded, as a run's title names it
TF32_SCOPES = {
    "all": "",
    "physics": " in the MJX substeps only",  # products traced inside `physics.integrate`
    "rays": " in the ray casts only",  # `PursuitEnv.sense` (lidars, line of sight, FOV, the evader's rays) and `static_rays` (the belief map's)
    "evader_rays": " in the evader's rays only",  # the `EVADER_SENSORS` of `sense`: its perception and clearance
    "pursuer_rays": " in the pursuers' rays only",  # every other field of `sense`, and `static_rays`
    "fov_rays": " in the line-of-sight and FOV rays only",  # `target_los`, `target_visible`
    "lidar_rays": " in the lidar rays only",  # `wall_lidar`, `mate_lidar`
    "map_rays": " in the belief map's rays only",  # `static_rays`
    "other": " outside the MJX substeps",  # everything but `physics.integrate`
}
EVADER_SENSORS = ("evader_sees", "evader_clearance")  # the `Sensors` fields the evader reads


@contextlib.contextmanager
def tf32_dots(clear_caches: bool = True, scope: str = "all"):
    """Within the block, every `lax.dot_general` traced (jnp.dot, matmul, tensordot, flax's Dense;
    MJX's products) rounds its float32 inputs to TF32 first; `scope` (a key of `TF32_SCOPES`)
    restricts that to the products traced inside some functions. Where a scope takes only some
    fields of `PursuitEnv.sense`, `sense` is traced twice, rounded and not, and the fields
    combined. A function traced before the block would keep what it was traced with, so by
    default JAX's caches and the evaluator's compiled rollouts are dropped on entering and on
    leaving (`clear_caches=False` only for functions never traced before)."""
    import jax
    import jax.numpy as jp
    from jax._src.lax import lax as lax_internal

    from pgf_mjx.eval import evaluate
    from pgf_mjx.sim import physics
    from pgf_mjx.sim.env import PursuitEnv, Sensors

    if scope not in TF32_SCOPES:
        raise ValueError(f"scope must be one of {tuple(TF32_SCOPES)}, got {scope!r}")

    def clear():
        if clear_caches:
            jax.clear_caches()
            evaluate._COMPILED.clear()

    full = lax_internal.dot_general
    if getattr(full, "rounds_to_tf32", False):
        raise RuntimeError("tf32_dots is already active")
    rounding = {"on": scope in ("all", "other")}  # read at trace time

    def dot_general(lhs, rhs, *args, **kwargs):
        if rounding["on"]:
            lhs, rhs = round_to_tf32(jp.asarray(lhs)), round_to_tf32(jp.asarray(rhs))
        return full(lhs, rhs, *args, **kwargs)

    # jnp.dot, matmul, ... are jitted functions whose traces JAX caches by shapes and by its trace
    # context, not by `rounding`: a product traced rounded in one scope would be reused unrounded
    # in another of the same shapes. JAX's default matmul precision is part of that context (and
    # does not change a CPU's float32 products), so each rounding state traces under its own tag
    tag = {True: "tensorfloat32", False: "float32"}

    def call(fn, on: bool, *args, **kwargs):
        before, rounding["on"] = rounding["on"], on
        try:
            with jax.default_matmul_precision(tag[on]):
                return fn(*args, **kwargs)
        finally:
            rounding["on"] = before

    def scoped(fn, on: bool):
        return lambda *args, **kwargs: call(fn, on, *args, **kwargs)

    def merged(fn, rounded_fields: tuple[str, ...]):
        """`fn` (returning `Sensors`) traced with and without rounding, `rounded_fields` taken
        from the rounded one."""
        def wrapped(*args, **kwargs):
            rounded, exact = call(fn, True, *args, **kwargs), call(fn, False, *args, **kwargs)
            return exact.replace(**{f: getattr(rounded, f) for f in rounded_fields})

        return wrapped

    pursuer_sensors = tuple(f.name for f in dataclasses.fields(Sensors) if f.name not in EVADER_SENSORS)
    # (owner, attribute, wrapper) of the functions whose products the scope sets apart
    patches = {
        "all": [], "physics": [(physics, "integrate", lambda f: scoped(f, True))],
        "other": [(physics, "integrate", lambda f: scoped(f, False))],
        "rays": [(PursuitEnv, "sense", lambda f: scoped(f, True)), (PursuitEnv, "static_rays", lambda f: scoped(f, True))],
        "evader_rays": [(PursuitEnv, "sense", lambda f: merged(f, EVADER_SENSORS))],
        "pursuer_rays": [(PursuitEnv, "sense", lambda f: merged(f, pursuer_sensors)),
                         (PursuitEnv, "static_rays", lambda f: scoped(f, True))],
        "fov_rays": [(PursuitEnv, "sense", lambda f: merged(f, ("target_los", "target_visible")))],
        "lidar_rays": [(PursuitEnv, "sense", lambda f: merged(f, ("wall_lidar", "mate_lidar")))],
        "map_rays": [(PursuitEnv, "static_rays", lambda f: scoped(f, True))],
    }[scope]
    originals = [(owner, name, getattr(owner, name)) for owner, name, _ in patches]
    dot_general.rounds_to_tf32 = True
    clear()
    lax_internal.dot_general = jax.lax.dot_general = dot_general
    for owner, name, wrap in patches:
        setattr(owner, name, wrap(getattr(owner, name)))
    try:
        with jax.default_matmul_precision(tag[rounding["on"]]) if patches else contextlib.nullcontext():
            yield
    finally:
        lax_internal.dot_general = jax.lax.dot_general = full
        for owner, name, fn in originals:
            setattr(owner, name, fn)
        clear()


def tf32_words(scope: str | None) -> str:
    """How a title names the TF32 emulation of a run (`--tf32 SCOPE`)."""
    return "" if scope is None else f", TF32-rounded dot products{TF32_SCOPES[scope]}"


def nudged_runs(evaluator, setup: tuple, nudges: list[float]) -> list[dict]:
    """One row per nudge (0 first, the starts as they are): Table I statistics of the method
    (`setup`: its PGF switches and policy, as `evaluate.method_setup` gives them) on
    `evaluator`'s starts with the headings turned, paired with the un-nudged run."""
    from pgf_mjx.eval import evaluate, rule_eval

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
                         "captured": [bool(c) for c in res["captured"]],
                         "compile_s": res["compile_s"], "run_s": res["run_s"]})
    finally:
        evaluator.pose = pose
    return rows


SPREAD_MIN_RUNS = 3  # the un-nudged run and two nudges: the table and the JSON show the spread from here


def spread(rows: list[dict]) -> dict:
    """How the capture rate varies over the runs of `rows` (the un-nudged run and every nudge):
    mean and sample standard deviation of SR, against the standard deviation one run of that many
    episodes would have if each were an independent draw at the mean SR (binomial); and how many
    episodes were captured in every run, in none, in some. Where the nudges scramble which
    episodes are captured, the runs are resamples, and a spread at the binomial figure says any
    one run's SR is one such draw."""
    import numpy as np

    if len(rows) < 2:
        raise ValueError(f"a spread needs at least 2 runs, got {len(rows)}")
    sr = np.array([r["sr"] for r in rows])
    captured = np.array([r["captured"] for r in rows], bool)  # (runs, episodes)
    episodes = captured.shape[1]
    mean = float(sr.mean())
    return {"runs": len(rows), "episodes": episodes, "sr_mean": mean, "sr_sd": float(sr.std(ddof=1)),
            "binomial_sd": float(np.sqrt(mean * (1 - mean) / episodes)),
            "captured_in_every_run": int(captured.all(0).sum()), "captured_in_none": int((~captured).all(0).sum()),
            "captured_in_some": int((captured.any(0) & ~captured.all(0)).sum())}


def markdown(rows: list[dict], title: str) -> str:
    from pgf_mjx.eval.rule_eval import sr_steps_cells

    lines = [title, "", "| heading nudge (rad) | SR (95% CI) | mean / median steps | both / un-nudged only / nudged only / neither | McNemar p |",
             "|---|---|---|---|---|"]
    for r in rows:
        p = r["paired_with_unnudged"]
        lines.append(f"| {r['nudge_rad']:g} | {sr_steps_cells(r)} "
                     f"| {p['both']} / {p['only_reference']} / {p['only_method']} / {p['neither']} | {p['mcnemar_p']:.3g} |")
    if len(rows) >= SPREAD_MIN_RUNS:
        sp = spread(rows)
        lines += ["", f"Over the {sp['runs']} runs: SR {100 * sp['sr_mean']:.1f}% on average, standard deviation "
                      f"{100 * sp['sr_sd']:.1f} points (one run's binomial standard deviation at that SR: "
                      f"{100 * sp['binomial_sd']:.1f}); episodes captured in every run / in some / in none: "
                      f"{sp['captured_in_every_run']} / {sp['captured_in_some']} / {sp['captured_in_none']}."]
    return "\n".join(lines) + "\n"


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def main(argv=None) -> None:
    xla_flags.set_defaults()  # first: JAX reads XLA_FLAGS once, when a check below may already start it
    from pgf_mjx.eval import evaluate, rule_eval

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--method", default="pid", help=f"one of: {', '.join(evaluate.METHODS)} (or a --policy NAME)")
    cli.add_episode_flags(p, size=20)
    cli.add_policy_flags(p)
    p.add_argument("--nudge", type=float, nargs="*", default=[], metavar="RAD",
                   help="heading turns in radians, each run beside the un-nudged starts (e.g. 1e-6 1e-3 -0.001)")
    p.add_argument("--tf32", nargs="?", const="all", default=None, choices=list(TF32_SCOPES), metavar="SCOPE",
                   help="round float32 dot products' inputs to TF32 (CPU emulation of the GPU default): all of them "
                        "(default), or only those " + ", ".join(f"{k}:{w.removesuffix(' only')}" for k, w in TF32_SCOPES.items() if k != "all"))
    p.add_argument("--out", required=True, help="folder for nudge.json and nudge.md")
    args, unknown = p.parse_known_args(argv)
    if unknown:
        if all(_is_float(x) for x in unknown):  # argparse takes "-1e-3" for an option, not a number
            p.error(f"write negative --nudge turns as decimals (e.g. -0.001), not {' '.join(unknown)}")
        p.error(f"unrecognized arguments: {' '.join(unknown)}")
    if any(not abs(n) < 3.2 for n in args.nudge):  # also refuses nan and inf
        p.error(f"--nudge takes small heading turns in radians (|RAD| < 3.2), got {args.nudge}")
    policies = evaluate.parse_policies(p, args.policy)
    if args.method == "all":
        p.error("--method takes one method (not all)")
    try:
        (method,) = evaluate.resolve([args.method], policies)
        evaluate.check_family(args.family, [args.size], "--size")
        setup = evaluate.method_setup(method, args.checkpoints, policies, args.layer)
    except (ValueError, FileNotFoundError) as e:
        p.error(str(e))
    meta = rule_eval.device_meta()
    device = meta["device"]
    t0 = time.perf_counter()
    ev = evaluate.Evaluator(args.size, args.episodes, args.layouts, args.steps, args.seed, args.layout_set, args.family)
    with tf32_dots(scope=args.tf32) if args.tf32 else contextlib.nullcontext():
        rows = nudged_runs(ev, setup, args.nudge)
    title = (f"{method} on {args.size}x{args.size} ({args.family}, {args.layout_set} layouts), {args.episodes} episodes, "
             f"seed {args.seed}, start headings turned ({device}{tf32_words(args.tf32)})")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    extra = {"spread": spread(rows)} if len(rows) >= SPREAD_MIN_RUNS else {}
    (out / "nudge.json").write_text(json.dumps({**meta, "args": vars(args), "rows": rows, **extra}, indent=1))
    table = markdown(rows, title)
    (out / "nudge.md").write_text(table)
    print(table)
    print(f"total {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
