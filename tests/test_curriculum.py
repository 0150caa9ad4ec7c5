"""The curriculum is data that changes the env at runtime, without recompiling."""

from __future__ import annotations

import jax
import jax.numpy as jp
import numpy as np
import pytest

from pgf_mjx.guidance import curriculum


def test_stage_values_follow_the_paper():
    s = [curriculum.stage(i) for i in range(curriculum.N_STAGES)]
    assert [float(x.r_fov) for x in s] == [10.0, 4.0, 1.5, 2.0, 2.0]
    assert [float(x.evader_v_max) for x in s[3:]] == pytest.approx([1.1, 1.3])
    assert [float(x.time_penalty) for x in s] == [-0.5, -0.5, -0.5, -2.0, -2.0]
    assert [float(x.collision_penalty) for x in s] == [-10.0, -10.0, -10.0, -20.0, -20.0]
    assert float(s[2].exploration_scale) > float(s[1].exploration_scale)


def test_stage_switch_does_not_recompile(train_env):
    pose = jp.array([[1.5, 5.0, 0.0], [9.3, 9.3, 0.0], [9.3, 0.7, 0.0], [4.5, 5.0, 0.0]])
    fn = jax.jit(lambda i: train_env.env.reset_to(0, pose, params=curriculum.stage(i).env_params()).sensors.target_visible)
    seen = [bool(fn(jp.int32(i))[0]) for i in range(curriculum.N_STAGES)]
    assert seen == [True, True, False, False, False]  # the evader is 3 m away
    assert fn._cache_size() == 1
    np.testing.assert_array_equal(np.asarray(curriculum.stage(99).r_fov), 2.0)  # clipped to the last
