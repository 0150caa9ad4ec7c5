"""Procedural 2-D arena layouts: a square walled arena with vertical circular obstacles.

Coordinates are metres; the arena is the square [0, L] x [0, L] and the walls' inner faces lie on
x = 0, x = L, y = 0 and y = L. Everything here is NumPy/SciPy and runs outside jit; `make_bank` pads
a list of layouts to a fixed obstacle count so the MJX model keeps one shape across layouts.

Seeds: evaluation layouts use seeds `EVAL_SEED_OFFSET + i` (`eval_layouts`). Training and development
code must only use seeds below `EVAL_SEED_OFFSET`, so evaluation layouts are never seen in training.

"Dense" (`DENSE_15`, `DENSE_20`) is the project's choice, the paper gives no numbers: 20 obstacles on
15 x 15 m and 36 on 20 x 20 m, radii uniform in [0.3, 0.8] m, a free gap of at least 0.6 m between
any two obstacles and between any obstacle and a wall, free space connected for a 0.25 m robot.
Dense is the family of Table I and of every committed policy's training.

"Boulders" (`BOULDERS_15`, `BOULDERS_20`, a second family, not Table I): fewer, larger obstacles,
8 on 15 x 15 m and 14 on 20 x 20 m, radii uniform in [1.0, 2.0] m, the same gap rule; about a
quarter of the floor (26% expected) against dense's 9%. Behind a boulder the straight line to a goal stays blocked for metres,
so it separates A* guidance from straight-line guidance more often than the dense maps do.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Sequence

import numpy as np
from scipy import ndimage

ROBOT_RADIUS = 0.25
# Evaluation seeds are EVAL_SEED_OFFSET + i; training/dev seeds must stay below it.
EVAL_SEED_OFFSET = 1_000_000
# Unused bank slots sit at PARK_XY + (2 i, 0), far outside the arena (the physics also sinks them
# below the floor).
PARK_XY = (-100.0, -100.0)
PARK_RADIUS = 0.1

# Whole-layout attempts (fresh derived rng stream each) before generate_layout gives up.
_LAYOUT_ATTEMPTS = 8
# Candidate centres drawn per vectorised rejection step.
_CHUNK = 128
# Spawn sampling: candidates per robot draw, and restarts per configuration.
_SPAWN_BATCH = 256
_SPAWN_RESTARTS = 100
_GRID_RESOLUTION = 0.05
# 8-connectivity: diagonal neighbours count as connected.
_EIGHT = np.ones((3, 3), dtype=bool)


@dataclasses.dataclass(frozen=True)
class LayoutSpec:
    """Parameters of a random obstacle layout.

    Attributes:
        arena_size: side L of the square arena, metres.
        n_obstacles: exact number of circular obstacles.
        radius_range: (r_min, r_max); radii are uniform in it.
        min_gap: least free gap between two obstacles and between an obstacle and a wall. It must
            exceed 2 * robot_radius, which is what guarantees connected free space.
        robot_radius: radius of the robots the free space must be connected for.
    """

    arena_size: float
    n_obstacles: int
    radius_range: tuple[float, float] = (0.3, 0.8)
    min_gap: float = 0.6
    robot_radius: float = ROBOT_RADIUS

    def __post_init__(self) -> None:
        if not self.arena_size > 0:
            raise ValueError(f"arena_size must be > 0, got {self.arena_size}")
        if int(self.n_obstacles) != self.n_obstacles or self.n_obstacles < 0:
            raise ValueError(f"n_obstacles must be an integer >= 0, got {self.n_obstacles}")
        if len(self.radius_range) != 2:
            raise ValueError(f"radius_range must be (r_min, r_max), got {self.radius_range}")
        r_min, r_max = self.radius_range
        if not 0 < r_min <= r_max:
            raise ValueError(f"radius_range must satisfy 0 < r_min <= r_max, got {self.radius_range}")
        if not self.robot_radius > 0:
            raise ValueError(f"robot_radius must be > 0, got {self.robot_radius}")
        if not self.min_gap >= 0:
            raise ValueError(f"min_gap must be >= 0, got {self.min_gap}")
        if not self.min_gap > 2 * self.robot_radius:
            raise ValueError(
                f"min_gap ({self.min_gap}) must exceed 2 * robot_radius ({2 * self.robot_radius}) "
                "so a robot fits through every gap and free space is connected; increase min_gap "
                "or decrease robot_radius"
            )


DENSE_15 = LayoutSpec(15.0, 20)
DENSE_20 = LayoutSpec(20.0, 36)
BOULDERS_15 = LayoutSpec(15.0, 8, radius_range=(1.0, 2.0))
BOULDERS_20 = LayoutSpec(20.0, 14, radius_range=(1.0, 2.0))
FAMILIES: dict[str, dict[float, LayoutSpec]] = {
    "dense": {15.0: DENSE_15, 20.0: DENSE_20},
    "boulders": {15.0: BOULDERS_15, 20.0: BOULDERS_20},
}


def family_spec(arena_size: float, family: str = "dense") -> LayoutSpec:
    """The layout spec of a family ("dense" or "boulders") for an arena size (15 or 20 m)."""
    specs = FAMILIES.get(family)
    if specs is None:
        raise ValueError(f"unknown layout family {family!r}; families: {', '.join(FAMILIES)}")
    spec = specs.get(float(arena_size))
    if spec is None:
        sizes = ", ".join(f"{s:g}" for s in specs)
        raise ValueError(f"no {family} layout spec for arena_size={arena_size}; supported sizes: {sizes}")
    return spec


def dense_spec(arena_size: float) -> LayoutSpec:
    """The project's dense evaluation spec for an arena size (15 or 20 m)."""
    return family_spec(arena_size, "dense")


@dataclasses.dataclass(frozen=True, eq=False)
class Layout:
    """One arena layout. Arrays are stored as read-only float64 copies.

    Attributes:
        arena_size: side L of the square arena, metres.
        centers: (M, 2) obstacle centres.
        radii: (M,) obstacle radii.
        seed: generating seed; None for the hand-placed training layout.
    """

    arena_size: float
    centers: np.ndarray
    radii: np.ndarray
    seed: int | None

    def __post_init__(self) -> None:
        centers = np.array(self.centers, dtype=np.float64).reshape(-1, 2)
        radii = np.array(self.radii, dtype=np.float64).reshape(-1)
        if not self.arena_size > 0:
            raise ValueError(f"arena_size must be > 0, got {self.arena_size}")
        if centers.shape[0] != radii.shape[0]:
            raise ValueError(f"{centers.shape[0]} centres but {radii.shape[0]} radii")
        if not (np.all(np.isfinite(centers)) and np.all(radii > 0) and np.all(np.isfinite(radii))):
            raise ValueError("obstacle centres must be finite and radii finite and > 0")
        centers.setflags(write=False)
        radii.setflags(write=False)
        object.__setattr__(self, "arena_size", float(self.arena_size))
        object.__setattr__(self, "centers", centers)
        object.__setattr__(self, "radii", radii)

    @property
    def n_obstacles(self) -> int:
        return int(self.radii.shape[0])


def training_layout() -> Layout:
    """The fixed sparse 10 x 10 m training map.

    Four obstacles of radius 0.7 m centred at (3, 3), (7, 3), (3, 7) and (7, 7): 2.6 m lanes between
    obstacles, 2.3 m corridors along the walls, and an open middle (the centre (5, 5) is 2.13 m from
    every obstacle surface). It also satisfies the dense specs' 0.6 m gap rule.
    """
    centers = np.array([[3.0, 3.0], [7.0, 3.0], [3.0, 7.0], [7.0, 7.0]])
    radii = np.full(4, 0.7)
    return Layout(10.0, centers, radii, seed=None)


def check_dev_seeds(first: int, n: int, key: str = "layout_seed") -> None:
    """A bank of dev seeds first..first+n-1 must stay below the evaluation seeds: a clear error
    naming `key` (the config field that set `first`) otherwise."""
    if isinstance(first, bool) or not isinstance(first, numbers.Integral) or not 0 <= first <= EVAL_SEED_OFFSET - n:
        raise ValueError(
            f"{key} must be an integer in [0, {EVAL_SEED_OFFSET - n}] so the dev seeds {key}..{key}+{n - 1} "
            f"stay below the evaluation seeds ({EVAL_SEED_OFFSET}), got {first!r}"
        )


def _check_seed(seed: int) -> int:
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    return int(seed)


def _derived_rng(seed: int, attempt: int) -> np.random.Generator:
    # Attempt 0 is the plain seed; later attempts use a spawn_key so they can never collide with
    # the stream of some other integer seed.
    if attempt == 0:
        return np.random.default_rng(seed)
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(attempt,)))


def _oler_bound(side: float, min_distance: float) -> float:
    """Upper bound on the points with pairwise distance >= min_distance in a square of this side.

    Oler's inequality (1961) for a convex set K: N <= (2/sqrt 3) A/d^2 + P/(2d) + 1.
    """
    if side < 0:
        return 0
    if min_distance <= 0:
        return math.inf
    d = min_distance
    return float(math.floor(2 / math.sqrt(3) * side**2 / d**2 + 4 * side / (2 * d) + 1 + 1e-9))


def _check_placeable(spec: LayoutSpec) -> None:
    """Raise at once when no draw of radii could ever be placed."""
    length, n, gap = spec.arena_size, spec.n_obstacles, spec.min_gap
    r_min, r_max = spec.radius_range
    if n == 0:
        return
    if 2 * (r_max + gap) > length:
        raise ValueError(
            f"an obstacle of radius {r_max} with min_gap {gap} to both walls needs an arena of at "
            f"least {2 * (r_max + gap):g} m, got {length:g} m; use smaller radii or min_gap, or a "
            "larger arena"
        )
    # Even if every radius were r_min, centres lie in a square of side L - 2 (r_min + gap) with
    # pairwise distance >= 2 r_min + gap.
    n_max = _oler_bound(length - 2 * (r_min + gap), 2 * r_min + gap)
    if n > n_max:
        raise ValueError(
            f"cannot place {n} obstacles: at most {n_max:g} fit in a {length:g} m arena even at "
            f"radius {r_min} with min_gap {gap} (packing bound); use fewer obstacles, a smaller "
            "min_gap or radii, or a larger arena"
        )


def _place_obstacles(
    spec: LayoutSpec, rng: np.random.Generator, max_tries: int
) -> tuple[np.ndarray, np.ndarray]:
    """Sequential rejection sampling; returns the (k, 2) centres and (k,) radii placed, k <= n."""
    length, n, gap = spec.arena_size, spec.n_obstacles, spec.min_gap
    # Radii are fixed before placement so a large radius is never rejected in favour of a small
    # one: the radii stay i.i.d. uniform.
    radii = rng.uniform(*spec.radius_range, size=n)
    centers = np.empty((n, 2))
    for k in range(n):
        r = radii[k]
        tries = 0
        placed = False
        while tries < max_tries and not placed:
            m = min(_CHUNK, max_tries - tries)
            tries += m
            cand = rng.uniform(r + gap, length - r - gap, size=(m, 2))
            dist = np.linalg.norm(cand[:, None, :] - centers[None, :k], axis=-1)
            ok = np.all(dist - radii[:k] - r >= gap, axis=1)
            hits = np.flatnonzero(ok)
            if hits.size:
                centers[k] = cand[hits[0]]
                placed = True
        if not placed:
            return centers[:k], radii[:k]
    return centers, radii


def generate_layout(spec: LayoutSpec, seed: int, max_tries: int = 2000) -> Layout:
    """Random layout with exactly `spec.n_obstacles` obstacles and connected free space.

    Radii are uniform in `spec.radius_range`; centres are uniform subject to a free gap of at least
    `spec.min_gap` to every wall and every earlier obstacle. Deterministic in `seed`.

    Args:
        spec: what to generate.
        seed: integer >= 0 (training seeds < EVAL_SEED_OFFSET).
        max_tries: candidate centres drawn per obstacle before the attempt is abandoned.

    Returns:
        The layout, with `seed` recorded.

    Raises:
        ValueError: the obstacles cannot be placed (a packing bound or bounded rejection sampling
            says so), or no attempt gave connected free space.
    """
    seed = _check_seed(seed)
    if max_tries < 1:
        raise ValueError(f"max_tries must be >= 1, got {max_tries}")
    _check_placeable(spec)
    most_placed = 0
    n_disconnected = 0
    for attempt in range(_LAYOUT_ATTEMPTS):
        centers, radii = _place_obstacles(spec, _derived_rng(seed, attempt), max_tries)
        most_placed = max(most_placed, len(radii))
        if len(radii) < spec.n_obstacles:
            continue
        layout = Layout(spec.arena_size, centers, radii, seed)
        if is_connected(layout, clearance=spec.robot_radius):
            return layout
        n_disconnected += 1
    if n_disconnected == 0:
        raise ValueError(
            f"could place only {most_placed} of {spec.n_obstacles} obstacles in a "
            f"{spec.arena_size:g} m arena with min_gap {spec.min_gap} and radii {spec.radius_range} "
            f"({_LAYOUT_ATTEMPTS} attempts, max_tries={max_tries} per obstacle); use fewer "
            "obstacles, a smaller min_gap or radii, or a larger arena"
        )
    raise ValueError(
        f"no layout with connected free space for robot radius {spec.robot_radius} in "
        f"{_LAYOUT_ATTEMPTS} attempts; increase min_gap or use fewer obstacles"
    )


def _cell_centres(arena_size: float, resolution: float) -> np.ndarray:
    """(n,) centres of the grid cells along one axis; cell j spans [j h, (j + 1) h]."""
    # The small slack keeps L / h = 299.99999... from adding a cell.
    n = int(math.ceil(arena_size / resolution - 1e-9))
    return (np.arange(n) + 0.5) * resolution


def free_space_grid(
    layout: Layout, clearance: float = ROBOT_RADIUS, resolution: float = _GRID_RESOLUTION
) -> np.ndarray:
    """Cells whose centre admits a disc of radius `clearance` (touching allowed).

    Args:
        layout: the arena.
        clearance: disc radius, metres.
        resolution: cell side h, metres.

    Returns:
        (H, W) bool, H = W = ceil(L / h); entry [i, j] is the cell centred at
        x = (j + 0.5) h, y = (i + 0.5) h.
    """
    if not resolution > 0:
        raise ValueError(f"resolution must be > 0, got {resolution}")
    if not clearance >= 0:
        raise ValueError(f"clearance must be >= 0, got {clearance}")
    length = layout.arena_size
    xs = _cell_centres(length, resolution)
    inside = (xs >= clearance) & (xs <= length - clearance)
    free = inside[:, None] & inside[None, :]
    # Each obstacle only touches the cells of its bounding box, so work on that window alone.
    for (cx, cy), r in zip(layout.centers, layout.radii):
        reach = r + clearance
        j0, j1 = np.searchsorted(xs, [cx - reach, cx + reach], side="left")
        i0, i1 = np.searchsorted(xs, [cy - reach, cy + reach], side="left")
        if j0 >= j1 or i0 >= i1:
            continue
        dx = xs[j0:j1] - cx
        dy = xs[i0:i1] - cy
        blocked = dy[:, None] ** 2 + dx[None, :] ** 2 < reach**2
        free[i0:i1, j0:j1] &= ~blocked
    return free


def is_connected(
    layout: Layout, clearance: float = ROBOT_RADIUS, resolution: float = _GRID_RESOLUTION
) -> bool:
    """True iff the free cells of `free_space_grid` form exactly one 8-connected component."""
    _, n_components = ndimage.label(free_space_grid(layout, clearance, resolution), structure=_EIGHT)
    return n_components == 1


def _largest_component(layout: Layout) -> np.ndarray:
    """(H, W) bool mask of the largest free component for a robot of ROBOT_RADIUS."""
    labels, n_components = ndimage.label(free_space_grid(layout, ROBOT_RADIUS), structure=_EIGHT)
    if n_components == 0:
        raise ValueError(
            f"no free space for a robot of radius {ROBOT_RADIUS} in this {layout.arena_size:g} m "
            "layout; use fewer or smaller obstacles or a larger arena"
        )
    sizes = np.bincount(labels.ravel())[1:]
    return labels == 1 + int(np.argmax(sizes))


def _spawn_candidates(
    layout: Layout, rng: np.random.Generator, clearance: float, component: np.ndarray
) -> np.ndarray:
    """(k, 2) uniform points with `clearance` to walls and obstacles, inside `component`."""
    length = layout.arena_size
    # Rounded to float32 before checking, so the float32 spawns we return satisfy every check.
    pts = rng.uniform(clearance, length - clearance, size=(_SPAWN_BATCH, 2))
    pts = pts.astype(np.float32).astype(np.float64)
    ok = np.all((pts >= clearance) & (pts <= length - clearance), axis=1)
    if layout.n_obstacles:
        dist = np.linalg.norm(pts[:, None, :] - layout.centers[None], axis=-1)
        ok &= np.all(dist - layout.radii >= clearance, axis=1)
    cells = np.clip((pts / _GRID_RESOLUTION).astype(np.int64), 0, component.shape[0] - 1)
    ok &= component[cells[:, 1], cells[:, 0]]
    return pts[ok]


def _sample_config(
    layout: Layout,
    rng: np.random.Generator,
    n_pursuers: int,
    min_separation: float,
    evader_distance: float,
    clearance: float,
    component: np.ndarray,
) -> np.ndarray | None:
    """One (n_pursuers + 1, 2) configuration (evader last), or None if a draw ran dry."""
    evader = _spawn_candidates(layout, rng, clearance, component)
    if evader.size == 0:
        return None
    placed = [evader[0]]
    for _ in range(n_pursuers):
        cand = _spawn_candidates(layout, rng, clearance, component)
        ok = np.linalg.norm(cand - placed[0], axis=1) >= evader_distance
        if len(placed) > 1:
            dist = np.linalg.norm(cand[:, None, :] - np.asarray(placed[1:])[None], axis=-1)
            ok &= np.all(dist >= min_separation, axis=1)
        hits = np.flatnonzero(ok)
        if hits.size == 0:
            return None
        placed.append(cand[hits[0]])
    return np.asarray(placed[1:] + placed[:1])


def sample_spawns(
    layout: Layout,
    n_pursuers: int,
    n_configs: int,
    seed: int,
    min_separation: float = 1.0,
    min_evader_distance: float = 3.0,
    clearance: float = 0.35,
) -> np.ndarray:
    """Random start positions for pursuers and evader. Deterministic in `seed`.

    Every position keeps `clearance` from walls and obstacle surfaces and lies in the free
    component of the layout (the largest one, should a hand-made layout have several).

    Args:
        layout: the arena.
        n_pursuers: pursuers per configuration (>= 1).
        n_configs: configurations to draw (>= 1).
        seed: integer >= 0.
        min_separation: least distance between any two robots.
        min_evader_distance: least distance from the evader to every pursuer.
        clearance: least distance to walls and obstacle surfaces (>= ROBOT_RADIUS).

    Returns:
        (n_configs, n_pursuers + 1, 2) float32; rows 0..n_pursuers-1 pursuers, last row the evader.

    Raises:
        ValueError: the request is impossible (checked by bounds first, then by bounded attempts).
    """
    rng = np.random.default_rng(_check_seed(seed))
    if n_pursuers < 1 or n_configs < 1:
        raise ValueError(f"need n_pursuers >= 1 and n_configs >= 1, got {n_pursuers}, {n_configs}")
    if min_separation < 0 or min_evader_distance < 0:
        raise ValueError("min_separation and min_evader_distance must be >= 0")
    if clearance < ROBOT_RADIUS:
        raise ValueError(
            f"clearance ({clearance}) must be >= ROBOT_RADIUS ({ROBOT_RADIUS}) or robots would "
            "spawn overlapping walls or obstacles"
        )
    length = layout.arena_size
    side = length - 2 * clearance
    if side < 0:
        raise ValueError(
            f"a {length:g} m arena leaves no room for a robot with clearance {clearance}; use a "
            "larger arena or a smaller clearance"
        )
    if min_evader_distance > side * math.sqrt(2):
        raise ValueError(
            f"min_evader_distance {min_evader_distance} exceeds the largest distance between two "
            f"spawn points ({side * math.sqrt(2):.2f} m) in a {length:g} m arena; use a larger "
            "arena or a smaller min_evader_distance"
        )
    n_max = _oler_bound(side, min_separation)
    if n_pursuers + 1 > n_max:
        raise ValueError(
            f"at most {n_max:g} robots with min_separation {min_separation} fit in a {length:g} m "
            f"arena, asked for {n_pursuers + 1}; use fewer robots, a smaller min_separation or a "
            "larger arena"
        )
    component = _largest_component(layout)
    evader_distance = max(min_separation, min_evader_distance)
    out = np.empty((n_configs, n_pursuers + 1, 2), dtype=np.float32)
    for i in range(n_configs):
        for _ in range(_SPAWN_RESTARTS):
            config = _sample_config(
                layout, rng, n_pursuers, min_separation, evader_distance, clearance, component
            )
            if config is not None:
                out[i] = config
                break
        else:
            raise ValueError(
                f"could sample only {i} of {n_configs} spawn configurations ({_SPAWN_RESTARTS} "
                f"restarts each) for {n_pursuers} pursuers + 1 evader in this {length:g} m layout; "
                "use fewer robots, smaller min_separation / min_evader_distance / clearance, or a "
                "larger or emptier arena"
            )
    return out


@dataclasses.dataclass(frozen=True, eq=False)
class LayoutBank:
    """Layouts padded to a fixed obstacle count, with spawn configurations, for batched simulation.

    Attributes:
        arena_size: side L shared by every layout.
        max_obstacles: padded obstacle count M.
        centers: (B, M, 2) float32; unused slot j sits at PARK_XY + (2 j, 0).
        radii: (B, M) float32; unused slots have radius PARK_RADIUS (0.1).
        n_obstacles: (B,) int32 real obstacles per layout (slots 0..n-1).
        spawns: (B, n_configs, n_pursuers + 1, 2) float32, evader last.
        seeds: (B,) tuple of layout seeds (None for the training layout).
    """

    arena_size: float
    max_obstacles: int
    centers: np.ndarray
    radii: np.ndarray
    n_obstacles: np.ndarray
    spawns: np.ndarray
    seeds: tuple

    def layout(self, i: int) -> Layout:
        """Un-padded layout i (float32 values widened back to float64)."""
        n = int(self.n_obstacles[i])
        return Layout(self.arena_size, self.centers[i, :n], self.radii[i, :n], self.seeds[i])

    def __len__(self) -> int:
        return int(self.n_obstacles.shape[0])


def make_bank(
    layouts: Sequence[Layout],
    n_pursuers: int,
    n_configs: int = 64,
    max_obstacles: int | None = None,
    spawn_seed: int = 0,
) -> LayoutBank:
    """Pad layouts to `max_obstacles` slots and draw spawn configurations for each.

    Layout i's spawns are `sample_spawns(layouts[i], n_pursuers, n_configs, spawn_seed + i)` with
    the default distances.

    Args:
        layouts: B >= 1 layouts sharing one arena_size.
        n_pursuers: pursuers per spawn configuration.
        n_configs: spawn configurations per layout.
        max_obstacles: slot count M; defaults to the largest obstacle count.
        spawn_seed: base seed of the spawn draws.

    Returns:
        The bank.
    """
    if len(layouts) == 0:
        raise ValueError("make_bank needs at least one layout")
    sizes = sorted({lay.arena_size for lay in layouts})
    if len(sizes) > 1:
        raise ValueError(f"all layouts must share arena_size; got sizes {sizes}; make one bank per size")
    counts = np.array([lay.n_obstacles for lay in layouts], dtype=np.int32)
    if max_obstacles is None:
        max_obstacles = int(counts.max())
    if counts.max() > max_obstacles:
        raise ValueError(
            f"a layout has {int(counts.max())} obstacles but max_obstacles is {max_obstacles}; "
            "raise max_obstacles"
        )
    if n_pursuers < 1 or n_configs < 1:
        raise ValueError(f"need n_pursuers >= 1 and n_configs >= 1, got {n_pursuers}, {n_configs}")
    seed0 = _check_seed(spawn_seed)
    slots = np.arange(max_obstacles)
    park = np.stack([PARK_XY[0] + 2.0 * slots, np.full(max_obstacles, PARK_XY[1])], axis=-1)
    centers = np.broadcast_to(park, (len(layouts), max_obstacles, 2)).astype(np.float32)
    radii = np.full((len(layouts), max_obstacles), PARK_RADIUS, dtype=np.float32)
    spawns = np.empty((len(layouts), n_configs, n_pursuers + 1, 2), dtype=np.float32)
    for i, lay in enumerate(layouts):
        n = lay.n_obstacles
        centers[i, :n] = lay.centers
        radii[i, :n] = lay.radii
        spawns[i] = sample_spawns(lay, n_pursuers, n_configs, seed0 + i)
    return LayoutBank(
        arena_size=sizes[0],
        max_obstacles=int(max_obstacles),
        centers=centers,
        radii=radii,
        n_obstacles=counts,
        spawns=spawns,
        seeds=tuple(lay.seed for lay in layouts),
    )


def eval_layouts(arena_size: float, n: int, family: str = "dense") -> list[Layout]:
    """The first n evaluation layouts of a size and family: seeds EVAL_SEED_OFFSET + i."""
    spec = family_spec(arena_size, family)
    return [generate_layout(spec, EVAL_SEED_OFFSET + i) for i in range(n)]
