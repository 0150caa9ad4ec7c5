"""MJCF arenas built with `mujoco.MjSpec`: walls, padded obstacle slots, pursuers and an evader.

One compiled model serves every layout of an arena size: it has `max_obstacles` obstacle slots whose
positions and radii are per-environment model fields (see `pgf_mjx.sim.physics.layout_model`). A slot
that a layout does not use is parked far outside the arena and below the floor, where no robot, ray
or contact reaches it.

Why capsules: MJX ray casting skips CYLINDER geoms and MJX has no BOX-CYLINDER pair. A vertical
capsule whose straight part spans the robot/sensor height has the same circular cross-section as a
cylinder there, so it collides and ray-casts like one; a cylinder of the same radius (contype 0) is
drawn on top of it for the viewer.
"""

from __future__ import annotations

import atexit
import dataclasses
import importlib.resources
import math
import shutil
import tempfile
from pathlib import Path

import mujoco
import numpy as np

from pgf_mjx.sim import layout as layout_lib


def _asset_dir() -> Path:
    """The folder of the MJCF assets, package data of `pgf_mjx` (pyproject's package-data).

    MuJoCo opens the files and their `<include>`s itself, so it needs a folder on disk: that is the
    package's own folder for a regular or editable install. A package imported from a zip file gets
    a copy in a temporary folder, removed at exit.
    """
    root = importlib.resources.files("pgf_mjx") / "assets" / "mjcf"
    if isinstance(root, Path):
        return root.resolve()
    copy = Path(tempfile.mkdtemp(prefix="pgf_mjx_mjcf_"))
    atexit.register(shutil.rmtree, copy, ignore_errors=True)
    for f in root.iterdir():
        if f.is_file():
            (copy / f.name).write_bytes(f.read_bytes())
    return copy


ASSET_DIR = _asset_dir()

# Geom groups. Visuals sit in group 0 (shown by the viewer), the geoms that rays and contacts see in
# groups 3-5 (hidden by default; press 3/4/5 in the viewer to show them).
GROUP_VISUAL = 0
GROUP_STATIC = 3
GROUP_PURSUER = 4
GROUP_EVADER = 5
# geomgroup masks for mjx.ray / mujoco.mj_ray (one flag per group 0..5)
RAY_STATIC = (0, 0, 0, 1, 0, 0)
RAY_PURSUERS = (0, 0, 0, 0, 1, 0)
RAY_STATIC_AND_PURSUERS = (0, 0, 0, 1, 1, 0)

SENSOR_HEIGHT = 0.15  # z of robot centres, lidar origins and the collision spheres
OBSTACLE_HALF_HEIGHT = 0.5  # half-length of the capsule's straight part
OBSTACLE_Z = 0.3  # straight part spans z in [-0.2, 0.8], well around SENSOR_HEIGHT
PARK_Z = -50.0
PARK_RADIUS = 0.1
WALL_THICKNESS = 0.2
WALL_HEIGHT = 1.0
N_LIDAR = 8
CONTACT_MARGIN = 0.05  # on the robot collider: contacts engage 5 cm before surfaces touch


@dataclasses.dataclass(frozen=True)
class ArenaIds:
    """Indices into the compiled model (same in MuJoCo C and MJX)."""

    pursuer_qpos: np.ndarray  # (N, 3) qpos addresses of x, y, yaw per pursuer
    evader_qpos: np.ndarray  # (3,)
    pursuer_body: np.ndarray  # (N,)
    evader_body: int
    pursuer_geom: np.ndarray  # (N,) collision spheres
    evader_geom: int
    obstacle_geom: np.ndarray  # (max_obstacles,) capsule colliders
    obstacle_visual: np.ndarray  # (max_obstacles,) cylinder visuals
    wall_geom: np.ndarray  # (4,) box colliders


def _robot_ids(model: mujoco.MjModel, prefix: str) -> tuple[np.ndarray, int, int]:
    body = model.body(f"{prefix}body").id
    qpos = np.array([model.jnt_qposadr[model.joint(f"{prefix}{j}").id] for j in ("x", "y", "yaw")])
    geom = model.geom(f"{prefix}collider").id
    return qpos, body, geom


def arena_ids(model: mujoco.MjModel, n_pursuers: int, max_obstacles: int) -> ArenaIds:
    """Looks up the ids the env needs in a model built by `build_spec`."""
    p = [_robot_ids(model, f"pursuer{i}_") for i in range(n_pursuers)]
    e_qpos, e_body, e_geom = _robot_ids(model, "evader_")
    return ArenaIds(
        pursuer_qpos=np.stack([q for q, _, _ in p]),
        evader_qpos=e_qpos,
        pursuer_body=np.array([b for _, b, _ in p]),
        evader_body=e_body,
        pursuer_geom=np.array([g for _, _, g in p]),
        evader_geom=e_geom,
        obstacle_geom=np.array([model.geom(f"obstacle{j}").id for j in range(max_obstacles)], dtype=np.int64),
        obstacle_visual=np.array(
            [model.geom(f"obstacle{j}_visual").id for j in range(max_obstacles)], dtype=np.int64
        ),
        wall_geom=np.array([model.geom(f"wall_{s}").id for s in ("south", "north", "west", "east")]),
    )


def _attach_robot(spec: mujoco.MjSpec, kind: str, prefix: str, xy: tuple[float, float]) -> None:
    child = mujoco.MjSpec.from_file(str(ASSET_DIR / f"{kind}.xml"))
    child.body(kind).name = "body"
    for light in list(child.worldbody.lights):
        child.delete(light)
    frame = spec.worldbody.add_frame(pos=[xy[0], xy[1], 0.0])
    frame.attach_body(child.body("body"), prefix, "")
    # the child's copy of the shared materials came along prefixed: point its geoms at the arena's
    for geom in spec.geoms:
        if geom.name.startswith(prefix) and geom.material.startswith(prefix):
            geom.material = geom.material[len(prefix) :]
    for mat in list(spec.materials):
        if mat.name.startswith(prefix):
            spec.delete(mat)
    for tex in list(spec.textures):
        if tex.name.startswith(prefix):
            spec.delete(tex)


def build_spec(
    arena_size: float,
    n_pursuers: int,
    max_obstacles: int,
    layout: layout_lib.Layout | None = None,
    timestep: float = 0.05,
    max_contact_points: int | None = None,
    max_geom_pairs: int | None = None,
    robot_xy: np.ndarray | None = None,
) -> mujoco.MjSpec:
    """Builds the arena as an `MjSpec`.

    Args:
      arena_size: side L of the square arena [0, L]^2 in metres.
      n_pursuers: number of pursuer robots (bodies `pursuer{i}_body`); one evader (`evader_body`).
      max_obstacles: number of obstacle slots (geoms `obstacle{j}` / `obstacle{j}_visual`).
      layout: obstacles to place in the slots; None parks every slot (the env fills them per layout).
      timestep: physics substep in seconds.
      max_contact_points, max_geom_pairs: MJX collision limits (custom numerics), None for no limit.
      robot_xy: (N + 1, 2) where to attach pursuers then evader; None attaches all at the origin,
        so that a robot's slide-joint qpos is its world position (what the env relies on).

    Returns:
      The spec; `spec.compile()` gives the MjModel, `spec.to_xml()` a standalone MJCF.
    """
    if n_pursuers < 1:
        raise ValueError(f"n_pursuers must be >= 1, got {n_pursuers}")
    if layout is not None:
        if abs(layout.arena_size - arena_size) > 1e-9:
            raise ValueError(f"layout is for a {layout.arena_size} m arena, not {arena_size} m")
        if len(layout.radii) > max_obstacles:
            raise ValueError(
                f"layout has {len(layout.radii)} obstacles but the arena has {max_obstacles} slots; "
                "raise max_obstacles"
            )
    L = float(arena_size)
    spec = mujoco.MjSpec.from_file(str(ASSET_DIR / "materials.xml"))
    spec.modelname = f"pgf_arena_{L:g}m"
    spec.option.timestep = timestep
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.iterations = 4
    spec.option.ls_iterations = 8
    spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    spec.stat.center = [L / 2, L / 2, 0.0]
    spec.stat.extent = L
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    for name, value in (("max_contact_points", max_contact_points), ("max_geom_pairs", max_geom_pairs)):
        if value is not None:
            spec.add_numeric(name=name, data=[float(value)])

    wb = spec.worldbody
    wb.add_light(pos=[L / 2, L / 2, 2.0 * L], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, diffuse=[0.7, 0.7, 0.7])
    wb.add_camera(name="top", pos=[L / 2, L / 2, 1.25 * L], xyaxes=[1, 0, 0, 0, 1, 0], fovy=45.0)
    wb.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[L / 2 + 1, L / 2 + 1, 0.1],
        pos=[L / 2, L / 2, 0], material="floor", contype=0, conaffinity=0, group=GROUP_VISUAL,
    )
    # Walls: colliders are planes facing into the arena (MJX's sphere-box path ignores the contact
    # margin, its sphere-plane path does not); boxes of the same inner faces are drawn for the viewer.
    t, h = WALL_THICKNESS, WALL_HEIGHT
    walls = {  # name: (inner-face centre, inward normal, box centre, box half-size)
        "south": ([L / 2, 0, h / 2], [0, 1, 0], [L / 2, -t / 2, h / 2], [L / 2 + t, t / 2, h / 2]),
        "north": ([L / 2, L, h / 2], [0, -1, 0], [L / 2, L + t / 2, h / 2], [L / 2 + t, t / 2, h / 2]),
        "west": ([0, L / 2, h / 2], [1, 0, 0], [-t / 2, L / 2, h / 2], [t / 2, L / 2 + t, h / 2]),
        "east": ([L, L / 2, h / 2], [-1, 0, 0], [L + t / 2, L / 2, h / 2], [t / 2, L / 2 + t, h / 2]),
    }
    for name, (face, normal, box_pos, box_size) in walls.items():
        # plane frame: x along the wall, y up, z = x cross y = the inward normal
        along = np.cross([0.0, 0.0, 1.0], normal)
        wb.add_geom(
            name=f"wall_{name}", type=mujoco.mjtGeom.mjGEOM_PLANE, pos=face,
            size=[L / 2, h / 2, 0.1], xyaxes=[*along, 0.0, 0.0, 1.0], group=GROUP_STATIC,
            material="wall", contype=1, conaffinity=2, condim=1,
        )
        wb.add_geom(
            name=f"wall_{name}_visual", type=mujoco.mjtGeom.mjGEOM_BOX, pos=box_pos, size=box_size,
            group=GROUP_VISUAL, material="wall", contype=0, conaffinity=0,
        )

    centers, radii = obstacle_slots(max_obstacles, layout)
    for j in range(max_obstacles):
        (x, y, z), r = centers[j], radii[j]
        wb.add_geom(
            name=f"obstacle{j}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, pos=[x, y, z],
            size=[r, OBSTACLE_HALF_HEIGHT, 0], group=GROUP_STATIC, material="obstacle",
            contype=1, conaffinity=2, condim=1,
        )
        wb.add_geom(
            name=f"obstacle{j}_visual", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            pos=[x, y, z - OBSTACLE_Z + OBSTACLE_HALF_HEIGHT], size=[r, OBSTACLE_HALF_HEIGHT, 0],
            group=GROUP_VISUAL, material="obstacle", contype=0, conaffinity=0,
        )

    xy = np.zeros((n_pursuers + 1, 2)) if robot_xy is None else np.asarray(robot_xy, dtype=float)
    if xy.shape != (n_pursuers + 1, 2):
        raise ValueError(f"robot_xy must have shape ({n_pursuers + 1}, 2), got {xy.shape}")
    for i in range(n_pursuers):
        _attach_robot(spec, "pursuer", f"pursuer{i}_", tuple(xy[i]))
    _attach_robot(spec, "evader", "evader_", tuple(xy[-1]))
    return spec


def obstacle_slots(
    max_obstacles: int, layout: layout_lib.Layout | None
) -> tuple[np.ndarray, np.ndarray]:
    """Capsule centres (max_obstacles, 3) and radii (max_obstacles,) of a layout, padded and parked."""
    centers = np.zeros((max_obstacles, 3))
    radii = np.full((max_obstacles,), PARK_RADIUS)
    for j in range(max_obstacles):
        centers[j] = [layout_lib.PARK_XY[0] + 2.0 * j, layout_lib.PARK_XY[1], PARK_Z]
    if layout is not None:
        m = len(layout.radii)
        centers[:m, :2] = layout.centers
        centers[:m, 2] = OBSTACLE_Z
        radii[:m] = layout.radii
    return centers, radii


def write_xml(layout: layout_lib.Layout, path: str | Path, n_pursuers: int = 3) -> Path:
    """Writes one layout as a standalone MJCF file (materials inlined, no project code needed).

    The robots are attached at the layout's first spawn configuration, so the viewer opens on a
    valid start.
    """
    spawn = layout_lib.sample_spawns(layout, n_pursuers, 1, seed=0)[0]
    spec = build_spec(layout.arena_size, n_pursuers, max(len(layout.radii), 1), layout, robot_xy=spawn)
    path = Path(path)
    path.write_text(spec.to_xml())
    return path


def lidar_angles() -> np.ndarray:
    """(8,) body-frame ray angles, 45 degrees apart, ray 0 straight ahead."""
    return np.arange(N_LIDAR) * (2 * math.pi / N_LIDAR)
