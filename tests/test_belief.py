"""Belief maps against brute-force NumPy references: a fine ray march for the lidar rays, a
per-cell loop for the FOV rule and the fusion rule, hand-made grids for coverage and patches."""

from __future__ import annotations

import math

import jax
import jax.numpy as jp
import numpy as np
import pytest

from pgf_mjx.guidance import belief

MAX_RANGE = 10.0
MARCH_STEP = 1e-4  # metres between brute-force march points
NEAR = 1e-3  # a cell this close to a ray counts as touched by it (float32 sampling slack)

# jitted once per shape: op-by-op dispatch of the unjitted functions dominates the test time
update = jax.jit(
    belief.update,
    static_argnames=("fused", "max_range", "fov_half_angle", "fov_free", "n_samples", "with_seen", "odds_hit", "odds_cap"),
)
ray_update = jax.jit(belief.ray_update, static_argnames=("max_range", "res", "n_samples"))
fov_mask = jax.jit(belief.fov_mask, static_argnames=("shape", "res", "half_angle"))


def _march(origin, angle, length, res, shape):
    """Brute-force ray march in float64: chord length (m) of [0, length] in every cell, and the
    march points."""
    t = np.arange(0.0, length, MARCH_STEP) + MARCH_STEP / 2
    pts = np.asarray(origin, np.float64) + t[:, None] * np.array([math.cos(angle), math.sin(angle)])
    rows = np.floor(pts[:, 1] / res).astype(int)
    cols = np.floor(pts[:, 0] / res).astype(int)
    inside = (rows >= 0) & (rows < shape[0]) & (cols >= 0) & (cols < shape[1])
    chords = np.zeros(shape)
    np.add.at(chords, (rows[inside], cols[inside]), MARCH_STEP)
    return chords, pts


def _distance_to_cell(pts, cell, res):
    """Least distance from any of `pts` to the square of cell (row, col)."""
    lo = np.array([cell[1], cell[0]]) * res
    gap = np.maximum(np.maximum(lo - pts, pts - (lo + res)), 0.0)
    return np.sqrt((gap**2).sum(-1)).min()


def _cell(xy, res):
    return int(math.floor(xy[1] / res)), int(math.floor(xy[0] / res))


def _check_ray(grid, origin, angle, d, res):
    """Assert the documented single-ray rule on `grid` (the update of an all-unknown map)."""
    shape = grid.shape
    hit = d < MAX_RANGE
    chords, _ = _march(origin, angle, d, res, shape)
    end = d + (belief.HIT_NUDGE * res if hit else 0.0)
    _, pts = _march(origin, angle, end + MARCH_STEP, res, shape)
    direction = np.array([math.cos(angle), math.sin(angle)])
    hit_cell = _cell(np.asarray(origin) + end * direction, res)
    hit_inside = 0 <= hit_cell[0] < shape[0] and 0 <= hit_cell[1] < shape[1]

    occupied = {tuple(c) for c in np.argwhere(grid == belief.OCCUPIED)}
    assert occupied == ({hit_cell} if hit and hit_inside else set())
    # every cell the ray crosses for more than the sample spacing is free
    must_be_free = chords > res / 2 + 2 * MARCH_STEP
    if hit and hit_inside:
        must_be_free[hit_cell] = False
    assert np.all(grid[must_be_free] == belief.FREE), np.argwhere(must_be_free & (grid != belief.FREE))
    # nothing changes away from the segment, in particular nothing beyond the hit
    for cell in np.argwhere(grid != belief.UNKNOWN):
        assert _distance_to_cell(pts, cell, res) < NEAR, (cell, grid[tuple(cell)])


RAY_CASES = [
    # origin, world angle, distance, res  (hits placed away from cell boundaries)
    ((10.1, 10.2), 0.0, 3.33, 0.25),
    ((10.1, 10.2), math.pi / 2, 2.61, 0.25),
    ((10.1, 10.2), math.pi, 4.07, 0.25),
    ((10.1, 10.2), -math.pi / 2, 1.13, 0.25),
    ((10.125, 10.125), math.pi / 4, 3.0, 0.25),  # diagonal through exact cell corners
    ((10.1, 10.2), 3 * math.pi / 4, 5.55, 0.25),
    ((10.1, 10.2), -3 * math.pi / 4, 7.7, 0.25),
    ((10.1, 10.2), -math.pi / 4, 0.9, 0.25),
    ((10.1, 10.2), 0.3, 6.21, 0.25),
    ((7.3, 12.9), 2.0, 4.44, 0.25),
    ((10.1, 10.2), 0.7, MAX_RANGE, 0.25),  # no hit: free to the end
    ((10.1, 10.2), 4.0, MAX_RANGE, 0.25),
    ((10.1, 10.2), 1.1, 4.21, 0.5),
    ((10.1, 10.2), -2.5, 2.37, 0.1),
]


@pytest.mark.parametrize("origin, angle, d, res", RAY_CASES)
def test_single_ray_matches_march(origin, angle, d, res):
    shape = belief.grid_shape(20.0, res)
    grid = ray_update(
        jp.full(shape, belief.UNKNOWN, jp.int8), jp.array(origin), jp.array([angle]), jp.array([d]),
        MAX_RANGE, res,
    )
    _check_ray(np.asarray(grid), origin, angle, d, res)


def test_axis_aligned_ray_exact():
    res = 0.25
    grid = np.asarray(ray_update(
        jp.full((80, 80), belief.UNKNOWN, jp.int8), jp.array([2.1, 3.3]),
        jp.array([0.0, math.pi / 2]), jp.array([1.0, 0.6]), MAX_RANGE, res,
    ))
    expected = np.full((80, 80), belief.UNKNOWN, np.int8)
    expected[13, 8:12] = belief.FREE  # x from 2.1 to 3.1: columns 8..11, hit at x = 3.1 in column 12
    expected[13, 12] = belief.OCCUPIED
    expected[14:15, 8] = belief.FREE  # y from 3.3 to 3.9: rows 13..15, hit in row 15
    expected[15, 8] = belief.OCCUPIED
    np.testing.assert_array_equal(grid, expected)


def test_samples_in_hit_cell_are_not_free():
    """A hit in the middle of a cell that the ray has crossed for most of its length."""
    res = 0.25
    grid = np.asarray(ray_update(
        jp.full((40, 40), belief.UNKNOWN, jp.int8), jp.array([5.01, 5.1]), jp.array([0.0]),
        jp.array([0.23]), MAX_RANGE, res,
    ))
    assert grid[20, 20] == belief.OCCUPIED  # origin and hit share the cell: occupied wins
    assert np.sum(grid != belief.UNKNOWN) == 1


@pytest.mark.parametrize("origin, angle", [
    ((0.6, 0.4), math.pi), ((0.6, 0.4), -math.pi / 2), ((0.6, 0.4), 5 * math.pi / 4),
    ((9.7, 9.2), 0.1), ((9.7, 9.2), math.pi / 2 - 0.05), ((0.3, 9.9), 2.5),
])
def test_no_hit_ray_stays_inside_arena(origin, angle):
    """Rays at max range that leave the 10 m arena: free inside, no wrapped-around writes."""
    res = 0.25
    grid = np.asarray(ray_update(
        jp.full((40, 40), belief.UNKNOWN, jp.int8), jp.array(origin), jp.array([angle]),
        jp.array([MAX_RANGE]), MAX_RANGE, res,
    ))
    _check_ray(grid, origin, angle, MAX_RANGE, res)
    assert np.sum(grid == belief.FREE) > 0


def test_hit_on_arena_wall_marks_no_arena_cell_occupied():
    """Wall faces lie on cell boundaries: the hit cell is outside, the last inside cell is free."""
    rng = np.random.default_rng(0)
    res, size = 0.25, 10.0
    xy = rng.uniform(0.5, 9.5, size=(200, 2)).astype(np.float32)
    # distances to the four walls along the axes, in float32 as the env computes them
    d = np.stack([size - xy[:, 0], size - xy[:, 1], xy[:, 0], xy[:, 1]], axis=1).astype(np.float32)
    angles = np.array([0.0, math.pi / 2, math.pi, -math.pi / 2], np.float32)
    batched_update = jax.jit(jax.vmap(
        lambda p, dist: ray_update(jp.full((40, 40), belief.UNKNOWN, jp.int8), p, angles, dist, MAX_RANGE, res)
    ))
    grids = np.asarray(batched_update(xy, d))
    assert not np.any(grids == belief.OCCUPIED)
    rows, cols = np.floor(xy[:, 1] / res).astype(int), np.floor(xy[:, 0] / res).astype(int)
    n = np.arange(len(xy))
    assert np.all(grids[n, rows, 39] == belief.FREE) and np.all(grids[n, rows, 0] == belief.FREE)
    assert np.all(grids[n, 39, cols] == belief.FREE) and np.all(grids[n, 0, cols] == belief.FREE)


def test_hit_margin_marks_the_cell_before_a_surface_that_close():
    """A ray east from x = 1.1 hitting 5 mm past the cell boundary x = 2.0: with a 2 cm margin the
    cell before the boundary is occupied too, with a 2 mm margin (or none) it is free; a no-hit ray
    gains no occupied cell; the margin never reaches before the origin."""
    res, origin = 0.25, jp.array([1.1, 1.1])  # row 4
    grid = jp.full((40, 40), belief.UNKNOWN, jp.int8)
    ev = lambda d, m: np.asarray(belief.ray_evidence((40, 40), res, origin, jp.array([0.0]), jp.array([d]), MAX_RANGE, hit_margin=m))
    for m, before in [(0.0, belief.FREE), (0.002, belief.FREE), (0.02, belief.OCCUPIED)]:
        e = ev(0.905, m)  # surface at x = 2.005, cell 8; x = 1.985 (2 cm before) is cell 7
        assert e[4, 8] == belief.OCCUPIED and e[4, 7] == before and e[4, 6] == belief.FREE
        assert np.sum(e == belief.OCCUPIED) == (2 if before == belief.OCCUPIED else 1)
    np.testing.assert_array_equal(ev(MAX_RANGE, 0.05), ev(MAX_RANGE, 0.0))
    near = ev(0.01, 0.05)  # hit 1 cm out: the margin point clips to the origin, in the same cell
    assert np.sum(near == belief.OCCUPIED) == 1 and near[4, 4] == belief.OCCUPIED
    np.testing.assert_array_equal(
        np.asarray(ray_update(grid, origin, jp.array([0.0]), jp.array([0.905]), MAX_RANGE, res)), ev(0.905, 0.0)
    )


def test_occupied_is_sticky_and_rays_combine_by_max():
    res = 0.25
    prior = jp.full((40, 40), belief.UNKNOWN, jp.int8).at[20, 25].set(belief.OCCUPIED)
    origin = jp.array([5.1, 5.1])
    after = np.asarray(ray_update(prior, origin, jp.array([0.0]), jp.array([MAX_RANGE]), MAX_RANGE, res))
    assert after[20, 25] == belief.OCCUPIED and after[20, 24] == belief.FREE and after[20, 26] == belief.FREE
    # a free cell that a later ray hits becomes occupied
    later = np.asarray(ray_update(jp.asarray(after), origin, jp.array([0.0]), jp.array([0.6]), MAX_RANGE, res))
    assert later[20, 22] == belief.OCCUPIED
    # within one call too: ray 0 hits (6.6, 5.13), cell (20, 26), which ray 1 crosses later
    angles = jp.array([0.02, 0.0, 0.2, 1.0, 3.0])
    dists = jp.array([1.5, MAX_RANGE, MAX_RANGE, 0.6, 2.2])
    together = np.asarray(ray_update(prior, origin, angles, dists, MAX_RANGE, res))
    assert together[20, 26] == belief.OCCUPIED and together[20, 27] == belief.FREE
    single = [ray_update(prior, origin, angles[k : k + 1], dists[k : k + 1], MAX_RANGE, res) for k in range(5)]
    np.testing.assert_array_equal(together, np.max(np.stack(single), axis=0))


def _fov_reference(shape, res, xy, heading, radius, distances, half_angle):
    """The documented FOV rule, cell by cell in float64; None where a margin is within 1e-4."""
    m = len(distances)
    out = np.zeros(shape, dtype=object)
    for i in range(shape[0]):
        for j in range(shape[1]):
            dx, dy = (j + 0.5) * res - xy[0], (i + 0.5) * res - xy[1]
            dist = math.hypot(dx, dy)
            bearing = (math.atan2(dy, dx) - heading) % (2 * math.pi)
            wedge = bearing / (2 * math.pi / m)  # in ray spacings
            k = int(wedge) % m
            reach = min(distances[k], distances[(k + 1) % m])
            sector = math.cos(bearing) - math.cos(half_angle)
            margins = [abs(dist - radius), abs(dist - reach), abs(wedge - round(wedge))]
            if half_angle < math.pi:
                margins.append(abs(sector))
            out[i, j] = None if min(margins) < 1e-4 else (dist < radius and dist < reach and sector >= 0)
    out[_cell(xy, res)] = True
    return out


@pytest.mark.parametrize("half_angle", [math.pi, math.pi / 3])
def test_fov_mask_matches_loop(half_angle):
    rng = np.random.default_rng(1)
    res, shape = 0.25, (24, 24)
    for _ in range(3):
        xy = rng.uniform(1.0, 5.0, size=2)
        heading = rng.uniform(-math.pi, math.pi)
        dist = rng.uniform(0.3, 3.0, size=8)
        mask = np.asarray(fov_mask(
            shape, res, jp.asarray(xy, jp.float32), jp.float32(heading), 2.0, jp.asarray(dist, jp.float32), half_angle
        ))
        ref = _fov_reference(shape, res, xy, heading, 2.0, dist, half_angle)
        sure = ref != None  # noqa: E711 (object array)
        np.testing.assert_array_equal(mask[sure], ref[sure].astype(bool))
        assert mask.sum() > 1


def test_fov_blocked_behind_obstacle():
    xy, res = jp.array([2.0, 2.0]), 0.25
    dist = jp.full((8,), MAX_RANGE).at[0].set(1.0)  # ray 0 (east) hits at 1 m
    mask = np.asarray(fov_mask((24, 24), res, xy, jp.float32(0.0), 2.0, dist))
    assert mask[_cell((2.6, 2.1), res)] and mask[_cell((0.6, 2.1), res)] and mask[_cell((2.1, 3.6), res)]
    assert not mask[_cell((3.5, 2.1), res)] and not mask[_cell((3.5, 1.9), res)]
    assert not mask[_cell((4.5, 2.1), res)]  # beyond R_fov anyway


def _random_inputs(rng, n, size):
    xy = rng.uniform(0.5, size - 0.5, size=(n, 2)).astype(np.float32)
    heading = rng.uniform(-math.pi, math.pi, size=n).astype(np.float32)
    lidar = rng.uniform(0.3, MAX_RANGE, size=(n, 8)).astype(np.float32)
    lidar[rng.random((n, 8)) < 0.3] = MAX_RANGE
    return jp.asarray(xy), jp.asarray(heading), jp.asarray(lidar)


def test_coverage_monotone_under_random_updates():
    rng = np.random.default_rng(2)
    state = belief.init_belief(2, 6.0, 0.25)
    free = jp.asarray(rng.random((24, 24)) < 0.8)
    cov = [float(belief.coverage(state, free))]
    for t in range(25):
        new = update(state, *_random_inputs(rng, 2, 6.0), jp.float32(1.5), fused=bool(t % 2))
        assert np.all(np.asarray(new.observed) >= np.asarray(state.observed))
        # known cells stay known, occupied stays occupied
        old_b, new_b = np.asarray(state.belief), np.asarray(new.belief)
        assert np.all(new_b[old_b != belief.UNKNOWN] != belief.UNKNOWN)
        assert np.all(new_b[old_b == belief.OCCUPIED] == belief.OCCUPIED)
        state = new
        cov.append(float(belief.coverage(state, free)))
    assert np.all(np.diff(cov) >= 0) and cov[-1] > cov[1] > 0


def test_coverage_reaches_one():
    """A 2 x 2 m arena at 0.5 m (4 x 4 cells), one obstacle cell (3, 3); an agent visits the
    centres of the four quadrants with R_fov 0.75 m and an open lidar: each visit sees exactly its
    quadrant's 2 x 2 block (centres 0.35 m away; the next ones are 0.79 m away)."""
    state = belief.init_belief(1, 2.0, 0.5)
    free = np.ones((4, 4), bool)
    free[3, 3] = False
    lidar = jp.full((1, 8), MAX_RANGE)
    covs = []
    for xy in [(0.5, 0.5), (1.5, 0.5), (0.5, 1.5), (1.5, 1.5)]:
        state = update(state, jp.array([xy]), jp.zeros(1), lidar, 0.75)
        covs.append(float(belief.coverage(state, jp.asarray(free))))
    np.testing.assert_allclose(covs, [4 / 15, 8 / 15, 12 / 15, 1.0], rtol=1e-6)
    assert float(belief.coverage(state, jp.zeros((4, 4), bool))) == 0.0


def test_team_fusion_rule():
    """Two agents: B's ray hits a cell A's ray crosses; random prior maps check the rule on every
    combination of values."""
    res = 0.5
    xy = jp.array([[1.25, 2.25], [3.75, 0.75]])
    heading = jp.array([0.0, math.pi / 2])
    lidar = jp.full((2, 8), MAX_RANGE).at[1, 0].set(1.6)  # B looks north and hits at (3.75, 2.35)
    state = belief.init_belief(2, 5.0, res)
    own = update(state, xy, heading, lidar, 1.0, fused=False)
    shared = update(state, xy, heading, lidar, 1.0, fused=True)
    a, b = np.asarray(own.belief)
    assert a[4, 7] == belief.FREE and b[4, 7] == belief.OCCUPIED and own.team[4, 7] == belief.OCCUPIED
    assert a[4, 3] == belief.FREE and b[4, 3] == belief.UNKNOWN and own.team[4, 3] == belief.FREE
    assert a[9, 4] == b[9, 4] == own.team[9, 4] == belief.UNKNOWN
    np.testing.assert_array_equal(shared.team, own.team)
    np.testing.assert_array_equal(shared.belief, np.stack([own.team, own.team]))
    np.testing.assert_array_equal(shared.confidence[0], shared.confidence[1])
    np.testing.assert_array_equal(shared.confidence[0], np.max(np.asarray(own.confidence), axis=0))

    rng = np.random.default_rng(3)
    prior = state.replace(belief=jp.asarray(rng.integers(-1, 2, size=(2, 10, 10)), jp.int8))
    out = update(prior, xy, heading, lidar, 1.0, fused=False)
    per_agent = np.asarray(out.belief)
    any_occ = np.any(per_agent == belief.OCCUPIED, axis=0)
    any_free = np.any(per_agent == belief.FREE, axis=0)
    expected = np.where(any_occ, belief.OCCUPIED, np.where(any_free, belief.FREE, belief.UNKNOWN))
    np.testing.assert_array_equal(out.team, expected)
    assert np.all(per_agent[np.asarray(prior.belief) == belief.OCCUPIED] == belief.OCCUPIED)


def _odds_reference(evidences, fov, fused, odds_hit, odds_cap):
    """Log-odds maps after a sequence of steps, cell by cell in Python: per step and agent, + hit on
    an occupied evidence cell, - 1 on a free one; fused agents add up on one count; clip; a cell is
    known once any evidence (or, given, the FOV) touched it; occupied while its count is > 0."""
    n, h, w = evidences[0].shape
    odds = np.zeros((n, h, w), int)
    known = np.zeros((n, h, w), bool)
    for ev, seen in zip(evidences, fov):
        for i in range(h):
            for j in range(w):
                deltas = [odds_hit if ev[a, i, j] == belief.OCCUPIED else -1 if ev[a, i, j] == belief.FREE else 0 for a in range(n)]
                touched = [ev[a, i, j] != belief.UNKNOWN or (seen is not None and seen[a, i, j]) for a in range(n)]
                if fused:
                    odds[:, i, j] = min(max(odds[0, i, j] + sum(deltas), -odds_cap), odds_cap)
                    known[:, i, j] |= any(touched)
                else:
                    for a in range(n):
                        odds[a, i, j] = min(max(odds[a, i, j] + deltas[a], -odds_cap), odds_cap)
                        known[a, i, j] |= touched[a]
    maps = np.where(known, np.where(odds > 0, belief.OCCUPIED, belief.FREE), belief.UNKNOWN)
    return odds, maps


@pytest.mark.parametrize("fused", [False, True])
def test_log_odds_matches_reference(fused):
    """Random lidar over several steps: counts, maps and team map as the cell-by-cell rule gives
    them (evidence from `ray_evidence`, tested above against the ray march)."""
    rng = np.random.default_rng(7 + fused)
    n, size, res, hit, cap = 2, 6.0, 0.25, 3, 4
    state = belief.init_belief(n, size, res, odds=True)
    evidences, fovs = [], []
    xy0, heading0, _ = _random_inputs(rng, n, size)
    for t in range(9):
        xy, heading, lidar = _random_inputs(rng, n, size)
        if t % 2 == 0:  # every other step (the last too) from the first poses, ray 0 hitting at 1 m: counts reach the clip
            xy, heading, lidar = xy0, heading0, lidar.at[:, 0].set(1.0)
        state, seen = update(state, xy, heading, lidar, 1.0, fused=fused, fov_free=True, with_seen=True, odds_hit=hit, odds_cap=cap)
        angles = heading[:, None] + belief.ray_body_angles(8)[None]
        evidences.append(np.stack([np.asarray(belief.ray_evidence((24, 24), res, xy[a], angles[a], lidar[a], MAX_RANGE)) for a in range(n)]))
        fovs.append(np.asarray(seen))
    odds, maps = _odds_reference(evidences, fovs, fused, hit, cap)
    np.testing.assert_array_equal(np.asarray(state.odds), odds)
    np.testing.assert_array_equal(np.asarray(state.belief), maps)
    np.testing.assert_array_equal(np.asarray(state.team), np.max(maps, axis=0))
    assert np.any(odds == cap) and np.any(odds == -cap)  # the clip was exercised
    assert np.any((maps == belief.FREE) & (odds == 0))  # cells known from the FOV alone (or back to 0)


def test_log_odds_outvotes_a_spurious_hit_that_sticky_keeps():
    """One stray return in free space, then clean passes over that cell: sticky occupancy keeps the
    phantom obstacle for good, log-odds clears it after odds_hit + ... passes; a real obstacle hit
    on every step stays occupied in both."""
    res, hit = 0.25, 3
    xy = jp.array([[1.1, 1.1]])
    clean = jp.full((1, 8), MAX_RANGE).at[0, 2].set(2.0)  # ray 2 (north) hits at y = 3.1 every step
    stray = clean.at[0, 0].set(1.0)  # ray 0 (east) returns once at x = 2.1, cell (4, 8)
    sticky, odds = belief.init_belief(1, 10.0, res), belief.init_belief(1, 10.0, res, odds=True)
    history = []
    for t in range(6):
        lidar = stray if t == 0 else clean
        sticky = update(sticky, xy, jp.zeros(1), lidar, 0.5)
        odds = update(odds, xy, jp.zeros(1), lidar, 0.5, odds_hit=hit, odds_cap=8)
        history.append((int(sticky.belief[0, 4, 8]), int(odds.belief[0, 4, 8]), int(odds.odds[0, 4, 8])))
    assert [h[0] for h in history] == [belief.OCCUPIED] * 6
    # counts 3, 2, 1, 0, -1, -2: occupied while > 0
    assert [h[2] for h in history] == [3, 2, 1, 0, -1, -2]
    assert [h[1] for h in history] == [belief.OCCUPIED] * 3 + [belief.FREE] * 3
    assert int(odds.belief[0, 12, 4]) == int(sticky.belief[0, 12, 4]) == belief.OCCUPIED  # (x 1.1, y 3.1)
    assert int(odds.odds[0, 12, 4]) == 8  # six hits of 3, clipped at the cap


def test_log_odds_fov_only_makes_cells_known():
    """With fov_free, the FOV disc turns unknown cells free (known) and leaves every count alone."""
    state = belief.init_belief(1, 10.0, 0.25, odds=True)
    lidar, sight = jp.full((1, 8), 0.3), jp.full((1, 32), MAX_RANGE)  # short map rays, a clear 1.5 m FOV
    args = (state, jp.array([[5.1, 5.1]]), jp.zeros(1), lidar, 1.5)
    after = update(*args, fov_lidar=sight, fov_free=True, odds_hit=2, odds_cap=8)
    without = update(*args, fov_lidar=sight, fov_free=False, odds_hit=2, odds_cap=8)
    np.testing.assert_array_equal(after.odds, without.odds)
    newly = (np.asarray(after.belief) != belief.UNKNOWN) & (np.asarray(without.belief) == belief.UNKNOWN)
    assert newly.any() and np.all(np.asarray(after.belief)[newly] == belief.FREE)
    assert np.all(np.asarray(after.odds)[newly] == 0)


def test_log_odds_bad_weights_are_clear_errors():
    for hit, cap in [(0, 8), (3, 2), (2, 200)]:
        with pytest.raises(ValueError, match="odds_hit"):
            belief.check_odds(hit, cap)
    from pgf_mjx.guidance.pgf import PGFConfig
    with pytest.raises(ValueError, match="map_odds_hit"):
        PGFConfig(map_odds_hit=-1)
    with pytest.raises(ValueError, match="odds_cap"):
        PGFConfig(map_odds_hit=4, map_odds_cap=3)
    PGFConfig(map_odds_hit=0, map_odds_cap=0)  # sticky occupancy ignores the cap


def test_confidence_decays_where_not_sensed():
    state = belief.init_belief(1, 10.0, 0.25)
    short = jp.full((1, 8), 0.5)
    # ray 0 reaches 3 m, far beyond R_fov = 0.5 m: the lidar alone senses cell (8, 16) at x = 4
    state = update(state, jp.array([[2.1, 2.1]]), jp.zeros(1), short.at[0, 0].set(3.0), 0.5, decay=0.9)
    assert float(state.confidence[0, 8, 8]) == 1.0 and float(state.confidence[0, 8, 16]) == 1.0
    assert not state.observed[8, 16] and float(state.confidence[0, 30, 30]) == 0.0
    for _ in range(3):
        state = update(state, jp.array([[7.1, 7.1]]), jp.zeros(1), short, 0.5, decay=0.9)
    assert float(state.confidence[0, 8, 8]) == pytest.approx(0.9**3)
    assert float(state.confidence[0, 8, 16]) == pytest.approx(0.9**3)
    assert float(state.confidence[0, 28, 28]) == 1.0


def test_vmap_equals_items():
    rng = np.random.default_rng(4)
    batch, n = 4, 3
    states = jax.vmap(lambda _: belief.init_belief(n, 20.0, 0.25))(jp.arange(batch))
    inputs = [_random_inputs(rng, n, 20.0) for _ in range(batch)]
    xy, heading, lidar = (jp.stack(z) for z in zip(*inputs))
    r_fov = jp.asarray(rng.uniform(1.0, 4.0, size=batch), jp.float32)
    batched = jax.jit(jax.vmap(belief.update))(states, xy, heading, lidar, r_fov)
    for k in range(batch):
        item = jax.tree.map(lambda x: x[k], states)
        ref = update(item, xy[k], heading[k], lidar[k], r_fov[k])
        for field in ("belief", "team", "confidence", "observed"):
            np.testing.assert_array_equal(getattr(batched, field)[k], getattr(ref, field))
        patch = belief.local_patch(ref.team, xy[k, 0], 0.25)
        np.testing.assert_array_equal(jax.vmap(belief.local_patch, (None, 0, None))(ref.team, xy[k], 0.25)[0], patch)
    assert batched.belief.shape == (batch, n, 80, 80) and batched.belief.dtype == jp.int8


def test_local_patch():
    res = 1.0
    grid = np.array(
        [[0, -1, 1, 0], [1, 0, 0, -1], [-1, -1, 0, 1], [0, 1, -1, 0]], dtype=np.int8
    )  # row = y, column = x; not symmetric so a transposition shows
    g = jp.asarray(grid)
    np.testing.assert_array_equal(belief.local_patch(g, jp.array([1.5, 1.5]), res), grid[0:3, 0:3].ravel())
    np.testing.assert_array_equal(belief.local_patch(g, jp.array([2.5, 1.2]), res), grid[0:3, 1:4].ravel())
    corner = np.ones((3, 3))
    corner[1:, 1:] = grid[0:2, 0:2]  # cells below y = 0 and left of x = 0 are outside: occupied
    np.testing.assert_array_equal(belief.local_patch(g, jp.array([0.2, 0.7]), res), corner.ravel())
    far = np.ones((3, 3))
    far[:2, :2] = grid[2:4, 2:4]
    np.testing.assert_array_equal(belief.local_patch(g, jp.array([3.9, 3.5]), res), far.ravel())
    assert belief.local_patch(g, jp.array([1.5, 1.5]), res).dtype == jp.float32
    assert belief.local_patch(g, jp.array([1.5, 1.5]), res, size=5).shape == (25,)


def test_grid_shape_and_cell_of():
    assert belief.grid_shape(20.0, 0.25) == (80, 80)
    assert belief.grid_shape(30.0, 0.1) == (300, 300)  # 30 / 0.1 = 299.99999...
    assert belief.grid_shape(10.0, 0.3) == (34, 34)
    cells = belief.cell_of(jp.array([[0.3, 0.6], [19.99, 0.0], [20.0, -0.1]]), 0.25, (80, 80))
    np.testing.assert_array_equal(cells, [[2, 1], [0, 79], [0, 79]])
    assert belief.n_ray_samples(10.0, 0.25) == 81
