"""The PGF layer wired into the env step: observation, exact potential shaping on the cached field,
replanning cadence, coverage, auto-reset, runtime stage switches, and the PID baseline end to end."""

from __future__ import annotations

import jax
import jax.numpy as jp
import numpy as np
import pytest

from pgf_mjx.guidance import astar, belief, curriculum, hfsm, observation, pid
from pgf_mjx.guidance.grid import cell_of
from pgf_mjx.guidance import pgf
from pgf_mjx.guidance.pgf import PGFConfig, PGFEnv, make_pgf_config

T = 40  # steps of the shared rollout
B = 3  # environments in it


class Rollout:
    """A jitted PID rollout of the PGF env on the training map, kept for the whole module."""

    def __init__(self, env, cfg: PGFConfig):
        self.pgf = PGFEnv(env, cfg)
        pe = self.pgf
        self.reset = jax.jit(pe.reset)
        self.step = jax.jit(pe.step)
        self.reset_to = jax.jit(pe.reset_to)  # call with an int32 array layout index: one compile
        self.act = jax.jit(lambda st: pid.pid_action(pe, st))

        def body(s, _):
            a = jax.vmap(lambda st: pid.pid_action(pe, st))(s)
            nxt = jax.vmap(pe.step)(s, a)
            return nxt, nxt

        @jax.jit
        def run(key):
            s0 = jax.vmap(pe.reset)(jax.random.split(key, B))
            _, states = jax.lax.scan(body, s0, None, T)
            return s0, states

        s0, states = run(jax.random.PRNGKey(3))
        # states[t] for t = 0..T, host copies
        self.states = jax.tree.map(lambda a, b: np.concatenate([np.asarray(a)[None], np.asarray(b)]), s0, states)

    def at(self, t: int, b: int):
        return jax.tree.map(lambda x: x[t, b], self.states)


@pytest.fixture(scope="module")
def rollout(train_env) -> Rollout:
    return Rollout(train_env.env, PGFConfig(auto_reset=True))


def test_observation_has_the_table_size_and_is_finite(rollout):
    obs = rollout.states.obs
    assert obs.shape == (T + 1, B, 3, observation.size(3)) == (T + 1, B, 3, 53)
    assert np.all(np.isfinite(obs))
    assert np.all(np.isfinite(rollout.states.reward))


def _slot(name: str, n: int = 3) -> slice:
    start = 0
    for s in observation.table(n):
        if s.name == name:
            return slice(start, start + s.size)
        start += s.size
    raise KeyError(name)


def test_observation_slots_hold_what_the_table_says(rollout):
    s = rollout.at(10, 0)
    pose = s.env.pose
    o = s.obs
    np.testing.assert_allclose(o[:, _slot("position")], pose[:3, :2] / 10.0, atol=1e-6)
    np.testing.assert_allclose(o[:, _slot("heading")], np.stack([np.cos(pose[:3, 2]), np.sin(pose[:3, 2])], -1), atol=1e-6)
    np.testing.assert_allclose(o[:, _slot("wall_lidar")], s.env.sensors.wall_lidar / 10.0, atol=1e-6)
    np.testing.assert_allclose(o[:, _slot("v_guide")], s.layer.v_guide, atol=1e-6)
    np.testing.assert_array_equal(o[:, _slot("agent_id")], np.eye(3))
    # the patch is the agent's 3x3 belief neighbourhood
    i, j = np.asarray(cell_of(jp.asarray(pose[0, :2]), 0.25, (40, 40)))
    padded = np.pad(s.layer.belief.belief[0], 1, constant_values=belief.OCCUPIED)
    np.testing.assert_array_equal(o[0, _slot("patch")], padded[i : i + 3, j : j + 3].reshape(-1))
    # v_guide is a unit body-frame vector towards the waypoint
    rel = s.layer.waypoint - pose[:3, :2]
    c, si = np.cos(pose[:3, 2]), np.sin(pose[:3, 2])
    body = np.stack([c * rel[:, 0] + si * rel[:, 1], -si * rel[:, 0] + c * rel[:, 1]], -1)
    moving = np.linalg.norm(rel, axis=-1) > 1e-3
    np.testing.assert_allclose(s.layer.v_guide[moving], (body / np.linalg.norm(body, axis=-1, keepdims=True))[moving], atol=1e-5)


def test_potential_term_is_gamma_phi_next_minus_phi_on_the_new_field(rollout):
    cfg = rollout.pgf.cfg.reward
    checked = 0
    for t in range(T):
        for b in range(B):
            s, s1 = rollout.at(t, b), rollout.at(t + 1, b)
            if s.env.done or s1.env.done:
                continue
            c0 = np.asarray(cell_of(jp.asarray(s.env.pose[:3, :2]), 0.25, (40, 40)))
            c1 = np.asarray(cell_of(jp.asarray(s1.env.pose[:3, :2]), 0.25, (40, 40)))
            f = s1.layer.field
            d0 = f[np.arange(3), c0[:, 0], c0[:, 1]]
            d1 = f[np.arange(3), c1[:, 0], c1[:, 1]]
            ok = (d0 < astar.UNREACHABLE) & (d1 < astar.UNREACHABLE) & s1.layer.planned
            phi0, phi1 = -np.minimum(d0, cfg.max_distance), -np.minimum(d1, cfg.max_distance)
            expected = np.where(ok, cfg.potential * (cfg.gamma * phi1 - phi0), 0.0)
            np.testing.assert_allclose(s1.info["reward/potential"], expected, rtol=1e-5, atol=1e-5)
            checked += ok.sum()
    assert checked > 50


def test_cached_field_is_the_exact_distance_field_of_its_goal(rollout):
    """Every field is the distance field (on the planning map of the step it was computed) of the
    goal it is rooted at; it is recomputed on every k-th step of the batch (sync_replan) and
    cached in between."""
    k = rollout.pgf.cfg.replan_every
    assert rollout.pgf.cfg.sync_replan
    replans = 0
    for t in range(1, T + 1):
        for b in range(B):
            s0, s = rollout.at(t - 1, b), rollout.at(t, b)
            if s.env.step == 0:  # auto-reset: a fresh layer
                continue
            age, age0 = s.layer.plan_age, s0.layer.plan_age
            moved = np.any(
                np.asarray(cell_of(jp.asarray(s.layer.hfsm.subgoal), 0.25, (40, 40)))
                != np.asarray(cell_of(jp.asarray(s0.layer.plan_goal), 0.25, (40, 40))), axis=-1
            )
            del moved  # goal moves wait for the next tick
            expect_replan = np.full(3, s.tick % k == 0)
            assert s.tick == t
            np.testing.assert_array_equal(age == 0, expect_replan)
            np.testing.assert_array_equal(age[~expect_replan], age0[~expect_replan] + 1)
            np.testing.assert_array_equal(s.layer.field[~expect_replan], s0.layer.field[~expect_replan])
            if t % 7 == 0 and expect_replan.any():
                i = int(np.argmax(expect_replan))
                blocked = s.layer.belief.belief[i] == belief.OCCUPIED
                for cell in (cell_of(jp.asarray(s.env.pose[i, :2]), 0.25, (40, 40)),
                             cell_of(jp.asarray(s.layer.plan_goal[i]), 0.25, (40, 40))):
                    blocked[int(cell[0]), int(cell[1])] = False
                goal = cell_of(jp.asarray(s.layer.plan_goal[i]), 0.25, (40, 40))
                ref = np.asarray(astar.distance_field(jp.asarray(blocked), goal, 0.25))
                np.testing.assert_allclose(s.layer.field[i], ref, rtol=1e-6)
                replans += 1
    assert replans > 0


def test_coverage_is_monotone_and_grows(rollout):
    cov = rollout.states.info["coverage"]  # (T + 1, B)
    fresh = rollout.states.env.step[1:] == 0  # auto-reset: a new episode starts afresh
    assert np.all((np.diff(cov, axis=0) >= 0) | fresh)
    for b in range(B):
        ends = np.nonzero(fresh[:, b])[0]
        last = ends[0] if ends.size else T  # last step of the first episode
        assert cov[last, b] > cov[0, b]
    assert np.all((cov >= 0) & (cov <= 1))


def test_hfsm_modes_follow_the_target(rollout):
    vis = rollout.states.env.sensors.target_visible.any(-1)  # (T + 1, B)
    mode = rollout.states.layer.hfsm.mode  # (T + 1, B, 3)
    assert np.all(mode[vis] == hfsm.PURSUIT)
    h = rollout.states.layer.hfsm
    evader = rollout.states.env.pose[..., 3, :2][vis]
    np.testing.assert_allclose(h.lkp[vis], evader, atol=1e-6)  # the LKP is the sighting
    # the sub-goals lead the target by at most lead_max seconds of its estimated velocity
    cfg = rollout.pgf.cfg.hfsm
    lead = np.linalg.norm(h.subgoal[vis] - evader[:, None], axis=-1)
    speed = np.linalg.norm(h.lkp_velocity[vis], axis=-1)
    assert np.all(lead <= cfg.lead_max * speed[:, None] + 1e-4)
    assert vis.any()


def test_acquisition_and_exposure_flags_follow_the_sightings(rollout):
    """`info["acquired"]` (the `reward.sighting` event) fires on an episode's first sighting, and
    only where the team held no valid LKP; `info["exposed"]` marks the pursuers the evader perceives
    while the team has no sighting or valid LKP."""
    st = rollout.states
    vis = st.env.sensors.target_visible.any(-1)  # (T + 1, B)
    valid = st.layer.hfsm.lkp_valid
    first = st.env.step == 0  # a reset or an auto-reset: no transition into this state
    acq = st.info["acquired"]
    assert np.all(acq[0] == 0) and np.all(acq[first] == 0)
    expected = vis[1:] & ~valid[:-1] & ~first[1:]
    np.testing.assert_array_equal(acq[1:] == 1, expected)
    assert expected.sum() >= 1  # the rollout has acquisitions
    for b in range(B):  # the first sighting of each episode after its start is an acquisition
        starts = np.flatnonzero(first[:, b])
        for s0, s1 in zip(starts, [*starts[1:], T + 1]):
            seen = np.flatnonzero(vis[s0:s1, b])
            if seen.size and seen[0] > 0:
                assert acq[s0 + seen[0], b] == 1
    exp = st.info["exposed"]
    want = st.env.sensors.evader_sees & ~valid[..., None] & ~first[..., None]
    np.testing.assert_array_equal(exp[1:] == 1, want[1:])
    assert want.any() and (st.env.sensors.evader_sees & valid[..., None]).any()  # both cases occur
    assert np.all(st.info["reward/sighting"] == 0) and np.all(st.info["reward/exposure"] == 0)  # off by default


def test_pid_captures_a_cornered_evader(rollout):
    pe = rollout.pgf
    pose = jp.array([[1.8, 1.6, 3.9], [0.5, 2.6, -1.5], [2.6, 0.5, 3.1], [0.6, 0.6, 0.8]])
    s = rollout.reset_to(jp.int32(0), pose)
    for _ in range(20):
        s = rollout.step(s, rollout.act(s))
        if bool(s.env.terminated):
            break
    assert bool(s.env.terminated)
    assert float(s.info["reward/capture"][0]) >= pe.cfg.reward.capture


def test_stage_switch_changes_runtime_parameters(rollout):
    pe = rollout.pgf
    s = rollout.reset(jax.random.PRNGKey(0))
    s0 = pe.with_stage(s, 0)
    assert float(s0.env.params.r_fov) == curriculum.STAGES[0][0]
    s1 = rollout.step(s0, jp.zeros((3, 2)))  # same compiled step
    assert float(s1.env.params.r_fov) == curriculum.STAGES[0][0]
    assert float(s1.info["reward/time"][0]) == curriculum.STAGES[0][2]


def test_config_errors_name_the_fix():
    with pytest.raises(ValueError, match="valid keys"):
        make_pgf_config(resolution=0.5)
    with pytest.raises(ValueError, match="guidance"):
        PGFConfig(guidance="straight")
    with pytest.raises(ValueError, match="path_cells"):
        PGFConfig(res=0.1, path_cells=8)
    with pytest.raises(ValueError, match="min_gain"):
        PGFConfig(min_gain=1.5)
    with pytest.raises(ValueError, match="gain_radius"):
        PGFConfig(gain_radius=0.1)
    with pytest.raises(ValueError, match="search_memory"):
        PGFConfig(search_memory=-1)
    # a value of the wrong kind (a misspelt flag would be a truthy string) names the field's kind
    with pytest.raises(ValueError, match=r"PGFConfig.suppression takes True or False \(default True\), got 'flase'"):
        make_pgf_config(suppression="flase")
    with pytest.raises(ValueError, match="PGFConfig.guidance takes a string"):
        make_pgf_config(guidance=1)
    with pytest.raises(ValueError, match="HFSMConfig.lkp_expiry takes a number"):
        make_pgf_config(**{"hfsm.lkp_expiry": "forty"})
    assert make_pgf_config(suppression=False, min_gain=1, search_memory=0).min_gain == 1


def test_dotted_keys_set_one_field_of_a_nested_config():
    cfg = make_pgf_config(**{"hfsm.lkp_expiry": 7, "hfsm.lead_max": 1.0, "reward.gamma": 0.9, "search_memory": 5})
    assert (cfg.hfsm.lkp_expiry, cfg.hfsm.lead_max, cfg.reward.gamma, cfg.search_memory) == (7, 1.0, 0.9, 5)
    default = PGFConfig()
    assert cfg.hfsm.approach_radius == default.hfsm.approach_radius  # the other fields stay
    assert cfg.reward.capture == default.reward.capture
    with pytest.raises(ValueError, match="unknown HFSMConfig keys .'lkp'.; valid keys"):
        make_pgf_config(**{"hfsm.lkp": 3})
    with pytest.raises(ValueError, match="only hfsm.NAME and reward.NAME"):
        make_pgf_config(**{"belief.res": 0.5})
    with pytest.raises(ValueError, match="field of HFSMConfig, not of PGFConfig: use hfsm.lkp_expiry"):
        make_pgf_config(lkp_expiry=40)


def test_no_guidance_switch_zeroes_the_guidance_slots(rollout):
    s = jax.tree.map(jp.asarray, rollout.at(12, 1))
    none = PGFEnv(rollout.pgf.env, PGFConfig(guidance="none"))
    o_none = np.asarray(none._observe(s.layer, s.env))
    o = np.asarray(s.obs)
    zeroed = [_slot(k) for k in ("v_guide", "subgoal", "astar_distance", "phase")]
    for sl in zeroed:
        assert np.all(o_none[:, sl] == 0)
    keep = np.ones(o.shape[-1], bool)
    for sl in zeroed:
        keep[sl] = False
    np.testing.assert_array_equal(o_none[:, keep], o[:, keep])
    assert np.any(o[:, _slot("v_guide")] != 0)


def test_euclidean_guidance_points_straight_at_the_subgoal(rollout):
    s = jax.tree.map(jp.asarray, rollout.at(12, 0))
    pe = PGFEnv(rollout.pgf.env, PGFConfig(guidance="euclidean"))
    n = 3
    xy, heading = s.env.pose[:n, :2], s.env.pose[:n, 2]
    layer = pe._plan(s.layer, xy, heading, s.tick)  # eager: no compilation
    rel = np.asarray(layer.hfsm.subgoal - xy)
    c, si = np.cos(np.asarray(heading)), np.sin(np.asarray(heading))
    body = np.stack([c * rel[:, 0] + si * rel[:, 1], -si * rel[:, 0] + c * rel[:, 1]], -1)
    far = np.linalg.norm(rel, axis=-1) > 1e-3
    assert far.any()
    np.testing.assert_allclose(np.asarray(layer.v_guide)[far], (body / np.linalg.norm(body, axis=-1, keepdims=True))[far], atol=1e-5)
    np.testing.assert_allclose(np.asarray(layer.distance), np.linalg.norm(rel, axis=-1), rtol=1e-6)
    # the potential is the straight-line distance to the goal at both positions
    old, new = xy, xy + jp.array([0.1, -0.2])
    phi0, phi1, ok = pe._potentials(layer.field, layer.plan_goal, old, new)
    np.testing.assert_allclose(np.asarray(phi0), -np.linalg.norm(rel, axis=-1), rtol=1e-6)
    np.testing.assert_allclose(np.asarray(phi1), -np.linalg.norm(np.asarray(layer.plan_goal - new), axis=-1), rtol=1e-6)
    assert np.all(np.asarray(ok))


def test_point_potential_reads_the_field_at_the_position(rollout):
    """`reward.potential_at="point"`: Phi is -`astar.point_distance` on the same field, within a
    hop of the cell's value, and (unlike it) changes for a move inside one cell."""
    rcfg = rollout.pgf.cfg.reward
    pe = PGFEnv(rollout.pgf.env, make_pgf_config(**{"reward.potential_at": "point"}))
    checked = 0
    for t in (8, 16, 24):
        s = jax.tree.map(jp.asarray, rollout.at(t, 1))
        old = s.env.pose[:3, :2]
        for new in (old + jp.array([0.1, -0.05]), old + 0.02):
            phi0, phi1, ok = pe._potentials(s.layer.field, s.layer.plan_goal, old, new)  # eager: no compilation
            cell0, cell1, cell_ok = rollout.pgf._potentials(s.layer.field, s.layer.plan_goal, old, new)
            finite = np.ones(3, bool)
            for xy, phi, cell in ((old, phi0, cell0), (new, phi1, cell1)):
                d = np.array([astar.point_distance(f, p, 0.25) for f, p in zip(s.layer.field, xy)])
                np.testing.assert_allclose(np.asarray(phi), -np.minimum(d, rcfg.max_distance), rtol=1e-6)
                near = np.asarray(cell_ok)
                assert np.all(np.abs(np.asarray(phi - cell))[near] <= 0.25 * np.sqrt(2) + 1e-5)
                finite &= d < astar.UNREACHABLE
            np.testing.assert_array_equal(np.asarray(ok), finite)
            checked += int(np.sum(ok))
    assert checked >= 12
    # a 2 cm move inside a cell: the cell potential stays put, the point potential moves
    s = jax.tree.map(jp.asarray, rollout.at(8, 1))
    xy = astar.cell_centre(cell_of(s.env.pose[:3, :2], 0.25, (40, 40)), 0.25)
    phi0, phi1, ok = pe._potentials(s.layer.field, s.layer.plan_goal, xy, xy + 0.02)
    cell0, cell1, _ = rollout.pgf._potentials(s.layer.field, s.layer.plan_goal, xy, xy + 0.02)
    assert np.any(np.asarray(ok)) and np.all(np.asarray(cell1 == cell0))
    assert np.all(np.abs(np.asarray(phi1 - phi0))[np.asarray(ok)] > 1e-3)
    with pytest.raises(ValueError, match="potential_at must be one of"):
        make_pgf_config(**{"reward.potential_at": "centre"})


def test_line_of_sight_guidance_takes_the_straight_line_where_the_map_is_clear(rollout):
    """`line_of_sight`: where nothing the map shows lies between an agent and its sub-goal, v_guide,
    w* and D are the straight line's; elsewhere the A* guidance is unchanged. Phi still reads the field."""
    base = rollout.pgf
    los = PGFEnv(base.env, make_pgf_config(auto_reset=True, line_of_sight=True))
    seen = {True: 0, False: 0, "shortcut": 0}
    for t in (6, 12, 24, 40):
        s = jax.tree.map(jp.asarray, rollout.at(t, 1))
        xy, heading = s.env.pose[:3, :2], s.env.pose[:3, 2]
        a = base._plan(s.layer, xy, heading, s.tick)  # eager: no compilation
        b = los._plan(s.layer, xy, heading, s.tick)
        np.testing.assert_array_equal(np.asarray(a.field), np.asarray(b.field))
        moved = xy + 0.1
        for x, y in zip(base._potentials(a.field, a.plan_goal, xy, moved), los._potentials(b.field, b.plan_goal, xy, moved)):
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y))  # the shaping is the field's either way
        goal = s.layer.hfsm.subgoal
        blocked = base._blocked(s.layer, xy, a.plan_goal)
        for i in range(3):
            clear = bool(astar.line_clear(blocked[i], xy[i], goal[i], 0.25))
            seen[clear] += 1
            if clear:
                line = np.asarray(goal[i] - xy[i])
                np.testing.assert_allclose(np.asarray(b.guide_world[i]), line / np.linalg.norm(line), atol=1e-6)
                np.testing.assert_allclose(np.asarray(b.v_guide[i]), np.asarray(astar.body_frame(heading[i], b.guide_world[i])), atol=1e-6)
                np.testing.assert_allclose(float(b.distance[i]), np.linalg.norm(line), rtol=1e-6)
                np.testing.assert_array_equal(np.asarray(b.waypoint[i]), np.asarray(goal[i]))
                np.testing.assert_allclose(np.asarray(b.path[i, -1]), np.asarray(goal[i]), atol=1e-6)  # the drawn path too
                assert bool(b.reachable[i])
                seen["shortcut"] += float(jp.dot(a.guide_world[i], b.guide_world[i])) < np.cos(np.radians(1.0))
            else:
                for x, y in ((a.guide_world, b.guide_world), (a.distance, b.distance), (a.waypoint, b.waypoint), (a.path, b.path)):
                    np.testing.assert_array_equal(np.asarray(x[i]), np.asarray(y[i]))
    assert seen[True] >= 2 and seen[False] >= 1 and seen["shortcut"] >= 1  # some clear lines the field bent
    with pytest.raises(ValueError, match="needs guidance='astar'"):
        make_pgf_config(guidance="euclidean", line_of_sight=True)


def test_auto_reset_starts_a_fresh_layer_after_capture(rollout):
    pose = jp.array([[1.8, 1.6, 3.9], [0.5, 2.6, -1.5], [2.6, 0.5, 3.1], [0.6, 0.6, 0.8]])
    reset_to = rollout.reset_to
    s = reset_to(jp.int32(0), pose)
    for _ in range(20):
        s_prev, s = s, rollout.step(s, rollout.act(s))
        if bool(s.env.terminated):
            break
    assert bool(s.env.terminated)  # the flags of the step that ended the episode ...
    assert float(s.info["reward/capture"][0]) > 0
    assert int(s.env.step) == 0  # ... on the first state of the next episode
    assert int(s.tick) == int(s_prev.tick) + 1  # the replanning clock runs on
    # the new episode's layer is what a reset at its spawn gives: its own first sensing only
    fresh = reset_to(s.env.layout, s.env.pose)
    np.testing.assert_array_equal(np.asarray(s.layer.belief.belief), np.asarray(fresh.layer.belief.belief))
    np.testing.assert_array_equal(np.asarray(s.layer.belief.observed), np.asarray(fresh.layer.belief.observed))
    np.testing.assert_array_equal(np.asarray(s.layer.hfsm.mode), np.asarray(fresh.layer.hfsm.mode))
    np.testing.assert_array_equal(np.asarray(s.layer.search_age), np.asarray(fresh.layer.search_age))
    assert np.any(np.asarray(s_prev.layer.belief.observed) != np.asarray(s.layer.belief.observed))


def test_gain_is_the_open_fraction_of_the_window_around_each_cell(rollout):
    """`_gain` against a brute-force window count (cells outside the arena count as not open)."""
    layer = rollout.at(T, 0).layer
    bel, age = layer.belief, layer.search_age
    open_ = np.asarray((~bel.observed) & (bel.team != belief.OCCUPIED))
    h, w = open_.shape
    for radius, r in ((0.5, 2), (2.0, 8)):  # metres, cells at res 0.25
        gain = np.asarray(PGFEnv(rollout.pgf.env, PGFConfig(gain_radius=radius))._gain(bel, age))
        padded = np.pad(open_, r)
        want = np.array([[padded[i : i + 2 * r + 1, j : j + 2 * r + 1].mean() for j in range(w)] for i in range(h)])
        np.testing.assert_allclose(gain, want, atol=1e-6)
        assert want.min() < 0.5 < want.max()  # the rollout observed some cells and not others
    # with re-search, cells last searched `search_memory` steps ago or more count as open again
    old = np.zeros((h, w), np.int32)
    old[:, : w // 3] = 60
    old[:, w // 3 : 2 * w // 3] = 59  # one step short: still searched
    old[np.asarray(~bel.observed)] = pgf.SEARCH_AGE_CAP
    open_ = np.asarray(bel.team != belief.OCCUPIED) & (old >= 60)
    gain = np.asarray(PGFEnv(rollout.pgf.env, PGFConfig(gain_radius=0.5, search_memory=60))._gain(bel, jp.asarray(old)))
    padded = np.pad(open_, 2)
    want = np.array([[padded[i : i + 5, j : j + 5].mean() for j in range(w)] for i in range(h)])
    np.testing.assert_allclose(gain, want, atol=1e-6)
    assert (want[:, : w // 3 - 2] > 0).mean() > 0.9  # the old strip is open again


def test_min_gain_keeps_only_informative_frontier_cells(rollout):
    layer = rollout.at(T // 4, 0).layer
    bel, age = layer.belief, layer.search_age
    nobody = jp.zeros((3,), bool)
    goals = jp.zeros((3, 2))
    plain = np.asarray(PGFEnv(rollout.pgf.env, PGFConfig(min_gain=0.0))._candidates(bel, age, goals, nobody))
    counts = np.asarray(PGFEnv(rollout.pgf.env, PGFConfig(gain_radius=0.5))._open_count(bel, age))
    gain = counts / 25.0  # 5x5 windows
    threshold = float(np.sort(gain[plain])[plain.sum() // 2])  # a gain that occurs: about half the frontier passes
    pe = PGFEnv(rollout.pgf.env, PGFConfig(min_gain=threshold, gain_radius=0.5))
    cand = np.asarray(pe._candidates(bel, age, goals, nobody))
    informative = plain & (gain >= threshold)
    assert 3 <= informative.sum() < plain.sum()  # the filter bites here
    np.testing.assert_array_equal(cand, informative)
    # once every cell is observed (just now) nothing is informative: the whole frontier stays a candidate
    seen = bel.replace(observed=jp.ones_like(bel.observed))
    np.testing.assert_array_equal(np.asarray(pe._candidates(seen, jp.zeros_like(age), goals, nobody)), plain)


def test_search_age_counts_steps_since_the_cell_was_last_in_an_fov(rollout):
    """Layer.search_age against its recurrence: 0 on the cells some FOV covered this step (the
    step's masks recomputed from the previous belief), previous age + 1 elsewhere."""
    pe = rollout.pgf
    sense = jax.jit(pe._sense)  # one compile instead of B * T eager calls (~30 s on the 2-core CPU)
    checked = 0
    for b in range(B):
        for t in range(2, T + 1):
            prev, cur = rollout.at(t - 1, b), rollout.at(t, b)
            if int(cur.env.step) != int(prev.env.step) + 1:
                continue  # an auto-reset between the two
            _, seen = sense(prev.layer.belief, cur.env)
            seen = np.asarray(seen).any(0)
            want = np.where(seen, 0, np.asarray(prev.layer.search_age) + 1)
            np.testing.assert_array_equal(np.asarray(cur.layer.search_age), np.minimum(want, pgf.SEARCH_AGE_CAP))
            checked += 1
    assert checked >= T
    age = np.asarray(rollout.at(T, 0).layer.search_age)
    assert (age == 0).any() and ((age > 0) & (age < pgf.SEARCH_AGE_CAP)).any() and (age == pgf.SEARCH_AGE_CAP).any()


def test_search_memory_re_searches_cells_not_seen_for_that_long(rollout):
    """With every cell observed the frontier has no informative cell; with `search_memory` the
    known-free cells whose window is mostly unsearched-for-that-long become the candidates, and
    the Local Sweep targets those cells too."""
    layer = rollout.at(T, 0).layer
    bel = layer.belief.replace(observed=jp.ones_like(layer.belief.observed))
    h, w = bel.observed.shape
    old = np.zeros((h, w), np.int32)
    old[: h // 2, : w // 2] = 100  # a quadrant last searched 100 steps ago, the rest just now
    age = jp.asarray(old)
    nobody, goals = jp.zeros((3,), bool), jp.zeros((3, 2))
    plain = np.asarray(PGFEnv(pe_env := rollout.pgf.env, PGFConfig(search_memory=0))._candidates(bel, age, goals, nobody))
    pe = PGFEnv(pe_env, PGFConfig(search_memory=50))
    cand = np.asarray(pe._candidates(bel, age, goals, nobody))
    free = np.asarray(bel.team) == belief.FREE
    np.testing.assert_array_equal(cand, free & np.asarray(pe._rich(bel, age)))
    assert cand.sum() >= 3 and not cand[h // 2 :, :].any() and not cand[:, w // 2 :].any()
    assert (plain != cand).any()  # without re-search: the whole (uninformative) frontier
    # a memory longer than the quadrant's age: nothing is re-searched, the frontier comes back
    longer = PGFEnv(pe_env, PGFConfig(search_memory=101))
    np.testing.assert_array_equal(np.asarray(longer._candidates(bel, age, goals, nobody)), plain)
    # while the frontier still has N informative cells, old free cells do not join it
    real = rollout.at(1, 0).layer.belief  # early: most of the frontier is informative
    aged = jp.asarray(np.where(np.asarray(real.observed), old, pgf.SEARCH_AGE_CAP))
    raw = np.asarray(PGFEnv(pe_env, PGFConfig(min_gain=0.0))._candidates(real, aged, goals, nobody))
    rich_early = np.asarray(pe._rich(real, aged))
    free_early = np.asarray(real.team) == belief.FREE
    assert (raw & rich_early).sum() >= 3 and (free_early & rich_early & ~raw).any()  # old free cells that must stay out
    np.testing.assert_array_equal(np.asarray(pe._candidates(real, aged, goals, nobody)), raw & rich_early)
    # the Local Sweep around a goal in the old quadrant targets an unsearched free cell there
    xy = jp.full((3, 2), 2.0)
    goal, left = pe._sweep_target(bel, age, xy, xy, layer.hfsm.replace(mode=jp.zeros((3,), jp.int32)))
    assert np.asarray(left).all()
    c = np.asarray(cell_of(goal, pe.cfg.res, pe.shape))
    assert (old[c[:, 0], c[:, 1]] >= 50).all() and free[c[:, 0], c[:, 1]].all()


def test_gate_runs_fn_only_where_asked_and_compaction_changes_nothing():
    """`pgf._gated`: per element `fn(*operands)` where `pred`, else `fallback`, with no, few (gathered)
    or many (whole batch) elements asking, through nested vmaps and unbatched arguments; the
    gathered path runs `fn` on a quarter of the batch only."""

    def fn(x, y):
        return jp.sin(x) * 3.0 + jp.sum(y), x > 0.5

    def gate(compact):
        return lambda p, fb, x, y: pgf._gated(p, fn, fb, (x, y), compact)

    rng = np.random.default_rng(0)
    x = jp.asarray(rng.random((32, 2)), jp.float32)
    y = jp.asarray(rng.random(5), jp.float32)  # unbatched
    fb = (jp.full((32, 2), -1.0), jp.zeros((32, 2), bool))
    want_on = jax.jit(jax.vmap(fn, in_axes=(0, None)))(x, y)
    for n_asking in (0, 3, 8, 9, 20, 32):  # the gate gathers up to 32 // 4 = 8 of them
        p = jp.asarray(rng.permutation(32) < n_asking)
        for compact in (True, False):
            got = jax.jit(jax.vmap(gate(compact), in_axes=(0, 0, 0, None)))(p, fb, x, y)
            nested = jax.jit(jax.vmap(jax.vmap(gate(compact), in_axes=(0, 0, 0, None)), in_axes=(0, 0, 0, None)))(
                p.reshape(4, 8), jax.tree.map(lambda a: a.reshape(4, 8, 2), fb), x.reshape(4, 8, 2), y)
            for k in range(2):
                want = np.where(np.asarray(p)[:, None], np.asarray(want_on[k]), np.asarray(fb[k]))
                np.testing.assert_array_equal(np.asarray(got[k]), want)
                np.testing.assert_array_equal(np.asarray(nested[k]).reshape(32, 2), want)
    # the gathered branch computes `fn` on (8, 2) arrays, the whole-batch one on (32, 2)
    traced = {c: str(jax.make_jaxpr(jax.vmap(gate(c), in_axes=(0, 0, 0, None)))(p, fb, x, y)) for c in (True, False)}
    assert "sin" in traced[True] and "f32[8,2] = sin" in traced[True] and "f32[8,2] = sin" not in traced[False]
    # unbatched predicate and fallback over batched operands; no vmap at all
    shared = jax.jit(jax.vmap(gate(True), in_axes=(None, None, 0, None)))(jp.array(False), (fb[0][0], fb[1][0]), x, y)
    np.testing.assert_array_equal(np.asarray(shared[0]), np.broadcast_to(np.asarray(fb[0][0]), (32, 2)))
    alone = jax.jit(gate(True))(jp.array(True), (fb[0][0], fb[1][0]), x[0], y)
    np.testing.assert_array_equal(np.asarray(alone[0]), np.asarray(want_on[0][0]))
    with pytest.raises(ValueError, match="does not match the fallback"):
        pgf._gated(jp.array(True), fn, (fb[0][0].astype(jp.int32), fb[1][0]), (x[0], y))


def test_compacted_allocation_equals_the_whole_batch_allocation(rollout):
    """The allocator behind the gate on the rollout's states (123 envs): with the envs that request
    (a few: gathered) and with every env (more than a quarter: the whole batch), compacted and
    whole-batch results are equal, and equal the allocator run on every env."""
    pe = rollout.pgf
    n = pe.env.n_pursuers
    flat = jax.tree.map(lambda a: a.reshape(a.shape[0] * a.shape[1], *a.shape[2:]), rollout.states)
    h = flat.layer.hfsm
    ops = (flat.layer.belief, flat.layer.search_age, flat.env.pose[:, :n, :2], flat.env.pose[:, :n, 2],
           h.requesting, h.explore_goal, (h.mode == hfsm.EXPLORATION) & (h.phase != hfsm.ASSIGN))
    fb = (h.explore_goal, jp.zeros_like(h.requesting))
    asks = np.asarray(jp.any(h.requesting, axis=-1))
    every = np.ones_like(asks)
    assert 0 < asks.sum() <= len(asks) // 4
    run = jax.jit(jax.vmap(lambda p, fb, *o: pgf._gated(p, pe._allocate, fb, o, True)))
    whole = jax.jit(jax.vmap(lambda p, fb, *o: pgf._gated(p, pe._allocate, fb, o, False)))
    ref = jax.jit(jax.vmap(pe._allocate))(*ops)
    for pred in (asks, every):
        got, got_whole = run(jp.asarray(pred), fb, *ops), whole(jp.asarray(pred), fb, *ops)
        for k in range(2):
            want = np.where(pred.reshape(-1, *[1] * (ref[k].ndim - 1)), np.asarray(ref[k]), np.asarray(fb[k]))
            np.testing.assert_array_equal(np.asarray(got[k]), want)
            np.testing.assert_array_equal(np.asarray(got_whole[k]), want)


def test_log_odds_reach_the_layer(rollout):
    """A log-odds layer's first sensing step is sticky occupancy's, outvoted where teammates saw a
    hit cell free: the same known cells, occupied only where sticky says so."""
    from pgf_mjx.guidance import belief

    env = rollout.pgf.env
    s = jax.tree.map(jp.asarray, rollout.at(12, 0))
    sticky_pe, odds_pe = PGFEnv(env, PGFConfig()), PGFEnv(env, PGFConfig(map_odds_hit=2))

    sticky, _ = sticky_pe._sense(sticky_pe._fresh(s.env).belief, s.env)
    odds, _ = odds_pe._sense(odds_pe._fresh(s.env).belief, s.env)
    assert sticky.odds is None and odds.odds.shape == sticky.belief.shape
    np.testing.assert_array_equal(np.asarray(odds.belief) != belief.UNKNOWN, np.asarray(sticky.belief) != belief.UNKNOWN)
    occ_odds, occ_sticky = np.asarray(odds.team) == belief.OCCUPIED, np.asarray(sticky.team) == belief.OCCUPIED
    assert occ_odds.any() and not np.any(occ_odds & ~occ_sticky)
