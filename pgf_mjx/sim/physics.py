"""Differential-drive robots in MJX: the paper's action model, contacts, impact damping, repulsion.

Each robot is one body with slide-x, slide-y and hinge-yaw joints and a sphere collider. Once per
0.2 s control step the action a = [dtheta, dv] sets the heading and the forward speed (the paper:
theta <- theta + dtheta, v <- clip(v + dv, 0, v_max)); the body velocity is set along the new
heading and MJX integrates the step in `n_substeps` substeps. In free space nothing acts on the body,
so x <- x + v cos(theta) dt exactly and the lateral (body-y) velocity is 0: the robot is
non-holonomic. Against obstacles and walls the frictionless (condim 1) contacts remove the normal
velocity and leave the tangential one (wall-sliding); after an impact the speed is damped by 0.2
(head-on) or 0.9 (glancing). Robots closer than 0.6 m push each other apart with a force applied to
the slide joints during the step.

Robot axis order everywhere: pursuers 0..N-1, then the evader (index N).
"""

from __future__ import annotations

import jax
import jax.numpy as jp
from jaxtyping import Array, Bool, Float
from mujoco import mjx

from pgf_mjx.sim import arena


def obstacle_fields(
    centers: Float[Array, "n_obs 2"], radii: Float[Array, " n_obs"], active: Bool[Array, " n_obs"]
) -> tuple[Float[Array, "n_obs 3"], Float[Array, "n_obs 3"]]:
    """geom_pos and geom_size of a layout's capsule slots; inactive slots parked below the floor."""
    z = jp.where(active, arena.OBSTACLE_Z, arena.PARK_Z)
    pos = jp.concatenate([centers, z[:, None]], axis=-1)
    size = jp.stack([radii, jp.full_like(radii, arena.OBSTACLE_HALF_HEIGHT), jp.zeros_like(radii)], -1)
    return pos, size


def layout_model(
    m: mjx.Model,
    obstacle_geom: jax.Array,
    centers: Float[Array, "n_obs 2"],
    radii: Float[Array, " n_obs"],
    active: Bool[Array, " n_obs"],
) -> mjx.Model:
    """Puts one layout's obstacles into the obstacle slots of the model.

    Under `vmap` over layouts this gives a batched `mjx.Model` (one obstacle set per environment),
    as Playground's domain randomisation does. Inactive slots are parked below the floor.
    """
    pos, size = obstacle_fields(centers, radii, active)
    return m.replace(
        geom_pos=m.geom_pos.at[obstacle_geom].set(pos),
        geom_size=m.geom_size.at[obstacle_geom].set(size),
        # the MJX broad phase (max_geom_pairs) culls by bounding radius
        geom_rbound=m.geom_rbound.at[obstacle_geom].set(radii + arena.OBSTACLE_HALF_HEIGHT),
    )


def wrap_angle(a: Float[Array, "..."]) -> Float[Array, "..."]:
    """Angle wrapped to [-pi, pi)."""
    return jp.mod(a + jp.pi, 2 * jp.pi) - jp.pi


def drive(
    heading: Float[Array, " n"],
    speed: Float[Array, " n"],
    action: Float[Array, "n 2"],
    v_max: Float[Array, " n"],
    max_turn: float,
    max_accel: float,
) -> tuple[Float[Array, " n"], Float[Array, " n"]]:
    """SPEC action model: clipped [dtheta, dv] -> new heading (wrapped to [-pi, pi)) and speed."""
    dtheta = jp.clip(action[:, 0], -max_turn, max_turn)
    dv = jp.clip(action[:, 1], -max_accel, max_accel)
    new_heading = wrap_angle(heading + dtheta)
    new_speed = jp.clip(speed + dv, 0.0, v_max)
    return new_heading, new_speed


def repulsion(xy: Float[Array, "n 2"], radius: float, accel: float) -> Float[Array, "n 2"]:
    """Inter-robot repulsion: acceleration accel * (1 - d / radius) away from every robot within radius."""
    diff = xy[:, None, :] - xy[None, :, :]
    dist = jp.linalg.norm(diff, axis=-1)
    n = xy.shape[0]
    close = (dist < radius) & ~jp.eye(n, dtype=bool)
    safe = jp.where(close, dist, 1.0)
    mag = jp.where(close, accel * (1.0 - dist / radius), 0.0)
    return jp.sum(mag[..., None] * diff / jp.maximum(safe, 1e-6)[..., None], axis=1)


def static_clearance(
    xy: Float[Array, "n 2"],
    centers: Float[Array, "n_obs 2"],
    radii: Float[Array, " n_obs"],
    arena_size: float | jax.Array,
    robot_radius: float,
) -> tuple[Float[Array, " n"], Float[Array, "n 2"]]:
    """Gap between each robot's disc and the nearest obstacle or wall, and that surface's normal.

    Returns:
      gap: (n,) distance from the robot's surface to the nearest static surface (negative: penetration).
      normal: (n, 2) unit normal of that surface, pointing from it towards the robot.
    """
    d_obs = xy[:, None, :] - centers[None]
    r_obs = jp.linalg.norm(d_obs, axis=-1)
    gap_obs = r_obs - radii[None] - robot_radius
    n_obs = d_obs / jp.maximum(r_obs, 1e-9)[..., None]
    x, y = xy[:, 0], xy[:, 1]
    gap_wall = jp.stack([x, arena_size - x, y, arena_size - y], axis=-1) - robot_radius
    n_wall = jp.broadcast_to(jp.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]), (xy.shape[0], 4, 2))
    gaps = jp.concatenate([gap_obs, gap_wall], axis=1)
    normals = jp.concatenate([n_obs, n_wall], axis=1)
    k = jp.argmin(gaps, axis=1)
    idx = jp.arange(xy.shape[0])
    return gaps[idx, k], normals[idx, k]


def impact_factor(
    heading: Float[Array, " n"],
    gap: Float[Array, " n"],
    normal: Float[Array, "n 2"],
    contact_gap: float,
    head_on_angle: float,
    head_on_damping: float,
    glancing_damping: float,
    min_incidence: float = 0.1,
) -> tuple[Float[Array, " n"], Bool[Array, " n"]]:
    """Speed factor after a control step, and whether the robot hit static geometry.

    A robot hits when its disc is within `contact_gap` of a surface while heading into it (the
    cosine between heading and inward normal above `min_incidence`, so that driving along a wall
    is not an impact). The impact angle is measured between the heading and the inward surface
    normal: within `head_on_angle` it is head-on, otherwise glancing.
    """
    fwd = jp.stack([jp.cos(heading), jp.sin(heading)], axis=-1)
    into = -jp.sum(fwd * normal, axis=-1)  # cos of the angle between heading and inward normal
    hit = (gap < contact_gap) & (into > min_incidence)
    factor = jp.where(into >= jp.cos(head_on_angle), head_on_damping, glancing_damping)
    return jp.where(hit, factor, 1.0), hit


def set_robots(
    d: mjx.Data,
    robot_qpos: jax.Array,
    pose: Float[Array, "n 3"],
    velocity: Float[Array, "n 2"],
    force: Float[Array, "n 2"],
) -> mjx.Data:
    """Writes poses [x, y, theta], world xy velocities and applied xy forces into MJX data.

    `robot_qpos` (n, 3) holds each robot's x, y, yaw qpos addresses; every joint here has one dof,
    so they are also its dof addresses.
    """
    qvel = jp.concatenate([velocity, jp.zeros_like(velocity[:, :1])], axis=-1)
    qfrc = jp.concatenate([force, jp.zeros_like(force[:, :1])], axis=-1)
    return d.replace(
        qpos=d.qpos.at[robot_qpos].set(pose),
        qvel=d.qvel.at[robot_qpos].set(qvel),
        qfrc_applied=d.qfrc_applied.at[robot_qpos].set(qfrc),
    )


def integrate(m: mjx.Model, d: mjx.Data, n_substeps: int) -> mjx.Data:
    """Advances MJX by `n_substeps` physics steps (the physics-only floor of a control step)."""
    return jax.lax.fori_loop(0, n_substeps, lambda _, d: mjx.step(m, d), d)


def read_robots(d: mjx.Data, robot_qpos: jax.Array) -> tuple[Float[Array, "n 3"], Float[Array, "n 2"]]:
    """Poses [x, y, theta] and world xy velocities of the robots."""
    return d.qpos[robot_qpos], d.qvel[robot_qpos[:, :2]]
