"""The rule-based "PID (Rule)" baseline and the coverage baselines' controllers.

`pid_action` follows the PGF layer's guidance vector v_guide (A* waypoint of the HFSM's sub-goal,
from Directional Frontier Allocation in Exploration, the target or its LKP in Pursuit) with
proportional control of heading and speed; no learning. The gains are the project's choice:

- heading: dtheta = clip(k_heading * e, +-max_turn), e the bearing of v_guide in the body frame
  (k_heading = 1 turns onto the guidance in one step when |e| <= 0.6 rad);
- avoidance: before the heading error is taken, v_guide is bent away from the occupied cells of
  the agent's belief map within `avoid_radius` (a repulsive vector, weight falling linearly to 0
  at that radius, times `k_avoid`): A* paths run through the free cells next to obstacles, and a
  robot of radius 0.25 m that follows them exactly scrapes along the surfaces;
- speed: towards v_max * clip(cos e, min_turn_speed, 1) (by default full speed through turns),
  slowed near static geometry ahead
  (lidar rays within +-45 deg closer than `slow_distance`), and towards 0 once at the sub-goal
  of a sweep or approach (v_guide = 0).

The integral and derivative terms are zero: the heading is a pure integrator of dtheta at 5 Hz,
which proportional control with gain 1 already settles in one step. `random_action` is the Random
coverage baseline (uniform actions); Greedy coverage is `pgf.PGFConfig(allocator="greedy")` driven
by `pid_action`.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jp
from jaxtyping import Array, Float

from pgf_mjx.guidance import belief
from pgf_mjx.guidance.astar import body_frame
from pgf_mjx.guidance.grid import cell_of
from pgf_mjx.guidance.pgf import PGFEnv, PGFState


def repulsion(
    belief_map: Float[Array, "h w"], xy: Float[Array, " 2"], res: float, radius: float
) -> Float[Array, " 2"]:
    """World-frame push away from the occupied cells within `radius` of `xy` (and the arena
    boundary, which counts as occupied): sum of unit vectors from each cell centre, weighted by
    1 - distance / radius."""
    half = int(radius / res) + 1
    size = 2 * half + 1
    padded = jp.pad(belief_map, half, constant_values=belief.OCCUPIED)
    i, j = cell_of(xy, res, belief_map.shape)
    window = jax.lax.dynamic_slice(padded, (i, j), (size, size)) == belief.OCCUPIED
    offs = jp.arange(-half, half + 1)
    cx = (j + offs + 0.5) * res  # window columns are x, rows are y
    cy = (i + offs + 0.5) * res
    dx = xy[0] - cx[None, :]
    dy = xy[1] - cy[:, None]
    dist = jp.sqrt(dx**2 + dy**2)
    weight = jp.where(window & (dist < radius), 1.0 - dist / radius, 0.0) / jp.maximum(dist, 1e-3)
    return jp.stack([jp.sum(weight * dx), jp.sum(weight * dy)])


@dataclasses.dataclass(frozen=True)
class PIDGains:
    k_heading: float = 1.0
    k_speed: float = 1.0
    # fraction of v_max kept while turning sharply: 1 = never slow down for a turn (at 1.2 m/s and
    # 0.6 rad per 0.2 s step the turn radius is 0.4 m); was 0.25 (see the README's coverage section)
    min_turn_speed: float = 1.0
    slow_distance: float = 0.6  # m: static geometry ahead closer than this slows the robot
    min_slow_speed: float = 0.3  # fraction of v_max kept right in front of an obstacle
    k_avoid: float = 0.7  # 1.5 touches obstacles less (22 vs 33 contact steps per 260-step 20x20 coverage episode) but covers less (81 vs 83% at 200 steps)
    avoid_radius: float = 0.75  # m


def pid_action(pgf_env: PGFEnv, state: PGFState, gains: PIDGains = PIDGains()) -> Float[Array, "n 2"]:
    """Action [dtheta, dv] per pursuer that follows v_guide (see the module docstring)."""
    ecfg = pgf_env.env.cfg
    n = pgf_env.n_pursuers
    xy, heading = state.env.pose[:n, :2], state.env.pose[:n, 2]
    push = jax.vmap(lambda b, p: repulsion(b, p, pgf_env.cfg.res, gains.avoid_radius))(state.layer.belief.belief, xy)
    v_guide = state.layer.v_guide
    guided = jp.linalg.norm(v_guide, axis=-1, keepdims=True) > 0
    v_guide = jp.where(guided, v_guide + gains.k_avoid * body_frame(heading, push), 0.0)
    norm = jp.linalg.norm(v_guide, axis=-1)
    err = jp.where(norm > 0, jp.arctan2(v_guide[:, 1], v_guide[:, 0]), 0.0)
    dtheta = jp.clip(gains.k_heading * err, -ecfg.max_turn, ecfg.max_turn)
    lidar = state.env.sensors.wall_lidar  # ray 0 straight ahead, 45 deg apart
    ahead = jp.min(jp.stack([lidar[:, 0], lidar[:, 1], lidar[:, -1]], axis=-1), axis=-1)
    slow = jp.clip(ahead / gains.slow_distance, gains.min_slow_speed, 1.0)
    target = ecfg.pursuer_v_max * jp.clip(jp.cos(err), gains.min_turn_speed, 1.0) * slow
    target = jp.where(norm > 0, target, 0.0)
    dv = jp.clip(gains.k_speed * (target - state.env.speed[:n]), -ecfg.max_accel, ecfg.max_accel)
    return jp.stack([dtheta, dv], axis=-1)


def random_action(pgf_env: PGFEnv, key: jax.Array) -> Float[Array, "n 2"]:
    """Uniform random [dtheta, dv] within the action limits (the Random coverage baseline)."""
    ecfg = pgf_env.env.cfg
    limits = jp.array([ecfg.max_turn, ecfg.max_accel])
    return jax.random.uniform(key, (pgf_env.n_pursuers, 2), minval=-1.0, maxval=1.0) * limits
