"""Per-pursuer occupancy belief built from the wall lidar, its team fusion, and search coverage.

Grid: the arena [0, L]^2 is cut into an (H, W) grid of cells of side `res`, H = W = ceil(L / res);
cell (i, j) has row i = y index and column j = x index, centre ((j + 0.5) res, (i + 0.5) res) (the
same grid as `layout.free_space_grid`). Belief maps are int8: -1 unknown, 0 free, 1 occupied.

Evidence forms a lattice, unknown < free < occupied, and every update is an elementwise max:
- the world is static, so occupied is sticky: a cell that ever held a lidar hit holds some
  obstacle, and a later ray passing through it only grazes the free part of the cell;
- a known cell never becomes unknown again;
- the team map is the max over agents: occupied if any agent saw it occupied, free if some agent
  saw it free and none occupied, unknown otherwise.
Max is order-independent, so rays of one step (and agents of one team) need no sequencing.

Sticky occupancy trusts every hit: one false return (dust, a reflection, a no-return read as a
range just short of the maximum) marks a free cell occupied for good. A sensor that reports its
no-returns as ranges fills the map with phantom obstacles that A* plans around (the README's
ray-noise screen: about 1,900 per 20x20 episode, and PID captures 27.5% against 46.5% with
log-odds); Gaussian range noise and rare short spurious returns did not cost it captures there.
`init_belief(..., odds=True)` keeps an int8 log-odds count per cell instead (the occupancy grid of
Thrun, Burgard and Fox's Probabilistic Robotics, with integer weights): a step's hit adds
`odds_hit`, a step's free pass subtracts 1, the count is clipped to [-odds_cap, odds_cap], and a
known cell is occupied while its count is > 0. Sums commute, so this is order-independent too.

Two kinds of seeing, kept apart:
- the belief maps come from the lidar rays alone (exact hits and free segments);
- `observed` (coverage: "has the team searched this cell for the target") comes from the
  target-detection disc of radius R_fov, with line of sight approximated by rays (`fov_mask`).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jp
from flax import struct
from jaxtyping import Array, Bool, Float, Int, Int8

from pgf_mjx.guidance.grid import cell_index, cell_of, offsets_to_centres  # noqa: F401  (cell_of is part of this module's API)

UNKNOWN = -1
FREE = 0
OCCUPIED = 1
# The lidar hit point lies on the obstacle surface; pushing it this fraction of a cell further
# along the ray puts it inside the obstacle, so float error cannot mark the free cell in front of
# a surface lying on a cell boundary (every arena wall) as occupied.
HIT_NUDGE = 0.01


@struct.dataclass
class BeliefState:
    """Belief of a team of `n` agents over an (h, w) grid.

    Attributes:
        belief: (n, h, w) int8 per-agent maps (-1 unknown, 0 free, 1 occupied).
        team: (h, w) int8 fused map, max over agents of `belief`.
        confidence: (n, h, w) float32 in [0, 1]: 1 on cells the agent sensed (lidar or FOV) this
            step, multiplied by `decay` on every step they are not sensed; 0 never sensed.
        observed: (h, w) bool, cells the team has ever had in its target-detection FOV.
        res: cell side, metres (static).
        odds: (n, h, w) int8 log-odds counts of the occupancy grid (with fused maps every agent's
            is the team's); None for sticky occupancy (see the module docstring).
    """

    belief: Int8[Array, "n h w"]
    team: Int8[Array, "h w"]
    confidence: Float[Array, "n h w"]
    observed: Bool[Array, "h w"]
    res: float = struct.field(pytree_node=False)
    odds: Int8[Array, "n h w"] | None = None


def grid_shape(arena_size: float, res: float) -> tuple[int, int]:
    """(H, W) = ceil(L / res) each, as `layout.free_space_grid` rounds it."""
    # The small slack keeps L / res = 79.99999... from adding a cell.
    n = int(math.ceil(arena_size / res - 1e-9))
    return n, n


def init_belief(n_agents: int, arena_size: float, res: float, odds: bool = False) -> BeliefState:
    """Everything unknown, nothing observed, zero confidence; with `odds`, log-odds occupancy
    (zero counts) instead of sticky occupancy."""
    shape = grid_shape(arena_size, res)
    return BeliefState(
        belief=jp.full((n_agents, *shape), UNKNOWN, jp.int8),
        team=jp.full(shape, UNKNOWN, jp.int8),
        confidence=jp.zeros((n_agents, *shape), jp.float32),
        observed=jp.zeros(shape, bool),
        res=float(res),
        odds=jp.zeros((n_agents, *shape), jp.int8) if odds else None,
    )


def check_odds(odds_hit: int, odds_cap: int) -> None:
    """Raise ValueError unless 1 <= odds_hit <= odds_cap <= 127 (int8 counts)."""
    if not 1 <= odds_hit <= odds_cap <= 127:
        raise ValueError(
            f"log-odds occupancy needs 1 <= odds_hit <= odds_cap <= 127 (int8 counts), got odds_hit={odds_hit}, odds_cap={odds_cap}"
        )


def odds_delta(evidence: Int8[Array, "... h w"], odds_hit: int) -> Int[Array, "... h w"]:
    """One step's change of the log-odds counts from its evidence (`ray_evidence` values):
    + odds_hit on occupied, - 1 on free, 0 on unknown."""
    return jp.where(evidence == OCCUPIED, odds_hit, jp.where(evidence == FREE, -1, 0)).astype(jp.int32)


def odds_step(odds: Int8[Array, "... h w"], delta: Int[Array, "... h w"], odds_cap: int) -> Int8[Array, "... h w"]:
    """Counts `odds` + `delta`, clipped to [-odds_cap, odds_cap]."""
    return jp.clip(odds.astype(jp.int32) + delta, -odds_cap, odds_cap).astype(jp.int8)


def n_ray_samples(max_range: float, res: float) -> int:
    """Samples per ray so that consecutive samples are at most res / 2 apart on any ray."""
    return int(math.ceil(2.0 * max_range / res)) + 1


def ray_body_angles(n_rays: int) -> Float[Array, " k"]:
    """Body-frame angles of `n_rays` evenly spaced rays, ray 0 along the heading (as the lidar)."""
    return jp.arange(n_rays, dtype=jp.float32) * (2.0 * math.pi / n_rays)


def ray_evidence(
    shape: tuple[int, int],
    res: float,
    origin_xy: Float[Array, " 2"],
    angles: Float[Array, " k"],
    distances: Float[Array, " k"],
    max_range: float,
    n_samples: int | None = None,
    hit_margin: float = 0.0,
) -> Int8[Array, "h w"]:
    """What one robot's rays say about each cell: -1 nothing, 0 free, 1 occupied.

    Each ray is sampled at `n_samples` evenly spaced points from the origin to its end point
    (spacing <= res / 2 with the default `n_ray_samples(max_range, res)`; a cell whose chord is
    shorter than the spacing may be skipped, so it stays unknown). A ray with distance < max_range
    hit something: the cell holding the (nudged) hit point is occupied, including the samples that
    fall in it before the hit, and nothing beyond the hit is touched. A ray at max_range is free
    up to and including its end point. Samples outside the grid are dropped.

    Args:
        shape: (h, w) of the grid.
        res: cell side, metres.
        origin_xy: (2,) ray origin, metres.
        angles: (k,) world-frame ray angles, radians.
        distances: (k,) measured distances, metres, clipped to [0, max_range].
        max_range: lidar range (static: it sets the sample count).
        n_samples: samples per ray; default `n_ray_samples(max_range, res)`.
        hit_margin: metres (static, >= 0); > 0 also marks occupied the cell of the point this far
            before each hit along its ray (clipped at the origin), so a surface within the margin of
            a cell boundary marks the cell in front of it too: a sub-cell inflation of what the
            rays hit. 0: only the hit's cell.

    Returns:
        (h, w) int8 evidence grid.
    """
    n = n_ray_samples(max_range, res) if n_samples is None else n_samples
    d = jp.clip(distances, 0.0, max_range)
    hit = d < max_range
    t = d[:, None] * jp.linspace(0.0, 1.0, n, dtype=jp.float32)[None]  # (k, n)
    t = t.at[:, -1].add(jp.where(hit, HIT_NUDGE * res, 0.0))
    if hit_margin > 0:  # one more sample per ray, occupied like the hit (a free sample of a no-hit ray)
        t = jp.concatenate([t[:, :-1], jp.maximum(d - hit_margin, 0.0)[:, None], t[:, -1:]], axis=1)
        n += 1
    direction = jp.stack([jp.cos(angles), jp.sin(angles)], axis=-1)  # (k, 2)
    row, col = cell_index(origin_xy + t[..., None] * direction[:, None, :], res)  # (k, n) each
    # Only the last sample is the hit (and, with a margin, the one before it); the max-scatter lets
    # it win over the free samples that fall in its cell before it (and over other rays crossing it).
    last = jp.arange(n) >= (n - 2 if hit_margin > 0 else n - 1)
    value = jp.where(hit[:, None] & last[None], OCCUPIED, FREE).astype(jp.int8)
    inside = (row >= 0) & (row < shape[0]) & (col >= 0) & (col < shape[1])
    # Negative indices wrap around under `.at[]`, so outside samples get a row past the end,
    # which mode="drop" discards whatever their column.
    row = jp.where(inside, row, shape[0])
    # The scatter runs on int32 and the result is cast: GPUs have no 8-bit atomic max, so an int8
    # scatter is a compare-and-swap loop on the enclosing word (same values either way).
    grid = jp.full(shape, UNKNOWN, jp.int32)
    return grid.at[row.ravel(), col.ravel()].max(value.ravel().astype(jp.int32), mode="drop").astype(jp.int8)


def ray_update(
    belief_map: Int8[Array, "h w"],
    origin_xy: Float[Array, " 2"],
    angles: Float[Array, " k"],
    distances: Float[Array, " k"],
    max_range: float,
    res: float,
    n_samples: int | None = None,
    hit_margin: float = 0.0,
) -> Int8[Array, "h w"]:
    """`belief_map` after one robot's rays (see `ray_evidence`): cells along a ray become free
    unless already occupied (occupied is sticky), hit cells become occupied.

    Args:
        belief_map: (h, w) int8 map.
        origin_xy, angles, distances, max_range, n_samples, hit_margin: as in `ray_evidence`.
        res: cell side, metres.

    Returns:
        (h, w) int8 updated map.
    """
    evidence = ray_evidence(belief_map.shape, res, origin_xy, angles, distances, max_range, n_samples, hit_margin)
    return jp.maximum(belief_map, evidence)


def fov_mask(
    shape: tuple[int, int],
    res: float,
    xy: Float[Array, " 2"],
    heading: Float[Array, ""],
    radius: Float[Array, ""] | float,
    distances: Float[Array, " m"],
    half_angle: float = math.pi,
) -> Bool[Array, "h w"]:
    """Cells in one robot's target-detection FOV: centre within `radius` and inside the sector
    |bearing| <= `half_angle`, and in line of sight, plus the robot's own cell.

    Line of sight is approximated by `m` rays at body angles 2 pi k / m (`ray_body_angles`) with
    static-geometry distances `distances`: a cell whose centre lies at bearing b between rays k
    and k + 1 is visible iff its centre is nearer than both of them (min of the bracketing rays,
    so the approximation errs towards unseen). An obstacle narrower than the gap between rays at
    that distance can be missed; pass more rays for a tighter mask.

    Args:
        shape: (h, w) of the grid.
        res: cell side, metres.
        xy: (2,) robot position, metres.
        heading: robot heading, radians.
        radius: FOV radius R_fov, metres (may be traced).
        distances: (m,) ray distances, metres, ray 0 along the heading; m >= 3.
        half_angle: sector half-angle, radians; pi = all around.

    Returns:
        (h, w) bool mask.
    """
    m = distances.shape[0]
    dx, dy = offsets_to_centres(xy[None], shape, res)
    dx, dy = jp.broadcast_to(dx[0], shape), jp.broadcast_to(dy[0], shape)
    dist = jp.sqrt(dx**2 + dy**2)
    # Wedge k (body bearing in [2 pi k / m, 2 pi (k + 1) / m)) from one arctan2 per cell and a
    # gather: O(h w) whatever m (the PGF layer casts m = 32 rays per agent).
    bearing = jp.mod(jp.arctan2(dy, dx) - heading, 2.0 * math.pi)
    wedge = jp.clip(jp.floor(bearing * (m / (2.0 * math.pi))).astype(jp.int32), 0, m - 1)
    pair = jp.minimum(distances, jp.roll(distances, -1))  # reach of wedge k
    reach = pair[wedge]
    forward = jp.cos(heading) * dx + jp.sin(heading) * dy
    in_sector = forward >= (math.cos(half_angle) - 1e-6) * dist
    mask = (dist < radius) & (dist < reach) & in_sector
    i, j = cell_of(xy, res, shape)
    return mask.at[i, j].set(True)


def fov_update(
    belief_map: Int8[Array, "h w"],
    xy: Float[Array, " 2"],
    heading: Float[Array, ""],
    radius: Float[Array, ""] | float,
    distances: Float[Array, " m"],
    res: float,
    half_angle: float = math.pi,
) -> Int8[Array, "h w"]:
    """`belief_map` with the unknown cells of `fov_mask` marked free (occupied cells stay).

    Only as good as the ray approximation of line of sight: with few rays it can call the inside
    of a small obstacle free, which the occupancy (A*, frontiers) then trusts. Args as `fov_mask`.
    """
    seen = fov_mask(belief_map.shape, res, xy, heading, radius, distances, half_angle)
    return jp.maximum(belief_map, jp.where(seen, FREE, UNKNOWN).astype(jp.int8))


def update(
    state: BeliefState,
    xy: Float[Array, "n 2"],
    heading: Float[Array, " n"],
    wall_lidar: Float[Array, "n 8"],
    r_fov: Float[Array, ""] | float,
    fused: bool = True,
    *,
    max_range: float = 10.0,
    decay: float = 0.99,
    fov_lidar: Float[Array, "n m"] | None = None,
    fov_half_angle: float = math.pi,
    fov_free: bool = False,
    n_samples: int | None = None,
    with_seen: bool = False,
    odds_hit: int = 2,
    odds_cap: int = 8,
    hit_margin: float = 0.0,
) -> BeliefState | tuple[BeliefState, Bool[Array, "n h w"]]:
    """One sensing step of the whole team.

    Every agent updates its map from its own wall lidar (`ray_update`; rays at world angles
    heading + 2 pi k / 8). The team map is the max over agents. With `fused` the agents share it:
    every agent's map becomes the team map and every agent's confidence the team's (max over
    agents); without, each keeps its own. `observed` gains every agent's `fov_mask`.

    Args:
        state: belief before the step.
        xy: (n, 2) positions, metres.
        heading: (n,) headings, radians.
        wall_lidar: (n, k) static distances of the lidar rays (k = 8), metres, capped at max_range.
        r_fov: target-detection radius, metres (may be traced: the curriculum changes it).
        fused: teammates share one map (static).
        max_range: lidar range, metres (static).
        decay: per-step confidence decay factor for cells not sensed this step.
        fov_lidar: (n, m) extra static ray distances (body angles 2 pi k / m) for the FOV
            line-of-sight test; None uses `wall_lidar`. They only shape `observed` (and the map,
            with `fov_free`), never the lidar hits, so they may be capped at R_fov.
        fov_half_angle: FOV sector half-angle, radians (static).
        fov_free: also mark the FOV cells free in the maps (`fov_update`); static.
        n_samples: samples per lidar ray; default `n_ray_samples(max_range, state.res)`.
        with_seen: also return each agent's FOV mask of this step (static).
        odds_hit, odds_cap: log-odds weights (static; used only when `state.odds` is set): a hit
            adds odds_hit, a free pass subtracts 1, counts stay in [-odds_cap, odds_cap]. With
            `fused` the agents' evidence of a step adds up on the one shared count; the FOV
            (with `fov_free`) only makes unknown cells known, never changes a count.
        hit_margin: as in `ray_evidence` (static).

    Returns:
        The updated `BeliefState`; with `with_seen`, also the (n, h, w) per-agent FOV masks.
    """
    shape = state.team.shape
    res = state.res
    angles = heading[:, None] + ray_body_angles(wall_lidar.shape[1])[None]
    evidence = jax.vmap(
        lambda p, a, d: ray_evidence(shape, res, p, a, d, max_range, n_samples, hit_margin)
    )(xy, angles, wall_lidar)
    fov_rays = wall_lidar if fov_lidar is None else fov_lidar
    seen_fov = jax.vmap(
        lambda p, h, d: fov_mask(shape, res, p, h, r_fov, d, fov_half_angle)
    )(xy, heading, fov_rays)

    odds = state.odds
    if odds is None:
        belief = jp.maximum(state.belief, evidence)
        if fov_free:
            belief = jp.maximum(belief, jp.where(seen_fov, FREE, UNKNOWN).astype(jp.int8))
    else:
        check_odds(odds_hit, odds_cap)
        known = (state.belief != UNKNOWN) | (evidence != UNKNOWN)
        if fov_free:
            known = known | seen_fov
        delta = odds_delta(evidence, odds_hit)
        if fused:
            odds = jp.broadcast_to(odds_step(odds[0], jp.sum(delta, axis=0), odds_cap), odds.shape)
            known = jp.broadcast_to(jp.any(known, axis=0), known.shape)
        else:
            odds = odds_step(odds, delta, odds_cap)
        belief = jp.where(known, jp.where(odds > 0, OCCUPIED, FREE), UNKNOWN).astype(jp.int8)
    team = jp.max(belief, axis=0)
    sensed = (evidence != UNKNOWN) | seen_fov
    confidence = jp.where(sensed, 1.0, decay * state.confidence).astype(jp.float32)
    if fused:
        belief = jp.broadcast_to(team, belief.shape)
        confidence = jp.broadcast_to(jp.max(confidence, axis=0), confidence.shape)
    new = state.replace(
        belief=belief,
        team=team,
        confidence=confidence,
        observed=state.observed | jp.any(seen_fov, axis=0),
        odds=odds,
    )
    return (new, seen_fov) if with_seen else new


def coverage(state: BeliefState, free_mask: Bool[Array, "h w"]) -> Float[Array, ""]:
    """Fraction of the truly free cells (`free_mask`, from the true layout) the team has observed;
    0 when there are none."""
    free = free_mask.astype(bool)
    n_free = jp.sum(free)
    seen = jp.sum(state.observed & free)
    return (seen / jp.maximum(n_free, 1)).astype(jp.float32)


def local_patch(
    belief_map: Int8[Array, "h w"], xy: Float[Array, " 2"], res: float, size: int = 3
) -> Float[Array, " s"]:
    """The size x size belief patch centred on the agent's cell, flattened row-major (s = size^2).

    World-aligned (not rotated by the heading): entry r * size + c is cell
    (i - size // 2 + r, j - size // 2 + c) for the agent's cell (i, j), so rows go up in y and
    columns up in x. Values -1 / 0 / 1 as float32; cells outside the arena count as occupied.
    """
    half = size // 2
    padded = jp.pad(belief_map, half, constant_values=OCCUPIED)
    i, j = cell_of(xy, res, belief_map.shape)
    # padded[i + half] is belief_map[i], so a slice starting at padded row i is centred on i
    patch = jax.lax.dynamic_slice(padded, (i, j), (size, size))
    return patch.reshape(-1).astype(jp.float32)
