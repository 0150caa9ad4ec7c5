"""The scripted evader: the opponent every method is scored against. FROZEN: changing anything here
(rules or defaults) means re-running every baseline.

Perception: pursuers within `perception_range` (4 m), all around, in line of sight (obstacles
occlude, robots do not), plus 32 static-only rays (walls and obstacles, 10 m) along its candidate
headings for its own clearance. It has no memory: only what it perceives this step.

Rules, once per control step, over 32 candidate headings u_k spaced 11.25 degrees apart starting
straight ahead, each with its ray clearance c_k:
- Flee (some pursuer perceived): q_k = p + u_k * clip(c_k - keep_clear, 0, v_max * lookahead) is
  where a run along u_k would take it; score_k = min_i |q_k - p_i| over perceived pursuers
  + w_open * min(c_k, open_cap) + w_keep * cos(u_k, heading). It runs at v_max towards the best
  candidate. The open-space term keeps it out of corners and makes it circle around a chaser.
- Wander (nobody perceived): score_k = w_open * min(c_k, open_cap) + w_keep * cos(u_k, heading)
  + wander_noise * Gumbel noise; it cruises at `wander_speed_frac` * v_max.
- Candidates with c_k < keep_clear + robot radius are excluded (unless all are).
The chosen heading becomes the action [dtheta, dv], clipped to the same limits as a pursuer's.

Measured (tests/test_evader.py): at 1.3 m/s a single straight-line chaser at 1.2 m/s starting 3 m or
more away never captures it in the open 10x10 arena within 512 steps; three such chasers often do.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jp
from jaxtyping import Array, Bool, Float

from pgf_mjx.sim.physics import wrap_angle

N_CANDIDATES = 32


@dataclasses.dataclass(frozen=True)
class EvaderConfig:
    perception_range: float = 4.0  # m
    lookahead: float = 2.0  # s of running it imagines along a candidate
    keep_clear: float = 0.45  # m kept between its centre and static geometry along a candidate
    open_cap: float = 3.0  # m of clearance beyond which more does not count
    w_open: float = 1.5
    w_keep: float = 0.3
    wander_noise: float = 0.3
    wander_speed_frac: float = 0.6


def candidate_headings(heading: jax.Array) -> Float[Array, " k"]:
    """World angles of the N_CANDIDATES candidates, the first straight ahead."""
    return heading + jp.arange(N_CANDIDATES) * (2 * math.pi / N_CANDIDATES)


def evader_action(
    key: jax.Array,
    pose: Float[Array, " 3"],
    speed: Float[Array, ""],
    v_max: Float[Array, ""],
    pursuer_xy: Float[Array, "n 2"],
    perceived: Bool[Array, " n"],
    clearance: Float[Array, " k"],
    robot_radius: float,
    max_turn: float,
    max_accel: float,
    cfg: EvaderConfig = EvaderConfig(),
) -> Float[Array, " 2"]:
    """One evader decision: the action [dtheta, dv] (see the module docstring for the rules).

    Args:
      key: PRNG key of this decision (wander noise).
      pose: [x, y, theta] of the evader.
      speed: its current forward speed.
      v_max: its maximum speed (runtime parameter, 1.1-1.3 m/s).
      pursuer_xy: (n, 2) pursuer positions.
      perceived: (n,) which pursuers it perceives this step.
      clearance: (N_CANDIDATES,) static ray distances along `candidate_headings(pose[2])` (capped at the
        lidar range).
    """
    xy, heading = pose[:2], pose[2]
    ang = candidate_headings(heading)
    u = jp.stack([jp.cos(ang), jp.sin(ang)], axis=-1)
    keep = cfg.w_keep * jp.cos(ang - heading)
    reach = jp.clip(clearance - cfg.keep_clear, 0.0, v_max * cfg.lookahead)
    q = xy[None] + reach[:, None] * u
    open_ = cfg.w_open * jp.minimum(clearance, cfg.open_cap)
    dist = jp.linalg.norm(q[:, None, :] - pursuer_xy[None], axis=-1)
    safety = jp.min(jp.where(perceived[None], dist, jp.inf), axis=-1)
    threat = jp.any(perceived)
    noise = cfg.wander_noise * jax.random.gumbel(key, (N_CANDIDATES,))
    score = jp.where(threat, safety + open_ + keep, open_ + keep + noise)
    blocked = clearance < cfg.keep_clear + robot_radius
    score = jp.where(blocked & ~jp.all(blocked), -jp.inf, score)
    best = jp.argmax(score)
    dtheta = jp.clip(wrap_angle(ang[best] - heading), -max_turn, max_turn)
    target_speed = jp.where(threat, v_max, cfg.wander_speed_frac * v_max)
    dv = jp.clip(target_speed - speed, -max_accel, max_accel)
    return jp.stack([dtheta, dv])
