"""Every asset and generated arena compiles in MuJoCo C and MJX; written-out arenas stand alone."""

from __future__ import annotations

import shutil

import jax
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from pgf_mjx.sim import arena, layout


@pytest.mark.parametrize("name", ["pursuer", "evader"])
def test_robot_asset_compiles_in_c_and_mjx(name, tmp_path):
    # copied beside its materials only, as a user would open it in the viewer
    for f in (f"{name}.xml", "materials.xml"):
        shutil.copy(arena.ASSET_DIR / f, tmp_path / f)
    model = mujoco.MjModel.from_xml_path(str(tmp_path / f"{name}.xml"))
    assert model.nsensor == arena.N_LIDAR
    assert model.nq == 3  # planar base: slide x, slide y, hinge yaw
    names = {model.geom(i).name for i in range(model.ngeom)}
    assert {"collider", "wheel_left", "wheel_right", "caster", "chassis"} <= names
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    mx = mjx.put_model(model)
    dx = jax.jit(mjx.step)(mx, mjx.put_data(model, data))
    assert np.all(np.isfinite(np.asarray(dx.qpos)))


def test_robots_have_distinct_colours():
    m = mujoco.MjModel.from_xml_path(str(arena.ASSET_DIR / "pursuer.xml"))
    e = mujoco.MjModel.from_xml_path(str(arena.ASSET_DIR / "evader.xml"))
    pc = m.mat_rgba[m.geom("chassis").matid]
    ec = e.mat_rgba[e.geom("chassis").matid]
    assert np.abs(pc - ec).max() > 0.3


def _arena_layouts():
    return [layout.training_layout(), *layout.eval_layouts(15.0, 2), *layout.eval_layouts(20.0, 2),
            *layout.eval_layouts(15.0, 1, "boulders"), *layout.eval_layouts(20.0, 1, "boulders")]


@pytest.mark.parametrize("lay", _arena_layouts(), ids=lambda l: f"{l.arena_size:g}m-{l.seed}-{l.n_obstacles}")
def test_generated_arena_compiles_and_places_obstacles(lay):
    spec = arena.build_spec(lay.arena_size, 3, lay.n_obstacles, lay)
    model = spec.compile()
    ids = arena.arena_ids(model, 3, lay.n_obstacles)
    np.testing.assert_allclose(model.geom_pos[ids.obstacle_geom, :2], lay.centers, atol=1e-9)
    np.testing.assert_allclose(model.geom_size[ids.obstacle_geom, 0], lay.radii, atol=1e-9)
    # visual cylinders match the capsule colliders' cross-section
    np.testing.assert_allclose(model.geom_size[ids.obstacle_visual, 0], lay.radii, atol=1e-9)
    assert all(model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE for g in ids.obstacle_geom)
    # the capsule's straight part spans the sensor height and the robot spheres' centres, so rays
    # and contacts there see a cylinder's cross-section
    lo = model.geom_pos[ids.obstacle_geom, 2] - model.geom_size[ids.obstacle_geom, 1]
    hi = model.geom_pos[ids.obstacle_geom, 2] + model.geom_size[ids.obstacle_geom, 1]
    assert np.all(lo < arena.SENSOR_HEIGHT - 0.2) and np.all(hi > arena.SENSOR_HEIGHT + 0.2)
    mjx.put_model(model)


def test_written_arena_loads_alone(tmp_path):
    lay = layout.eval_layouts(20.0, 1)[0]
    path = arena.write_xml(lay, tmp_path / "arena.xml")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arena.xml"]
    model = mujoco.MjModel.from_xml_path(str(path))
    ids = arena.arena_ids(model, 3, lay.n_obstacles)
    # MJCF text keeps 6 significant digits
    np.testing.assert_allclose(model.geom_pos[ids.obstacle_geom, :2], lay.centers, atol=1e-4)
    # robots are attached at a valid spawn: clear of obstacles and walls
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    for b in [*ids.pursuer_body, ids.evader_body]:
        xy = data.xpos[b, :2]
        gap = np.min(np.hypot(*(lay.centers - xy).T) - lay.radii) - layout.ROBOT_RADIUS
        assert gap > 0.05 and np.all(xy > 0.3) and np.all(xy < lay.arena_size - 0.3)
    mujoco.mj_step(model, data)
    assert data.ncon == 0


def test_build_spec_rejects_bad_requests():
    lay = layout.eval_layouts(15.0, 1)[0]
    with pytest.raises(ValueError, match="raise max_obstacles"):
        arena.build_spec(15.0, 3, 5, lay)
    with pytest.raises(ValueError, match="not 20"):
        arena.build_spec(20.0, 3, 40, lay)
    with pytest.raises(ValueError, match="n_pursuers"):
        arena.build_spec(15.0, 0, 40, lay)
