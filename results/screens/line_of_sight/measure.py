"""How far the A* guidance is from the straight line where the map shows nothing between an agent
and its sub-goal, on PID (Rule) rollouts of the dense 20x20 dev layouts (the default layer: A*
guidance, `line_of_sight=False`).

    PYTHONPATH=. python results/screens/line_of_sight/measure.py > results/screens/line_of_sight/summary.md

Per planned agent-step inside an episode (path found, sub-goal > 0.5 m away): whether the segment
from the agent to its current sub-goal is clear in its planning grid (`astar.line_clear` on the
layer's `_blocked` grid of that step), the angle between the A* direction (`guide_world`) and the
bearing of the current sub-goal and of the planning goal (the sub-goal of the last replan, which
the field leads to), and D_A* over the straight-line distance to the planning goal. Writes
`steps.json` beside this file.
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
from pathlib import Path

with contextlib.redirect_stdout(io.StringIO()):  # MJX's import notes stay out of the table
    import jax
    import jax.numpy as jp
    import numpy as np

    from pgf_mjx import astar, evaluate, rule_eval

N_ENVS, STEPS, LAYOUTS, SEED = 32, 256, 50, 11


def main() -> None:
    with contextlib.redirect_stdout(io.StringIO()):  # building it imports the controller: MJX's notes again
        pe = rule_eval.make_envs(20, LAYOUTS, {}, {"layout_set": "dev"})
    assert not pe.cfg.line_of_sight and pe.cfg.guidance == "astar"
    n, res = pe.n_pursuers, pe.cfg.res
    lay, pose = rule_eval.starts(pe, N_ENVS, SEED)
    keys = jax.random.split(jax.random.PRNGKey(SEED + 1), N_ENVS)

    def record(nxt):  # the batch after a step
        xy, layer = nxt.env.pose[:, :n, :2], nxt.layer
        goal = layer.hfsm.subgoal
        blocked = jax.vmap(pe._blocked)(layer, xy, layer.plan_goal)
        clear = jax.vmap(jax.vmap(lambda b, p, g: astar.line_clear(b, p, g, res)))(blocked, xy, goal)
        cos = jp.sum(astar.unit_vector(goal - xy) * layer.guide_world, axis=-1)
        cos_plan = jp.sum(astar.unit_vector(layer.plan_goal - xy) * layer.guide_world, axis=-1)
        line = jp.linalg.norm(layer.plan_goal - xy, axis=-1)
        ok = layer.planned & layer.reachable & (layer.distance < astar.UNREACHABLE) & (line > 0.5)
        ok &= ~nxt.env.done[:, None] & (jp.linalg.norm(layer.guide_world, axis=-1) > 0.5)
        ok &= jp.linalg.norm(goal - xy, axis=-1) > 0.5
        return clear, cos, cos_plan, layer.distance / jp.maximum(line, 1e-6), ok

    _, trace = evaluate.make_rule_rollout(pe, N_ENVS, STEPS, record)(None, lay, pose, keys)
    clear, cos, cos_plan, ratio, ok = (np.asarray(x) for x in trace)
    clear, ratio = clear[ok], ratio[ok]
    angle = np.degrees(np.arccos(np.clip(cos[ok], -1.0, 1.0)))
    angle_plan = np.degrees(np.arccos(np.clip(cos_plan[ok], -1.0, 1.0)))
    rows = {}
    for name, m in (("clear", clear), ("blocked", ~clear), ("all", np.ones_like(clear))):
        r = ratio[m]
        rows[name] = {"agent_steps": int(m.sum()), "share": float(m.mean()),
                      "median_d_over_line": float(np.median(r)), "p90_d_over_line": float(np.percentile(r, 90))}
        for key, a in (("goal", angle[m]), ("plan_goal", angle_plan[m])):
            rows[name][key] = {**{f"angle_gt_{k}deg": float(np.mean(a > k)) for k in (5, 10, 20, 45)},
                               "mean_angle_deg": float(a.mean())}
    meta = {"envs": N_ENVS, "steps": STEPS, "layouts": LAYOUTS, "seed": SEED, "size": 20, "layout_set": "dev",
            "controller": "pid", **rule_eval.device_meta()}
    Path(__file__).with_name("steps.json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    print(f"PID (Rule), {N_ENVS} dev episodes of 20x20 (seed {SEED}), {STEPS} steps, {meta['device']}: "
          f"{rows['all']['agent_steps']:,} planned agent-steps, sub-goal > 0.5 m away.\n")
    print("| line to the sub-goal in the planning map | share of steps | A* direction off the current sub-goal's bearing by > 5 / 10 / 20 / 45 deg (mean) "
          "| off the planning goal's bearing by > 5 / 10 / 20 / 45 deg (mean) | D_A* / line to the planning goal: median, p90 |")
    print("|---|---|---|---|---|")
    for name in ("clear", "blocked", "all"):
        r = rows[name]
        cols = [" / ".join(f"{r[k][f'angle_gt_{d}deg']:.1%}" for d in (5, 10, 20, 45)) + f" ({r[k]['mean_angle_deg']:.1f} deg)"
                for k in ("goal", "plan_goal")]
        print(f"| {name} | {r['share']:.1%} | {cols[0]} | {cols[1]} | {r['median_d_over_line']:.3f}, {r['p90_d_over_line']:.3f} |")


if __name__ == "__main__":
    sys.exit(main())
