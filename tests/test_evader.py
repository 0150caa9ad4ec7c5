"""The scripted evader is a credible escaper, and not an invincible one."""

from __future__ import annotations

import jax
import jax.numpy as jp
import numpy as np
import pytest

from pgf_mjx.sim import scripted, wrappers
from pgf_mjx.sim.config import make_config
from pgf_mjx.sim.env import PursuitEnv

STEPS = 512


def _captures(env: PursuitEnv, batch: int, key: jax.Array) -> tuple[np.ndarray, np.ndarray]:
    """Straight-line chasers (1.2 m/s, they always know where the evader is) against the evader
    for 512 steps, no auto-reset. Returns whether each episode saw a capture, and the closest
    pursuer-evader distance at the start."""
    venv = wrappers.VmapWrapper(env)
    n = env.n_pursuers

    def body(state, _):
        state = venv.step(state, jax.vmap(lambda s: scripted.chase_action(env, s))(state))
        return state, state.terminated

    @jax.jit
    def run(key):
        state = venv.reset(jax.random.split(key, batch))
        start = jp.linalg.norm(state.pose[:, :n, :2] - state.pose[:, n:, :2], axis=-1).min(-1)
        _, captured = jax.lax.scan(body, state, None, STEPS)
        return captured.any(0), start

    captured, start = run(key)
    return np.asarray(captured), np.asarray(start)


def test_single_slower_chaser_never_captures(open_layout):
    env = PursuitEnv(make_config(n_pursuers=1, evader_v_max=1.3), layouts=[open_layout])
    captured, start = _captures(env, 32, jax.random.PRNGKey(0))
    assert np.all(start >= 3.0)
    assert not captured.any(), f"captured in {captured.sum()} of 32 episodes"


def test_three_chasers_capture_sometimes(open_layout):
    env = PursuitEnv(make_config(n_pursuers=3, evader_v_max=1.3), layouts=[open_layout])
    captured, _ = _captures(env, 16, jax.random.PRNGKey(1))
    assert 0 < captured.sum()


def test_evader_speed_is_a_runtime_parameter(train_env):
    env = train_env.env
    state = env.reset_to(0, jp.array([[5.0, 5.0, 0.0], [1.0, 9.0, 0.0], [9.0, 1.0, 0.0], [6.5, 5.0, 0.0]]))
    speeds = {}
    for v in (1.1, 1.3):
        s = state.replace(params=state.params.replace(evader_v_max=jp.float32(v)))
        for _ in range(6):  # it sees the pursuer 1.5 m away and flees at full speed
            s = train_env.step(s, jp.zeros((3, 2)))
        speeds[v] = float(s.speed[3])
    assert speeds[1.1] == pytest.approx(1.1, abs=0.15) and speeds[1.3] == pytest.approx(1.3, abs=0.15)
    assert speeds[1.3] > speeds[1.1]
