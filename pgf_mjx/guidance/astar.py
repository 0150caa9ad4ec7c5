"""A* topological guidance: exact grid distance fields, the A* path's local waypoint w* and the
guidance vector v_guide (SPEC "A* topological guidance"), plus the Euclidean Guidance baseline.

Grid convention (shared with the belief and frontier modules): the arena [0, L]^2 is an (H, W) grid
of `res`-metre cells; cell (i, j) has row i = y index, column j = x index and centre
((j + 0.5) res, (i + 0.5) res). `blocked` is True for occupied cells; the caller decides what
unknown cells are (the guidance layer passes them as free).

Moves are 8-connected between cell centres: a straight step costs `res`, a diagonal step
`res * sqrt(2)`. A diagonal step is allowed only if both orthogonally adjacent cells are free (no
corner cutting), so paths never squeeze between two diagonally touching obstacles.

Instead of one A* search per query, `distance_field` computes the exact shortest-path length from
every cell to the goal (Dijkstra's field from the goal; moves are symmetric). The A* distance of any
start is then a lookup, and the path A* returns is the field's steepest descent, which
`descent_path` follows for a fixed number of steps. One field serves every query to the same goal.

Algorithm: Bellman-Ford (Jacobi) relaxation on the 8-connected graph augmented with exact
straight-run shortcuts. Besides its 8 neighbours, each cell relaxes from the cells 2, 4 and 8 steps
away in each of the 8 directions, at 2, 4 or 8 times the step cost, when every move of that
straight run is allowed (read from per-line run lengths computed once). A shortcut is the length
of a real path, so distances are unchanged, but an optimal path needs far fewer relaxation steps:
about the sum over its straight segments of popcount(length) rather than its number of cells. A
step is one fused whole-grid kernel over 32 candidates; steps repeat in a `lax.while_loop`, checked
every `_CHECK_EVERY` steps, until a check finds no value changed (bounded by H * W steps, so it
cannot hang). Distances are integers (below), so the loop stops at the exact fixpoint, which is
Dijkstra's result.

Why this scheme (2-core CPU, 64 grids, distances to a random free goal): on the 20x20 eval layouts
(80x80 cells at res 0.25) plain 8-neighbour Bellman-Ford needs up to 104 steps (173 ms);
Gauss-Seidel directional sweeps (Hillis-Steele min-plus scans along rows, columns and diagonals)
need 5-10 rounds of 8 sweeps x 7 doubling levels, ~560 sequential whole-grid ops (218 ms);
shortcut relaxation needs at most 28 steps (20 on average; ~80 ms). It also has the fewest
sequential kernels (one launch and one pass over memory per step), which is what bounds a GPU.
Open 80x80: 16 steps (47 ms); the 10x10 training map at 40x40: 14 steps (18 ms); 0-40% random
cell noise: up to 98 steps (250 ms) (all with the "runs" kernel below).

Batches (`_converge`): under `vmap` a plain while loop runs every grid of the batch for as long as
the slowest needs (on 1024 grids of the 20x20 eval layouts: 17.2 steps on average, 24 at most). The
field is therefore one `custom_vmap` function: any (nested) `vmap` of it, e.g. the agents of an env
and the envs of a batch, solves one flat batch, and once at most a quarter of that batch is still
running the running grids are gathered into a batch of that size, which converges the same way
(no level below 16 grids), and scattered back. Each grid gets the same steps and checks as on its own, so
fields and step counts are unchanged; 2-core CPU, those 1024 grids: 412 ms without, 341 ms with
compaction. Under a plain `jit` of a sharded batch the gathered levels would be replicated on
every device (still exact); the trainer steps the envs under `jax.shard_map`
(`mappo.sharded_env_step`), so each device compacts its own grids.

Kernel (`KERNELS`, same fields bit for bit): "bits" packs the 32 jump permissions of every cell
(is the straight run into it at least n moves long) into one uint32 before the loop, so a step
reads the field at the 32 offsets and one word per cell; "runs" reads the four int8 run-length
maps at the jump offsets and compares inside the loop. On 12,288 grids of the 20x20 eval layouts
(4096 envs x 3 agents; `python -m research.breakdown --fields 12288`, before compaction): H100 54 vs
72 ms per batch of fields; 2-core CPU, 64 grids: 45 vs 58 ms. The bits are built from the
permissions "run >= 2^k" by doubling, every shift a slice of a padded array (2-core CPU, 1024 grids:
124 -> 43 ms for the setup, which had been a third of the field's time).

Memory per grid in the loop ("bits"): the int32 field, its padded copy and one uint32 word per
cell, about 8 H W + 4 (H + 16)(W + 16) bytes (~88 kB at 80x80; the setup before the loop holds 16
padded bool maps, ~150 kB); the compacted levels add copies of at most a quarter, a sixteenth, ...
of the batch ("runs": 4 int8 run-length maps padded by 8 cells instead of the word).
"""

from __future__ import annotations

import functools
import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jp
from jaxtyping import Array, Bool, Float, Int

from pgf_mjx.guidance.batching import fold_vmaps
from pgf_mjx.guidance.grid import cell_centre, cell_of  # noqa: F401  (part of this module's API)

UNREACHABLE = 1e6
"""Distance (m) of blocked cells and of cells with no path to the goal: longer than any path on a
grid of fewer than 7e5 / res cells (res in m), and never NaN or inf. A potential -D_A* must still
be clipped (see `pgf_mjx.guidance.reward.potential`)."""

# Distances are integers in units of res / S, a diagonal step D units with D / S a Pell convergent
# of sqrt(2) (relative error 4e-11 at 80x80, 1e-8 at 250x250). Integer sums are exact, so a step
# changes a value only when it finds a genuinely shorter path and the loop stops at the exact
# fixpoint; with float32 sums, different groupings of the same path keep producing 1-ulp
# "improvements" (measured with directional sweeps: 15-18 rounds instead of 2 on an open grid).
_BIG = 2**30 - 1  # "no path"; _BIG + any jump cost still fits in int32


def _pell_units(n_cells: int) -> tuple[int, int]:
    """The most accurate (S, D) ~ (1, sqrt 2) such that no simple path overflows: n_cells * D < _BIG."""
    s, d = 1, 1
    while n_cells * (d + 2 * s) < _BIG:
        s, d = d + s, d + 2 * s
    if d == 1:
        raise ValueError(f"a grid of {n_cells} cells is too large for int32 distances")
    return s, d


# (di, dj) of the 8 moves
_MOVES = ((0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (-1, -1), (1, -1), (-1, 1))
# one direction per family of grid lines (rows, columns, diagonals, anti-diagonals)
_LINES = ((0, 1), (1, 0), (1, 1), (1, -1))
# Straight jumps of 1, 2, 4, 8 steps. Adding 16..64 cut the eval maps' worst case only from 28 to
# 26 steps, at twice the work per step.
_N_JUMPS = 4
_MAX_JUMP = 1 << (_N_JUMPS - 1)
_CHECK_EVERY = 2  # relaxation steps between convergence checks

# below this squared length (1 um^2) the guidance direction is undefined
_MIN_SQ_NORM = 1e-12


def _shift(x: Array, di: int, dj: int, fill) -> Array:
    """y[i, j] = x[i - di, j - dj] (static offsets), `fill` where that falls outside the grid."""
    h, w = x.shape
    pad = ((max(di, 0), max(-di, 0)), (max(dj, 0), max(-dj, 0)))
    xp = jp.pad(x, pad, constant_values=fill)
    i0, j0 = max(-di, 0), max(-dj, 0)
    return xp[i0 : i0 + h, j0 : j0 + w]


def _move_ok(free: Bool[Array, "h w"], di: int, dj: int) -> Bool[Array, "h w"]:
    """Whether the move (i - di, j - dj) -> (i, j) is allowed, stored at (i, j): both ends free and
    inside the grid, and for a diagonal both orthogonally adjacent cells free (no corner cutting)."""
    ok = free & _shift(free, di, dj, False)
    if di and dj:
        ok = ok & _shift(free, di, 0, False) & _shift(free, 0, dj, False)
    return ok


def _run_length(ok: Bool[Array, "h w"], di: int, dj: int) -> Int[Array, "h w"]:
    """Consecutive allowed moves along (di, dj) ending at each cell, capped at _MAX_JUMP (int8)."""
    run = jp.zeros(ok.shape, jp.int8)
    for _ in range(_MAX_JUMP):
        run = jp.where(ok, _shift(run, di, dj, 0) + 1, 0).astype(jp.int8)
    return run


KERNELS = ("bits", "runs")
"""Relaxation kernels of `distance_field`, same fields bit for bit (see the module docstring);
"runs" is the earlier one, kept for A/B timing (`PGFConfig(field_kernel="runs")`)."""


def _start_field(blocked: Bool[Array, "h w"], goal_cell: Int[Array, "2"], h: int, w: int) -> Int[Array, "h w"]:
    """The field before any relaxation step: 0 at the goal cell if it is free, _BIG elsewhere."""
    rows = jp.arange(h)[:, None]
    cols = jp.arange(w)[None, :]
    is_goal = (rows == goal_cell[0]) & (cols == goal_cell[1]) & ~blocked
    return jp.where(is_goal, 0, _BIG).astype(jp.int32)


def _kernel(h: int, w: int, kernel: str):
    """(prepare, relax) of one (h, w) grid (`kernel` one of `KERNELS`): `prepare(blocked, goal_cell)` -> (d0,
    carried), the initial int32 field and the kernel's loop data; `relax(d, carried)` -> (d,
    carried), one relaxation step."""
    if kernel not in KERNELS:
        raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")
    straight, diagonal = _pell_units(h * w)
    p = _MAX_JUMP

    def at(x: Array, oi: int, oj: int) -> Array:
        """x[..., c + (oi, oj)] for every cell c of the grid, x padded by p."""
        return x[..., p + oi : p + oi + h, p + oj : p + oj + w]

    # the 32 jumps into each cell c: (offset of the source cell, cost, and where and how long the
    # run into c must be: runs[line] at c + (pi, pj) >= n). n moves along +u from c - n u end at c;
    # along -u from c + n u they are the +u moves ending at c + n u (moves are symmetric)
    jumps = []
    for line, (di, dj) in enumerate(_LINES):
        unit = diagonal if di and dj else straight
        for k in range(_N_JUMPS):
            n = 1 << k
            jumps.append((-n * di, -n * dj, n * unit, line, 0, 0, n))
            jumps.append((n * di, n * dj, n * unit, line, n * di, n * dj, n))

    def allowed(runs, line, pi, pj, n):
        return at(runs[line], pi, pj) >= n

    def prepare(blocked: Bool[Array, "h w"], goal_cell: Int[Array, "2"]):
        free = ~blocked
        d0 = _start_field(blocked, goal_cell, h, w)
        if kernel == "runs":
            runs = jp.stack([_run_length(_move_ok(free, di, dj), di, dj) for di, dj in _LINES])
            return d0, jp.pad(runs, ((0, 0), (p, p), (p, p)))  # 0 outside: no move leaves the grid
        assert len(jumps) <= 32, "the bits kernel packs at most 32 jumps into a uint32"
        # at_least[line][k]: whether the run of allowed moves along the line ending at c is at
        # least 2^k long, by doubling (>= 2n at c iff >= n at c and at c - n u), padded by p with
        # False (no move leaves the grid). Every shift is a slice of a padded array, as in the
        # loop: built from shifted copies instead, this took 3x as long (2-core CPU).
        fp = jp.pad(free, p)
        at_least = []
        for di, dj in _LINES:
            ok = free & at(fp, -di, -dj)
            if di and dj:  # no corner cutting
                ok = ok & at(fp, -di, 0) & at(fp, 0, -dj)
            runs = [jp.pad(ok, p)]
            for k in range(1, _N_JUMPS):
                s = 1 << (k - 1)
                runs.append(jp.pad(at(runs[-1], 0, 0) & at(runs[-1], -s * di, -s * dj), p))
            at_least.append(runs)
        perm = jp.zeros((h, w), jp.uint32)
        for b, (*_, line, pi, pj, n) in enumerate(jumps):
            perm = perm | (at(at_least[line][n.bit_length() - 1], pi, pj).astype(jp.uint32) << b)
        return d0, perm

    if kernel == "bits":

        def relax(d, perm):
            dp = jp.pad(d, p, constant_values=_BIG)
            new = d
            for b, (oi, oj, cost, *_) in enumerate(jumps):
                new = jp.minimum(new, jp.where(((perm >> b) & 1) != 0, at(dp, oi, oj) + cost, _BIG))
            # Loop-variant on purpose (d is never negative, XLA cannot know it): otherwise XLA's
            # loop-invariant code motion hoists the 32 permission masks out of the loop, 32
            # arrays read on every step instead of one word.
            return new, jp.where(new[0, 0] < 0, jp.uint32(0), perm)

    else:

        def relax(d, runs):
            dp = jp.pad(d, p, constant_values=_BIG)
            new = d
            for oi, oj, cost, line, pi, pj, n in jumps:
                new = jp.minimum(new, at(dp, oi, oj) + jp.where(allowed(runs, line, pi, pj, n), cost, _BIG))
            # The no-op clamp makes `runs` loop-variant (see above; hoisted, the 32 jump masks
            # would be int32 arrays, 32x the memory of the field).
            return new, jp.minimum(runs, p)

    return prepare, relax


_SHRINK = 4  # a compaction level keeps at most 1/_SHRINK of its grids ...
_MIN_LEVEL = 16  # ... and none below this many


class _Loop(NamedTuple):
    """Carry of `_converge`'s loop over a flat batch of B grids."""

    d: Int[Array, "b h w"]  # the fields (int32 units)
    carried: Any  # the kernel's per-grid loop data
    running: Bool[Array, " b"]  # the last check found a change and the step limit is not reached
    n_steps: Int[Array, " b"]  # relaxation steps each grid has run


def _converge(relax, loop: _Loop, limit: int) -> tuple[Int[Array, "b h w"], Int[Array, " b"]]:
    """Relaxes the running grids of a flat batch until a check (every `_CHECK_EVERY` steps) finds
    no change or `limit` steps are reached; each grid keeps its own step count. Returns the fields
    and the step counts.

    Compaction: once at most B // _SHRINK grids are still running, they are gathered into a batch
    of that size, which converges the same way, and scattered back. Every grid gets the same steps
    and checks as on its own (a grid that has stopped is left as it is), so the fields and counts
    equal the per-grid loop's, but a step costs in proportion to the grids still running instead
    of the whole batch: under `vmap` a plain loop runs every grid for as long as the slowest
    needs."""
    b = loop.d.shape[0]
    cap = b // _SHRINK if b // _SHRINK >= _MIN_LEVEL else 0
    step = jax.vmap(relax)

    def check(c: _Loop) -> _Loop:
        new, carried = jax.lax.fori_loop(0, _CHECK_EVERY, lambda _, x: step(*x), (c.d, c.carried))
        new = jp.where(c.running[:, None, None], new, c.d)
        n_steps = c.n_steps + _CHECK_EVERY * c.running
        return _Loop(new, carried, jp.any(new < c.d, axis=(1, 2)) & (n_steps < limit), n_steps)

    loop = jax.lax.while_loop(lambda c: jp.sum(c.running) > cap, check, loop)
    if not cap:
        return loop.d, loop.n_steps

    def compact(c: _Loop):
        # every running grid is among the first `cap` (argsort is a permutation: distinct indices)
        idx = jp.argsort(~c.running)[:cap]
        sub_d, sub_n = _converge(relax, jax.tree.map(lambda x: x[idx], c), limit)
        return (c.d.at[idx].set(sub_d, unique_indices=True),
                c.n_steps.at[idx].set(sub_n, unique_indices=True))

    # nothing left running (e.g. every grid converged at this level): no gather
    return jax.lax.cond(jp.any(loop.running), compact, lambda c: (c.d, c.n_steps), loop)


@functools.cache
def _field_solver(kernel: str, compact: bool):
    """The int32 field and step count of grids with any leading batch shape, as one function whose
    `vmap` (nested or not) folds the new axis into the batch (`fold_vmaps`): the whole batch of fields of a
    vmapped env step is one flat batch, so `_converge` can compact it, and a batch with no active
    grid (the steps between replanning ticks) skips the kernel's setup too."""

    def flat(blocked, goal_cell, active):
        *lead, h, w = blocked.shape
        size = math.prod(lead)
        prepare, relax = _kernel(h, w, kernel)
        blocked, goal_cell, active = blocked.reshape(size, h, w), goal_cell.reshape(size, 2), active.reshape(size)

        def solve():
            d0, carried = jax.vmap(prepare)(blocked, goal_cell)
            start = _Loop(d0, carried, active, jp.zeros(size, jp.int32))
            if compact:
                return _converge(relax, start, h * w)
            # one loop per grid, vmapped: every grid runs as long as the batch's slowest (A/B timing)
            one = jax.vmap(lambda c: _converge(relax, jax.tree.map(lambda x: x[None], c), h * w))
            d, n_steps = one(start)
            return d[:, 0], n_steps[:, 0]

        def idle():  # no step runs: only the goal cells are set
            d0 = jax.vmap(_start_field, in_axes=(0, 0, None, None))(blocked, goal_cell, h, w)
            return d0, jp.zeros(size, jp.int32)

        d, n_steps = jax.lax.cond(jp.any(active), solve, idle)
        return d.reshape(*lead, h, w), n_steps.reshape(tuple(lead))

    return fold_vmaps(flat)


def _solve(
    blocked: Bool[Array, "h w"], goal_cell: Int[Array, "2"], res: float, active: Bool[Array, ""] | None = None,
    kernel: str = "bits", compact: bool = True,
) -> tuple[Float[Array, "h w"], Int[Array, ""]]:
    """`distance_field` and the number of relaxation steps it ran (the last check found no change).

    With `active` False the loop runs no step (the result is then only the goal cell at 0, to be
    discarded by the caller): grids that need no new field cost nothing. Under `vmap` the fields of
    the whole batch converge together, compacted (`_converge`) unless `compact` is False."""
    goal_cell = jp.asarray(goal_cell)
    if not jp.issubdtype(goal_cell.dtype, jp.integer):
        raise TypeError(f"goal_cell must be an integer (row, col) cell, e.g. from cell_of; got dtype {goal_cell.dtype}")
    h, w = blocked.shape
    straight, _ = _pell_units(h * w)
    active = jp.array(True) if active is None else jp.asarray(active, bool)
    d, n_steps = _field_solver(kernel, compact)(blocked, goal_cell.astype(jp.int32), active)
    metres = d.astype(jp.float32) * (res / straight)
    return jp.where(d >= _BIG, UNREACHABLE, metres).astype(jp.float32), n_steps


def distance_field(
    blocked: Bool[Array, "h w"], goal_cell: Int[Array, "2"], res: float, active: Bool[Array, ""] | None = None,
    kernel: str = "bits", compact: bool = True,
) -> Float[Array, "h w"]:
    """Exact shortest 8-connected path length (m) from every cell to `goal_cell`.

    Args:
      blocked: (H, W) occupancy, True = occupied.
      goal_cell: (2,) int (row, col) of the goal, e.g. from `cell_of`.
      res: cell size in metres.
      active: optional traced flag; False skips the relaxation (see `_solve`): the result is then
        meaningless and the caller keeps its cached field (`jp.where(active, new, cached)`).
      kernel: one of `KERNELS` (same result; a speed choice).
      compact: under `vmap`, converge the batch's fields with compaction (same result; a speed
        choice, see `_converge`).
    Returns:
      (H, W) float32 distances; `UNREACHABLE` for blocked cells and cells with no path. If the goal
      cell is blocked (or outside the grid) every cell is `UNREACHABLE`: the caller should pick a
      free goal cell (the frontier allocator's sub-goals are free cells).
    """
    return _solve(blocked, goal_cell, res, active, kernel, compact)[0]


def path_length(field: Float[Array, "h w"], cell: Int[Array, "... 2"]) -> Float[Array, "..."]:
    """A* path length D_A* (m) from `cell` (row, col) to the field's goal; `UNREACHABLE` if none."""
    return field[cell[..., 0], cell[..., 1]]


def _at(grid: Array, c: Int[Array, "... 2"], fill) -> Array:
    """`grid` at the cells `c` (row, col), `fill` where a cell lies outside the grid."""
    hi = jp.array(grid.shape) - 1
    inside = jp.all((c >= 0) & (c <= hi), axis=-1)
    cc = jp.clip(c, 0, hi)
    return jp.where(inside, grid[cc[..., 0], cc[..., 1]], fill)


def point_distance(field: Float[Array, "h w"], xy: Float[Array, "2"], res: float) -> Float[Array, ""]:
    """Path length (m) from the point `xy` itself, not its cell, to the field's goal: the shortest
    straight hop from `xy` to the centre of its own cell or of an allowed 8-neighbour, plus that
    cell's field value. `UNREACHABLE` if no hop reaches a cell with a path.

    `path_length` is constant over a cell and jumps by `res` (or `res * sqrt(2)`) at its edges;
    this changes with the position in between. At a cell centre it is that cell's field value (a
    hop to a neighbour and the field's move from it cost the same), so it is the same A* distance
    sampled everywhere. A diagonal hop needs both orthogonally adjacent cells to have a path, as
    the field's no-corner-cutting rule (blocked cells are `UNREACHABLE` in the field).
    """
    cell = cell_of(xy, res, field.shape)
    moves = jp.array(((0, 0),) + _MOVES, jp.int32)
    cand = cell + moves
    f_cand = _at(field, cand, UNREACHABLE)
    diagonal = jp.all(moves != 0, axis=-1)
    corners = (_at(field, cell + moves * jp.array([1, 0]), UNREACHABLE) < UNREACHABLE) & (
        _at(field, cell + moves * jp.array([0, 1]), UNREACHABLE) < UNREACHABLE
    )
    # a straight hop needs only its cell (the point may stand in a cell planned as blocked)
    ok = (f_cand < UNREACHABLE) & (~diagonal | corners)
    hop = jp.linalg.norm(cell_centre(cand, res) - xy, axis=-1)
    return jp.minimum(jp.min(jp.where(ok, f_cand + hop, UNREACHABLE)), UNREACHABLE)


def line_clear(blocked: Bool[Array, "h w"], a: Float[Array, "2"], b: Float[Array, "2"], res: float) -> Bool[Array, ""]:
    """Whether the segment from `a` to `b` (m) passes through no `blocked` cell.

    Exact on the grid: the segment is cut where it crosses the grid lines x = k res and
    y = k res, and the cell of each piece's midpoint is every cell the segment passes through
    (its supercover), so no cell is skipped however thin the corner it clips. A segment that only
    touches a cell's corner or runs along its edge may count that cell or not (a measure-zero
    case). Parts of the segment outside the grid are read as their clipped border cells.
    """
    h, w = blocked.shape
    d = b - a

    def crossings(k_max, a_i, d_i):
        lines = jp.arange(1, k_max, dtype=jp.float32) * res
        safe = jp.where(d_i == 0, 1.0, d_i)
        t = (lines - a_i) / safe
        return jp.where((d_i != 0) & (t > 0) & (t < 1), t, 1.0)

    t = jp.sort(jp.concatenate([jp.zeros((1,)), crossings(w, a[0], d[0]), crossings(h, a[1], d[1]), jp.ones((1,))]))
    mid = a + 0.5 * (t[1:] + t[:-1])[:, None] * d
    cells = cell_of(mid, res, (h, w))
    return ~jp.any(blocked[cells[:, 0], cells[:, 1]])


def descent_path(
    field: Float[Array, "h w"], blocked: Bool[Array, "h w"], start_cell: Int[Array, "2"], res: float, n_steps: int
) -> Int[Array, "n_steps+1 2"]:
    """The A* path from `start_cell` as cells: `n_steps` (static) steepest-descent steps of `field`.

    Each step goes to the allowed 8-neighbour (free, no corner cutting) with the smallest
    field + step cost, i.e. a predecessor on an optimal path, and only if it is strictly nearer the
    goal; the path therefore stays at the goal once there, and stays at the start if the start is
    blocked or cannot reach the goal. Row 0 is `start_cell`.
    """
    h, w = field.shape
    free = ~blocked
    moves = jp.array(_MOVES, jp.int32)
    step_cost = res * jp.where(jp.all(moves != 0, axis=-1), math.sqrt(2.0), 1.0)
    hi = jp.array([h - 1, w - 1])

    def free_at(c: Int[Array, "... 2"]) -> Bool[Array, "..."]:
        return _at(free, c, False)

    def step(cell, _):
        cand = cell + moves
        # the two cells orthogonally adjacent to the move; for a straight move they are the
        # endpoints themselves, so one rule covers both kinds
        ok = (
            free_at(cell)
            & free_at(cand)
            & free_at(cell + moves * jp.array([1, 0]))
            & free_at(cell + moves * jp.array([0, 1]))
        )
        cc = jp.clip(cand, 0, hi)
        f_cand = field[cc[:, 0], cc[:, 1]]
        k = jp.argmin(jp.where(ok, f_cand + step_cost, jp.inf))
        move = ok[k] & (f_cand[k] < field[cell[0], cell[1]])
        nxt = jp.where(move, cand[k], cell)
        return nxt, nxt

    start_cell = start_cell.astype(jp.int32)
    _, cells = jax.lax.scan(step, start_cell, None, length=n_steps)
    return jp.concatenate([start_cell[None], cells], axis=0)


def waypoint(
    field: Float[Array, "h w"],
    blocked: Bool[Array, "h w"],
    start_xy: Float[Array, "2"],
    res: float,
    lookahead: float = 1.5,
    max_path_cells: int = 32,
    goal_xy: Float[Array, "2"] | None = None,
) -> Float[Array, "2"]:
    """Local waypoint w* (m): the farthest point of the A* path still within `lookahead` of the start.

    The path is the cell centres of `descent_path` from the start's cell (`max_path_cells` steps,
    static). "Farthest" is along the path: w* is the last point of the path's first stretch inside
    the lookahead disc, so once the path leaves the disc (say, to go around a thin wall) its
    points that come back into the disc behind the wall are never taken. The straight line from p
    to w* is not checked against obstacles (w* is a path point; at 1.5 m it may clip a corner).
    With `max_path_cells` >= lookahead / res + 2 the path only ends early at the goal.

    Args:
      field: (H, W) `distance_field` of the goal.
      blocked: (H, W) the occupancy the field was computed on.
      start_xy: (2,) agent position p (m).
      res: cell size (m).
      lookahead: d_lookahead (m).
      max_path_cells: path steps followed (static).
      goal_xy: (2,) optional exact goal position, used instead of the goal cell's centre as the
        path's end point, so that near the goal v_guide points at the goal itself.
    Returns:
      (2,) w*; the start cell's centre if no path point is within `lookahead`; `start_xy` itself
      (so v_guide = 0) if the start cell is blocked or cannot reach the goal.
    """
    start = cell_of(start_xy, res, field.shape)
    cells = descent_path(field, blocked, start, res, max_path_cells)
    return lookahead_point(field, cells, start_xy, res, lookahead, goal_xy)


def path_points(
    field: Float[Array, "h w"], cells: Int[Array, "p 2"], res: float, goal_xy: Float[Array, "2"] | None = None
) -> Float[Array, "p 2"]:
    """World points of a `descent_path`: cell centres, the goal cell's replaced by `goal_xy`."""
    pts = cell_centre(cells, res)
    if goal_xy is not None:
        pts = jp.where((path_length(field, cells) == 0.0)[:, None], goal_xy, pts)
    return pts


def lookahead_point(
    field: Float[Array, "h w"],
    cells: Int[Array, "p 2"],
    start_xy: Float[Array, "2"],
    res: float,
    lookahead: float = 1.5,
    goal_xy: Float[Array, "2"] | None = None,
) -> Float[Array, "2"]:
    """w* of `waypoint` from an already computed `descent_path` `cells` (row 0 the start's cell)."""
    pts = path_points(field, cells, res, goal_xy)
    inside = jp.linalg.norm(pts - start_xy, axis=-1) <= lookahead
    n_inside = jp.sum(jp.cumprod(inside))  # length of the first stretch inside the disc
    w_star = pts[jp.maximum(n_inside - 1, 0)]
    return jp.where(path_length(field, cells[0]) < UNREACHABLE, w_star, start_xy)


def unit_vector(vec: Float[Array, "... 2"]) -> Float[Array, "... 2"]:
    """`vec` / ||vec|| along the last axis; the zero vector where ||vec|| is below 1 um."""
    sq = jp.sum(vec**2, axis=-1, keepdims=True)
    ok = sq > _MIN_SQ_NORM
    # the where-guarded rsqrt keeps NaN out of values and gradients for a zero vector
    return jp.where(ok, vec * jax.lax.rsqrt(jp.where(ok, sq, 1.0)), 0.0)


def body_frame(heading: Float[Array, "..."], vec: Float[Array, "... 2"]) -> Float[Array, "... 2"]:
    """World-frame vectors R(-heading) vec in the body frame (x forward, y left)."""
    c, s = jp.cos(heading), jp.sin(heading)
    return jp.stack([c * vec[..., 0] + s * vec[..., 1], -s * vec[..., 0] + c * vec[..., 1]], axis=-1)


def guidance(
    start_xy: Float[Array, "2"], heading: Float[Array, ""], waypoint_xy: Float[Array, "2"]
) -> Float[Array, "2"]:
    """v_guide = R(-heading) (w* - p) / ||w* - p||: unit direction to the waypoint in the body
    frame (x forward, y left); the zero vector when w* is (within 1 um of) p."""
    return body_frame(heading, unit_vector(waypoint_xy - start_xy))


def euclidean_guidance(
    start_xy: Float[Array, "2"], heading: Float[Array, ""], goal_xy: Float[Array, "2"]
) -> Float[Array, "2"]:
    """Euclidean Guidance baseline: body-frame unit vector straight to the goal, obstacles ignored."""
    return guidance(start_xy, heading, goal_xy)


def euclidean_distance(start_xy: Float[Array, "... 2"], goal_xy: Float[Array, "... 2"]) -> Float[Array, "..."]:
    """Euclidean Guidance baseline's D (m): straight-line distance, replacing D_A* in the potential."""
    return jp.linalg.norm(goal_xy - start_xy, axis=-1)
