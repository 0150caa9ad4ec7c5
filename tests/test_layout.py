"""Tests for pgf_mjx.sim.layout against brute-force geometry."""

from __future__ import annotations

import collections
import time

import numpy as np
import pytest

from pgf_mjx.sim import layout as lay

N_SEEDS = 200
N_CONFIGS = 4


def _gaps(layout: lay.Layout) -> np.ndarray:
    """(M, M) free gap between every pair, inf on the diagonal, by explicit loops."""
    m = layout.n_obstacles
    out = np.full((m, m), np.inf)
    for i in range(m):
        for j in range(m):
            if i != j:
                d = np.hypot(*(layout.centers[i] - layout.centers[j]))
                out[i, j] = d - layout.radii[i] - layout.radii[j]
    return out


def _brute_free_grid(layout: lay.Layout, clearance: float, resolution: float) -> np.ndarray:
    """Per-cell check over every obstacle, no windowing."""
    n = int(round(layout.arena_size / resolution))
    xs = (np.arange(n) + 0.5) * resolution
    free = np.ones((n, n), dtype=bool)
    for i, y in enumerate(xs):
        for j, x in enumerate(xs):
            if not (clearance <= x <= layout.arena_size - clearance):
                free[i, j] = False
            elif not (clearance <= y <= layout.arena_size - clearance):
                free[i, j] = False
            else:
                d = np.hypot(layout.centers[:, 0] - x, layout.centers[:, 1] - y) - layout.radii
                free[i, j] = bool(np.all(d >= clearance))
    return free


def _bfs_components(free: np.ndarray) -> int:
    """Number of 8-connected components by breadth-first search."""
    seen = np.zeros_like(free)
    n_components = 0
    for start in zip(*np.nonzero(free)):
        if seen[start]:
            continue
        n_components += 1
        seen[start] = True
        queue = collections.deque([start])
        while queue:
            i, j = queue.popleft()
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    a, b = i + di, j + dj
                    if 0 <= a < free.shape[0] and 0 <= b < free.shape[1]:
                        if free[a, b] and not seen[a, b]:
                            seen[a, b] = True
                            queue.append((a, b))
    return n_components


def _ring(n_discs: int, skip: int = 0) -> lay.Layout:
    """Discs of radius 0.6 on a circle of radius 2.5 around (5, 5), the first `skip` left out."""
    ang = 2 * np.pi * np.arange(n_discs) / n_discs
    centers = 5.0 + 2.5 * np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    return lay.Layout(10.0, centers[skip:], np.full(n_discs - skip, 0.6), seed=None)


def _check_spawns(layout: lay.Layout, spawns: np.ndarray, n_pursuers: int, clearance: float = 0.35,
                  min_separation: float = 1.0, min_evader_distance: float = 3.0) -> None:
    assert spawns.dtype == np.float32
    assert spawns.shape[1:] == (n_pursuers + 1, 2)
    free = lay.free_space_grid(layout, lay.ROBOT_RADIUS)
    length = layout.arena_size
    for config in spawns.astype(np.float64):
        for k, p in enumerate(config):
            assert clearance <= p[0] <= length - clearance and clearance <= p[1] <= length - clearance
            for c, r in zip(layout.centers, layout.radii):
                assert np.hypot(*(p - c)) - r >= clearance
            assert free[int(p[1] / 0.05), int(p[0] / 0.05)]
            for q in config[k + 1:]:
                assert np.hypot(*(p - q)) >= min_separation
        for p in config[:-1]:
            assert np.hypot(*(p - config[-1])) >= min_evader_distance


@pytest.fixture(scope="module", params=[lay.DENSE_15, lay.DENSE_20, lay.BOULDERS_15, lay.BOULDERS_20],
                ids=["dense15", "dense20", "boulders15", "boulders20"])
def dense_layouts(request) -> tuple[lay.LayoutSpec, list[lay.Layout]]:
    spec = request.param
    return spec, [lay.generate_layout(spec, seed) for seed in range(N_SEEDS)]


def test_dense_layouts_geometry(dense_layouts):
    spec, layouts = dense_layouts
    r_min, r_max = spec.radius_range
    length = spec.arena_size
    for layout in layouts:
        assert layout.centers.shape == (spec.n_obstacles, 2)
        assert layout.radii.shape == (spec.n_obstacles,)
        assert layout.arena_size == length
        assert np.all((layout.radii >= r_min) & (layout.radii <= r_max))
        for (x, y), r in zip(layout.centers, layout.radii):
            assert min(x - r, length - x - r, y - r, length - y - r) >= spec.min_gap
        assert _gaps(layout).min() >= spec.min_gap


def test_dense_layouts_connected_and_spawnable(dense_layouts):
    spec, layouts = dense_layouts
    for layout in layouts:
        assert lay.is_connected(layout)
        _check_spawns(layout, lay.sample_spawns(layout, 3, N_CONFIGS, seed=layout.seed), 3)


def test_dense_layouts_use_the_range(dense_layouts):
    # Guards against a sampler that only ever accepts small radii or clusters in one corner.
    spec, layouts = dense_layouts
    radii = np.concatenate([la.radii for la in layouts])
    centers = np.concatenate([la.centers for la in layouts])
    r_min, r_max = spec.radius_range
    span = r_max - r_min  # dense: max > 0.75, min < 0.35, mean within 0.02 of 0.55
    assert radii.max() > r_max - 0.1 * span and radii.min() < r_min + 0.1 * span
    assert abs(radii.mean() - (r_min + r_max) / 2) < 0.04 * span
    assert abs(centers.mean() - spec.arena_size / 2) < 0.2


def test_free_space_grid_matches_brute_force():
    layouts = [lay.training_layout(), _ring(12), lay.generate_layout(lay.DENSE_15, 3)]
    for layout in layouts:
        for clearance in (0.0, 0.25, 0.5):
            fast = lay.free_space_grid(layout, clearance, resolution=0.1)
            np.testing.assert_array_equal(fast, _brute_free_grid(layout, clearance, 0.1))


def test_empty_arena_free_fraction():
    for length, clearance, res in [(10.0, 0.25, 0.05), (15.0, 0.35, 0.05), (7.3, 0.4, 0.1)]:
        empty = lay.Layout(length, np.zeros((0, 2)), np.zeros(0), seed=None)
        free = lay.free_space_grid(empty, clearance, res)
        assert free.shape == (int(np.ceil(length / res - 1e-9)),) * 2
        expected_side = (length - 2 * clearance) / res
        assert abs(np.sqrt(free.sum()) - expected_side) <= 1.0
        assert abs(free.mean() - (length - 2 * clearance) ** 2 / length**2) <= 4 * res / length
        assert lay.is_connected(empty, clearance, res)


def test_ring_is_disconnected_and_open_ring_connected():
    closed, opened = _ring(12), _ring(12, skip=1)
    assert not lay.is_connected(closed)
    assert lay.is_connected(opened)
    for layout, expected in [(closed, 2), (opened, 1)]:
        assert _bfs_components(lay.free_space_grid(layout, resolution=0.1)) == expected
        assert lay.is_connected(layout, resolution=0.1) == (expected == 1)


def test_spawns_avoid_enclosed_pocket():
    closed = _ring(12)
    spawns = lay.sample_spawns(closed, 3, 32, seed=0)
    _check_spawns(closed, spawns, 3)
    # the pocket inside the ring is the smaller component; nobody may start there
    assert np.all(np.hypot(spawns[..., 0] - 5.0, spawns[..., 1] - 5.0) > 2.5)


def test_training_layout():
    train = lay.training_layout()
    assert train.arena_size == 10.0 and train.n_obstacles == 4 and train.seed is None
    assert lay.is_connected(train)
    assert _gaps(train).min() >= 0.6
    for (x, y), r in zip(train.centers, train.radii):
        assert min(x - r, 10 - x - r, y - r, 10 - y - r) >= 0.6
    # the middle is open
    assert np.min(np.hypot(*(train.centers - 5.0).T) - train.radii) > 1.5
    _check_spawns(train, lay.sample_spawns(train, 3, 64, seed=0), 3)


def test_determinism():
    a, b = lay.generate_layout(lay.DENSE_20, 11), lay.generate_layout(lay.DENSE_20, 11)
    np.testing.assert_array_equal(a.centers, b.centers)
    np.testing.assert_array_equal(a.radii, b.radii)
    c = lay.generate_layout(lay.DENSE_20, 12)
    assert not np.allclose(a.centers, c.centers)
    s1 = lay.sample_spawns(a, 3, 8, seed=5)
    np.testing.assert_array_equal(s1, lay.sample_spawns(a, 3, 8, seed=5))
    assert not np.allclose(s1, lay.sample_spawns(a, 3, 8, seed=6))
    # configurations within one draw differ from each other
    assert len({cfg.tobytes() for cfg in s1}) == len(s1)


def test_layout_arrays_read_only():
    layout = lay.generate_layout(lay.DENSE_15, 0)
    with pytest.raises(ValueError):
        layout.centers[0, 0] = 1.0


def _raises_promptly(match: str, fn, *args, **kwargs) -> None:
    start = time.perf_counter()
    with pytest.raises(ValueError, match=match):
        fn(*args, **kwargs)
    assert time.perf_counter() - start < 5.0


def test_impossible_requests_raise_promptly():
    _raises_promptly("cannot place 200 obstacles: at most", lay.generate_layout, lay.LayoutSpec(5.0, 200), 0)
    _raises_promptly("could place only", lay.generate_layout, lay.LayoutSpec(10.0, 60), 0)
    _raises_promptly("needs an arena of at least", lay.generate_layout, lay.LayoutSpec(2.0, 1), 0)
    tiny = lay.Layout(2.0, np.zeros((0, 2)), np.zeros(0), seed=None)
    _raises_promptly("min_evader_distance 3.0 exceeds", lay.sample_spawns, tiny, 3, 1, 0)
    # 4 robots 1.0 apart fit in the 1.3 m free square (its corners); 1.5 apart they cannot
    assert lay.sample_spawns(tiny, 3, 2, 0, min_separation=1.0, min_evader_distance=1.0).shape == (2, 4, 2)
    _raises_promptly("at most 3 robots with min_separation", lay.sample_spawns, tiny, 3, 1, 0,
                     min_separation=1.5, min_evader_distance=1.5)
    crowded = lay.generate_layout(lay.DENSE_15, 0)
    _raises_promptly("could sample only 0 of", lay.sample_spawns, crowded, 40, 1, 0,
                     min_separation=2.5, min_evader_distance=2.5)
    _raises_promptly("clearance", lay.sample_spawns, crowded, 3, 1, 0, clearance=0.1)
    _raises_promptly("no free space", lay.sample_spawns,
                     lay.Layout(3.0, [[1.5, 1.5]], [1.6], seed=None), 1, 1, 0, min_evader_distance=0.5)
    _raises_promptly("supported sizes: 15, 20", lay.dense_spec, 12.0)
    _raises_promptly("share arena_size", lay.make_bank,
                     [lay.training_layout(), lay.generate_layout(lay.DENSE_15, 0)], 3, 2)
    _raises_promptly("raise max_obstacles", lay.make_bank, [lay.training_layout()], 3, 2, max_obstacles=3)
    _raises_promptly("seed must be", lay.generate_layout, lay.DENSE_15, -1)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(min_gap=0.5), "must exceed 2 \\* robot_radius"),
        (dict(min_gap=0.4), "increase min_gap"),
        (dict(radius_range=(0.0, 0.5)), "0 < r_min <= r_max"),
        (dict(radius_range=(0.8, 0.3)), "0 < r_min <= r_max"),
        (dict(arena_size=0.0), "arena_size must be > 0"),
        (dict(n_obstacles=-1), "n_obstacles must be"),
    ],
)
def test_spec_validation(kwargs, match):
    base = dict(arena_size=15.0, n_obstacles=20)
    with pytest.raises(ValueError, match=match):
        lay.LayoutSpec(**{**base, **kwargs})


def test_packing_bound_is_not_too_strict():
    # A 7 x 7 square grid of r = 0.3 discs at pitch 1.2 is a valid 49-obstacle layout of this spec,
    # so the quick bound must let it through (rejection sampling may still fail, with its own message).
    spec = lay.LayoutSpec(10.0, 49, radius_range=(0.3, 0.3), min_gap=0.6)
    xs = 0.9 + 1.2 * np.arange(7)
    grid = lay.Layout(10.0, np.stack(np.meshgrid(xs, xs), -1).reshape(-1, 2), np.full(49, 0.3), None)
    assert _gaps(grid).min() >= 0.6 - 1e-9 and grid.centers.max() + 0.3 <= 10 - 0.6 + 1e-9
    try:
        lay.generate_layout(spec, 0, max_tries=200)
    except ValueError as err:
        assert "could place only" in str(err)


def test_dense_spec():
    assert lay.dense_spec(15) is lay.DENSE_15 and lay.dense_spec(20.0) is lay.DENSE_20
    assert (lay.DENSE_15.n_obstacles, lay.DENSE_20.n_obstacles) == (20, 36)


def test_family_spec_and_boulder_eval_layouts():
    assert lay.family_spec(15) is lay.DENSE_15 and lay.family_spec(20, "boulders") is lay.BOULDERS_20
    assert (lay.BOULDERS_15.n_obstacles, lay.BOULDERS_20.n_obstacles) == (8, 14)
    assert lay.BOULDERS_20.radius_range == (1.0, 2.0) and lay.BOULDERS_20.min_gap == lay.DENSE_20.min_gap
    with pytest.raises(ValueError, match="families: dense, boulders"):
        lay.family_spec(15, "maze")
    with pytest.raises(ValueError, match="no boulders layout spec for arena_size=10"):
        lay.family_spec(10, "boulders")
    # same seeds, other obstacles: the family is part of what an evaluation layout is
    boulders, dense = lay.eval_layouts(20.0, 2, "boulders"), lay.eval_layouts(20.0, 2)
    assert [la.seed for la in boulders] == [la.seed for la in dense] == [lay.EVAL_SEED_OFFSET + i for i in range(2)]
    ref = lay.generate_layout(lay.BOULDERS_20, lay.EVAL_SEED_OFFSET + 1)
    np.testing.assert_array_equal(boulders[1].centers, ref.centers)
    assert boulders[0].n_obstacles == 14 and dense[0].n_obstacles == 36
    # about a quarter of the floor (expected 26%) against dense's 9%
    cover = lambda las: np.mean([np.pi * np.sum(la.radii ** 2) / la.arena_size ** 2 for la in las])  # noqa: E731
    assert 0.18 < cover(boulders) < 0.34 and 0.06 < cover(dense) < 0.12


def test_make_bank_padding_and_round_trip():
    layouts = [lay.generate_layout(lay.DENSE_15, s) for s in range(3)]
    layouts.append(lay.Layout(15.0, [[4.0, 4.0], [10.0, 9.0]], [0.5, 0.7], seed=99))
    bank = lay.make_bank(layouts, n_pursuers=3, n_configs=5, max_obstacles=24, spawn_seed=7)
    assert len(bank) == 4 and bank.max_obstacles == 24 and bank.arena_size == 15.0
    assert bank.centers.shape == (4, 24, 2) and bank.centers.dtype == np.float32
    assert bank.radii.shape == (4, 24) and bank.radii.dtype == np.float32
    assert bank.spawns.shape == (4, 5, 4, 2) and bank.spawns.dtype == np.float32
    assert bank.n_obstacles.dtype == np.int32 and bank.n_obstacles.tolist() == [20, 20, 20, 2]
    assert bank.seeds == (0, 1, 2, 99)
    for i, original in enumerate(layouts):
        n = original.n_obstacles
        parked_c, parked_r = bank.centers[i, n:].astype(np.float64), bank.radii[i, n:]
        np.testing.assert_array_equal(parked_r, np.float32(0.1))
        # parked far outside the arena and clear of each other
        assert np.all((parked_c[:, 1] < -50) | (parked_c[:, 0] < -50))
        for a in range(len(parked_c)):
            for b in range(a + 1, len(parked_c)):
                assert np.hypot(*(parked_c[a] - parked_c[b])) > parked_r[a] + parked_r[b]
        back = bank.layout(i)
        assert back.seed == original.seed and back.arena_size == original.arena_size
        np.testing.assert_allclose(back.centers, original.centers, rtol=0, atol=1e-5)
        np.testing.assert_allclose(back.radii, original.radii, rtol=0, atol=1e-6)
        np.testing.assert_array_equal(bank.spawns[i], lay.sample_spawns(original, 3, 5, seed=7 + i))
        _check_spawns(original, bank.spawns[i], 3)
    # parked slot j sits at the same place in every layout
    np.testing.assert_array_equal(bank.centers[0, 20:], bank.centers[3, 20:])
    np.testing.assert_allclose(bank.centers[3, 5], [lay.PARK_XY[0] + 10.0, lay.PARK_XY[1]])


def test_make_bank_default_max_obstacles():
    bank = lay.make_bank([lay.training_layout()], n_pursuers=2, n_configs=3)
    assert bank.max_obstacles == 4 and bank.centers.shape == (1, 4, 2)
    assert bank.spawns.shape == (1, 3, 3, 2) and bank.seeds == (None,)


def test_eval_layouts():
    layouts = lay.eval_layouts(15.0, 3)
    assert [la.seed for la in layouts] == [lay.EVAL_SEED_OFFSET + i for i in range(3)]
    assert all(la.seed >= lay.EVAL_SEED_OFFSET for la in layouts)
    ref = lay.generate_layout(lay.DENSE_15, lay.EVAL_SEED_OFFSET + 1)
    np.testing.assert_array_equal(layouts[1].centers, ref.centers)
    assert all(la.seed >= lay.EVAL_SEED_OFFSET for la in lay.eval_layouts(20, 2))
