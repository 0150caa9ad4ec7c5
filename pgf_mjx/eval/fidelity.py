"""MJX's physics against MuJoCo C on the env's own control steps.

    python -m pgf_mjx.eval.fidelity --size 20 --envs 16 --steps 128 --out results/fidelity/cpu.json
    JAX_DEFAULT_MATMUL_PRECISION=highest python -m pgf_mjx.eval.fidelity --out DIR/gpu_highest.json   # a GPU at full float32

The env steps its robots with MJX (float32, on the device); MuJoCo C (float64, on the host) is the
reference. PID (Rule) rollouts on `evaluate`'s starts of one size give the states: it drives at
full speed, so most episodes touch obstacles, walls and teammates. At every step the data the env
hands to the physics (`PursuitEnv.physics_input`: poses, new headings and velocities, repulsion
forces, the solver's warm start) is stepped `n_substeps` times by `mujoco.mj_step` on the same
layout's MuJoCo C model, and the robots' poses are compared with the env's own next poses. One
step at a time: the error of a step, not of a trajectory (trajectories with contacts diverge from
any float difference, see `research.sensitivity`).

Reports, over all recorded robot-steps and over the robot-steps in which that robot touched an
obstacle, a wall or another robot in MuJoCo C: the median, 99th percentile and largest position
error (m) and heading error (rad). Writes `--out` (JSON) and prints a
Markdown table.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
from pathlib import Path

import jax
import jax.numpy as jp
import mujoco
import numpy as np

from pgf_mjx.eval import evaluate, rule_eval
from pgf_mjx import xla_flags
from pgf_mjx.sim.env import PursuitEnv, State
from pgf_mjx.sim.layout import FAMILIES


def physics_pairs(env: PursuitEnv, before: State, action, after: State) -> dict[str, np.ndarray]:
    """Host arrays of a batch of control steps `before` -> `after` (leading axes any, the same
    for all three): the physics input of each step (`PursuitEnv.physics_input` of `before` and
    `action`) and the MJX poses after it (`after.data.qpos`). `after` must be `env.step(before,
    action)` without an auto-reset in between."""
    lead = before.layout.shape
    m = math.prod(lead)
    flat = lambda t: jax.tree.map(lambda x: jp.reshape(x, (m, *jp.shape(x)[len(lead):])), t)  # noqa: E731
    b, a = flat(before), flat(jp.asarray(action))
    _, d, _ = jax.jit(jax.vmap(env.physics_input))(b, a)
    return {
        "layout": np.asarray(b.layout), "qpos": np.asarray(d.qpos), "qvel": np.asarray(d.qvel),
        "qfrc_applied": np.asarray(d.qfrc_applied), "qacc_warmstart": np.asarray(d.qacc_warmstart),
        "mjx_qpos": np.asarray(after.data.qpos).reshape(m, -1),
    }


def c_reference(env: PursuitEnv, pairs: dict[str, np.ndarray], n_substeps: int | None = None):
    """MuJoCo C's poses after each step of `pairs` (`physics_pairs`) and which robots touched
    something (an obstacle, a wall or another robot) in one of its substeps: (qpos (m, nq), contact
    (m, robots), robots in the env's order). `n_substeps` defaults to the env's (another value is a
    wrong reference, for tests)."""
    n_substeps = env.cfg.n_substeps if n_substeps is None else n_substeps
    models: dict[int, tuple[mujoco.MjModel, mujoco.MjData]] = {}
    out = np.empty_like(pairs["mjx_qpos"], dtype=np.float64)
    robot_geoms = [*env.ids.pursuer_geom.tolist(), int(env.ids.evader_geom)]
    robot_of = np.full(max(robot_geoms) + 1, -1)
    robot_of[robot_geoms] = np.arange(len(robot_geoms))
    contact = np.zeros((len(out), len(robot_geoms)), bool)
    for i, idx in enumerate(pairs["layout"].tolist()):
        if idx not in models:
            m = env.host_model(idx)
            m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_SENSOR
            models[idx] = (m, mujoco.MjData(m))
        m, d = models[idx]
        for name in ("qpos", "qvel", "qfrc_applied", "qacc_warmstart"):
            getattr(d, name)[:] = pairs[name][i]
        for _ in range(n_substeps):
            mujoco.mj_step(m, d)
            g = d.contact.geom[: d.ncon].ravel()
            hit = robot_of[g[g < len(robot_of)]]
            contact[i, hit[hit >= 0]] = True
        out[i] = d.qpos
    return out, contact


def errors(env: PursuitEnv, pairs: dict[str, np.ndarray], c_qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per step and robot: position error (m) and wrapped heading error (rad) of MJX against C."""
    q = np.asarray(env._robot_qpos)  # (robots, [x, y, yaw])
    mjx_pose, c_pose = pairs["mjx_qpos"][:, q], c_qpos[:, q]
    pos = np.linalg.norm(mjx_pose[..., :2] - c_pose[..., :2], axis=-1)
    yaw = np.abs((mjx_pose[..., 2] - c_pose[..., 2] + np.pi) % (2 * np.pi) - np.pi)
    return pos, yaw


def summary(pos: np.ndarray, yaw: np.ndarray) -> dict:
    """Median / 99th percentile / max of both errors, over the given robot-steps."""
    if pos.size == 0:
        return {"robot_steps": 0}
    q = lambda x: {"median": float(np.median(x)), "p99": float(np.percentile(x, 99)), "max": float(np.max(x))}  # noqa: E731
    return {"robot_steps": int(pos.size), "position_m": q(pos), "heading_rad": q(yaw)}


def pid_rollout_pairs(size: int, envs: int, steps: int, seed: int, family: str = "dense") -> tuple[PursuitEnv, dict]:
    """`physics_pairs` of a PID (Rule) rollout of `envs` episodes on `evaluate`'s starts of one
    size (episode i: layout i mod 50, spawn configuration i div 50, headings from `seed`)."""
    from pgf_mjx.guidance import pid
    from pgf_mjx.sim.rollout import rollout

    pe = rule_eval.make_envs(size, 50, {}, {"layout_family": family} if family != "dense" else None)
    lay, pose = rule_eval.starts(pe, envs, seed)
    keys = jax.random.split(jax.random.PRNGKey(seed + 1), envs)

    def act(carry, s):
        return carry, jax.vmap(lambda st: pid.pid_action(pe, st))(s)

    @jax.jit
    def pairs(lay, pose, keys):  # every step as the env took it, ended episodes too (no freezing)
        s0 = jax.vmap(pe.reset_to)(lay, pose, keys)
        return rollout(jax.vmap(pe.step), act, s0, steps, record=lambda s, a, nxt: (s.env, a, nxt.env), freeze=False)[2]

    before, action, after = pairs(lay, pose, keys)
    return pe.env, physics_pairs(pe.env, before, action, after)


def run(size: int, envs: int, steps: int, seed: int, family: str) -> dict:
    env, pairs = pid_rollout_pairs(size, envs, steps, seed, family)
    c_qpos, contact = c_reference(env, pairs)
    pos, yaw = errors(env, pairs, c_qpos)
    return {
        "all": summary(pos, yaw),
        "contact": summary(pos[contact], yaw[contact]),
        "steps_with_contact": float(contact.any(axis=1).mean()),
    }


def markdown(result: dict) -> str:
    rows = ["| robot-steps | n | position error median / p99 / max (m) | heading error median / p99 / max (rad) |",
            "|---|---|---|---|"]
    for name in ("all", "contact"):
        r = result[name]
        if not r["robot_steps"]:
            rows.append(f"| {name} | 0 | - | - |")
            continue
        p, h = r["position_m"], r["heading_rad"]
        rows.append(f"| {name} | {r['robot_steps']} | {p['median']:.2e} / {p['p99']:.2e} / {p['max']:.2e} "
                    f"| {h['median']:.2e} / {h['p99']:.2e} / {h['max']:.2e} |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> None:
    xla_flags.set_defaults()  # first: JAX reads XLA_FLAGS once, before the first array below
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=int, default=20, choices=(10, 15, 20))
    ap.add_argument("--envs", type=int, default=16, help="episodes rolled out at once")
    ap.add_argument("--steps", type=int, default=128, help="control steps recorded per episode")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--family", choices=list(FAMILIES), default="dense")
    ap.add_argument("--out", type=Path, required=True, help="JSON file to write")
    args = ap.parse_args(argv)
    if args.envs < 1 or args.steps < 1:
        ap.error(f"--envs and --steps must be >= 1, got {args.envs} and {args.steps}")
    try:
        evaluate.check_family(args.family, [args.size], "--size")
    except ValueError as e:
        ap.error(str(e))
    result = run(args.size, args.envs, args.steps, args.seed, args.family)
    result.update(
        **rule_eval.device_meta(), host=platform.node(), mujoco=mujoco.__version__,
        args={k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"MJX against MuJoCo C, {args.size}x{args.size} {args.family}, {args.envs} PID episodes x {args.steps} steps, "
          f"{result['device']}, matmul precision {result['matmul_precision']}; "
          f"{100 * result['steps_with_contact']:.0f}% of steps with a contact")
    print(markdown(result))


if __name__ == "__main__":
    main()
