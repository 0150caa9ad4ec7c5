"""Scripted pursuer controllers on the simulator alone (no belief map or planner).

- `chase_action`: omniscient straight-line chaser (always turns towards the evader at full
  acceleration); the yardstick the evader is tested against.
- `search_action`: an honest reactive searcher: chases while the evader is in its FOV, otherwise
  cruises towards the most open lidar direction, each pursuer with its own turning bias so the team
  spreads. It is the demo controller until the PGF guidance layer gives the PID baseline.
"""

from __future__ import annotations

import jax.numpy as jp
from jaxtyping import Array, Float

from pgf_mjx.sim import arena
from pgf_mjx.sim.env import PursuitEnv, State
from pgf_mjx.sim.physics import wrap_angle


def steer_towards(
    env: PursuitEnv, state: State, target_heading: Float[Array, " n"], target_speed: Float[Array, " n"]
) -> Float[Array, "n 2"]:
    """Action [dtheta, dv] that turns each pursuer towards `target_heading` and `target_speed`."""
    n = env.n_pursuers
    cfg = env.cfg
    dtheta = jp.clip(wrap_angle(target_heading - state.pose[:n, 2]), -cfg.max_turn, cfg.max_turn)
    dv = jp.clip(target_speed - state.speed[:n], -cfg.max_accel, cfg.max_accel)
    return jp.stack([dtheta, dv], axis=-1)


def chase_action(env: PursuitEnv, state: State) -> Float[Array, "n 2"]:
    """Every pursuer heads straight at the evader's true position at full speed."""
    n = env.n_pursuers
    rel = state.pose[n, :2] - state.pose[:n, :2]
    return steer_towards(env, state, jp.arctan2(rel[:, 1], rel[:, 0]), jp.full((n,), env.cfg.pursuer_v_max))


def search_action(env: PursuitEnv, state: State) -> Float[Array, "n 2"]:
    """Chase what is seen; otherwise head for open space (see the module docstring)."""
    n = env.n_pursuers
    rel = state.pose[n, :2] - state.pose[:n, :2]
    chase = jp.arctan2(rel[:, 1], rel[:, 0])
    angles = jp.asarray(arena.lidar_angles())
    bias = jp.linspace(-0.4, 0.4, n) if n > 1 else jp.zeros((1,))
    # prefer open rays, mildly prefer straight ahead, and a per-agent side preference
    score = jp.minimum(state.sensors.wall_lidar, 4.0) + 1.5 * jp.cos(angles)[None] + bias[:, None] * jp.sin(angles)[None]
    explore = state.pose[:n, 2] + angles[jp.argmax(score, axis=-1)]
    heading = jp.where(state.sensors.target_visible, chase, explore)
    return steer_towards(env, state, heading, jp.full((n,), env.cfg.pursuer_v_max))
