"""MJX lidar and line of sight against MuJoCo C `mj_ray` with the same geom groups."""

from __future__ import annotations

import jax
import jax.numpy as jp
import mujoco
import numpy as np
import pytest

from pgf_mjx.sim import arena, layout

TOL = 5e-4
N_POSES = 60  # per arena; two arenas give 120 poses, 8 * 3 rays of each lidar per pose


def _random_poses(env, idx: int, rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, N+1, 3) non-penetrating poses; every other sample puts pursuer 1 on one of pursuer 0's
    rays so that teammate hits are exercised."""
    lay = env.bank.layout(idx)
    free = layout.free_space_grid(lay, clearance=0.3, resolution=0.1)
    cells = np.argwhere(free)
    r = env.n_pursuers + 1
    out = []
    while len(out) < n:
        ij = cells[rng.integers(len(cells), size=r)]
        xy = (ij[:, ::-1] + 0.5) * 0.1  # row = y
        theta = rng.uniform(-np.pi, np.pi, size=r)
        if len(out) % 2:
            k = rng.integers(arena.N_LIDAR)
            ang = theta[0] + k * np.pi / 4
            xy[1] = xy[0] + rng.uniform(0.7, 3.0) * np.array([np.cos(ang), np.sin(ang)])
            if not free[min(int(xy[1, 1] / 0.1), free.shape[0] - 1), min(int(xy[1, 0] / 0.1), free.shape[1] - 1)]:
                continue
        d = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + 10 * np.eye(r)
        if d.min() < 0.6 or np.any(xy < 0.3) or np.any(xy > lay.arena_size - 0.3):
            continue
        out.append(np.concatenate([xy, theta[:, None]], axis=-1))
    return np.asarray(out, dtype=np.float32)


def _c_reference(env, idx: int, pose: np.ndarray, max_range: float):
    """Wall lidar, teammate lidar and line of sight to the evader by MuJoCo C `mj_ray`."""
    model = env.host_model(idx)
    data = mujoco.MjData(model)
    ids = env.ids
    qpos = np.concatenate([ids.pursuer_qpos, ids.evader_qpos[None]])
    for i, q in enumerate(qpos):
        data.qpos[q] = pose[i]
    mujoco.mj_forward(model, data)
    n = env.n_pursuers
    static = np.array(arena.RAY_STATIC, dtype=np.uint8)
    mates = np.array(arena.RAY_STATIC_AND_PURSUERS, dtype=np.uint8)
    geomid = np.zeros(1, dtype=np.int32)
    wall = np.zeros((n, arena.N_LIDAR))
    mate = np.zeros((n, arena.N_LIDAR))
    kinds = {"obstacle": 0, "wall": 0, "teammate": 0}
    for i in range(n):
        pnt = np.array([pose[i, 0], pose[i, 1], arena.SENSOR_HEIGHT], dtype=np.float64)
        for k in range(arena.N_LIDAR):
            ang = pose[i, 2] + k * np.pi / 4
            vec = np.array([np.cos(ang), np.sin(ang), 0.0])
            dist = mujoco.mj_ray(model, data, pnt, vec, static, 1, -1, geomid)
            wall[i, k] = max_range if dist < 0 else min(dist, max_range)
            if geomid[0] in ids.obstacle_geom and dist <= max_range:
                kinds["obstacle"] += 1
            elif geomid[0] in ids.wall_geom and dist <= max_range:
                kinds["wall"] += 1
            dist = mujoco.mj_ray(model, data, pnt, vec, mates, 1, int(ids.pursuer_body[i]), geomid)
            hit_mate = dist >= 0 and geomid[0] in ids.pursuer_geom
            mate[i, k] = min(dist, max_range) if hit_mate else max_range
            kinds["teammate"] += int(hit_mate and dist <= max_range)
    los = np.zeros(n, dtype=bool)
    for i in range(n):
        delta = pose[n, :2] - pose[i, :2]
        length = np.linalg.norm(delta)
        pnt = np.array([pose[i, 0], pose[i, 1], arena.SENSOR_HEIGHT])
        vec = np.array([*(delta / length), 0.0])
        dist = mujoco.mj_ray(model, data, pnt, vec, static, 1, -1, geomid)
        los[i] = dist < 0 or dist >= length
    return wall, mate, los, kinds


def _sense_fn(env):
    """Jitted, vmapped: sensors and pursuer-to-evader line of sight at given poses in MJX."""

    def fn(idx, pose):
        sensors = env.reset_to(idx, pose).sensors
        return sensors, sensors.target_los

    return jax.jit(jax.vmap(fn))


@pytest.mark.parametrize("which", ["train_env", "dense_env"])
def test_lidar_matches_mujoco_c(which, request):
    env = request.getfixturevalue(which).env
    rng = np.random.default_rng(0)
    idx = np.arange(N_POSES) % env.n_layouts
    poses = np.stack([_random_poses(env, int(i), rng, 1)[0] for i in idx])
    sensors, los_mjx = _sense_fn(env)(jp.asarray(idx), jp.asarray(poses))
    totals = {"obstacle": 0, "wall": 0, "teammate": 0}
    n_blocked = 0
    for s in range(N_POSES):
        wall, mate, los, kinds = _c_reference(env, int(idx[s]), poses[s], env.cfg.lidar_range)
        np.testing.assert_allclose(np.asarray(sensors.wall_lidar[s]), wall, atol=TOL)
        np.testing.assert_allclose(np.asarray(sensors.mate_lidar[s]), mate, atol=TOL)
        np.testing.assert_array_equal(np.asarray(los_mjx[s]), los)
        n_blocked += int((~los).sum())
        for k in totals:
            totals[k] += kinds[k]
    # the comparison covered every kind of hit, and occluded lines of sight
    assert totals["obstacle"] > 20 and totals["wall"] > 20 and totals["teammate"] > 10, totals
    if which == "dense_env":
        assert n_blocked > 5
