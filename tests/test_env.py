"""Env API: FOV, termination, auto-reset, determinism, batching, runtime parameters, bad input."""

from __future__ import annotations

import jax
import jax.numpy as jp
import numpy as np
import pytest

from pgf_mjx.sim import wrappers
from pgf_mjx.sim.config import make_config
from pgf_mjx.sim.env import EnvParams, PursuitEnv


# one batch size per shared env, so the tests here and in test_physics share compiled functions
B_TRAIN = 8  # train_env: vreset / vstep / auto_step
B_DENSE = 4  # dense_env: vreset / vstep / auto_step


def _params(r_fov, speed=1.3):
    return EnvParams(r_fov=jp.float32(r_fov), evader_v_max=jp.float32(speed))


@pytest.fixture(scope="module")
def sense_at(train_env):
    return jax.jit(lambda pose, params: train_env.env.reset_to(0, pose, params=params).sensors)


def test_fov_radius_and_occlusion(sense_at):
    # training map obstacles: radius 0.7 at (3,3), (7,3), (3,7), (7,7); pursuers 1, 2 out of the way
    others = [[9.3, 9.3, 0.0], [9.3, 0.7, 0.0]]
    open_line = jp.array([[1.5, 5.0, 0.0], *others, [4.5, 5.0, 0.0]])  # 3 m apart, clear
    behind = jp.array([[1.5, 3.0, 0.0], *others, [4.5, 3.0, 0.0]])  # 3 m apart, obstacle between
    assert bool(sense_at(open_line, _params(4.0)).target_visible[0])
    assert not bool(sense_at(open_line, _params(2.0)).target_visible[0])  # outside the radius
    assert not bool(sense_at(behind, _params(4.0)).target_visible[0])  # occluded
    assert not bool(sense_at(behind, _params(10.0)).target_visible[0])
    # the evader perceives within 4 m in line of sight, whatever R_fov
    assert bool(sense_at(open_line, _params(1.0)).evader_sees[0])
    assert not bool(sense_at(behind, _params(1.0)).evader_sees[0])


def test_r_fov_is_runtime(train_env):
    fn = jax.jit(lambda pose, params: train_env.env.reset_to(0, pose, params=params).sensors.target_visible)
    pose = jp.array([[1.5, 5.0, 0.0], [9.3, 9.3, 0.0], [9.3, 0.7, 0.0], [4.5, 5.0, 0.0]])
    seen = [bool(fn(pose, _params(r))[0]) for r in (1.5, 2.0, 4.0, 10.0)]
    assert seen == [False, False, True, True]
    assert fn._cache_size() == 1  # one compilation served every R_fov


def test_capture_terminates(train_env):
    pose = jp.array([[5.0, 5.0, 0.0], [1.0, 9.0, 0.0], [9.0, 1.0, 0.0], [5.72, 5.0, 0.0]])
    state = train_env.env.reset_to(0, pose)
    state = train_env.step(state, jp.array([[0.0, 0.4], [0.0, 0.0], [0.0, 0.0]]))
    d = float(jp.linalg.norm(state.pose[0, :2] - state.pose[3, :2]))
    assert bool(state.terminated) == (d < 0.8)
    assert bool(state.terminated) and not bool(state.truncated) and bool(state.metrics.captured)


def test_time_limit_truncates_and_auto_reset_restarts(train_env):
    env = train_env.env
    state = train_env.vreset(jax.random.split(jax.random.PRNGKey(0), B_TRAIN))
    state = state.replace(step=jp.full((B_TRAIN,), env.cfg.max_steps - 1, jp.int32))
    nxt = train_env.vstep(state, jp.zeros((B_TRAIN, 3, 2)))
    assert np.all(np.asarray(nxt.truncated | nxt.terminated))
    assert np.all(np.asarray(nxt.step) == env.cfg.max_steps)
    auto = train_env.auto_step(state, jp.zeros((B_TRAIN, 3, 2)))
    assert np.all(np.asarray(auto.truncated | auto.terminated))  # the end is reported ...
    assert np.all(np.asarray(auto.step) == 0)  # ... on the first state of the next episode
    assert np.all(np.asarray(auto.metrics.steps) == env.cfg.max_steps)
    assert not np.allclose(np.asarray(auto.pose), np.asarray(nxt.pose))
    again = train_env.auto_step(auto, jp.zeros((B_TRAIN, 3, 2)))
    assert np.all(np.asarray(again.step) == 1) and not np.any(np.asarray(again.done))
    assert np.all(np.asarray(again.metrics.episode_collisions) <= 3)


def _rollout(compiled, key, steps=20):
    state = compiled.vreset(jax.random.split(key, B_DENSE))
    keys = jax.random.split(jax.random.fold_in(key, 1), steps)
    poses = []
    for k in keys:
        action = jax.random.uniform(k, (B_DENSE, 3, 2), minval=-1, maxval=1) * jp.array([0.6, 0.4])
        state = compiled.auto_step(state, action)
        poses.append(np.asarray(state.pose))
    return np.stack(poses), state


def test_determinism(dense_env):
    a, sa = _rollout(dense_env, jax.random.PRNGKey(7))
    b, sb = _rollout(dense_env, jax.random.PRNGKey(7))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(np.asarray(sa.sensors.wall_lidar), np.asarray(sb.sensors.wall_lidar))
    c, _ = _rollout(dense_env, jax.random.PRNGKey(8))
    assert not np.allclose(a, c)


def test_different_keys_give_different_layouts_and_spawns(dense_env):
    state = dense_env.vreset(jax.random.split(jax.random.PRNGKey(0), 16))
    assert len(set(np.asarray(state.layout).tolist())) >= 3
    # the bank holds 4 layouts x 8 spawn configurations; headings are drawn fresh every reset
    xy = np.asarray(state.pose[:, :, :2]).reshape(16, -1)
    assert len({tuple(np.round(r, 4)) for r in xy}) >= 8
    heading = np.asarray(state.pose[:, :, 2]).reshape(16, -1)
    assert len({tuple(np.round(r, 4)) for r in heading}) == 16


def test_vmap_equals_unbatched_and_layouts_step_alone(dense_env):
    env = dense_env.env
    keys = jax.random.split(jax.random.PRNGKey(11), B_DENSE)
    batched = dense_env.vreset(keys)
    assert len(set(np.asarray(batched.layout).tolist())) >= 2  # several layouts in one batch
    singles = [dense_env.reset(k) for k in keys]
    rng = np.random.default_rng(0)
    for _ in range(6):
        action = jp.asarray(rng.uniform(-1, 1, (B_DENSE, 3, 2)) * [0.6, 0.4], dtype=jp.float32)
        batched = dense_env.vstep(batched, action)
        singles = [dense_env.step(s, action[i]) for i, s in enumerate(singles)]
    for i, s in enumerate(singles):
        np.testing.assert_allclose(np.asarray(batched.pose[i]), np.asarray(s.pose), atol=1e-5)
        np.testing.assert_allclose(np.asarray(batched.sensors.wall_lidar[i]), np.asarray(s.sensors.wall_lidar), atol=1e-4)
        np.testing.assert_array_equal(np.asarray(batched.sensors.target_visible[i]), np.asarray(s.sensors.target_visible))
        assert int(batched.layout[i]) == int(s.layout)
    del env


def test_long_random_rollout_has_no_nan(train_env):
    state = train_env.vreset(jax.random.split(jax.random.PRNGKey(5), B_TRAIN))
    pose, wall, done = [], [], []
    for k in jax.random.split(jax.random.PRNGKey(6), 600):
        a = jax.random.uniform(k, (B_TRAIN, 3, 2), minval=-1, maxval=1) * jp.array([0.6, 0.4])
        state = train_env.auto_step(state, a)
        pose.append(np.asarray(state.pose))
        wall.append(np.asarray(state.sensors.wall_lidar))
        done.append(np.asarray(state.done))
    pose, wall, done = np.stack(pose), np.stack(wall), np.stack(done)
    assert np.all(np.isfinite(pose)) and np.all(np.isfinite(wall))
    assert np.all(wall >= 0) and np.all(wall <= 10.0)
    assert done.sum() >= 8  # episodes ended and restarted


def test_bad_input_fails_clearly(train_env):
    with pytest.raises(ValueError, match=r"action must have shape \(3, 2\)"):
        train_env.env.step(train_env.reset(jax.random.PRNGKey(0)), jp.zeros((2, 2)))
    with pytest.raises(ValueError, match="pose must have shape"):
        train_env.env.reset_to(0, jp.zeros((3, 3)))
    with pytest.raises(ValueError, match="unknown EnvConfig keys"):
        make_config(arena=20)
    with pytest.raises(ValueError, match="layout_set='eval'"):
        make_config(arena_size=20.0)
    with pytest.raises(ValueError, match="batch of keys"):
        wrappers.VmapWrapper(train_env.env).reset(jax.random.PRNGKey(0))
    with pytest.raises(ValueError, match="supported"):
        PursuitEnv(make_config(arena_size=12.0, layout_set="eval"))
    with pytest.raises(ValueError, match="layout_family must be one of dense, boulders"):
        make_config(arena_size=20.0, layout_set="eval", layout_family="maze")
    with pytest.raises(ValueError, match="the 10 m training map is one fixed layout"):
        make_config(layout_family="boulders")


def test_the_envs_and_wrappers_implement_the_contract(train_env):
    """`pgf_mjx.sim.base`: the simulator and its wrappers are `Env`s; the PGF env and FastEnv, which a
    learner trains, are `LearnerEnv`s; the simulator alone is not (it has no observation)."""
    from pgf_mjx.guidance.pgf import PGFEnv
    from pgf_mjx.learn.fast_env import FastEnv
    from pgf_mjx.sim.base import Env, LearnerEnv, missing_members

    env = train_env.env
    for e in (env, wrappers.AutoResetWrapper(env), wrappers.VmapWrapper(env)):
        assert isinstance(e, Env) and (e.action_scale, e.max_steps) == ((0.6, 0.4), 512)
    assert not isinstance(env, LearnerEnv) and missing_members(env, LearnerEnv) == ["observation_size", "with_stage"]
    pgf = PGFEnv(env)
    for e in (pgf, FastEnv()):
        assert isinstance(e, LearnerEnv)
    assert (pgf.observation_size, pgf.action_scale, pgf.max_steps) == (53, env.action_scale, env.max_steps)
