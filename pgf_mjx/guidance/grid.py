"""The grid convention shared by the belief map, A* and frontier allocation.

An arena [0, L]^2 is rasterised into an (H, W) grid of cell size `res`, H = W = ceil(L / res);
cell (row, col): row is the y index, col the x index; its centre is ((col + 0.5) res, (row + 0.5) res).
The same convention as `pgf_mjx.sim.layout.free_space_grid`.
"""

from __future__ import annotations

import jax.numpy as jp
from jaxtyping import Array, Float, Int


def cell_index(xy: Float[Array, "... 2"], res: float) -> tuple[Int[Array, "..."], Int[Array, "..."]]:
    """Unclipped (row, col) of the cells holding points `xy` (may lie outside the grid)."""
    col = jp.floor(xy[..., 0] / res).astype(jp.int32)
    row = jp.floor(xy[..., 1] / res).astype(jp.int32)
    return row, col


def cell_of(xy: Float[Array, "... 2"], res: float, shape: tuple[int, int]) -> Int[Array, "... 2"]:
    """(row, col) int32 of the cell holding each point `xy` (m), clipped into the (H, W) grid."""
    row, col = cell_index(xy, res)
    return jp.stack([jp.clip(row, 0, shape[0] - 1), jp.clip(col, 0, shape[1] - 1)], axis=-1)


def cell_centre(cell: Int[Array, "... 2"], res: float) -> Float[Array, "... 2"]:
    """World (x, y) in metres of the centre of cell (row, col)."""
    return (cell[..., ::-1].astype(jp.float32) + 0.5) * res


def offsets_to_centres(
    xy: Float[Array, "n 2"], shape: tuple[int, int], res: float
) -> tuple[Float[Array, "n 1 w"], Float[Array, "n h 1"]]:
    """(x_col - x, y_row - y) from each point of `xy` to the cell centres of an (H, W) grid, as one
    row of x and one column of y offsets per point (they broadcast to (n, H, W)): separable, several
    times cheaper than differencing an (H, W, 2) table of centres, with the same values."""
    h, w = shape
    cx = (jp.arange(w) + 0.5) * res
    cy = (jp.arange(h) + 0.5) * res
    return cx[None, None, :] - xy[:, 0, None, None], cy[None, :, None] - xy[:, 1, None, None]


def sq_distance_to_centres(xy: Float[Array, "n 2"], shape: tuple[int, int], res: float) -> Float[Array, "n h w"]:
    """Squared distance (m^2) from each point of `xy` to every cell centre of an (H, W) grid, from
    `offsets_to_centres`: the values of the (H, W, 2)-table form up to a fused multiply-add (1 ulp)
    that XLA may apply to one form and not the other."""
    dx, dy = offsets_to_centres(xy, shape, res)
    return dx**2 + dy**2
