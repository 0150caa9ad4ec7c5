"""Batched grid A* (`pgf_mjx.guidance.astar`) against a plain-Python `heapq` A* and Dijkstra with the same
move rules, plus hand-made guidance cases. Everything is compiled once per shape."""

from __future__ import annotations

import functools
import heapq
import math

import jax
import jax.numpy as jp
import numpy as np
import pytest

from pgf_mjx.guidance import astar

N = 24  # random grids are N x N
N_GRIDS = 256
RES = 0.25
REL_TOL = 1e-5
SQRT2 = math.sqrt(2.0)

field_batch = jax.jit(jax.vmap(astar.distance_field, in_axes=(0, 0, None)))
field_one = jax.jit(astar.distance_field)


def _moves(blocked: np.ndarray, i: int, j: int):
    """Allowed 8-connected moves from free cell (i, j), in cells: no corner cutting."""
    h, w = blocked.shape
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            a, b = i + di, j + dj
            if (di or dj) and 0 <= a < h and 0 <= b < w and not blocked[a, b]:
                if di and dj and (blocked[i + di, j] or blocked[i, j + dj]):
                    continue
                yield (a, b), SQRT2 if di and dj else 1.0


def astar_ref(blocked: np.ndarray, start: tuple, goal: tuple) -> float:
    """Textbook A* (octile heuristic, consistent for these moves); path length in cells, inf if none."""
    if blocked[start] or blocked[goal]:
        return math.inf

    def octile(c):
        di, dj = abs(c[0] - goal[0]), abs(c[1] - goal[1])
        return max(di, dj) + (SQRT2 - 1.0) * min(di, dj)

    best = {start: 0.0}
    heap = [(octile(start), 0.0, start)]
    closed = set()
    while heap:
        _, g, c = heapq.heappop(heap)
        if c == goal:
            return g
        if c in closed:
            continue
        closed.add(c)
        for n, cost in _moves(blocked, *c):
            if g + cost < best.get(n, math.inf):
                best[n] = g + cost
                heapq.heappush(heap, (g + cost + octile(n), g + cost, n))
    return math.inf


def dijkstra_ref(blocked: np.ndarray, goal: tuple) -> np.ndarray:
    """Distance (cells) from every cell to `goal`; inf where none."""
    dist = np.full(blocked.shape, math.inf)
    if blocked[goal]:
        return dist
    dist[goal] = 0.0
    heap = [(0.0, goal)]
    while heap:
        d, c = heapq.heappop(heap)
        if d > dist[c]:
            continue
        for n, cost in _moves(blocked, *c):
            if d + cost < dist[n]:
                dist[n] = d + cost
                heapq.heappush(heap, (d + cost, n))
    return dist


def to_metres(cells: np.ndarray) -> np.ndarray:
    return np.where(np.isinf(cells), astar.UNREACHABLE, np.asarray(cells) * RES)


def assert_lengths_match(got, ref_cells):
    ref = to_metres(ref_cells)
    unreachable = np.isinf(ref_cells)
    np.testing.assert_array_equal(np.asarray(got)[unreachable], astar.UNREACHABLE)
    np.testing.assert_array_less(np.abs(got - ref)[~unreachable], REL_TOL * np.maximum(ref, RES)[~unreachable])


@pytest.fixture(scope="module")
def cases():
    """Random N x N grids (0-40% blocked) with start and goal cells; k % 8 forces some cases."""
    rng = np.random.default_rng(0)
    blocked = np.zeros((N_GRIDS, N, N), bool)
    starts = rng.integers(0, N, (N_GRIDS, 2))
    goals = rng.integers(0, N, (N_GRIDS, 2))
    for k in range(N_GRIDS):
        kind = k % 8
        blocked[k] = rng.random((N, N)) < (0.0 if kind == 4 else rng.uniform(0.0, 0.4))
        gi, gj = goals[k]
        if kind == 0:  # goal cell blocked
            blocked[k, gi, gj] = True
        elif kind == 1:  # goal free, its 4 orthogonal neighbours blocked: without corner
            blocked[k, gi, gj] = False  # cutting, no other cell can reach it
            for di, dj in ((0, 1), (0, -1), (1, 0), (-1, 0)):
                if 0 <= gi + di < N and 0 <= gj + dj < N:
                    blocked[k, gi + di, gj + dj] = True
            starts[k] = (gi + 2) % N, (gj + 3) % N
        elif kind == 2:  # start blocked
            blocked[k, starts[k, 0], starts[k, 1]] = True
        elif kind == 3 and k % 3 == 0:  # start at the goal
            starts[k] = goals[k]
            blocked[k, gi, gj] = False
        else:
            blocked[k, starts[k, 0], starts[k, 1]] = False
            blocked[k, gi, gj] = False
    fields = np.asarray(field_batch(jp.asarray(blocked), jp.asarray(goals), RES))
    return blocked, starts, goals, fields


def test_path_length_matches_heapq_astar(cases):
    blocked, starts, goals, fields = cases
    ref = np.array([astar_ref(b, tuple(s), tuple(g)) for b, s, g in zip(blocked, starts, goals)])
    got = np.asarray(jax.vmap(astar.path_length)(jp.asarray(fields), jp.asarray(starts)))
    assert_lengths_match(got, ref)
    # the sample exercises every regime
    assert np.isinf(ref).sum() >= 60 and np.isfinite(ref).sum() >= 120
    assert (ref == 0).sum() >= 5 and (ref > 20).sum() >= 20
    assert np.all(got[1::8] == astar.UNREACHABLE)  # enclosed goals: corner cutting would escape


def test_field_matches_heapq_dijkstra(cases):
    blocked, _, goals, fields = cases
    for k in (0, 1, 4, 5, 6, 7, 13, 22):  # includes blocked and enclosed goals, an empty grid
        assert_lengths_match(fields[k], dijkstra_ref(blocked[k], tuple(goals[k])))
    assert np.all(fields[0] == astar.UNREACHABLE)
    assert np.all(np.isfinite(fields)) and fields.dtype == np.float32


def test_kernels_agree_bit_for_bit(cases):
    """Both relaxation kernels (`astar.KERNELS`) give the same fields and step counts; the other
    kernel is also checked against heapq A* through the default kernel's fields."""
    blocked, _, goals, fields = cases
    solve = jax.jit(jax.vmap(astar._solve, in_axes=(0, 0, None, None, None)), static_argnums=(2, 4))
    bits, n_bits = solve(jp.asarray(blocked), jp.asarray(goals), RES, None, "bits")
    runs, n_runs = solve(jp.asarray(blocked), jp.asarray(goals), RES, None, "runs")
    np.testing.assert_array_equal(np.asarray(bits), fields)
    np.testing.assert_array_equal(np.asarray(runs), fields)
    np.testing.assert_array_equal(np.asarray(n_bits), np.asarray(n_runs))
    with pytest.raises(ValueError, match="kernel must be one of"):
        astar.distance_field(jp.asarray(blocked[0]), jp.asarray(goals[0]), RES, kernel="fast")


def test_compaction_changes_nothing(cases):
    """Under `vmap` the batch's fields converge with compaction (`astar._converge` gathers the grids
    still running into ever smaller batches): fields and per-grid step counts equal the per-grid
    loop's (`compact=False`), through nested vmaps, with an unbatched argument and inactive grids."""
    blocked, _, goals, fields = cases
    active = np.random.default_rng(5).random(N_GRIDS) < 0.8
    plain = jax.jit(jax.vmap(lambda b, g, a: astar._solve(b, g, RES, a, "bits", False)))
    ref, n_ref = (np.asarray(x) for x in plain(jp.asarray(blocked), jp.asarray(goals), jp.asarray(active)))
    assert n_ref.max() >= n_ref[active].min() + 4  # grids stop at different steps: levels compact
    nested = jax.jit(jax.vmap(jax.vmap(lambda b, g, a: astar._solve(b, g, RES, a))))
    got, n_got = nested(*(jp.asarray(x).reshape(N_GRIDS // 4, 4, *x.shape[1:]) for x in (blocked, goals, active)))
    np.testing.assert_array_equal(np.asarray(got).reshape(ref.shape), ref)
    np.testing.assert_array_equal(np.asarray(n_got).reshape(-1), n_ref)
    np.testing.assert_array_equal(ref[active], fields[active])
    idle = ~active  # no step: only the goal cell is set (if it is free)
    assert np.all(n_ref[idle] == 0)
    goal_mask = np.zeros(ref.shape, bool)
    goal_mask[np.arange(N_GRIDS), goals[:, 0], goals[:, 1]] = True
    goal_mask &= ~blocked
    np.testing.assert_array_equal(ref[idle], np.where(goal_mask[idle], 0.0, astar.UNREACHABLE))
    none, n_none = nested(*(jp.asarray(x).reshape(N_GRIDS // 4, 4, *x.shape[1:])
                            for x in (blocked, goals, np.zeros(N_GRIDS, bool))))  # no grid active: no setup either
    np.testing.assert_array_equal(np.asarray(none).reshape(ref.shape), np.where(goal_mask, 0.0, astar.UNREACHABLE))
    assert not np.any(np.asarray(n_none))
    one_goal = jax.jit(jax.vmap(lambda b: astar._solve(b, jp.asarray(goals[0]), RES)))(jp.asarray(blocked))
    ref_goal = jax.jit(jax.vmap(lambda b: astar._solve(b, jp.asarray(goals[0]), RES, None, "bits", False)))(
        jp.asarray(blocked))
    np.testing.assert_array_equal(np.asarray(one_goal[0]), np.asarray(ref_goal[0]))
    np.testing.assert_array_equal(np.asarray(one_goal[1]), np.asarray(ref_goal[1]))


def test_converge_runs_the_per_grid_loop_rule_up_to_the_step_limit(cases):
    """`astar._converge` (compacting: 80 grids, levels of 20) against a Python loop per grid of the
    same rule: `_CHECK_EVERY` relaxation steps, then stop if nothing changed or `limit` steps ran;
    idle grids run none. Small limits stop most grids unconverged."""
    blocked, _, goals, _ = cases
    b = 80
    prepare, relax = astar._kernel(N, N, "bits")
    d0, perm = jax.jit(jax.vmap(prepare))(jp.asarray(blocked[:b]), jp.asarray(goals[:b]))
    active = np.random.default_rng(7).random(b) < 0.9
    relax_one = jax.jit(relax)
    for limit in (4, 6, N * N):
        start = astar._Loop(d0, perm, jp.asarray(active), jp.zeros(b, jp.int32))
        d, n = jax.jit(functools.partial(astar._converge, relax, limit=limit))(start)
        for g in range(b):
            field, extra, running, steps = d0[g], perm[g], bool(active[g]), 0
            while running:
                new = field
                for _ in range(astar._CHECK_EVERY):
                    new, extra = relax_one(new, extra)
                steps += astar._CHECK_EVERY
                running = bool(jp.any(new < field)) and steps < limit
                field = new
            assert int(n[g]) == steps, (limit, g)
            np.testing.assert_array_equal(np.asarray(d[g]), np.asarray(field))
    assert int(n.max()) > 6  # the last limit let grids run to convergence
    with pytest.raises(TypeError, match="goal_cell must be an integer"):
        astar.distance_field(jp.asarray(blocked[0]), jp.array([3.5, 4.5]), RES)


def test_vmap_equals_single_grid(cases):
    blocked, _, goals, fields = cases
    for k in (3, 4, 9):
        single = field_one(jp.asarray(blocked[k]), jp.asarray(goals[k]), RES)
        np.testing.assert_array_equal(np.asarray(single), fields[k])


def test_few_relaxation_steps():
    """The straight-run shortcuts keep the loop short (plain 8-neighbour relaxation needs ~N steps
    on an open grid and more around obstacles)."""
    solve = jax.jit(astar._solve)
    open_grid = jp.zeros((N, N), bool)
    assert int(solve(open_grid, jp.array([0, 0]), RES)[1]) <= 12
    comb = np.zeros((N, N), bool)
    comb[2:, 4::8] = True  # walls from the bottom, gaps at the top
    comb[:-2, 8::8] = True  # walls from the top, gaps at the bottom: a zigzag corridor
    field, n_steps = solve(jp.asarray(comb), jp.array([0, 0]), RES)
    assert_lengths_match(np.asarray(field), dijkstra_ref(comb, (0, 0)))
    assert int(n_steps) <= 40


def test_descent_path_is_an_optimal_path(cases):
    blocked, starts, goals, fields = cases
    paths = jax.jit(jax.vmap(functools.partial(astar.descent_path, res=RES, n_steps=N * N)))(
        jp.asarray(fields), jp.asarray(blocked), jp.asarray(starts)
    )
    n_checked = 0
    for b, s, g, f, path in zip(blocked, starts, goals, fields, np.asarray(paths)):
        assert tuple(path[0]) == tuple(s)
        if f[tuple(s)] == astar.UNREACHABLE:
            assert np.all(path == s)  # stays put
            continue
        length, cur = 0.0, tuple(s)
        for nxt in map(tuple, path[1:]):
            if nxt == cur:
                assert cur == tuple(g)  # only stalls at the goal
                continue
            length += dict(_moves(b, *cur))[nxt]  # KeyError: not an allowed move
            cur = nxt
        assert cur == tuple(g)
        assert abs(length * RES - f[tuple(s)]) <= REL_TOL * max(length * RES, RES)
        n_checked += 1
    assert n_checked >= 120


def test_waypoint_within_lookahead_and_guidance_finite(cases):
    blocked, starts, goals, fields = cases
    rng = np.random.default_rng(1)
    start_xy = (starts[:, ::-1] + rng.uniform(0.0, 1.0, starts.shape)) * RES  # anywhere in the cell
    heading = rng.uniform(-np.pi, np.pi, N_GRIDS)
    wp = jax.jit(jax.vmap(functools.partial(astar.waypoint, res=RES, lookahead=1.5)))
    w = np.asarray(wp(jp.asarray(fields), jp.asarray(blocked), jp.asarray(start_xy, jp.float32)))
    v = np.asarray(jax.vmap(astar.guidance)(jp.asarray(start_xy, jp.float32), jp.asarray(heading), jp.asarray(w)))
    reachable = fields[np.arange(N_GRIDS), starts[:, 0], starts[:, 1]] < astar.UNREACHABLE
    dist = np.linalg.norm(w - start_xy, axis=-1)
    assert np.all(dist[reachable] <= 1.5 + 1e-5)
    np.testing.assert_array_equal(w[~reachable], start_xy[~reachable].astype(np.float32))
    assert np.all(np.isfinite(v))
    norms = np.linalg.norm(v, axis=-1)
    assert np.all(norms[~reachable] == 0.0)
    np.testing.assert_allclose(norms[reachable & (dist > 1e-3)], 1.0, atol=1e-5)
    # a waypoint moves along the path: mostly a good stretch ahead, not the start's own cell
    assert np.mean(dist[reachable & (fields[np.arange(N_GRIDS), starts[:, 0], starts[:, 1]] > 2.0)] > 1.0) > 0.9


def _rot(theta: float, v: np.ndarray) -> np.ndarray:
    """R(-theta) v: world to body frame."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1]])


def _wall(gap_at_top: bool) -> np.ndarray:
    """N x N (6 m) arena with a wall at x in [3.0, 3.25] m, open for 1.5 m at one end."""
    blocked = np.zeros((N, N), bool)
    if gap_at_top:
        blocked[:18, 12] = True  # y in [0, 4.5]
    else:
        blocked[6:, 12] = True  # y in [1.5, 6]
    return blocked


@pytest.mark.parametrize("gap_at_top", [True, False])
def test_guidance_goes_around_wall_euclidean_into_it(gap_at_top):
    blocked = _wall(gap_at_top)
    y = 2.0 if gap_at_top else 4.0
    p, goal, heading = np.array([1.5, y]), np.array([4.5, y]), 0.4
    field = field_one(jp.asarray(blocked), astar.cell_of(jp.asarray(goal), RES, (N, N)), RES)
    w = np.asarray(astar.waypoint(field, jp.asarray(blocked), jp.asarray(p, jp.float32), RES, goal_xy=jp.asarray(goal)))
    v_body = np.asarray(astar.guidance(jp.asarray(p), heading, jp.asarray(w)))
    v = _rot(-heading, v_body)  # back to the world frame
    side = 1.0 if gap_at_top else -1.0
    assert side * v[1] > 0.9  # along the wall, towards the gap
    assert abs(v[0]) < 0.45  # little of it across the wall
    assert w[0] < 3.0 and np.linalg.norm(w - p) <= 1.5 + 1e-5
    np.testing.assert_allclose(v_body, _rot(heading, (w - p) / np.linalg.norm(w - p)), atol=1e-6)
    e = _rot(-heading, np.asarray(astar.euclidean_guidance(jp.asarray(p), heading, jp.asarray(goal))))
    np.testing.assert_allclose(e, [1.0, 0.0], atol=1e-6)  # straight into the wall
    assert float(astar.euclidean_distance(jp.asarray(p), jp.asarray(goal))) == pytest.approx(3.0)
    assert float(astar.path_length(field, astar.cell_of(jp.asarray(p), RES, (N, N)))) > 5.0


def test_waypoint_never_jumps_back_behind_wall():
    """The goal is 1 m away, inside the lookahead, but behind the wall: w* is the last path point of
    the path's first stretch inside the disc, on the agent's side, not the goal."""
    blocked = _wall(gap_at_top=True)
    p, goal = np.array([2.6, 2.0]), np.array([3.6, 2.0])
    field = field_one(jp.asarray(blocked), astar.cell_of(jp.asarray(goal), RES, (N, N)), RES)
    w = astar.waypoint(
        field, jp.asarray(blocked), jp.asarray(p, jp.float32), RES, max_path_cells=N * N, goal_xy=jp.asarray(goal)
    )
    w = np.asarray(w)
    assert w[0] < 3.0 and w[1] > 3.0
    v = np.asarray(astar.guidance(jp.asarray(p), 0.0, jp.asarray(w)))
    assert v[1] > 0.9


def test_open_space_guidance_is_direction_to_goal():
    rng = np.random.default_rng(2)
    k, lookahead = 64, 1.5
    blocked = jp.zeros((N, N), bool)
    p = rng.uniform(1.0, N * RES - 1.0, (k, 2))
    ang = rng.uniform(-np.pi, np.pi, k)
    goal = p + rng.uniform(0.3, lookahead - 2 * RES, (k, 1)) * np.stack([np.cos(ang), np.sin(ang)], -1)
    goal_cell = astar.cell_of(jp.asarray(goal, jp.float32), RES, (N, N))
    heading = rng.uniform(-np.pi, np.pi, k)
    fields = field_batch(jp.broadcast_to(blocked, (k, N, N)), goal_cell, RES)

    def v_guide(field, p, heading, goal):
        w = astar.waypoint(field, blocked, p, RES, lookahead=lookahead, goal_xy=goal)
        return astar.guidance(p, heading, w)

    pj, gj = jp.asarray(p, jp.float32), jp.asarray(goal, jp.float32)
    got = np.asarray(jax.vmap(v_guide)(fields, pj, jp.asarray(heading), gj))
    want = np.stack([_rot(t, (g - q) / np.linalg.norm(g - q)) for t, g, q in zip(heading, goal, p)])
    np.testing.assert_allclose(got, want, atol=1e-5)
    # the same with the goal at its cell centre and no exact goal given
    centre = np.asarray(astar.cell_centre(goal_cell, RES))
    got = np.asarray(jax.vmap(v_guide)(fields, pj, jp.asarray(heading), jp.asarray(centre)))
    want = np.stack([_rot(t, (g - q) / np.linalg.norm(g - q)) for t, g, q in zip(heading, centre, p)])
    np.testing.assert_allclose(got, want, atol=1e-5)
    # in open space the field is the octile distance
    d = np.abs(np.asarray(goal_cell)[0] - np.indices((N, N)).reshape(2, -1).T)
    octile = (d.max(-1) + (SQRT2 - 1.0) * d.min(-1)).reshape(N, N) * RES
    np.testing.assert_allclose(np.asarray(fields[0]), octile, rtol=REL_TOL)


def test_guidance_zero_not_nan():
    p = jp.array([1.0, 2.0])
    assert np.all(np.asarray(astar.guidance(p, 0.3, p)) == 0.0)
    assert np.all(np.asarray(jax.grad(lambda q: astar.guidance(q, 0.3, p).sum())(p)) == 0.0)
    # heading +90 deg (facing +y): a waypoint along +x is to the right, body -y
    v = astar.guidance(p, np.pi / 2, p + jp.array([2.0, 0.0]))
    np.testing.assert_allclose(np.asarray(v), [0.0, -1.0], atol=1e-6)


def test_cells():
    cells = jp.array([[0, 0], [3, 7], [N - 1, N - 1]])
    np.testing.assert_array_equal(np.asarray(astar.cell_of(astar.cell_centre(cells, RES), RES, (N, N))), cells)
    np.testing.assert_allclose(np.asarray(astar.cell_centre(jp.array([3, 7]), RES)), [1.875, 0.875])
    np.testing.assert_array_equal(np.asarray(astar.cell_of(jp.array([-1.0, 100.0]), RES, (N, N))), [N - 1, 0])
    np.testing.assert_array_equal(np.asarray(astar.cell_of(jp.array([1.0, 0.3]), RES, (N, N))), [1, 4])


def point_distance_ref(field: np.ndarray, xy: np.ndarray) -> float:
    """`astar.point_distance` by hand: the shortest hop from `xy` to the centre of its own or an
    8-neighbouring cell with a path (a diagonal hop past two cells with paths) plus that cell's field."""
    h, w = field.shape
    i, j = min(int(xy[1] // RES), h - 1), min(int(xy[0] // RES), w - 1)

    def has_path(a, b):
        return 0 <= a < h and 0 <= b < w and field[a, b] < astar.UNREACHABLE

    best = astar.UNREACHABLE
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            a, b = i + di, j + dj
            if not has_path(a, b) or (di and dj and not (has_path(i + di, j) and has_path(i, j + dj))):
                continue
            hop = math.hypot((b + 0.5) * RES - xy[0], (a + 0.5) * RES - xy[1])
            best = min(best, float(field[a, b]) + hop)
    return best


point_distance_batch = jax.jit(jax.vmap(astar.point_distance, in_axes=(0, 0, None)))


def test_point_distance_matches_a_hand_loop_and_the_field_at_centres(cases):
    blocked, starts, _, fields = cases
    rng = np.random.default_rng(5)
    # per grid: a random point in the start's cell (blocked or not, with or without a path)
    xy = (starts[:, ::-1] + rng.uniform(0.0, 1.0, starts.shape)) * RES
    got = np.asarray(point_distance_batch(jp.asarray(fields), jp.asarray(xy, jp.float32), RES))
    ref = np.array([point_distance_ref(f, p) for f, p in zip(fields, xy.astype(np.float32))])
    np.testing.assert_allclose(got, ref, rtol=1e-6)
    finite = ref < astar.UNREACHABLE
    own = fields[np.arange(N_GRIDS), starts[:, 0], starts[:, 1]]
    assert finite.sum() >= 120 and (~finite).sum() >= 30
    assert np.sum(finite & (own == astar.UNREACHABLE)) >= 5  # a point in a blocked cell next to a path
    # within a cell it is at most the cell's own value plus the hop to its centre
    hop = np.linalg.norm(xy - (starts[:, ::-1] + 0.5) * RES, axis=-1)
    reach = own < astar.UNREACHABLE
    assert np.all(got[reach] <= own[reach] + hop[reach] + 1e-4)
    # at a cell centre it is the field's value there
    centres = (starts[:, ::-1] + 0.5) * RES
    at_centre = np.asarray(point_distance_batch(jp.asarray(fields), jp.asarray(centres, jp.float32), RES))
    np.testing.assert_allclose(at_centre[reach], own[reach], rtol=REL_TOL, atol=1e-5)
    assert np.all(at_centre[~reach & ~finite] == astar.UNREACHABLE)


def test_point_distance_follows_every_step_where_the_cell_value_jumps():
    """Driving straight at the goal in open space in 5 cm steps: the cell's value stays put on most
    steps and jumps at cell edges; the point distance falls by about the step on every one."""
    blocked = jp.zeros((N, N), bool)
    goal_cell = jp.array([N - 3, N - 4])
    field = field_one(blocked, goal_cell, RES)
    goal = np.asarray(astar.cell_centre(goal_cell, RES))
    start = np.array([0.6, 0.9])
    u = (goal - start) / np.linalg.norm(goal - start)
    pts = start + 0.05 * np.arange(60)[:, None] * u
    point = np.asarray(jax.vmap(astar.point_distance, in_axes=(None, 0, None))(field, jp.asarray(pts, jp.float32), RES))
    cell = np.asarray(astar.path_length(field, astar.cell_of(jp.asarray(pts, jp.float32), RES, (N, N))))
    step_point, step_cell = -np.diff(point), -np.diff(cell)
    assert np.mean(step_cell == 0) > 0.5 and step_cell.max() >= RES - 1e-6
    # (an octile path length falls up to 8% faster than the straight line: 1.08 x 5 cm)
    assert np.all(step_point > 0.04) and np.all(step_point <= 0.05 * 1.0824 + 1e-5)
    # and it is an octile path length: between the straight line and the cell's value plus a hop
    straight = np.linalg.norm(goal - pts, axis=-1)
    assert np.all(point >= straight - 1e-5) and np.all(point <= cell + RES / SQRT2 + 1e-5)


def segment_chord_ref(blocked: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Longest piece (m) of the segment a-b inside any blocked cell: Liang-Barsky clipping of the
    segment against each blocked cell's square, in float64."""
    d, best = b - a, 0.0
    for r, c in zip(*np.nonzero(blocked)):
        lo, hi = 0.0, 1.0
        for a_i, d_i, low, high in ((a[0], d[0], c * RES, (c + 1) * RES), (a[1], d[1], r * RES, (r + 1) * RES)):
            if d_i == 0.0:
                lo, hi = (lo, hi) if low < a_i < high else (1.0, 0.0)
            else:
                t0, t1 = sorted(((low - a_i) / d_i, (high - a_i) / d_i))
                lo, hi = max(lo, t0), min(hi, t1)
        best = max(best, (hi - lo) * float(np.linalg.norm(d)))
    return best


def test_line_clear_matches_segment_clipping_against_every_blocked_cell():
    rng = np.random.default_rng(7)
    k = 400
    blocked = rng.random((k, N, N)) < 0.04
    a = rng.uniform(0.0, N * RES, (k, 2)).astype(np.float32)
    b = rng.uniform(0.0, N * RES, (k, 2)).astype(np.float32)
    b[:40] = a[:40] + rng.uniform(-0.3, 0.3, (40, 2)).astype(np.float32)  # short ones, within a cell or two
    b = np.clip(b, 0.0, N * RES - 1e-3)
    got = np.asarray(jax.jit(jax.vmap(lambda g, p, q: astar.line_clear(g, p, q, RES)))(blocked, a, b))
    chord = np.array([segment_chord_ref(g, p.astype(np.float64), q.astype(np.float64)) for g, p, q in zip(blocked, a, b)])
    # exact but for pieces too short for float32 to place: any chord of a blocked cell blocks the line
    sure = (chord == 0.0) | (chord > 1e-4)
    np.testing.assert_array_equal(got[sure], chord[sure] == 0.0)
    assert sure.mean() > 0.99 and 0.2 < got.mean() < 0.8  # both outcomes, many times


def test_line_clear_sees_a_corner_that_sparse_samples_skip():
    blocked = np.zeros((N, N), bool)
    blocked[1, 1] = True  # x, y in [0.25, 0.5]
    a, b = jp.array([0.3, 0.06]), jp.array([0.9, 0.66])  # y = x - 0.24: 1.4 cm through the cell's corner
    assert segment_chord_ref(blocked, np.asarray(a, np.float64), np.asarray(b, np.float64)) == pytest.approx(0.01 * SQRT2)
    assert not bool(astar.line_clear(jp.asarray(blocked), a, b, RES))
    t = np.linspace(0.0, 1.0, int(np.ceil(float(jp.linalg.norm(b - a)) / (RES / 4))) + 1)  # samples every res / 4
    cells = np.asarray(astar.cell_of(a[None] + jp.asarray(t)[:, None] * (b - a)[None], RES, (N, N)))
    assert not blocked[cells[:, 0], cells[:, 1]].any()  # sampling would have called this line clear
    assert bool(astar.line_clear(jp.asarray(blocked), a + jp.array([0.02, 0.0]), b + jp.array([0.02, 0.0]), RES))
    assert bool(astar.line_clear(jp.asarray(blocked), a, a, RES))  # a point in a free cell
