"""Frontier allocation: Hungarian against SciPy and brute force, FPS against a loop reference."""

import itertools
import math

import jax
import jax.numpy as jp
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from pgf_mjx.guidance import frontier

RES = 0.5
vhungarian = jax.jit(jax.vmap(frontier.hungarian))


def total(cost: np.ndarray, col: np.ndarray) -> float:
    rows = np.flatnonzero(col >= 0)
    return float(cost[rows, col[rows]].sum())


def angdist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs((a - b + np.pi) % (2 * np.pi) - np.pi)


# --- Hungarian -------------------------------------------------------------------------------


@pytest.mark.parametrize("n,k", [(4, 4), (6, 6), (3, 7), (5, 9)])
def test_hungarian_matches_scipy(n, k):
    rng = np.random.default_rng(n * 100 + k)
    cost = rng.normal(size=(100, n, k)).astype(np.float32) * 10.0
    col = np.asarray(vhungarian(cost))
    for c, a in zip(cost, col):
        r, ref = linear_sum_assignment(c)
        assert (a >= 0).all() and len(set(a.tolist())) == n
        assert total(c, a) == pytest.approx(c[r, ref].sum(), abs=1e-3)
        # Continuous random costs: the optimum is unique.
        np.testing.assert_array_equal(a, ref)


@pytest.mark.parametrize("n,k", [(4, 4), (3, 7)])
def test_hungarian_matches_brute_force_with_ties(n, k):
    # Small integer costs create many ties: only the optimal total is unique.
    rng = np.random.default_rng(7)
    cost = rng.integers(0, 4, size=(60, n, k)).astype(np.float32)
    col = np.asarray(vhungarian(cost))
    for c, a in zip(cost, col):
        best = min(c[np.arange(n), list(p)].sum() for p in itertools.permutations(range(k), n))
        assert len(set(a.tolist())) == n and (a >= 0).all()
        assert total(c, a) == best


def test_hungarian_masks_match_scipy_on_reduced_matrix():
    rng = np.random.default_rng(3)
    b, n, k = 200, 5, 8
    cost = rng.random((b, n, k)).astype(np.float32)
    rows = rng.random((b, n)) < 0.7
    cols = rng.random((b, k)) < 0.5  # often fewer available columns than active rows
    # Masked-out entries may hold anything, even inf.
    cost_in = np.where(rows[:, :, None] & cols[:, None, :], cost, np.inf).astype(np.float32)
    col = np.asarray(vhungarian(cost_in, rows, cols))
    for c, a, r, cv in zip(cost, col, rows, cols):
        assert (a[~r] == -1).all()
        assigned = a[a >= 0]
        assert cv[assigned].all() and len(set(assigned.tolist())) == len(assigned)
        ri, ci = np.flatnonzero(r), np.flatnonzero(cv)
        sub = c[np.ix_(ri, ci)]
        rr, cc = linear_sum_assignment(sub)
        assert len(assigned) == len(rr)  # as many rows served as possible
        assert total(c, a) == pytest.approx(sub[rr, cc].sum(), abs=1e-4)


def test_hungarian_more_rows_than_columns_and_empty_masks():
    cost = jp.array([[1.0, 5.0], [2.0, 1.0], [0.0, 0.0]])
    col = np.asarray(jax.jit(frontier.hungarian)(cost))
    # Two of three rows get a column; the best pairs cost 1 ({r0: c0, r2: c1} or {r2: c0, r1: c1}).
    assert (col >= 0).sum() == 2 and total(np.asarray(cost), col) == 1.0
    none = frontier.hungarian(cost, row_active=jp.zeros(3, bool))
    np.testing.assert_array_equal(none, [-1, -1, -1])
    nocol = frontier.hungarian(cost, col_available=jp.zeros(2, bool))
    np.testing.assert_array_equal(nocol, [-1, -1, -1])


@pytest.mark.parametrize("n,k", [(3, 6), (2, 5), (4, 4), (3, 2)])
def test_enumeration_equals_hungarian_and_scipy_with_masks(n, k):
    rng = np.random.default_rng(10 * n + k)
    b = 300
    cost = (rng.random((b, n, k)) * 10.0).astype(np.float32)
    rows = rng.random((b, n)) < 0.7
    cols = rng.random((b, k)) < 0.6
    cost_in = np.where(rows[:, :, None] & cols[:, None, :], cost, np.nan).astype(np.float32)
    enum = np.asarray(jax.jit(jax.vmap(frontier.enumerate_assignment))(cost_in, rows, cols))
    # Continuous random costs: one optimum, so the two exact methods agree entry for entry.
    np.testing.assert_array_equal(enum, np.asarray(vhungarian(cost_in, rows, cols)))
    for c, a, r, cv in zip(cost, enum, rows, cols):
        assert (a[~r] == -1).all()
        assigned = a[a >= 0]
        assert cv[assigned].all() and len(set(assigned.tolist())) == len(assigned)
        ri, ci = np.flatnonzero(r), np.flatnonzero(cv)
        rr, cc = linear_sum_assignment(c[np.ix_(ri, ci)])
        assert len(assigned) == len(rr)
        assert total(c, a) == pytest.approx(c[np.ix_(ri, ci)][rr, cc].sum(), abs=1e-4)


def test_enumeration_ties_go_to_the_lexicographically_first_optimum():
    # Integer costs tie often: the documented rule (lowest column for row 0, then row 1, ...)
    # against a loop over every permutation in lexicographic order.
    rng = np.random.default_rng(11)
    n, k = 3, 6
    cost = rng.integers(0, 3, size=(80, n, k)).astype(np.float32)
    enum = np.asarray(jax.jit(jax.vmap(frontier.enumerate_assignment))(cost))
    for c, a in zip(cost, enum):
        first = min(itertools.permutations(range(k), n), key=lambda p: c[np.arange(n), list(p)].sum())
        np.testing.assert_array_equal(a, first)


def test_assign_dispatch_and_errors():
    cost = jp.asarray(np.random.default_rng(0).random((3, 6)), jp.float32)
    auto = jax.jit(lambda c: frontier.assign(c, method="auto"))(cost)
    np.testing.assert_array_equal(auto, jax.jit(frontier.enumerate_assignment)(cost))
    np.testing.assert_array_equal(jax.jit(lambda c: frontier.assign(c, method="jv"))(cost), jax.jit(frontier.hungarian)(cost))
    with pytest.raises(ValueError, match="ASSIGNERS|one of"):
        frontier.assign(cost, method="greedy")
    with pytest.raises(ValueError, match="ENUMERATE_LIMIT"):
        frontier.enumerate_assignment(jp.zeros((6, 9)))


# --- frontier mask ---------------------------------------------------------------------------


def test_frontier_mask_hand_made():
    u, f, o = -1, 0, 1
    belief = np.array(
        [
            [f, f, f, u, u],
            [f, o, f, f, u],
            [f, f, f, o, u],
            [o, f, f, f, f],
            [u, f, f, f, f],
        ],
        np.int8,
    )
    expected = np.array(
        [
            [0, 0, 1, 0, 0],
            [0, 0, 0, 1, 0],
            [0, 0, 0, 0, 0],  # occupied cells are never frontier, even next to unknown (2, 3)
            [0, 0, 0, 0, 1],  # (3, 3) touches unknown (2, 4) only diagonally: not a frontier
            [0, 1, 0, 0, 0],
        ],
        bool,
    )
    np.testing.assert_array_equal(frontier.frontier_mask(jp.asarray(belief)), expected)
    # One unknown cell in free space: its 4 neighbours are frontier, its diagonals are not.
    hole = np.zeros((5, 5), np.int8)
    hole[2, 2] = u
    plus = np.zeros((5, 5), bool)
    plus[[1, 3, 2, 2], [2, 2, 1, 3]] = True
    np.testing.assert_array_equal(frontier.frontier_mask(jp.asarray(hole)), plus)
    # The grid border is a wall, not unknown space; an all-known map has no frontier.
    assert not frontier.frontier_mask(jp.zeros((4, 4), jp.int8)).any()
    assert not frontier.frontier_mask(jp.full((4, 4), -1, jp.int8)).any()


def test_frontier_mask_matches_loop_reference():
    rng = np.random.default_rng(5)
    beliefs = rng.integers(-1, 2, size=(8, 9, 7)).astype(np.int8)
    got = np.asarray(jax.jit(jax.vmap(frontier.frontier_mask))(beliefs))
    for b, g in zip(beliefs, got):
        h, w = b.shape
        ref = np.zeros_like(g)
        for i, j in itertools.product(range(h), range(w)):
            nbrs = [(i + di, j + dj) for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1))]
            ref[i, j] = b[i, j] == 0 and any(
                0 <= a < h and 0 <= c < w and b[a, c] == -1 for a, c in nbrs
            )
        np.testing.assert_array_equal(g, ref)


# --- directional FPS -------------------------------------------------------------------------


def fps_reference(mask, res, req_xy, req_valid, k, suppression, relax=False):
    """Plain-loop Directional FPS with the same conventions (first: farthest from the centroid);
    with `relax`, a slot with no unsuppressed cell left takes the plain FPS pick."""
    h, w = mask.shape
    cells = [(i, j) for i in range(h) for j in range(w) if mask[i, j]]
    xy = {c: np.array([(c[1] + 0.5) * res, (c[0] + 0.5) * res], np.float32) for c in cells}
    req = [p for p, v in zip(req_xy, req_valid) if v]
    centroid = np.mean(req, 0) if req else np.array([w * res / 2, h * res / 2])
    bearing = lambda p, c: np.arctan2(xy[c][1] - p[1], xy[c][0] - p[0])  # noqa: E731
    chosen = []

    def best_cell(s, suppress):
        best, best_score = None, -1.0
        for c in cells:  # row-major order: strict ">" keeps the lowest flat index on ties
            if c in chosen:
                continue
            if s == 0:
                score = float(np.sum((xy[c] - centroid) ** 2))
            else:
                score = min((c[0] - d[0]) ** 2 + (c[1] - d[1]) ** 2 for d in chosen)
                blocked = any(
                    angdist(bearing(p, c), bearing(p, d)) < math.pi / 4 for p in req for d in chosen
                )
                if suppress and blocked:
                    continue
            if score > best_score:
                best, best_score = c, score
        return best

    for s in range(k):
        best = best_cell(s, suppression)
        if best is None and suppression and relax:
            best = best_cell(s, False)
        if best is None:
            break
        chosen.append(best)
    return chosen


def random_masks(rng, b, h, w, p):
    return rng.random((b, h, w)) < p


@pytest.fixture(scope="module")
def fps_batch():
    rng = np.random.default_rng(11)
    b, h, w, k = 24, 16, 16, 8
    masks = random_masks(rng, b, h, w, 0.15)
    req = rng.uniform(0.5, 7.5, size=(b, 1, 2)).astype(np.float32)
    valid = np.ones((b, 1), bool)
    run = lambda sup: jax.jit(  # noqa: E731
        jax.vmap(lambda m, x, v: frontier.directional_fps(m, RES, x, v, k, suppression=sup))
    )
    on, off = run(True), run(False)
    return masks, req, valid, k, on(masks, req, valid), off(masks, req, valid), on


def test_fps_sector_separation(fps_batch):
    masks, req, _, k, (cand, ok), (cand_off, ok_off), _ = fps_batch
    violations_off = 0
    for m, p, c, v, c2, v2 in zip(masks, req, np.asarray(cand), np.asarray(ok), cand_off, ok_off):
        assert v.sum() >= 3
        b = np.arctan2(c[v, 1] - p[0, 1], c[v, 0] - p[0, 0])
        for x, y in itertools.combinations(range(len(b)), 2):
            assert angdist(b[x], b[y]) >= math.pi / 4 - 1e-5
        # Candidates are distinct frontier cells.
        ij = np.floor(c[v][:, ::-1] / RES).astype(int)
        assert m[ij[:, 0], ij[:, 1]].all() and len({tuple(t) for t in ij}) == len(ij)
        assert np.asarray(v2).all()  # plain FPS fills every slot on a rich frontier
        b2 = np.arctan2(c2[:, 1] - p[0, 1], c2[:, 0] - p[0, 0])
        violations_off += any(angdist(x, y) < math.pi / 4 for x, y in itertools.combinations(b2, 2))
    assert violations_off > 0  # without suppression, candidates do share sectors


def test_fps_matches_loop_reference(fps_batch):
    masks, req, valid, k, (cand, ok), (cand_off, ok_off), _ = fps_batch
    for i in range(6):
        for sup, c, v in ((True, cand[i], ok[i]), (False, cand_off[i], ok_off[i])):
            ref = fps_reference(masks[i], RES, req[i], valid[i], k, sup)
            ij = np.floor(np.asarray(c)[np.asarray(v)][:, ::-1] / RES).astype(int)
            got = [tuple(t) for t in ij]
            assert got == ref


def test_fps_relaxed_fill_matches_loop_reference(fps_batch):
    """With `relax`, slots the 45 deg sectors leave empty take plain FPS picks, as in the loop
    reference (8 slots around one requester: at most ~4 sectors fit, the rest are relaxed)."""
    masks, req, valid, k, (cand, ok), _, _ = fps_batch
    relaxed = jax.jit(jax.vmap(lambda m, x, v: frontier.directional_fps(m, RES, x, v, k, relax=True)))
    cand_r, ok_r = relaxed(masks[:6], req[:6], valid[:6])
    n_relaxed = 0
    for i in range(6):
        ref = fps_reference(masks[i], RES, req[i], valid[i], k, True, relax=True)
        ij = np.floor(np.asarray(cand_r[i])[np.asarray(ok_r[i])][:, ::-1] / RES).astype(int)
        assert [tuple(t) for t in ij] == ref
        strict = int(np.asarray(ok[i]).sum())
        np.testing.assert_array_equal(np.asarray(cand_r[i])[:strict], np.asarray(cand[i])[:strict])
        n_relaxed += len(ref) - strict
    assert n_relaxed > 0


def test_fps_matches_loop_reference_on_a_non_square_grid_with_several_requesters():
    """Rows are y and columns x on a 9x14 grid; three requester rows of which one is not valid
    (it must neither suppress nor move the centroid); plain, suppressed and relaxed FPS."""
    rng = np.random.default_rng(5)
    masks = random_masks(rng, 4, 9, 14, 0.3)
    req = rng.uniform(0.2, 3.3, size=(4, 3, 2)).astype(np.float32)
    req[..., 1] *= 9 / 14  # inside the 3.5 x 2.25 m grid
    valid = np.array([[True, False, True]] * 4)
    for sup, relax in ((False, False), (True, False), (True, True)):
        fn = jax.jit(jax.vmap(lambda m, x, v: frontier.directional_fps(m, RES, x, v, 6, suppression=sup, relax=relax)))
        cand, ok = fn(masks, req, valid)
        for i in range(4):
            ref = fps_reference(masks[i], RES, req[i], valid[i], 6, sup, relax=relax)
            ij = np.floor(np.asarray(cand[i])[np.asarray(ok[i])][:, ::-1] / RES).astype(int)
            assert [tuple(t) for t in ij] == ref, (sup, relax, i)


def test_fps_deterministic(fps_batch):
    masks, req, valid, _, (cand, ok), _, on = fps_batch
    cand2, ok2 = on(masks, req, valid)
    np.testing.assert_array_equal(cand, cand2)
    np.testing.assert_array_equal(ok, ok2)


def test_fps_few_cells_valid_flags():
    fps = jax.jit(frontier.directional_fps, static_argnames=("k", "suppression", "relax"))
    mask = np.zeros((10, 10), bool)
    # Three cells on one ray from the requester, which sits at the centre of cell (0, 0).
    mask[2, 2] = mask[5, 5] = mask[8, 8] = True
    req, val = jp.array([[0.25, 0.25]]), jp.array([True])
    c, v = fps(mask, RES, req, val, k=5, suppression=False)
    np.testing.assert_array_equal(v, [True, True, True, False, False])
    np.testing.assert_allclose(c[0], [4.25, 4.25])  # farthest from the requester first
    np.testing.assert_allclose(c[3:], 0.0)
    c, v = fps(mask, RES, req, val, k=5, suppression=True)
    np.testing.assert_array_equal(v, [True, False, False, False, False])  # one sector only
    c, v = fps(mask, RES, req, val, k=5, suppression=True, relax=True)
    np.testing.assert_array_equal(v, [True, True, True, False, False])  # filled, never repeated
    assert len({tuple(x) for x in np.asarray(c[:3])}) == 3
    c, v = fps(np.zeros((10, 10), bool), RES, req, val, k=3)
    assert not np.asarray(v).any()


def test_fps_random_first_is_frontier():
    mask = np.zeros((10, 10), bool)
    mask[1, 3] = mask[7, 2] = mask[4, 9] = True
    req, val = jp.array([[2.5, 2.5]]), jp.array([True])
    first = jax.jit(lambda key: frontier.directional_fps(mask, RES, req, val, 2, key=key)[0][0])
    firsts = {tuple(np.asarray(first(jax.random.key(s)))) for s in range(12)}
    assert firsts <= {(1.75, 0.75), (1.25, 3.75), (4.75, 2.25)} and len(firsts) > 1


# --- cost and allocation ---------------------------------------------------------------------


def test_assignment_cost():
    c = frontier.assignment_cost(
        jp.array([[0.0, 0.0]]), jp.array([math.pi / 2]), jp.array([[0.0, 2.0], [-3.0, 0.0]]), 2.0
    )
    np.testing.assert_allclose(c, [[1.0, 1.5 + 2.0 * math.pi / 2]], rtol=1e-6)
    # Wrapping: heading just below +pi, goal bearing just above -pi: a tiny turn.
    c = frontier.assignment_cost(jp.array([[0.0, 0.0]]), jp.array([math.pi - 0.1]),
                                 jp.array([[-1.0, -0.1]]), 1.0)
    np.testing.assert_allclose(c, [[math.hypot(1.0, 0.1) + 2.0 * (0.1 + math.atan2(0.1, 1.0))]],
                               rtol=1e-5)


def half_known_belief():
    """10 m arena at 0.5 m: x < 5 m free, x >= 5 m unknown; the frontier is column 9 (x = 4.75)."""
    belief = np.full((20, 20), -1, np.int8)
    belief[:, :10] = 0
    return jp.asarray(belief)


@pytest.fixture(scope="module")
def alloc():
    return jax.jit(
        lambda b, xy, th, req, goal, lock: frontier.allocate(
            b, RES, xy, th, req, goal, lock, k=6, v_max=1.2
        )
    )


AGENTS = jp.array([[1.0, 2.0], [1.0, 5.0], [1.0, 8.0]])
HEADING = jp.zeros(3)
OLD = jp.array([[9.0, 9.0], [8.0, 8.0], [7.0, 7.0]])


def test_allocate_only_requesters(alloc):
    goals, got = alloc(half_known_belief(), AGENTS, HEADING, jp.array([True, False, False]), OLD,
                       jp.array([False, True, True]))
    np.testing.assert_array_equal(got, [True, False, False])
    np.testing.assert_array_equal(goals[1:], OLD[1:])
    assert float(goals[0, 0]) == 4.75  # on the frontier


def test_allocate_two_requesters_distinct(alloc):
    goals, got = alloc(half_known_belief(), AGENTS, HEADING, jp.array([True, False, True]), OLD,
                       jp.array([False, True, False]))
    np.testing.assert_array_equal(got, [True, False, True])
    assert float(jp.linalg.norm(goals[0] - goals[2])) > 1.0


def test_allocate_respects_locked_goal(alloc):
    # Agent 1 owns a goal on the frontier right in front of requester 0.
    locked_goal = jp.array([4.75, 2.25])
    old = OLD.at[1].set(locked_goal)
    req = jp.array([True, False, False])
    lock = jp.array([False, True, False])
    goals, got = alloc(half_known_belief(), AGENTS, HEADING, req, old, lock)
    assert bool(got[0]) and float(jp.linalg.norm(goals[0] - locked_goal)) >= 1.0
    np.testing.assert_array_equal(goals[1], locked_goal)
    # Without the lock the same requester would take a goal there, so the exclusion did the work.
    free, _ = alloc(half_known_belief(), AGENTS, HEADING, req, old, jp.array([False, False, False]))
    assert float(jp.linalg.norm(free[0] - locked_goal)) < 1.0


def test_allocate_batched_and_no_frontier():
    batched = jax.jit(jax.vmap(
        lambda b, req: frontier.allocate(b, RES, AGENTS, HEADING, req, OLD, ~req, k=4, v_max=1.2)
    ))
    beliefs = jp.stack([half_known_belief(), jp.zeros((20, 20), jp.int8)])
    req = jp.array([[True, True, True], [True, False, False]])
    goals, got = batched(beliefs, req)
    np.testing.assert_array_equal(got, [[True, True, True], [False, False, False]])
    assert len({tuple(g) for g in np.asarray(goals[0])}) == 3
    np.testing.assert_array_equal(goals[1], OLD)  # nothing to explore: goals unchanged


def test_separable_squared_distances_match_a_float32_reference():
    """`grid.sq_distance_to_centres` on a non-square grid: (n, H, W), cell (row, col) at centre
    ((col + 0.5) res, (row + 0.5) res), equal to dx * dx + dy * dy in numpy float32 (within 1 ulp:
    XLA may fuse a multiply-add) and to differencing the (H*W, 2) centre table."""
    from pgf_mjx.guidance.grid import sq_distance_to_centres

    h, w, res = 7, 11, 0.25
    xy = np.random.default_rng(3).uniform(-0.5, 3.5, (4, 2)).astype(np.float32)
    got = np.asarray(jax.jit(lambda p: sq_distance_to_centres(p, (h, w), res))(jp.asarray(xy)))
    assert got.shape == (4, h, w)
    cx = ((np.arange(w) + 0.5) * res).astype(np.float32)
    cy = ((np.arange(h) + 0.5) * res).astype(np.float32)
    dx = cx[None, None, :] - xy[:, 0, None, None]
    dy = cy[None, :, None] - xy[:, 1, None, None]
    np.testing.assert_allclose(got, dx * dx + dy * dy, rtol=2.5e-7, atol=0)
    table = jax.jit(lambda p: jp.sum((frontier.cell_centres(h, w, res)[None] - p[:, None]) ** 2, axis=-1))(xy)
    np.testing.assert_allclose(got.reshape(4, -1), np.asarray(table), rtol=2.5e-7, atol=0)
