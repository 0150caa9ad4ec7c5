"""How the A* potential moves from one step to the next, read at the agent's cell (how every
committed policy was trained) and at its position (`reward.potential_at="point"`), against the
straight-line progress to the same sub-goal, on PID (Rule) rollouts of the dense 20x20 dev layouts.

    PYTHONPATH=. python results/screens/potential_steps/measure.py > results/screens/potential_steps/summary.md

Per agent-step inside an episode (both potentials finite, the field planned), with the step's field
and planning goal for both positions, as the reward reads them: dPhi = Phi(s') - Phi(s) (the
shaping term's part that moves, before the (gamma - 1) Phi' drift) for "cell" and "point", and the
straight-line progress |p - g| - |p' - g|. Writes `steps.json` beside this file.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import sys
from pathlib import Path

with contextlib.redirect_stdout(io.StringIO()):  # MJX's import notes stay out of the table
    import jax
    import jax.numpy as jp
    import numpy as np

    from pgf_mjx import pid, rule_eval, wrappers
    from pgf_mjx.pgf import PGFEnv

N_ENVS, STEPS, LAYOUTS, SEED = 32, 256, 50, 11


def main() -> None:
    cell = rule_eval.make_envs(20, LAYOUTS, {}, {"layout_set": "dev"})
    point = PGFEnv(cell.env, dataclasses.replace(cell.cfg, reward=dataclasses.replace(cell.cfg.reward, potential_at="point")))
    assert cell.cfg.reward.potential_at == "cell"
    n = cell.n_pursuers
    lay, pose = rule_eval.starts(cell, N_ENVS, SEED)
    keys = jax.random.split(jax.random.PRNGKey(SEED + 1), N_ENVS)

    def body(s, _):
        a = jax.vmap(lambda st: pid.pid_action(cell, st))(s)
        nxt = wrappers.freeze_done(s, jax.vmap(cell.step)(s, a))
        old, new = s.env.pose[:, :n, :2], nxt.env.pose[:, :n, :2]
        field, goal = nxt.layer.field, nxt.layer.plan_goal
        c0, c1, c_ok = jax.vmap(cell._potentials)(field, goal, old, new)
        p0, p1, p_ok = jax.vmap(point._potentials)(field, goal, old, new)
        line = jp.linalg.norm(old - goal, axis=-1) - jp.linalg.norm(new - goal, axis=-1)
        live = ~s.env.done & ~nxt.env.done
        ok = c_ok & p_ok & nxt.layer.planned & live[:, None]
        return nxt, (c1 - c0, p1 - p0, line, ok)

    @jax.jit
    def rollout(lay, pose, keys):
        s0 = jax.vmap(cell.reset_to)(lay, pose, keys)
        return jax.lax.scan(body, s0, None, STEPS)[1]

    d_cell, d_point, line, ok = (np.asarray(x) for x in rollout(lay, pose, keys))
    d_cell, d_point, line = d_cell[ok], d_point[ok], line[ok]
    rows = {}
    for name, d in (("cell", d_cell), ("point", d_point)):
        rows[name] = {
            "agent_steps": int(d.size),
            "share_unchanged": float(np.mean(np.abs(d) < 1e-6)),
            "share_off_line_gt_0.1m": float(np.mean(np.abs(d - line) > 0.1)),
            "std_m": float(np.std(d)),
            "corr_with_line_progress": float(np.corrcoef(d, line)[0, 1]),
            "rms_minus_line_m": float(np.sqrt(np.mean((d - line) ** 2))),
        }
    rows["line"] = {"agent_steps": int(line.size), "std_m": float(np.std(line)),
                    "share_unchanged": float(np.mean(np.abs(line) < 1e-6))}
    meta = {"envs": N_ENVS, "steps": STEPS, "layouts": LAYOUTS, "seed": SEED, "size": 20, "layout_set": "dev",
            "controller": "pid", **rule_eval.device_meta()}
    Path(__file__).with_name("steps.json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    print(f"PID (Rule), {N_ENVS} dev episodes of 20x20 (seed {SEED}), {STEPS} steps, {meta['device']}: "
          f"{rows['cell']['agent_steps']:,} agent-steps inside episodes with both potentials finite.\n")
    print("| Phi read at | dPhi = 0 | dPhi off the line progress by > 0.1 m | std of dPhi (m) | corr. with line progress | rms(dPhi - line progress) (m) |")
    print("|---|---|---|---|---|---|")
    for name in ("cell", "point"):
        r = rows[name]
        print(f"| {name} | {r['share_unchanged']:.1%} | {r['share_off_line_gt_0.1m']:.1%} | {r['std_m']:.3f} | "
              f"{r['corr_with_line_progress']:.3f} | {r['rms_minus_line_m']:.3f} |")
    print(f"| (straight line) | {rows['line']['share_unchanged']:.1%} | 0 | {rows['line']['std_m']:.3f} | 1 | 0 |")


if __name__ == "__main__":
    sys.exit(main())
