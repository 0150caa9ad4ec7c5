"""Why episodes fail: every episode of one method, on the Table I starts, sorted into captured,
seen and lost (the target was detected at least once, then escaped) and never seen (no pursuer
ever had it in its field of view), with the pursuer-target distances that explain the split.

    python -m research.anatomy --method pid --size 15 --episodes 64 --layout-set dev --seed 11
    python -m research.anatomy --method pgf_mappo --checkpoints checkpoints/chunk2/los --layer current --size 15 --layout-set dev
    python -m research.anatomy --method pgf_mappo --checkpoints checkpoints/chunk2/los --layer current --size 20 --guidance   # A* vs straight line
    python -m research.anatomy --method pgf_mappo --checkpoints checkpoints/chunk2/los --layer current --size 20 --evader-range 3   # a what-if
    python -m research.anatomy --method pid --size 20 --pgf allocator=greedy   # a layer switch (dev layouts)

Per episode (until it ends; each figure is read from the state after a step, so the spawn state
itself is not counted): the first step the target is visible (-1: never), the steps it is visible,
the closest any pursuer comes to it, the steps some pursuer is within R_fov of it (in view or
occluded), and the steps the evader perceives a pursuer (it flees then). `--guidance` (methods with A* guidance)
adds how far the A* guidance is from what Euclidean guidance would give on the same steps: per
HFSM mode, over agent-steps whose sub-goal is more than 1 m away, the share where the A* direction
is more than 45 / 90 deg off the straight line to the sub-goal, and where the A* distance exceeds
the straight-line one by more than 20% (a detour); and the same fractions by the straight-line
distance to the sub-goal (1-3, 3-6, 6+ m, every mode). `--evader-range M` runs the same starts against an
evader that perceives pursuers at M m instead of the frozen evader's 4 m (`EnvConfig.evader_perception_range`):
a diagnostic of how much its perception advantage over R_fov costs, never a setting to evaluate with. The starts,
headings and evader keys are `evaluate`'s for the same --size, --layouts, --episodes, --seed and
--layout-set; choose on dev layouts, never on the evaluation ones.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

OUTCOMES = ("captured", "seen_lost", "never_seen")


def trace_step(pe, s) -> dict:
    """What a batched PGF state after one step records: target visible to some pursuer, the
    evader perceiving some pursuer, the closest pursuer's distance, R_fov, and the episode's end."""
    import jax.numpy as jp

    n = pe.n_pursuers
    gap = jp.linalg.norm(s.env.pose[:, :n, :2] - s.env.pose[:, n:, :2], axis=-1)
    return {"seen": jp.any(s.env.sensors.target_visible, axis=-1), "evader_sees": jp.any(s.env.sensors.evader_sees, axis=-1),
            "distance": jp.min(gap, axis=-1), "r_fov": s.env.params.r_fov, "done": s.done}


def running(done) -> np.ndarray:
    """(T, E) bool: the episode was still running before step t, so step t counts (the ending step
    included), from `done` (T, E) after each step."""
    done = np.asarray(done, bool)
    return ~np.vstack([np.zeros((1, done.shape[1]), bool), done[:-1]])


def classify(captured, seen, evader_sees, distance, r_fov, done) -> list[dict]:
    """Per-episode anatomy from a (T, E) trace (`trace_step` stacked over T steps; `done` after
    each step) and the episodes' `captured` (E,): steps count while the episode runs, i.e. up to
    and including the step that ends it."""
    captured = np.asarray(captured, bool)
    seen, evader_sees, done = (np.asarray(x, bool) for x in (seen, evader_sees, done))
    distance, r_fov = np.asarray(distance, float), np.asarray(r_fov, float)
    if seen.ndim != 2 or seen.shape[1] != captured.shape[0]:
        raise ValueError(f"trace must be (steps, episodes) with episodes = {captured.shape[0]}, got {seen.shape}")
    live = running(done)
    out = []
    for e in range(captured.shape[0]):
        on = live[:, e]
        vis = seen[:, e] & on
        first = int(np.argmax(vis)) if vis.any() else -1
        outcome = "captured" if captured[e] else ("seen_lost" if first >= 0 else "never_seen")
        out.append({
            "episode": e, "outcome": outcome, "first_seen": first, "seen_steps": int(vis.sum()),
            "min_distance": float(distance[on, e].min()) if on.any() else float("nan"),
            "steps_within_r_fov": int((on & (distance[:, e] < r_fov[:, e])).sum()),
            "evader_sees_steps": int((on & evader_sees[:, e]).sum()), "steps": int(on.sum()),
        })
    return out


def guidance_step(pe, s) -> dict:
    """What a batched PGF state after one step records for `guidance_summary`, per pursuer: the
    cosine between the A* guidance direction and the straight line to the sub-goal, the
    straight-line and the layer's (A*) distance to the sub-goal, the HFSM mode, the episode's end."""
    import jax.numpy as jp

    n = pe.n_pursuers
    line = s.layer.hfsm.subgoal - s.env.pose[:, :n, :2]
    euclid = jp.linalg.norm(line, axis=-1)
    cos = jp.sum(s.layer.guide_world * line, axis=-1) / jp.maximum(euclid, 1e-6)
    return {"cos": cos, "euclid": euclid, "goal_distance": s.layer.distance, "mode": s.layer.hfsm.mode, "done": s.done}


def _guidance_trace(cos, euclid, distance, done):
    cos, euclid, distance = (np.asarray(x, float) for x in (cos, euclid, distance))
    done = np.asarray(done, bool)
    if cos.ndim != 3 or done.shape != cos.shape[:2]:
        raise ValueError(f"trace must be (steps, episodes, pursuers) with done (steps, episodes), got {cos.shape} and {done.shape}")
    return cos, euclid, distance / np.maximum(euclid, 1e-6), running(done)[..., None]


def _guidance_row(m, cos, detour) -> dict:
    """The A*-vs-line fractions over the agent-steps of mask `m`."""
    k = int(m.sum())
    frac = lambda x: float(np.mean(x[m])) if k else None  # noqa: E731
    return {"agent_steps": k, "off_45": frac(cos < math.cos(math.pi / 4)), "off_90": frac(cos < 0.0),
            "detour_20": frac(detour > 1.2), "median_detour": float(np.median(detour[m])) if k else None}


def guidance_summary(cos, euclid, distance, mode, done, min_distance: float = 1.0) -> list[dict]:
    """One row per HFSM mode from a (T, E, N) trace (`guidance_step` stacked over T steps; `done`
    (T, E) after each step): over the agent-steps while the episode runs whose sub-goal is more than
    `min_distance` m away, their share, and the fractions where the A* direction is more than 45 /
    90 deg off the straight line and where the A* distance exceeds it by more than 20%."""
    from pgf_mjx.guidance import hfsm

    cos, euclid, detour, live = _guidance_trace(cos, euclid, distance, done)
    far = live & (euclid > min_distance)
    rows = []
    for code, name in ((hfsm.EXPLORATION, "exploration"), (hfsm.PURSUIT, "pursuit")):
        row = _guidance_row(far & (np.asarray(mode) == code), cos, detour)
        rows.append({"mode": name, **row, "share": row["agent_steps"] / max(1, int(far.sum()))})
    return rows


def guidance_bands(cos, euclid, distance, done, edges: tuple[float, ...] = (1.0, 3.0, 6.0)) -> list[dict]:
    """`guidance_summary`'s fractions by straight-line distance to the sub-goal (every mode): one
    row per band [edges[i], edges[i+1]) and a last one from edges[-1] on (upper bound None), m."""
    cos, euclid, detour, live = _guidance_trace(cos, euclid, distance, done)
    bounds = list(zip(edges, [*edges[1:], math.inf]))
    return [{"band": [lo, hi if hi < math.inf else None], **_guidance_row(live & (euclid >= lo) & (euclid < hi), cos, detour)}
            for lo, hi in bounds]


def summary(episodes: list[dict]) -> list[dict]:
    """One row per outcome: count, share, and medians of the per-episode figures."""
    rows = []
    for o in OUTCOMES:
        group = [e for e in episodes if e["outcome"] == o]
        med = lambda k: float(np.median([e[k] for e in group])) if group else None  # noqa: E731
        rows.append({"outcome": o, "episodes": len(group), "share": len(group) / max(1, len(episodes)),
                     **{f"median_{k}": med(k) for k in ("min_distance", "steps_within_r_fov", "evader_sees_steps",
                                                        "seen_steps", "steps")}})
    return rows


def setup(method: str, checkpoints: str = "checkpoints", policies: dict[str, str] | None = None,
          switches: dict | None = None, layer: str | None = None):
    """(PGF switches, policy or None) of one method (a name of `evaluate.METHODS`, or of
    `policies`), with `switches` set over its own and the merge checked (`evaluate.setup_methods`); an
    unknown name, "all", a missing checkpoint or a merge the layer refuses is a ValueError / FileNotFoundError."""
    from pgf_mjx.eval import evaluate

    names = evaluate.resolve([method], policies or {})
    if len(names) != 1:
        raise ValueError(f"anatomy runs one method at a time, got {method!r}")
    return evaluate.setup_methods(names, checkpoints, policies or {}, {names[0]: switches or {}}, layer)[names[0]]


def astar_methods(checkpoints: str = "checkpoints", layer: str | None = None) -> list[str]:
    """The methods of `evaluate.METHODS` whose layer runs A* guidance, by their policies in
    `checkpoints` (PID always; a method without a policy there is left out)."""
    from pgf_mjx.eval import evaluate

    names = []
    for name in evaluate.METHODS:
        try:
            switches, _ = evaluate.method_setup(name, checkpoints, {}, layer)
        except (FileNotFoundError, ValueError):  # no policy there, or one that does not load
            continue
        if switches.get("guidance", "astar") == "astar":
            names.append(name)
    return names


def run(method: str, size: int, episodes: int, layouts: int = 50, steps: int = 512, seed: int = 0,
        layout_set: str = "dev", checkpoints: str = "checkpoints", policies: dict[str, str] | None = None,
        family: str = "dense", layer: str | None = None) -> tuple[list[dict], str]:
    """(per-episode anatomy, hash of the starts as `evaluate` reports it) of one method."""
    return run_setup(setup(method, checkpoints, policies, layer=layer), size, episodes, layouts, steps, seed, layout_set,
                     family=family)[:2]


def check_evader_range(metres: float | None) -> None:
    """A what-if evader range must be a positive, finite distance (None: the frozen evader's)."""
    if metres is not None and not (math.isfinite(metres) and metres > 0):
        raise ValueError(f"--evader-range is the evader's perception range in metres, > 0; got {metres}")


def run_setup(method_setup: tuple, size: int, episodes: int, layouts: int = 50, steps: int = 512, seed: int = 0,
              layout_set: str = "dev", guidance: bool = False, family: str = "dense",
              evader_range: float | None = None) -> tuple[list[dict], str, list[dict] | None]:
    """`run` of a method already set up (`setup`'s switches and policy), plus, with `guidance`,
    {"modes": `guidance_summary`, "bands": `guidance_bands`} of the same rollout (else None).
    `evader_range` (m): the evader's perception range in place of the frozen 4 m (a diagnostic)."""
    from pgf_mjx.eval import evaluate

    switches, policy = method_setup
    evaluate.check_family(family, [size])
    check_evader_range(evader_range)
    env = {} if evader_range is None else {"evader_perception_range": float(evader_range)}
    ev = evaluate.Evaluator(size, episodes, layouts, steps, seed, layout_set, family, env_overrides=env)
    record = (lambda pe, s: {**trace_step(pe, s), **guidance_step(pe, s)}) if guidance else trace_step
    last, trace = ev.trace(switches, policy, record)
    episodes_ = classify(last.env.terminated, trace["seen"], trace["evader_sees"], trace["distance"], trace["r_fov"], trace["done"])
    guide = None
    if guidance:
        g = trace["cos"], trace["euclid"], trace["goal_distance"]
        guide = {"modes": guidance_summary(*g, trace["mode"], trace["done"]), "bands": guidance_bands(*g, trace["done"])}
    return episodes_, ev.starts, guide


def main(argv=None) -> None:
    from pgf_mjx import xla_flags

    xla_flags.set_defaults()  # first: JAX reads XLA_FLAGS once, when a check below may already start it
    from pgf_mjx import cli
    from pgf_mjx.eval import evaluate

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--method", default="pid", help=f"one of: {', '.join(evaluate.METHODS)} (or a --policy NAME)")
    cli.add_episode_flags(p, size=15, episodes=64, layout_set="dev")
    cli.add_policy_flags(p)
    p.add_argument("--guidance", action="store_true",
                   help="also: how far the A* guidance is from the straight line (methods with A* guidance)")
    p.add_argument("--evader-range", type=float, default=None, metavar="M",
                   help="what-if: the evader perceives pursuers at M m instead of the frozen 4 m (a diagnostic)")
    p.add_argument("--pgf", action="append", default=[], metavar="KEY=VALUE",
                   help="a PGF layer switch over the method's own, as evaluate's --switch (e.g. allocator=greedy)")
    p.add_argument("--out", default=None, help="a JSON file for the per-episode records and the summary")
    args = p.parse_args(argv)
    policies = evaluate.parse_policies(p, args.policy)
    try:
        check_evader_range(args.evader_range)
        evaluate.check_family(args.family, [args.size], "--size")
        switches, policy = setup(args.method, args.checkpoints, policies, cli.pgf_overrides(p, args.pgf), args.layer)
    except (ValueError, FileNotFoundError) as e:
        p.error(str(e))
    if args.guidance and switches.get("guidance", "astar") != "astar":
        p.error(f"--guidance compares A* with the straight line; {args.method} runs guidance "
                f"{switches['guidance']!r}: choose a method with A* guidance "
                f"({', '.join(astar_methods(args.checkpoints, args.layer))})")
    episodes, starts, guide = run_setup((switches, policy), args.size, args.episodes, args.layouts, args.steps, args.seed,
                                        args.layout_set, guidance=args.guidance, family=args.family,
                                        evader_range=args.evader_range)
    rows = summary(episodes)
    what_if = "" if args.evader_range is None else f", WHAT-IF evader perception range {args.evader_range:g} m (frozen: 4 m)"
    print(f"{args.method}, {args.size}x{args.size}, {args.episodes} episodes, {args.layout_set} layouts ({args.family}), "
          f"seed {args.seed}, starts {starts}{what_if}" + (f", layer switches {' '.join(args.pgf)}" if args.pgf else ""))
    print("| outcome | episodes | share | median closest distance (m) | median steps within R_fov "
          "| median steps the evader perceives a pursuer | median steps target seen |")
    print("|---|---|---|---|---|---|---|")
    fmt = lambda x: "-" if x is None else f"{x:.2f}" if isinstance(x, float) and x % 1 else f"{x:g}"  # noqa: E731
    for r in rows:
        print(f"| {r['outcome']} | {r['episodes']} | {r['share']:.1%} | {fmt(r['median_min_distance'])} "
              f"| {fmt(r['median_steps_within_r_fov'])} | {fmt(r['median_evader_sees_steps'])} | {fmt(r['median_seen_steps'])} |")
    if guide is not None:
        print("\n| HFSM mode | agent-steps (sub-goal > 1 m) | share | A* > 45 deg off the line | > 90 deg | A* distance > 1.2 x line | median ratio |")
        print("|---|---|---|---|---|---|---|")
        pct = lambda x: "-" if x is None else f"{x:.1%}"  # noqa: E731
        cells = lambda r: f"{pct(r['off_45'])} | {pct(r['off_90'])} | {pct(r['detour_20'])} | {fmt(r['median_detour'])} |"  # noqa: E731
        for r in guide["modes"]:
            print(f"| {r['mode']} | {r['agent_steps']} | {r['share']:.1%} | {cells(r)}")
        print("\n| straight line to the sub-goal (m) | agent-steps | A* > 45 deg off the line | > 90 deg | A* distance > 1.2 x line | median ratio |")
        print("|---|---|---|---|---|---|")
        for r in guide["bands"]:
            lo, hi = r["band"]
            band = f"{lo:g}+" if hi is None else f"{lo:g}-{hi:g}"
            print(f"| {band} | {r['agent_steps']} | {cells(r)}")
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        record = {"args": vars(args), "starts": starts, "summary": rows, "episodes": episodes}
        if guide is not None:
            record["guidance"], record["guidance_bands"] = guide["modes"], guide["bands"]
        Path(args.out).write_text(json.dumps(record, indent=1))


if __name__ == "__main__":
    main()
