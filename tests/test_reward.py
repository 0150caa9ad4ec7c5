"""Reward terms against their formulas, term by term."""

from __future__ import annotations

import jax.numpy as jp
import numpy as np
import pytest

from pgf_mjx.guidance import curriculum, reward

CFG = reward.RewardConfig()


def _terms(stage=curriculum.stage(4), **over):
    rng = np.random.default_rng(0)
    args = dict(
        captured=jp.bool_(False), episode_collisions=jp.float32(0), collided=jp.array([True, False, False]),
        speed=jp.array([0.0, 0.6, 1.2]), phi=jp.asarray(-rng.uniform(0, 10, 3), jp.float32),
        phi_next=jp.asarray(-rng.uniform(0, 10, 3), jp.float32), v_guide=jp.array([[1.0, 0.0], [0.6, 0.8], [-1.0, 0.0]]),
        exploring=jp.array([True, True, False]), new_cells=jp.array([3.0, 0.0, 5.0]),
        goal_progress=jp.array([0.2, -0.1, 0.3]), acquired=jp.bool_(False), exposed=jp.zeros(3, bool),
    )
    args.update(over)
    return reward.terms(stage, CFG, **args), args


def test_potential_shaping_is_gamma_phi_next_minus_phi():
    t, a = _terms()
    expected = CFG.potential * (CFG.gamma * np.asarray(a["phi_next"]) - np.asarray(a["phi"]))
    np.testing.assert_allclose(np.asarray(t["potential"]), expected, rtol=1e-6)
    # telescoping: along a trajectory the undiscounted-gamma=1 sum depends only on the ends
    phis = -np.array([9.0, 7.5, 8.0, 3.0])
    cfg1 = reward.RewardConfig(gamma=1.0)
    s = sum(float(reward.terms(curriculum.stage(0), cfg1, **{**a, "phi": jp.full(3, phis[i]), "phi_next": jp.full(3, phis[i + 1])})["potential"][0]) for i in range(3))
    assert s == pytest.approx(phis[-1] - phis[0])


def test_penalties_are_negative_and_follow_the_stage():
    for i in (0, 4):
        t, _ = _terms(stage=curriculum.stage(i))
        assert np.all(np.asarray(t["time"]) == float(curriculum.stage(i).time_penalty)) and np.all(np.asarray(t["time"]) < 0)
        np.testing.assert_array_equal(np.asarray(t["collision"]), [float(curriculum.stage(i).collision_penalty), 0, 0])
    t, _ = _terms()
    np.testing.assert_array_equal(np.asarray(t["static"]), [CFG.static, 0.0, 0.0])


def test_capture_bonus_shared_and_clean():
    t, _ = _terms(captured=jp.bool_(True))
    np.testing.assert_array_equal(np.asarray(t["capture"]), [6000.0] * 3)
    t, _ = _terms(captured=jp.bool_(True), episode_collisions=jp.float32(2))
    np.testing.assert_array_equal(np.asarray(t["capture"]), [CFG.capture] * 3)
    t, _ = _terms()
    np.testing.assert_array_equal(np.asarray(t["capture"]), [0.0] * 3)


def test_alignment_and_exploration_terms():
    t, a = _terms()
    v = np.asarray(a["speed"])
    g = np.asarray(a["v_guide"])[:, 0]
    np.testing.assert_allclose(np.asarray(t["align"]), CFG.align * np.clip(v * g, 0, 1) * v, rtol=1e-6)
    assert float(t["align"][2]) == 0.0  # moving against the guidance earns nothing
    exp = CFG.new_cell * np.array([3.0, 0.0]) + CFG.progress * np.array([0.2, -0.1])
    np.testing.assert_allclose(np.asarray(t["explore"]), [*exp, 0.0], rtol=1e-6)  # Exploration mode only
    total = reward.total(t)
    np.testing.assert_allclose(np.asarray(total), sum(np.asarray(x) for x in t.values()), rtol=1e-6)


def test_sighting_and_exposure_terms_are_off_by_default_and_scale_with_their_weights():
    t, _ = _terms(acquired=jp.bool_(True), exposed=jp.array([True, False, True]))
    np.testing.assert_array_equal(np.asarray(t["sighting"]), [0.0] * 3)  # defaults: off
    np.testing.assert_array_equal(np.asarray(t["exposure"]), [0.0] * 3)
    cfg = reward.RewardConfig(sighting=500.0, exposure=-2.0)
    _, a = _terms()
    on = reward.terms(curriculum.stage(4), cfg, **{**a, "acquired": jp.bool_(True), "exposed": jp.array([True, False, True])})
    np.testing.assert_array_equal(np.asarray(on["sighting"]), [500.0] * 3)  # a team bonus, every pursuer
    np.testing.assert_array_equal(np.asarray(on["exposure"]), [-2.0, 0.0, -2.0])  # per pursuer
    off = reward.terms(curriculum.stage(4), cfg, **a)  # nothing acquired, nobody exposed
    assert float(np.abs(np.asarray(off["sighting"])).sum() + np.abs(np.asarray(off["exposure"])).sum()) == 0.0
    assert set(on) == set(reward.TERMS)


@pytest.mark.parametrize("key,value", [("sighting", -1.0), ("sighting", float("nan")), ("exposure", 1.0), ("exposure", float("nan"))])
def test_sighting_and_exposure_refuse_the_wrong_sign(key, value):
    with pytest.raises(ValueError, match=f"reward.{key}"):
        reward.RewardConfig(**{key: value})
