"""Failure anatomy (research.anatomy): the per-episode split into captured / seen and lost / never
seen, on hand-made traces (steps after an episode ends never count)."""

from types import SimpleNamespace

import numpy as np
import pytest

from research import anatomy

T, F = True, False


def test_classify_hand_made_episodes():
    # 4 steps x 3 episodes: 0 captured on step 2 (seen on step 1; the frozen step 3 "sees" it again),
    # 1 seen on step 1 and lost (runs to the end), 2 never seen and ends on step 2
    seen = [[F, F, F], [T, T, F], [F, F, F], [T, F, F]]
    done = [[F, F, F], [F, F, F], [T, F, T], [T, F, T]]
    evader_sees = [[T, F, F], [T, F, F], [T, T, F], [T, T, T]]
    distance = np.array([[3.0, 5.0, 1.0], [1.5, 1.9, 2.5], [0.5, 2.5, 3.0], [0.5, 3.0, 0.1]])
    r_fov = np.full((4, 3), 2.0)
    eps = anatomy.classify([T, F, F], seen, evader_sees, distance, r_fov, done)
    assert [e["outcome"] for e in eps] == ["captured", "seen_lost", "never_seen"]
    assert [e["first_seen"] for e in eps] == [1, 1, -1]
    assert [e["seen_steps"] for e in eps] == [1, 1, 0]
    assert [e["steps"] for e in eps] == [3, 4, 3]
    assert [e["min_distance"] for e in eps] == [0.5, 1.9, 1.0]  # episode 2's 0.1 came after its end
    assert [e["steps_within_r_fov"] for e in eps] == [2, 1, 1]
    assert [e["evader_sees_steps"] for e in eps] == [3, 2, 0]
    rows = {r["outcome"]: r for r in anatomy.summary(eps)}
    assert [rows[o]["episodes"] for o in anatomy.OUTCOMES] == [1, 1, 1]
    assert rows["never_seen"]["median_min_distance"] == 1.0
    assert rows["captured"]["share"] == pytest.approx(1 / 3)


def test_trace_step_reads_the_sensors_and_the_closest_pursuer():
    """`trace_step` on a stand-in batched state (2 envs, 2 pursuers + evader): no compile needed."""
    import jax.numpy as jp

    env = SimpleNamespace(
        pose=jp.array([[[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [4.0, 0.0, 0.0]],
                       [[0.0, 0.0, 0.0], [0.0, 5.0, 0.0], [0.0, 2.0, 0.0]]]),
        sensors=SimpleNamespace(target_visible=jp.array([[F, T], [F, F]]), evader_sees=jp.array([[F, F], [T, F]])),
        params=SimpleNamespace(r_fov=jp.array([2.0, 2.0])),
    )
    rec = anatomy.trace_step(SimpleNamespace(n_pursuers=2), SimpleNamespace(env=env, done=jp.array([F, T])))
    np.testing.assert_array_equal(np.asarray(rec["seen"]), [T, F])
    np.testing.assert_array_equal(np.asarray(rec["evader_sees"]), [F, T])
    np.testing.assert_allclose(np.asarray(rec["distance"]), [1.0, 2.0])
    np.testing.assert_array_equal(np.asarray(rec["done"]), [F, T])


def test_classify_rejects_a_trace_of_other_episodes():
    with pytest.raises(ValueError, match="episodes = 2"):
        anatomy.classify([T, F], np.zeros((4, 3), bool), np.zeros((4, 3), bool), np.zeros((4, 3)), np.ones((4, 3)),
                         np.zeros((4, 3), bool))


def test_cli_bad_arguments_are_errors_before_anything_compiles(capsys):
    with pytest.raises(SystemExit):
        anatomy.main(["--policy", "nodir"])
    assert "NAME=DIR" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        anatomy.main(["--method", "nope"])
    assert "methods: all, pid" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        anatomy.main(["--method", "all"])
    assert "one method at a time" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        anatomy.main(["--method", "pgf_mappo", "--checkpoints", "no/such/folder"])
    for bad in ("0", "-1", "nan", "inf"):
        with pytest.raises(SystemExit):
            anatomy.main(["--method", "pid", "--evader-range", bad])
        assert "perception range in metres, > 0" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        anatomy.main(["--method", "pid", "--pgf", "allocator=nope"])
    assert "allocator must be one of" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # checked together with the policy's own switches (guidance=euclidean)
        anatomy.main(["--method", "euclidean", "--layer", "current", "--pgf", "line_of_sight=true"])
    assert "needs guidance='astar'" in capsys.readouterr().err


def test_what_if_evader_range_reaches_the_env_on_the_same_starts_and_compiles_apart():
    """The override builds its own env (host-side, nothing compiled) with the starts of the frozen evader's."""
    from pgf_mjx.eval import evaluate

    frozen = evaluate.Evaluator(10, 3, 4, 24, seed=2)
    near = evaluate.Evaluator(10, 3, 4, 24, seed=2, env_overrides={"evader_perception_range": 2.5})
    assert frozen._env({}).env.cfg.evader_perception_range == 4.0
    assert near._env({}).env.cfg.evader_perception_range == 2.5
    assert near.starts == frozen.starts
    # the process-wide cache of rollouts (jit wrappers, compiled on their first call) keys on the override:
    # with one key for both, the second would get the first's env
    assert near._fn({}, None)[0].env.cfg.evader_perception_range == 2.5
    assert frozen._fn({}, None)[0].env.cfg.evader_perception_range == 4.0
    with pytest.raises(ValueError, match="unknown EnvConfig keys"):
        evaluate.Evaluator(10, 3, 4, 24, seed=2, env_overrides={"evader_range": 2.5})


def guidance_trace():
    """(cos, euclid, distance, done) of 3 steps x 2 episodes x 2 pursuers: episode 1 ends on step 0
    (its later steps never count); pursuer 1's sub-goal is 0.5 m away on step 1."""
    cos = np.array([[[1.0, 0.5], [0.0, 0.0]], [[-0.2, 0.9], [0.0, 0.0]], [[0.6, 1.0], [-1.0, -1.0]]])
    euclid = np.array([[[2.0, 3.0], [2.0, 2.0]], [[4.0, 0.5], [2.0, 2.0]], [[2.0, 2.0], [2.0, 2.0]]])
    distance = np.array([[[2.0, 6.0], [9.0, 9.0]], [[4.4, 9.0], [9.0, 9.0]], [[3.0, 2.0], [9.0, 9.0]]])
    done = np.array([[False, True], [False, True], [False, True]])
    return cos, euclid, distance, done


def test_guidance_summary_hand_made_trace():
    """3 steps x 2 episodes x 2 pursuers: episode 1 ends on step 0 (its later steps never count),
    sub-goals within 1 m never count; cosines / distances chosen so each fraction is known."""
    from pgf_mjx.guidance.hfsm import EXPLORATION as X, PURSUIT as P

    cos, euclid, distance, done = guidance_trace()
    mode = np.array([[[X, X], [X, P]], [[X, X], [X, X]], [[P, X], [P, P]]])
    rows = {r["mode"]: r for r in anatomy.guidance_summary(cos, euclid, distance, mode, done)}
    # counted: episode 0 all steps except pursuer 1 at step 1 (0.5 m), episode 1 step 0 only
    ex, pu = rows["exploration"], rows["pursuit"]
    assert ex["agent_steps"] == 5 and pu["agent_steps"] == 2  # ex: (0,0,0) (0,0,1) (1,0,0) (2,0,1) (0,1,0)
    assert ex["share"] == pytest.approx(5 / 7)
    # exploration cosines 1.0, 0.5, -0.2, 1.0, 0.0: below cos 45 deg: 0.5, -0.2, 0.0; below 0: -0.2
    assert ex["off_45"] == pytest.approx(3 / 5) and ex["off_90"] == pytest.approx(1 / 5)
    # ratios 1.0, 2.0, 1.1, 1.0, 4.5: above 1.2: 2.0 and 4.5
    assert ex["detour_20"] == pytest.approx(2 / 5) and ex["median_detour"] == pytest.approx(1.1)
    # pursuit: (2,0,0) cos 0.6 ratio 1.5 and (0,1,1) cos 0.0 ratio 4.5
    assert pu["off_45"] == pytest.approx(1.0) and pu["off_90"] == 0.0 and pu["detour_20"] == 1.0
    with pytest.raises(ValueError, match="steps, episodes, pursuers"):
        anatomy.guidance_summary(cos[:, :, 0], euclid[:, :, 0], distance[:, :, 0], mode[:, :, 0], done)


def test_guidance_bands_hand_made_trace():
    """`guidance_trace` by straight-line distance to the sub-goal, every mode."""
    cos, euclid, distance, done = guidance_trace()
    near, mid, far = anatomy.guidance_bands(cos, euclid, distance, done)
    assert [near["band"], mid["band"], far["band"]] == [[1.0, 3.0], [3.0, 6.0], [6.0, None]]
    # 1-3 m: cosines 1.0, 0.0, 0.0, 0.6, 1.0 and ratios 1.0, 4.5, 4.5, 1.5, 1.0
    assert near["agent_steps"] == 5 and near["off_45"] == pytest.approx(3 / 5) and near["off_90"] == 0.0
    assert near["detour_20"] == pytest.approx(3 / 5) and near["median_detour"] == pytest.approx(1.5)
    # 3-6 m: cosines 0.5, -0.2 and ratios 2.0, 1.1
    assert mid["agent_steps"] == 2 and mid["off_45"] == 1.0 and mid["off_90"] == 0.5
    assert mid["detour_20"] == 0.5 and mid["median_detour"] == pytest.approx(1.55)
    assert far["agent_steps"] == 0 and far["off_45"] is None and far["median_detour"] is None
    (every,) = anatomy.guidance_bands(cos, euclid, distance, done, edges=(0.0,))  # the 0.5 m sub-goal joins
    assert every["agent_steps"] == 8 and every["off_90"] == pytest.approx(1 / 8)


def test_guidance_step_reads_the_line_to_the_subgoal():
    """`guidance_step` on a stand-in batched state (1 env, 2 pursuers + evader): no compile needed."""
    import jax.numpy as jp

    env = SimpleNamespace(pose=jp.array([[[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [5.0, 5.0, 0.0]]]))
    layer = SimpleNamespace(
        hfsm=SimpleNamespace(subgoal=jp.array([[[3.0, 0.0], [1.0, 3.0]]]), mode=jp.array([[1, 0]])),
        guide_world=jp.array([[[0.0, 1.0], [0.0, 1.0]]]), distance=jp.array([[4.0, 2.0]]),
    )
    rec = anatomy.guidance_step(SimpleNamespace(n_pursuers=2), SimpleNamespace(env=env, layer=layer, done=jp.array([False])))
    np.testing.assert_allclose(np.asarray(rec["cos"]), [[0.0, 1.0]], atol=1e-6)  # a wall ahead: guided sideways
    np.testing.assert_allclose(np.asarray(rec["euclid"]), [[3.0, 2.0]])
    np.testing.assert_allclose(np.asarray(rec["goal_distance"]), [[4.0, 2.0]])


def test_guidance_needs_a_method_with_astar_guidance(capsys, tmp_path):
    with pytest.raises(SystemExit):
        anatomy.main(["--method", "euclidean", "--layer", "current", "--guidance"])
    # the list comes from the policies' own switches: Euclidean and Vanilla run other guidance
    assert "choose a method with A* guidance (pid, no_suppression, pgf_mappo)" in capsys.readouterr().err
    assert anatomy.astar_methods(str(tmp_path)) == ["pid"]  # no policies there: the rule-based controller only
