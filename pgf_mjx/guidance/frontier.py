"""Directional Frontier Allocation: frontier cells, Directional FPS candidates, Hungarian matching.

The event-triggered allocator of the exploration sub-FSM (paper Sec. "Directional Frontier
Assignment Algorithm"): when agents request a sub-goal, K candidates are drawn from the team's
frontier by Farthest Point Sampling with sector suppression (phi_suppress = 45 deg, for angular
diversity as seen from the requesters), and the requesters are matched jointly to distinct
candidates by the Hungarian algorithm on C_im = ||p_i - g_m|| / v_max + w_angle |dtheta|.

Grid convention (shared with the belief map): the arena [0, L]^2 is an (H, W) grid of cell size
`res`; cell (i, j) has row i = y index, column j = x index and centre ((j+0.5) res, (i+0.5) res).
Belief values: -1 unknown, 0 free, 1 occupied.

Everything here is a pure function of fixed-shape arrays: jit- and vmap-able, bounded loops only.
"""

from __future__ import annotations

import functools
import itertools
import math

import jax
import jax.numpy as jp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from pgf_mjx.guidance.grid import offsets_to_centres, sq_distance_to_centres
from pgf_mjx.sim.physics import wrap_angle  # noqa: F401  (part of this module's API)

UNKNOWN, FREE, OCCUPIED = -1, 0, 1


def frontier_mask(belief: Int[Array, "h w"]) -> Bool[Array, "h w"]:
    """Frontier cells of a belief map: known-free cells with an unknown 4-neighbour.

    4-connectivity keeps the frontier one cell thick and avoids diagonal "leaks" through the
    corner of two occupied cells. Cells outside the grid count as known (the arena wall), so the
    border of the map is never a frontier by itself.

    Args:
      belief: (H, W) int map, -1 unknown, 0 free, 1 occupied.
    Returns:
      (H, W) bool.
    """
    unknown = jp.pad(belief == UNKNOWN, 1, constant_values=False)
    near_unknown = unknown[:-2, 1:-1] | unknown[2:, 1:-1] | unknown[1:-1, :-2] | unknown[1:-1, 2:]
    return (belief == FREE) & near_unknown


def cell_centres(h: int, w: int, res: float) -> Float[Array, "hw 2"]:
    """World (x, y) of every cell centre in flat (row-major) index order."""
    ii, jj = jp.meshgrid(jp.arange(h), jp.arange(w), indexing="ij")
    return jp.stack([(jj.ravel() + 0.5) * res, (ii.ravel() + 0.5) * res], axis=-1)


def directional_fps(
    frontier: Bool[Array, "h w"],
    res: float,
    requester_xy: Float[Array, "r 2"],
    requester_valid: Bool[Array, " r"],
    k: int,
    suppress_angle: float = math.pi / 4,
    suppression: bool = True,
    key: jax.Array | None = None,
    relax: bool = False,
) -> tuple[Float[Array, "k 2"], Bool[Array, " k"]]:
    """K candidate sub-goals by Farthest Point Sampling over frontier cells with sector suppression.

    - First candidate: with `key=None`, the frontier cell farthest from the centroid of the valid
      requesters (the grid centre if none is valid); with a key, a uniformly random frontier cell.
    - Each next candidate maximises the (squared, integer cell-unit, hence tie-exact) distance to
      the nearest chosen one among admissible cells: frontier cells not chosen yet and, with
      `suppression`, not inside the sector of half-angle `suppress_angle` (angular distance
      strictly below it) around a chosen candidate's bearing as seen from any valid requester.
      Ties go to the lowest flat index, so the result is deterministic.
    - Once no admissible cell is left the remaining slots are invalid, unless `relax`: then they
      are filled by plain FPS (no suppression) over the unchosen frontier cells, still valid.
      Slots left once the whole frontier is chosen are always invalid.
    - `suppression=False` is plain FPS (the "w/o Angle Suppression" ablation).

    A cell at a requester's own position has bearing atan2(0, 0) = 0 from it.

    Args:
      frontier: (H, W) bool frontier mask.
      res: cell size (m).
      requester_xy: (R, 2) positions of the agents the candidates are for.
      requester_valid: (R,) which rows of `requester_xy` are real requesters.
      k: number of candidates (static, >= 1).
      suppress_angle: sector half-width (rad), 45 deg by default.
      suppression: sector suppression on/off (static).
      key: optional PRNG key for a random first candidate.
      relax: fill slots left by suppression with plain FPS picks (static).
    Returns:
      candidates (K, 2) cell centres (0 where invalid), valid (K,) bool.
    """
    h, w = frontier.shape
    flat = frontier.ravel()
    xy = cell_centres(h, w, res)
    ii, jj = jp.divmod(jp.arange(h * w), w)
    rvalid = requester_valid.astype(bool)

    # Bearing of every cell from every requester, computed once: (R, HW)
    r = requester_xy.shape[0]
    rx, ry = offsets_to_centres(requester_xy, (h, w), res)
    bearing = jp.arctan2(jp.broadcast_to(ry, (r, h, w)), jp.broadcast_to(rx, (r, h, w))).reshape(r, h * w)

    if key is None:
        n_valid = rvalid.sum()
        centre = jp.full((2,), 0.5 * res) * jp.array([w, h])
        centroid = jp.where(
            n_valid > 0, (requester_xy * rvalid[:, None]).sum(0) / jp.maximum(n_valid, 1), centre
        )
        first_score = sq_distance_to_centres(centroid[None], (h, w), res).reshape(h * w)
    else:
        first_score = jax.random.uniform(key, (h * w,))

    def pick(state, score, admissible):
        """Take argmax of `score` over admissible cells; returns (state, idx, ok)."""
        mind, chosen, blocked = state
        idx = jp.argmax(jp.where(admissible, score, -jp.inf))
        ok = admissible.any()
        d2 = (ii - ii[idx]) ** 2 + (jj - jj[idx]) ** 2
        if suppression:
            near = jp.abs(wrap_angle(bearing - bearing[:, idx][:, None])) < suppress_angle
            blocked = blocked | (near & rvalid[:, None]).any(0)
        new = (jp.minimum(mind, d2), chosen.at[idx].set(True), blocked)
        state = jax.tree.map(lambda a, b: jp.where(ok, a, b), new, state)
        return state, idx, ok

    big = jp.iinfo(jp.int32).max
    state = (jp.full((h * w,), big, jp.int32), jp.zeros((h * w,), bool), jp.zeros((h * w,), bool))
    state, first_idx, first_ok = pick(state, first_score, flat)

    def step(state, _):
        mind, chosen, blocked = state
        free = flat & ~chosen
        admissible = free & ~blocked if suppression else free
        if relax and suppression:
            # once no unsuppressed cell is left none comes back (`chosen` and `blocked` only
            # grow), so `blocked` no longer matters: one pick over the strict cells if any, else
            # plain FPS over the free ones (one pick per slot, not a strict and a relaxed one)
            admissible = jp.where(admissible.any(), admissible, free)
        state, idx, ok = pick(state, mind, admissible)
        return state, (idx, ok)

    _, (idx, ok) = jax.lax.scan(step, state, None, length=k - 1)
    idx = jp.concatenate([first_idx[None], idx])
    ok = jp.concatenate([first_ok[None], ok])
    return jp.where(ok[:, None], xy[idx], 0.0), ok


def assignment_cost(
    agent_xy: Float[Array, "n 2"],
    agent_heading: Float[Array, " n"],
    goals: Float[Array, "k 2"],
    v_max: float,
    w_angle: float = 2.0,
) -> Float[Array, "n k"]:
    """Kinematic-aware cost C_im = ||p_i - g_m|| / v_max + w_angle |wrap(bearing_im - theta_i)|.

    A goal at the agent's own position has bearing atan2(0, 0) = 0.
    """
    rel = goals[None, :, :] - agent_xy[:, None, :]
    dist = jp.linalg.norm(rel, axis=-1)
    dtheta = wrap_angle(jp.arctan2(rel[..., 1], rel[..., 0]) - agent_heading[:, None])
    return dist / v_max + w_angle * jp.abs(dtheta)


def hungarian(
    cost: Float[Array, "n k"],
    row_active: Bool[Array, " n"] | None = None,
    col_available: Bool[Array, " k"] | None = None,
) -> Int[Array, " n"]:
    """Exact minimum-cost assignment of rows to distinct columns (Kuhn-Munkres).

    Shortest-augmenting-path (Jonker-Volgenant) form with row/column potentials, O(n^2 (n + k)):
    one Dijkstra-like search per active row, vectorised over columns, with bounded while loops.

    Masks: inactive rows get -1 and consume no column; unavailable columns are never assigned.
    Internally every masked-out pair and n padding columns cost BIG, above every real pair: as
    the real pairs are all (active row, available column) pairs, a row on a BIG column while an
    available column is free could always move there for less, so the result serves
    min(#active rows, #available columns) rows at minimum total cost; an active row left with a
    BIG column gets -1 (only when active rows outnumber available columns, so n > k is allowed
    too). Entries outside the masks are ignored (may be inf/nan); entries inside must be finite.
    Ties go to the lowest column index in the search, so the result is deterministic.

    Args:
      cost: (n, k) float cost matrix.
      row_active: (n,) bool, default all True.
      col_available: (k,) bool, default all True.
    Returns:
      (n,) int column of each row, -1 for unassigned.
    """
    n, k = cost.shape
    m = k + n  # n padding columns: every active row always has a free column to augment to
    row_active = jp.ones((n,), bool) if row_active is None else row_active.astype(bool)
    col_available = jp.ones((k,), bool) if col_available is None else col_available.astype(bool)
    real = row_active[:, None] & col_available[None, :]
    cost = cost.astype(jp.result_type(float))
    # Shift the real entries to [0, span] (a constant on every real pair changes no optimum) so
    # BIG = span + 1 is small: the float32 potentials then keep their precision.
    lo = jp.min(jp.where(real, cost, jp.inf))
    a = jp.where(real, cost - lo, 0.0)
    big = jp.max(a) + 1.0
    a = jp.concatenate([jp.where(real, a, big), jp.full((n, n), big)], axis=1)

    root = m  # virtual column holding the row being inserted (column 0 of the textbook form)
    inf = jp.inf

    def insert_row(i, carry):
        u, v, p = carry
        p = p.at[root].set(i)

        def search_cond(s):
            _, _, _, _, j0, _, p, it = s
            return (p[j0] >= 0) & (it <= m)

        def search_body(s):
            u, v, minv, way, j0, used, p, it = s
            used = used.at[j0].set(True)
            i0 = p[j0]
            cur = jp.append(a[i0] - u[i0] - v[:m], inf)
            better = ~used & (cur < minv)
            minv = jp.where(better, cur, minv)
            way = jp.where(better, j0, way)
            masked = jp.where(used, inf, minv)
            j1 = jp.argmin(masked)
            delta = masked[j1]
            u = u.at[jp.where(used, p, n)].add(delta, mode="drop")
            v = jp.where(used, v - delta, v)
            minv = jp.where(used, minv, minv - delta)
            return u, v, minv, way, j1, used, p, it + 1

        init = (
            u, v, jp.full((m + 1,), inf), jp.full((m + 1,), root), root,
            jp.zeros((m + 1,), bool), p, 0,
        )
        u, v, _, way, j0, _, p, _ = jax.lax.while_loop(search_cond, search_body, init)

        # Flip the alternating path from the free column j0 back to the virtual root.
        def aug_cond(s):
            j0, _, it = s
            return (j0 != root) & (it <= m)

        def aug_body(s):
            j0, p, it = s
            j1 = way[j0]
            return j1, p.at[j0].set(p[j1]), it + 1

        _, p, _ = jax.lax.while_loop(aug_cond, aug_body, (j0, p, 0))
        return u, v, p

    def maybe_insert(i, carry):
        return jax.lax.cond(row_active[i], insert_row, lambda _, c: c, i, carry)

    init = (jp.zeros((n,), a.dtype), jp.zeros((m + 1,), a.dtype), jp.full((m + 1,), -1))
    _, _, p = jax.lax.fori_loop(0, n, maybe_insert, init)

    col = jp.full((n,), -1).at[jp.where(p[:m] >= 0, p[:m], n)].set(jp.arange(m), mode="drop")
    ok = row_active & (col < k) & col_available[jp.clip(col, 0, k - 1)]
    return jp.where(ok, col, -1)


ASSIGNERS = ("auto", "enumerate", "jv")
ENUMERATE_LIMIT = 4096  # "auto" enumerates while (k + 1)^n is at most this


def _enumerable(n: int, k: int) -> bool:
    return (k + 1) ** n <= ENUMERATE_LIMIT


@functools.lru_cache(maxsize=None)
def _assignments(n: int, k: int) -> np.ndarray:
    """Every partial assignment of n rows to distinct columns of k (-1: row unassigned), (C, n),
    in lexicographic order with -1 ranked after every column (so ties go to low columns, row 0
    first)."""
    options = list(range(k)) + [-1]
    rows = [c for c in itertools.product(options, repeat=n) if len({x for x in c if x >= 0}) == sum(x >= 0 for x in c)]
    return np.asarray(rows, np.int32).reshape(-1, n)


def enumerate_assignment(
    cost: Float[Array, "n k"],
    row_active: Bool[Array, " n"] | None = None,
    col_available: Bool[Array, " k"] | None = None,
) -> Int[Array, " n"]:
    """`hungarian`'s result by exhaustive search: the same contract (masks, -1, as many active
    rows served as there can be, then minimum total cost), for small n and k only.

    All partial assignments to distinct columns (229 for n = 3, k = 6) are scored at once, with no
    loop: under `vmap` on a GPU this is a few fused kernels, where the Kuhn-Munkres search is
    nested while loops synchronised with the host at every iteration. Among equal totals the first
    in `_assignments` order wins (lowest column for row 0, then row 1, ...).
    """
    n, k = cost.shape
    if not _enumerable(n, k):
        raise ValueError(f"enumerate_assignment: (k + 1)^n = {(k + 1) ** n} combinations for n={n}, k={k} "
                         f"exceed ENUMERATE_LIMIT={ENUMERATE_LIMIT}; use hungarian (assigner 'jv' or 'auto')")
    row_active = jp.ones((n,), bool) if row_active is None else row_active.astype(bool)
    col_available = jp.ones((k,), bool) if col_available is None else col_available.astype(bool)
    combos = jp.asarray(_assignments(n, k))  # (C, n)
    on = combos >= 0
    c = jp.clip(combos, 0, k - 1)
    ok = jp.all(~on | (row_active[None, :] & col_available[c]), axis=1)
    served = jp.sum(on, axis=1)
    most = jp.max(jp.where(ok, served, -1))
    entry = cost.astype(jp.result_type(float))[jp.arange(n)[None, :], c]
    total = jp.sum(jp.where(on & ok[:, None], entry, 0.0), axis=1)
    best = jp.argmin(jp.where(ok & (served == most), total, jp.inf))
    return combos[best]


def assign(
    cost: Float[Array, "n k"],
    row_active: Bool[Array, " n"] | None = None,
    col_available: Bool[Array, " k"] | None = None,
    method: str = "auto",
) -> Int[Array, " n"]:
    """Minimum-cost assignment (`hungarian`'s contract) by `method` of `ASSIGNERS`: "jv" the
    Kuhn-Munkres search, "enumerate" exhaustive search, "auto" enumeration while (k + 1)^n <=
    ENUMERATE_LIMIT (n = 3 agents, K = 6 candidates: 343) and Kuhn-Munkres above. Both are exact;
    they can differ only in which of several equal-cost optima they return."""
    if method not in ASSIGNERS:
        raise ValueError(f"assignment method must be one of {ASSIGNERS}, got {method!r}")
    n, k = cost.shape
    if method == "enumerate" or (method == "auto" and _enumerable(n, k)):
        return enumerate_assignment(cost, row_active, col_available)
    return hungarian(cost, row_active, col_available)


def reserved_cells(
    shape: tuple[int, int],
    res: float,
    locked_goals: Float[Array, "n 2"],
    owners: Bool[Array, " n"],
    lock_radius: float = 1.0,
) -> Bool[Array, "h w"]:
    """Cells whose centre lies within `lock_radius` of a goal held by an `owners` agent."""
    d2 = sq_distance_to_centres(locked_goals, shape, res)
    return ((d2 < lock_radius**2) & owners.astype(bool)[:, None, None]).any(0)


def allocate(
    belief: Int[Array, "h w"],
    res: float,
    agent_xy: Float[Array, "n 2"],
    agent_heading: Float[Array, " n"],
    requesting: Bool[Array, " n"],
    locked_goals: Float[Array, "n 2"],
    locked: Bool[Array, " n"],
    k: int,
    v_max: float,
    w_angle: float = 2.0,
    suppression: bool = True,
    lock_radius: float = 1.0,
    relax: bool = True,
    frontier: Bool[Array, "h w"] | None = None,
    assigner: str = "auto",
) -> tuple[Float[Array, "n 2"], Bool[Array, " n"]]:
    """Event-triggered Directional Frontier Allocation for the requesting agents.

    Frontier cells within `lock_radius` of a goal locked by a non-requesting agent are removed
    before sampling (so no candidate slot is spent near a goal someone already owns); K
    candidates come from `directional_fps` around the requesters (with `relax`, slots that
    suppression leaves empty are filled by plain FPS); requesters are matched jointly to distinct
    valid candidates by `assign` (method `assigner`) on `assignment_cost`.

    Args:
      belief: (H, W) team belief map.
      res: cell size (m).
      agent_xy, agent_heading: (N, 2), (N,) poses of all agents.
      requesting: (N,) agents asking for a new sub-goal now.
      locked_goals: (N, 2) current sub-goals; locked: (N,) whether each one is held.
      k: number of candidates (static).
      v_max: agent speed for the travel-time term.
      frontier: optional (H, W) candidate cells to sample from instead of `frontier_mask(belief)`
        minus the reserved cells; the caller has already removed what it reserves (the PGF layer
        builds its candidates with `reserved_cells` and adds stale cells once the frontier runs
        short).
      assigner: `ASSIGNERS` method of the matching (static).
    Returns:
      new_goals (N, 2): the assigned candidate where `got`, else `locked_goals` unchanged;
      got (N,): requester that received a goal (False for non-requesters, and for requesters
      when no valid candidate was left for them).
    """
    requesting = requesting.astype(bool)
    if frontier is None:
        owners = locked.astype(bool) & ~requesting
        frontier = frontier_mask(belief) & ~reserved_cells(belief.shape, res, locked_goals, owners, lock_radius)
    goals, valid = directional_fps(
        frontier.astype(bool), res, agent_xy, requesting, k, suppression=suppression, relax=relax
    )
    cost = assignment_cost(agent_xy, agent_heading, goals, v_max, w_angle)
    col = assign(cost, row_active=requesting, col_available=valid, method=assigner)
    got = col >= 0
    new_goals = jp.where(got[:, None], goals[jp.clip(col, 0, k - 1)], locked_goals)
    return new_goals, got
