"""HFSM transitions on scripted scenarios."""

from __future__ import annotations

import jax.numpy as jp
import numpy as np

from pgf_mjx.guidance import hfsm

CFG = hfsm.HFSMConfig()
XY = jp.array([[1.0, 1.0], [5.0, 5.0], [9.0, 9.0]])
TARGET = jp.array([3.0, 3.0])
NONE = jp.zeros((3,), bool)


def _see(h, visible, target=TARGET, xy=XY):
    return hfsm.update_target_memory(h, xy, visible, target, CFG)


def test_target_seen_gives_pursuit_of_the_target():
    h = _see(hfsm.init_hfsm(XY), jp.array([False, True, False]))
    assert np.all(np.asarray(h.mode) == hfsm.PURSUIT)  # the team shares the sighting
    np.testing.assert_allclose(np.asarray(h.subgoal), np.tile(np.asarray(TARGET), (3, 1)))
    assert not np.any(np.asarray(h.requesting))


def test_lost_target_pursues_lkp_until_expiry():
    h = _see(hfsm.init_hfsm(XY), jp.array([True, False, False]))
    moved = jp.array([7.0, 7.0])
    for age in range(1, CFG.lkp_expiry + 1):
        h = _see(h, NONE, target=moved)
        assert np.all(np.asarray(h.mode) == hfsm.PURSUIT), age
        np.testing.assert_allclose(np.asarray(h.subgoal[0]), np.asarray(TARGET))  # the LKP, not the truth
    h = _see(h, NONE, target=moved)
    assert not bool(h.lkp_valid)
    assert np.all(np.asarray(h.mode) == hfsm.EXPLORATION)
    assert np.all(np.asarray(h.requesting))  # the old lock was dropped


def test_reaching_lkp_without_seeing_target_ends_pursuit():
    h = _see(hfsm.init_hfsm(XY), jp.array([True, False, False]))
    at_lkp = XY.at[2].set(TARGET + 0.2)
    h = _see(h, NONE, xy=at_lkp)
    assert np.all(np.asarray(h.mode) == hfsm.EXPLORATION)


def test_exploration_sub_fsm_assign_approach_sweep_request():
    h = hfsm.init_hfsm(XY)
    assert np.all(np.asarray(h.requesting))
    goals = jp.array([[1.0, 6.0], [5.0, 5.5], [9.0, 2.0]])
    granted = jp.array([True, True, False])
    h = hfsm.update_exploration(h, XY, goals, granted, NONE, CFG)
    # agent 1 is already within 2 m of its goal: straight to Sweep; agent 0 approaches; 2 still asks
    assert np.asarray(h.phase).tolist() == [hfsm.APPROACH, hfsm.SWEEP, hfsm.ASSIGN]
    np.testing.assert_allclose(np.asarray(h.subgoal[:2]), np.asarray(goals[:2]))
    # agent 0 approaches: Sweep starts inside 2.0 m, not before
    xy = XY.at[0].set(jp.array([1.0, 3.9]))
    h = hfsm.update_exploration(h, xy, goals, NONE, NONE, CFG)
    assert int(h.phase[0]) == hfsm.APPROACH
    xy = XY.at[0].set(jp.array([1.0, 4.1]))
    h = hfsm.update_exploration(h, xy, goals, NONE, NONE, CFG)
    assert int(h.phase[0]) == hfsm.SWEEP
    # a granted goal is locked: new allocator output does not change it outside ASSIGN
    h2 = hfsm.update_exploration(h, xy, goals + 3.0, jp.ones((3,), bool), NONE, CFG)
    np.testing.assert_allclose(np.asarray(h2.explore_goal[0]), np.asarray(goals[0]))
    # sweep ends when mapped, or at the step limit, then the agent requests again
    done = h.replace(phase=h.phase)
    done = hfsm.update_exploration(done, xy, goals, NONE, jp.array([True, False, False]), CFG)
    assert int(done.phase[0]) == hfsm.ASSIGN and bool(done.requesting[0])
    for _ in range(CFG.sweep_steps):
        h = hfsm.update_exploration(h, xy, goals, NONE, NONE, CFG)
    assert int(h.phase[0]) == hfsm.ASSIGN
