"""Lidar and line of sight through `mjx.ray` with geom groups, evaluated once per control step.

MuJoCo rangefinders cannot be limited to a geom group, so the env casts the same eight rays as the
MJCF rangefinders (kept in the model for the viewer) with `mjx.ray`:
- wall lidar: static geometry only (group 3: walls and obstacles), never robots, so the lidar cannot
  reveal the evader;
- teammate lidar: static geometry and pursuers (groups 3, 4); the reading is the distance to a
  teammate, or the range when the first thing the ray meets is an obstacle or a wall (obstacles
  occlude teammates) or nothing;
- line of sight between two points: blocked by static geometry only.
"""

from __future__ import annotations

import jax
import jax.numpy as jp
from jaxtyping import Array, Bool, Float, Int
from mujoco import mjx

from pgf_mjx import arena


def ray_directions(heading: Float[Array, " n"]) -> Float[Array, "n 8 3"]:
    """World-frame unit directions of the 8 lidar rays of each robot (ray 0 along the heading)."""
    ang = heading[:, None] + jp.asarray(arena.lidar_angles())[None]
    return jp.stack([jp.cos(ang), jp.sin(ang), jp.zeros_like(ang)], axis=-1)


def cast(
    m: mjx.Model, d: mjx.Data, pnt: Float[Array, "k 3"], vec: Float[Array, "k 3"], geomgroup: tuple
) -> tuple[Float[Array, " k"], Int[Array, " k"]]:
    """`mjx.ray` over a batch of rays: distance (-1: no hit) and geom id (-1: none)."""
    return jax.vmap(lambda p, v: mjx.ray(m, d, p, v, geomgroup=geomgroup))(pnt, vec)


def _origins(xy: Float[Array, "n 2"]) -> Float[Array, "n 3"]:
    return jp.concatenate([xy, jp.full_like(xy[:, :1], arena.SENSOR_HEIGHT)], axis=-1)


def wall_lidar(
    m: mjx.Model, d: mjx.Data, xy: Float[Array, "n 2"], heading: Float[Array, " n"], max_range: float
) -> Float[Array, "n 8"]:
    """Distance along each ray to the nearest wall or obstacle, capped at `max_range`."""
    n = xy.shape[0]
    vec = ray_directions(heading)
    pnt = jp.broadcast_to(_origins(xy)[:, None], vec.shape)
    dist, _ = cast(m, d, pnt.reshape(-1, 3), vec.reshape(-1, 3), arena.RAY_STATIC)
    dist = jp.where(dist < 0, max_range, jp.minimum(dist, max_range))
    return dist.reshape(n, -1)


def teammate_lidar(
    m: mjx.Model,
    d: mjx.Data,
    xy: Float[Array, "n 2"],
    heading: Float[Array, " n"],
    pursuer_geom: Int[Array, " n"],
    robot_radius: float,
    max_range: float,
) -> Float[Array, "n 8"]:
    """Distance along each ray to the first teammate it meets before any static geometry.

    Rays start just outside the robot's own collider (so it does not see itself) and the reading is
    measured from the robot's centre.
    """
    n = xy.shape[0]
    vec = ray_directions(heading)
    offset = robot_radius + 1e-3
    pnt = _origins(xy)[:, None] + offset * vec
    dist, geom = cast(m, d, pnt.reshape(-1, 3), vec.reshape(-1, 3), arena.RAY_STATIC_AND_PURSUERS)
    is_mate = jp.any(geom[:, None] == pursuer_geom[None], axis=-1) & (dist >= 0)
    dist = jp.where(is_mate, jp.minimum(dist + offset, max_range), max_range)
    return dist.reshape(n, -1)


def line_of_sight(
    m: mjx.Model, d: mjx.Data, a: Float[Array, "k 2"], b: Float[Array, "k 2"]
) -> Bool[Array, " k"]:
    """Whether the segment a -> b (at sensor height) is free of static geometry."""
    delta = b - a
    length = jp.linalg.norm(delta, axis=-1)
    unit = delta / jp.maximum(length, 1e-9)[:, None]
    vec = jp.concatenate([unit, jp.zeros_like(unit[:, :1])], axis=-1)
    dist, _ = cast(m, d, _origins(a), vec, arena.RAY_STATIC)
    return (dist < 0) | (dist >= length)
