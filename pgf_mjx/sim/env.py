"""The pursuit-evasion environment: pure, unbatched `reset(key)` / `step(state, action)` over MJX.

One `PursuitEnv` holds one compiled arena model (one arena size, `max_obstacles` padded slots) and a
bank of layouts. `reset` picks a layout index and a precomputed valid spawn configuration from the
bank, so one compiled step serves every layout of the size; under `vmap` the per-environment
obstacle fields make a batched `mjx.Model`. Agents are the leading axis of every per-robot array:
pursuers 0..N-1, then the evader at index N (`State.pose`, `State.speed`); pursuer-only arrays
(`action`, `Sensors`) have N rows.

Episodes end on capture (any pursuer within `capture_radius` of the evader: `terminated`) or after
`max_steps` control steps (`truncated`, so learners can bootstrap).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jp
import mujoco
import numpy as np
from flax import struct
from jaxtyping import Array, Bool, Float, Int
from mujoco import mjx

from pgf_mjx.sim import arena, evader, layout, lidar, physics
from pgf_mjx.sim.config import EnvConfig


@struct.dataclass
class EnvParams:
    """Runtime parameters: the curriculum changes them without recompiling the step."""

    r_fov: Float[Array, ""]  # target-detection radius (m)
    evader_v_max: Float[Array, ""]  # evader top speed (m/s)


@struct.dataclass
class Sensors:
    """What the robots sense at the current state (cast once per control step)."""

    wall_lidar: Float[Array, "n 8"]  # static geometry only, metres
    mate_lidar: Float[Array, "n 8"]  # teammates only (occluded by obstacles), metres
    target_los: Bool[Array, " n"]  # no static geometry between this pursuer and the evader
    target_visible: Bool[Array, " n"]  # evader inside this pursuer's FOV, in line of sight
    evader_sees: Bool[Array, " n"]  # the evader perceives this pursuer
    evader_clearance: Float[Array, " k"]  # evader's static rays along its candidate headings


@struct.dataclass
class Metrics:
    captured: Bool[Array, ""]  # capture happened on this step
    steps: Int[Array, ""]  # control steps taken in the episode so far
    collisions: Int[Array, " n"]  # per pursuer: hit static geometry or a robot on this step
    episode_collisions: Int[Array, ""]  # team collisions so far in the episode


@struct.dataclass
class State:
    data: mjx.Data  # MJX data of the last substep (every substep recomputes its kinematics)
    pose: Float[Array, "r 3"]  # [x, y, theta] per robot, r = n_pursuers + 1 (evader last)
    speed: Float[Array, " r"]  # forward speed per robot (the v of the paper's state [x, y, theta, v])
    layout: Int[Array, ""]  # index into the env's layout bank
    params: EnvParams
    sensors: Sensors
    metrics: Metrics
    step: Int[Array, ""]
    terminated: Bool[Array, ""]  # captured
    truncated: Bool[Array, ""]  # time limit, not captured
    key: jax.Array  # drives the evader's wander noise (and auto-reset)

    @property
    def done(self) -> Bool[Array, ""]:
        return self.terminated | self.truncated


def _make_layouts(cfg: EnvConfig) -> list[layout.Layout]:
    if cfg.layout_set == "train":
        return [layout.training_layout()]
    if cfg.layout_set == "eval":
        return layout.eval_layouts(cfg.arena_size, cfg.n_layouts, cfg.layout_family)
    spec = layout.family_spec(cfg.arena_size, cfg.layout_family)
    return [layout.generate_layout(spec, cfg.layout_seed + i) for i in range(cfg.n_layouts)]


class PursuitEnv:
    """Search-and-capture in one arena size; see the module docstring.

    Args:
      cfg: static configuration.
      layouts: layouts to use instead of the ones `cfg.layout_set` names (all of `cfg.arena_size`).
    """

    def __init__(self, cfg: EnvConfig = EnvConfig(), layouts: list[layout.Layout] | None = None):
        self.cfg = cfg
        layouts = _make_layouts(cfg) if layouts is None else layouts
        self.bank = layout.make_bank(
            layouts, cfg.n_pursuers, n_configs=cfg.n_spawn_configs, max_obstacles=cfg.max_obstacles
        )
        if abs(self.bank.arena_size - cfg.arena_size) > 1e-9:
            raise ValueError(f"layouts are {self.bank.arena_size} m arenas but cfg.arena_size={cfg.arena_size}")
        n_slots = max(self.bank.max_obstacles, 1)
        self.spec = arena.build_spec(
            cfg.arena_size, cfg.n_pursuers, n_slots, None, timestep=cfg.physics_dt,
            max_contact_points=cfg.max_contact_points, max_geom_pairs=cfg.max_geom_pairs,
        )
        self.mj_model = self.spec.compile()
        self.ids = arena.arena_ids(self.mj_model, cfg.n_pursuers, n_slots)
        # rangefinders stay in the MJCF for MuJoCo C and the viewer; the env casts its rays once per
        # control step instead of at every substep
        mj_sim = self.spec.compile()
        mj_sim.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_SENSOR
        self.mjx_model = mjx.put_model(mj_sim)
        self._data0 = mjx.make_data(self.mjx_model)
        self._robot_qpos = jp.asarray(np.concatenate([self.ids.pursuer_qpos, self.ids.evader_qpos[None]]))
        self._pursuer_geom = jp.asarray(self.ids.pursuer_geom)
        self._obstacle_geom = jp.asarray(self.ids.obstacle_geom)
        pad = n_slots - self.bank.max_obstacles
        centers = np.pad(self.bank.centers, ((0, 0), (0, pad), (0, 0)), constant_values=layout.PARK_XY[0])
        radii = np.pad(self.bank.radii, ((0, 0), (0, pad)), constant_values=layout.PARK_RADIUS)
        self._centers = jp.asarray(centers, dtype=jp.float32)
        self._radii = jp.asarray(radii, dtype=jp.float32)
        self._active = jp.asarray(np.arange(n_slots)[None] < self.bank.n_obstacles[:, None])
        self._spawns = jp.asarray(self.bank.spawns, dtype=jp.float32)
        # ray view (see pgf_mjx/sim/lidar.py): walls, obstacle slots, then pursuer spheres
        self._ray_geoms = np.concatenate([self.ids.wall_geom, self.ids.obstacle_geom, self.ids.pursuer_geom])
        mj_data = mujoco.MjData(mj_sim)
        mujoco.mj_kinematics(mj_sim, mj_data)
        self._ray_xmat = jp.asarray(mj_data.geom_xmat[self._ray_geoms].reshape(-1, 3, 3), dtype=jp.float32)
        self._wall_xpos = jp.asarray(mj_data.geom_xpos[self.ids.wall_geom], dtype=jp.float32)
        self._collider_offset = jp.asarray(mj_sim.geom_pos[self.ids.pursuer_geom], dtype=jp.float32)
        self._wall_size = jp.asarray(mj_sim.geom_size[self.ids.wall_geom], dtype=jp.float32)
        self._pursuer_size = jp.asarray(mj_sim.geom_size[self.ids.pursuer_geom], dtype=jp.float32)
        r = cfg.n_pursuers + 1
        self._v_max = np.full((r,), cfg.pursuer_v_max, dtype=np.float32)
        bodies = np.concatenate([self.ids.pursuer_body, [self.ids.evader_body]])
        self._mass = jp.asarray(self.mj_model.body_mass[bodies], dtype=jp.float32)
        self.evader_cfg = evader.EvaderConfig(perception_range=cfg.evader_perception_range)

    # -- sizes ---------------------------------------------------------------------------------
    @property
    def n_pursuers(self) -> int:
        return self.cfg.n_pursuers

    @property
    def n_layouts(self) -> int:
        return len(self.bank)

    @property
    def action_size(self) -> int:
        return 2

    @property
    def action_scale(self) -> tuple[float, float]:
        """Largest |dtheta| (rad) and |dv| (m/s) per step: larger commands are clipped."""
        return (self.cfg.max_turn, self.cfg.max_accel)

    @property
    def max_steps(self) -> int:
        """The episode limit T_max (control steps)."""
        return self.cfg.max_steps

    def default_params(self) -> EnvParams:
        return EnvParams(r_fov=jp.float32(self.cfg.r_fov), evader_v_max=jp.float32(self.cfg.evader_v_max))

    # -- physics model of a layout -------------------------------------------------------------
    def model(self, layout_index: jax.Array) -> mjx.Model:
        """The MJX model with layout `layout_index`'s obstacles in the slots."""
        return physics.layout_model(
            self.mjx_model, self._obstacle_geom, self._centers[layout_index],
            self._radii[layout_index], self._active[layout_index],
        )

    def host_model(self, layout_index: int) -> mujoco.MjModel:
        """A MuJoCo C model of layout `layout_index` (obstacles and their visuals placed), e.g. to
        compare with MuJoCo C, to render, or to open in the viewer. Sensors stay enabled.

        Compiled from the arena spec with the layout's obstacles in the slots, the same geoms as
        the env's model: MuJoCo C's collision needs the bounding boxes and the world body's
        bounding-volume hierarchy that only compilation builds (editing a compiled model's
        `geom_pos` / `geom_size` leaves them stale, and C then misses every obstacle contact)."""
        cfg = self.cfg
        return arena.build_spec(
            cfg.arena_size, cfg.n_pursuers, len(self.ids.obstacle_geom), self.bank.layout(int(layout_index)),
            timestep=cfg.physics_dt, max_contact_points=cfg.max_contact_points, max_geom_pairs=cfg.max_geom_pairs,
        ).compile()

    # -- API -----------------------------------------------------------------------------------
    def reset(self, key: jax.Array, params: EnvParams | None = None) -> State:
        """A new episode: random layout of the bank, random valid spawn, random headings."""
        return self.observe(self.spawn(key, self.default_params() if params is None else params))

    def reset_to(
        self,
        layout_index: jax.Array | int,
        pose: Float[Array, "r 3"],
        key: jax.Array | None = None,
        params: EnvParams | None = None,
    ) -> State:
        """An episode that starts at given robot poses [x, y, theta] (pursuers, then the evader) in
        layout `layout_index` of the bank, at rest. For scripted scenarios and tests."""
        r = self.n_pursuers + 1
        if pose.shape != (r, 3):
            raise ValueError(f"pose must have shape ({r}, 3) = (n_pursuers + 1, [x, y, theta]), got {pose.shape}")
        params = self.default_params() if params is None else params
        key = jax.random.PRNGKey(0) if key is None else key
        return self.observe(self._start(jp.asarray(layout_index, dtype=jp.int32), pose, key, params))

    def step(self, state: State, action: Float[Array, "n 2"]) -> State:
        """Advances one 0.2 s control step. `action` is [dtheta, dv] per pursuer (clipped to limits)."""
        return self.observe(self.advance(state, action))

    # -- the pieces of reset and step (the auto-reset wrapper recombines them) -----------------
    def spawn(self, key: jax.Array, params: EnvParams) -> State:
        """A fresh episode's state before sensing: random layout, spawn configuration and headings."""
        k_layout, k_spawn, k_heading, k_state = jax.random.split(key, 4)
        idx = jax.random.randint(k_layout, (), 0, self.n_layouts)
        cfg_idx = jax.random.randint(k_spawn, (), 0, self._spawns.shape[1])
        xy = self._spawns[idx, cfg_idx]
        heading = jax.random.uniform(k_heading, (xy.shape[0],), minval=-math.pi, maxval=math.pi)
        return self._start(idx, jp.concatenate([xy, heading[:, None]], axis=-1), k_state, params)

    def _start(self, idx: jax.Array, pose: jax.Array, key: jax.Array, params: EnvParams) -> State:
        r = self.n_pursuers + 1
        n = self.n_pursuers
        d = physics.set_robots(self._data0, self._robot_qpos, pose, jp.zeros((r, 2)), jp.zeros((r, 2)))
        metrics = Metrics(
            captured=jp.bool_(False), steps=jp.int32(0), collisions=jp.zeros((n,), jp.int32),
            episode_collisions=jp.int32(0),
        )
        return State(
            data=d, pose=pose, speed=jp.zeros((r,)), layout=idx, params=params,
            sensors=self._no_sensors(), metrics=metrics, step=jp.int32(0),
            terminated=jp.bool_(False), truncated=jp.bool_(False), key=key,
        )

    def _no_sensors(self) -> Sensors:
        n = self.n_pursuers
        return Sensors(
            wall_lidar=jp.zeros((n, arena.N_LIDAR)), mate_lidar=jp.zeros((n, arena.N_LIDAR)),
            target_los=jp.zeros((n,), bool), target_visible=jp.zeros((n,), bool),
            evader_sees=jp.zeros((n,), bool),
            evader_clearance=jp.zeros((evader.N_CANDIDATES,)),
        )

    def physics_input(self, state: State, action: Float[Array, "n 2"]) -> tuple[jax.Array, mjx.Data, Float[Array, " r"]]:
        """What one control step hands to the physics: the state's next key, the MJX data with every
        robot's new heading, velocity and repulsion force written in (the evader's decision taken),
        and the robots' new forward speeds. `advance` integrates that data for `n_substeps`; a
        MuJoCo C `mj_step` of the same data is the reference of `pgf_mjx.eval.fidelity`."""
        cfg = self.cfg
        n = self.n_pursuers
        if action.shape != (n, 2):
            raise ValueError(f"action must have shape ({n}, 2) = (n_pursuers, [dtheta, dv]), got {action.shape}")
        key, k_evader = jax.random.split(state.key)
        a_evader = evader.evader_action(
            k_evader, state.pose[n], state.speed[n], state.params.evader_v_max, state.pose[:n, :2],
            state.sensors.evader_sees, state.sensors.evader_clearance, layout.ROBOT_RADIUS,
            cfg.max_turn, cfg.max_accel, self.evader_cfg,
        )
        actions = jp.concatenate([action, a_evader[None]], axis=0)
        v_max = jp.asarray(self._v_max).at[n].set(state.params.evader_v_max)
        heading, speed = physics.drive(
            state.pose[:, 2], state.speed, actions, v_max, cfg.max_turn, cfg.max_accel
        )
        velocity = speed[:, None] * jp.stack([jp.cos(heading), jp.sin(heading)], axis=-1)
        force = self._mass[:, None] * physics.repulsion(
            state.pose[:, :2], cfg.repulsion_radius, cfg.repulsion_accel
        )
        pose = jp.concatenate([state.pose[:, :2], heading[:, None]], axis=-1)
        return key, physics.set_robots(state.data, self._robot_qpos, pose, velocity, force), speed

    def advance(self, state: State, action: Float[Array, "n 2"]) -> State:
        """Actions, evader decision, MJX substeps, impacts, capture and time limit; the returned
        state's sensors are stale until `observe`."""
        cfg = self.cfg
        n = self.n_pursuers
        key, d, speed = self.physics_input(state, action)
        d = physics.integrate(self.model(state.layout), d, cfg.n_substeps)
        pose, _ = physics.read_robots(d, self._robot_qpos)

        gap, normal = physics.static_clearance(
            pose[:, :2], self._centers[state.layout], self._radii[state.layout], cfg.arena_size,
            layout.ROBOT_RADIUS,
        )
        factor, hit_static = physics.impact_factor(
            pose[:, 2], gap, normal, arena.CONTACT_MARGIN + 0.01, cfg.head_on_angle,
            cfg.head_on_damping, cfg.glancing_damping,
        )
        speed = speed * factor
        robot_dist = jp.linalg.norm(pose[:, None, :2] - pose[None, :, :2], axis=-1)
        touching = robot_dist < 2 * layout.ROBOT_RADIUS + arena.CONTACT_MARGIN + 0.01
        hit_robot = jp.any(touching & ~jp.eye(n + 1, dtype=bool), axis=1)
        collisions = (hit_static | hit_robot)[:n].astype(jp.int32)

        dist_to_evader = jp.linalg.norm(pose[:n, :2] - pose[n, :2], axis=-1)
        captured = jp.any(dist_to_evader < cfg.capture_radius)
        step = state.step + 1
        # step 0 is a fresh episode: the auto-reset wrapper leaves the last episode's metrics there
        before = jp.where(state.step == 0, 0, state.metrics.episode_collisions)
        metrics = Metrics(
            captured=captured, steps=step, collisions=collisions,
            episode_collisions=before + jp.sum(collisions),
        )
        return state.replace(
            data=d, pose=pose, speed=speed, metrics=metrics, step=step,
            terminated=captured, truncated=(step >= cfg.max_steps) & ~captured, key=key,
        )

    def observe(self, state: State) -> State:
        """One pass of every sensor at the state's poses."""
        return state.replace(sensors=self.sense(state.layout, state.pose, state.params))

    # -- sensing -------------------------------------------------------------------------------
    def _ray_view(self, layout_index: jax.Array, pose: jax.Array) -> tuple[mjx.Model, mjx.Data]:
        n = self.n_pursuers
        obstacle_pos, obstacle_size = physics.obstacle_fields(
            self._centers[layout_index], self._radii[layout_index], self._active[layout_index]
        )
        pursuers = jp.concatenate([pose[:n, :2], jp.zeros((n, 1))], axis=-1) + self._collider_offset
        xpos = jp.concatenate([self._wall_xpos, obstacle_pos, pursuers])
        size = jp.concatenate([self._wall_size, obstacle_size, self._pursuer_size])
        return lidar.ray_view(self.mjx_model, self._data0, self._ray_geoms, xpos, self._ray_xmat, size)

    def sense(self, layout_index: jax.Array, pose: Float[Array, "r 3"], params: EnvParams) -> Sensors:
        """All sensors of the robots at poses `pose` (pursuers, then the evader) in a layout.

        Every static ray of the step (pursuer lidar, pursuer-to-evader line of sight, the evader's
        clearance rays) goes through one cast on the ray view; the teammate lidar adds a cast over
        the pursuer spheres.
        """
        m, d = self._ray_view(layout_index, pose)
        cfg = self.cfg
        n = self.n_pursuers
        xy, heading = pose[:, :2], pose[:, 2]
        k = n * arena.N_LIDAR
        lidar_vec = lidar.ray_directions(heading[:n]).reshape(k, 3)
        lidar_pnt = jp.repeat(lidar.at_sensor_height(xy[:n]), arena.N_LIDAR, axis=0)
        evader_xy = jp.broadcast_to(xy[n], (n, 2))
        ang = evader.candidate_headings(heading[n])
        evader_vec = jp.stack([jp.cos(ang), jp.sin(ang), jp.zeros_like(ang)], axis=-1)
        pnt = jp.concatenate([
            lidar_pnt, lidar.at_sensor_height(xy[:n]),
            jp.broadcast_to(lidar.at_sensor_height(xy[n:]), evader_vec.shape),
        ])
        vec = jp.concatenate([lidar_vec, lidar.towards(xy[:n], evader_xy), evader_vec])
        static = lidar.static_distance(m, d, pnt, vec, max_range=jp.inf)
        wall = jp.minimum(static[:k], cfg.lidar_range)
        mate = lidar.teammate_distance(
            m, d, lidar_pnt, lidar_vec, wall, layout.ROBOT_RADIUS, cfg.lidar_range
        )
        los = lidar.visible(static[k : k + n], xy[:n], evader_xy)
        rel = xy[n] - xy[:n]
        dist = jp.linalg.norm(rel, axis=-1)
        bearing = jp.arctan2(rel[:, 1], rel[:, 0]) - heading[:n]
        in_sector = jp.cos(bearing) >= math.cos(cfg.fov_half_angle) - 1e-6
        return Sensors(
            wall_lidar=wall.reshape(n, arena.N_LIDAR),
            mate_lidar=mate.reshape(n, arena.N_LIDAR),
            target_los=los,
            target_visible=los & (dist < params.r_fov) & in_sector,
            evader_sees=los & (dist < cfg.evader_perception_range),
            evader_clearance=jp.minimum(static[k + n :], cfg.lidar_range),
        )

    def static_rays(
        self, layout_index: jax.Array, pose: Float[Array, "r 3"], n_rays: int
    ) -> Float[Array, "n k"]:
        """Distances (m, capped at the lidar range) of `n_rays` static-geometry rays per pursuer at
        body angles 2 pi k / n_rays (ray 0 along the heading), cast like the wall lidar: a denser
        scan for the PGF layer's belief map (the 8 lidar rays are every n_rays / 8-th of them)."""
        m, d = self._ray_view(layout_index, pose)
        n = self.n_pursuers
        ang = pose[:n, 2:3] + jp.arange(n_rays) * (2 * math.pi / n_rays)
        vec = jp.stack([jp.cos(ang), jp.sin(ang), jp.zeros_like(ang)], axis=-1).reshape(-1, 3)
        pnt = jp.repeat(lidar.at_sensor_height(pose[:n, :2]), n_rays, axis=0)
        dist = lidar.static_distance(m, d, pnt, vec, max_range=jp.inf)
        return jp.minimum(dist, self.cfg.lidar_range).reshape(n, n_rays)

    # -- physics-only floor (benchmarks) -------------------------------------------------------
    def physics_step(self, state: State) -> State:
        """The MJX substeps of one control step alone: every robot keeps its heading and speed (no
        actions, evader, impacts, sensors or episode logic). MJX's solver stops early when
        nothing touches, so the floor drives the robots as the env does rather than stepping
        them at rest."""
        heading, speed = state.pose[:, 2], state.speed
        velocity = speed[:, None] * jp.stack([jp.cos(heading), jp.sin(heading)], axis=-1)
        d = physics.set_robots(state.data, self._robot_qpos, state.pose, velocity, jp.zeros_like(velocity))
        d = physics.integrate(self.model(state.layout), d, self.cfg.n_substeps)
        pose, _ = physics.read_robots(d, self._robot_qpos)
        return state.replace(data=d, pose=pose)
