"""Lidar and line of sight through `mjx.ray` with geom groups, evaluated once per control step.

MuJoCo rangefinders cannot be limited to a geom group, so the env casts the same eight rays as the
MJCF rangefinders (kept in the model for the viewer) with `mjx.ray`:
- wall lidar: static geometry only (group 3: walls and obstacles), never robots, so the lidar cannot
  reveal the evader;
- teammate lidar: the distance to the first teammate along the ray, when it is nearer than the
  static hit (obstacles occlude teammates), else the range. Equal to one `mj_ray` over groups 3 and
  4 that reports only pursuer hits, but computed as a second, cheap cast over the pursuer spheres
  alone (group 4) compared with the static distance of the first;
- line of sight between two points: blocked by static geometry only.

`mjx.ray` maps every ray into the frame of every geom of the model before its group filter
applies, so the env casts on a *ray view*: the model and data cut down to the geoms rays may hit
(static colliders and pursuer spheres; no visuals, no evader), with their world poses written
directly (static geoms do not move; a pursuer sphere sits at its robot's position), so no
kinematics pass is needed either. All static rays of a step (both lidars, line of sight, the
evader's clearance rays) go through one vmapped cast.
"""

from __future__ import annotations

import jax
import jax.numpy as jp
import numpy as np
from jaxtyping import Array, Bool, Float, Int
from mujoco import mjx

from pgf_mjx.sim import arena


def ray_view(
    m: mjx.Model,
    d: mjx.Data,
    geom_ids: np.ndarray,
    geom_xpos: Float[Array, "g 3"],
    geom_xmat: Float[Array, "g 3 3"],
    geom_size: Float[Array, "g 3"],
) -> tuple[mjx.Model, mjx.Data]:
    """`m` and `d` restricted to the geoms `geom_ids` (with world poses `geom_xpos`, `geom_xmat`
    and sizes `geom_size`) for `mjx.ray`, which reads only these fields. Geom ids in results
    index `geom_ids`."""
    view = m.replace(
        geom_bodyid=m.geom_bodyid[geom_ids], geom_group=m.geom_group[geom_ids],
        geom_type=m.geom_type[geom_ids], geom_size=geom_size,
        geom_matid=m.geom_matid[geom_ids], geom_rgba=m.geom_rgba[geom_ids],
    )
    return view, d.replace(geom_xpos=geom_xpos, geom_xmat=geom_xmat)


def ray_directions(heading: Float[Array, " n"]) -> Float[Array, "n 8 3"]:
    """World-frame unit directions of the 8 lidar rays of each robot (ray 0 along the heading)."""
    ang = heading[:, None] + jp.asarray(arena.lidar_angles())[None]
    return jp.stack([jp.cos(ang), jp.sin(ang), jp.zeros_like(ang)], axis=-1)


def cast(
    m: mjx.Model, d: mjx.Data, pnt: Float[Array, "k 3"], vec: Float[Array, "k 3"], geomgroup: tuple
) -> tuple[Float[Array, " k"], Int[Array, " k"]]:
    """`mjx.ray` over a batch of rays: distance (-1: no hit) and geom id (-1: none)."""
    return jax.vmap(lambda p, v: mjx.ray(m, d, p, v, geomgroup=geomgroup))(pnt, vec)


def at_sensor_height(xy: Float[Array, "n 2"]) -> Float[Array, "n 3"]:
    return jp.concatenate([xy, jp.full_like(xy[:, :1], arena.SENSOR_HEIGHT)], axis=-1)


def static_distance(
    m: mjx.Model, d: mjx.Data, pnt: Float[Array, "k 3"], vec: Float[Array, "k 3"], max_range: float
) -> Float[Array, " k"]:
    """Distance along each ray to walls and obstacles, capped at `max_range`."""
    dist, _ = cast(m, d, pnt, vec, arena.RAY_STATIC)
    return jp.where(dist < 0, max_range, jp.minimum(dist, max_range))


def teammate_distance(
    m: mjx.Model,
    d: mjx.Data,
    pnt: Float[Array, "k 3"],
    vec: Float[Array, "k 3"],
    static: Float[Array, " k"],
    robot_radius: float,
    max_range: float,
) -> Float[Array, " k"]:
    """Distance to the first pursuer along rays cast from pursuer centres, `max_range` if it is
    behind static geometry (`static`, from `static_distance`) or absent.

    The rays start just outside the casting robot's own sphere, so it does not see itself.
    """
    offset = robot_radius + 1e-3
    dist, _ = cast(m, d, pnt + offset * vec, vec, arena.RAY_PURSUERS)
    dist = dist + offset
    seen = (dist >= offset) & (dist < static) & (dist <= max_range)
    return jp.where(seen, dist, max_range)


def visible(
    static: Float[Array, " k"], a: Float[Array, "k 2"], b: Float[Array, "k 2"]
) -> Bool[Array, " k"]:
    """Line of sight a -> b given the static distance along the ray from a towards b."""
    return static >= jp.linalg.norm(b - a, axis=-1)


def towards(a: Float[Array, "k 2"], b: Float[Array, "k 2"]) -> Float[Array, "k 3"]:
    """Horizontal unit vectors from a to b."""
    delta = b - a
    unit = delta / jp.maximum(jp.linalg.norm(delta, axis=-1), 1e-9)[:, None]
    return jp.concatenate([unit, jp.zeros_like(unit[:, :1])], axis=-1)
