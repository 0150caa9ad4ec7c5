"""Differential-drive physics in MJX against the SPEC equations and geometric references."""

from __future__ import annotations

import jax
import jax.numpy as jp
import numpy as np
import pytest

from pgf_mjx.sim import layout, physics
from pgf_mjx.sim.config import make_config
from pgf_mjx.sim.env import PursuitEnv

DT = 0.2


def spec_kinematics(pose, speed, action, v_max=1.2):
    """the paper: theta += dtheta; v = clip(v + dv, 0, v_max); x += v cos(theta) dt (new theta and v)."""
    dtheta = np.clip(action[0], -0.6, 0.6)
    dv = np.clip(action[1], -0.4, 0.4)
    theta = pose[2] + dtheta
    v = np.clip(speed + dv, 0.0, v_max)
    return np.array([pose[0] + v * np.cos(theta) * DT, pose[1] + v * np.sin(theta) * DT, theta]), v


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def _single(open_layout, n_substeps):
    """One pursuer (and the evader, far away) in the open 10x10 arena."""
    env = PursuitEnv(make_config(n_pursuers=1, n_substeps=n_substeps), layouts=[open_layout])
    return env, jax.jit(env.reset_to), jax.jit(env.step)


@pytest.fixture(scope="module", params=[4, 10], ids=lambda s: f"substeps{s}")
def single_any(request, open_layout):
    return _single(open_layout, request.param)


@pytest.fixture(scope="module")
def single(single_any):
    return single_any


def test_free_space_kinematics_match_spec(single_any):
    env, reset_to, step = single_any
    rng = np.random.default_rng(0)
    state = reset_to(0, jp.array([[3.0, 5.0, 0.3], [9.5, 0.5, 0.0]]))
    pose, speed = np.array([3.0, 5.0, 0.3]), 0.0
    for t in range(12):
        action = rng.uniform([-1.0, -0.6], [1.0, 0.6])  # beyond the limits: clipping is part of it
        if t < 4:
            action[1] = 0.5
        state = step(state, jp.asarray(action[None], dtype=jp.float32))
        pose, speed = spec_kinematics(pose, speed, action)
        got = np.asarray(state.pose[0])
        assert np.linalg.norm(got[:2] - pose[:2]) < 0.02
        assert abs(_wrap(got[2] - pose[2])) < 0.02
        assert float(state.speed[0]) == pytest.approx(speed, abs=1e-5)
        # non-holonomic: no lateral (body-y) velocity in free motion
        vel = np.asarray(state.data.qvel[env.ids.pursuer_qpos[0][:2]])
        lateral = -np.sin(got[2]) * vel[0] + np.cos(got[2]) * vel[1]
        assert abs(lateral) < 1e-3


def test_too_long_substeps_are_rejected():
    with pytest.raises(ValueError, match="n_substeps >= 4"):
        make_config(n_substeps=2)


def test_speed_and_turn_limits(single):
    env, reset_to, step = single
    state = reset_to(0, jp.array([[5.0, 5.0, 0.0], [9.5, 0.5, 0.0]]))
    heading = 0.0
    for _ in range(5):  # pushing far beyond the limits
        state = step(state, jp.array([[3.0, 3.0]]))
        heading += 0.6
        assert abs(_wrap(float(state.pose[0, 2]) - heading)) < 1e-4
        assert float(state.speed[0]) <= env.cfg.pursuer_v_max + 1e-6
    assert float(state.speed[0]) == pytest.approx(env.cfg.pursuer_v_max)
    for _ in range(4):
        state = step(state, jp.array([[0.0, -3.0]]))
        assert float(state.speed[0]) >= 0.0
    assert float(state.speed[0]) == 0.0


def _at_speed(state, speed):
    return state.replace(speed=state.speed.at[0].set(speed))


def test_head_on_impact_damps_to_point_two(single):
    env, reset_to, step = single
    # facing the west wall (x = 0) 0.15 m from touching it, at full speed
    state = _at_speed(reset_to(0, jp.array([[0.4, 5.0, np.pi], [9.5, 9.5, 0.0]])), 1.2)
    state = step(state, jp.zeros((1, 2)))
    assert int(state.metrics.collisions[0]) == 1
    assert float(state.speed[0]) == pytest.approx(0.2 * 1.2, abs=1e-5)
    assert float(state.pose[0, 0]) >= layout.ROBOT_RADIUS - 0.01


def test_glancing_impact_damps_to_point_nine_and_slides(single):
    env, reset_to, step = single
    # 60 degrees from the wall's inward normal: glancing
    heading = np.pi - np.radians(60.0)
    state = _at_speed(reset_to(0, jp.array([[0.4, 5.0, heading], [9.5, 0.5, 0.0]])), 1.2)
    y0 = float(state.pose[0, 1])
    state = step(state, jp.zeros((1, 2)))
    assert int(state.metrics.collisions[0]) == 1
    assert float(state.speed[0]) == pytest.approx(0.9 * 1.2, abs=1e-5)
    # wall-sliding: the tangential motion carries on while the wall holds the robot
    assert float(state.pose[0, 1]) - y0 > 0.15
    assert float(state.pose[0, 0]) >= layout.ROBOT_RADIUS - 0.01


def test_no_damping_in_free_motion(single):
    env, reset_to, step = single
    state = _at_speed(reset_to(0, jp.array([[5.0, 5.0, 0.0], [9.5, 0.5, 0.0]])), 1.2)
    state = step(state, jp.zeros((1, 2)))
    assert int(state.metrics.collisions[0]) == 0
    assert float(state.speed[0]) == pytest.approx(1.2, abs=1e-6)


def test_repulsion_below_point_six(train_env):
    step, reset_to = train_env.step, jax.jit(train_env.env.reset_to)
    evader = [9.0, 9.0, 0.0]
    far = [1.0, 9.0, 0.0]
    close = reset_to(0, jp.array([[5.0, 5.0, 0.0], [5.0, 5.55, 0.0], far, evader]))
    apart = reset_to(0, jp.array([[5.0, 5.0, 0.0], [5.0, 5.65, 0.0], far, evader]))
    still = jp.zeros((3, 2))
    c, a = step(close, still), step(apart, still)
    d_close = float(jp.linalg.norm(c.pose[0, :2] - c.pose[1, :2]))
    d_apart = float(jp.linalg.norm(a.pose[0, :2] - a.pose[1, :2]))
    assert d_close > 0.55 + 0.01  # pushed apart
    assert d_apart == pytest.approx(0.65, abs=1e-5)  # beyond 0.6 m nothing acts


def test_repulsion_function_matches_formula():
    xy = jp.array([[0.0, 0.0], [0.3, 0.0], [5.0, 5.0]])
    acc = np.asarray(physics.repulsion(xy, 0.6, 4.0))
    expected = 4.0 * (1 - 0.3 / 0.6)
    np.testing.assert_allclose(acc[0], [-expected, 0.0], atol=1e-6)
    np.testing.assert_allclose(acc[1], [expected, 0.0], atol=1e-6)
    np.testing.assert_allclose(acc[2], [0.0, 0.0], atol=1e-6)


def test_no_penetration_in_long_full_speed_driving(dense_env):
    """500 steps of full-speed random driving in dense 20x20 arenas: every robot's disc stays
    within 1 cm of static surfaces and of the other robots, and nothing turns NaN."""
    env = dense_env.env
    batch = 4
    state = dense_env.vreset(jax.random.split(jax.random.PRNGKey(3), batch))
    rng = np.random.default_rng(1)
    poses, layouts, hits = [], [], 0
    for _ in range(500):
        action = np.stack([rng.uniform(-0.6, 0.6, (batch, 3)), np.full((batch, 3), 0.4)], axis=-1)
        state = dense_env.auto_step(state, jp.asarray(action, dtype=jp.float32))
        poses.append(np.asarray(state.pose))
        layouts.append(np.asarray(state.layout))
        hits += int(np.asarray(state.metrics.collisions).sum())
    pose, lay_of = np.stack(poses), np.stack(layouts)  # (500, batch, 4, 3), (500, batch)
    assert np.all(np.isfinite(pose))
    worst_static = np.inf
    for i in np.unique(lay_of):  # every robot-step on layout i at once
        lay = env.bank.layout(int(i))
        xy = pose[lay_of == i][:, :, :2].reshape(-1, 2)
        gap, _ = physics.static_clearance(
            jp.asarray(xy), jp.asarray(lay.centers), jp.asarray(lay.radii), float(lay.arena_size), layout.ROBOT_RADIUS
        )
        worst_static = min(worst_static, float(gap.min()))
    d = np.linalg.norm(pose[..., :, None, :2] - pose[..., None, :, :2], axis=-1) + 10 * np.eye(4)
    worst_robot = float(d.min()) - 2 * layout.ROBOT_RADIUS
    assert hits > 50  # the robots did drive into things
    assert worst_static >= -0.01
    assert worst_robot >= -0.01
