"""One function for a whole batch, however it is vmapped.

`fold_vmaps(flat)` wraps `flat`, a function whose array arguments all share one leading batch
shape (any number of axes, possibly none) and whose outputs have it too, as a
`jax.custom_batching.custom_vmap` function: each `vmap` of it, nested or not, only adds a leading
axis to the same call (unbatched arguments broadcast), so `flat` always sees the whole batch at
once and can choose how to spend work across it (the distance fields' compaction in
`pgf_mjx.guidance.astar`, the allocator's gate in `pgf_mjx.guidance.pgf`).

`flat` may close over constants and jit-traced values, not over values batched by an enclosing
`vmap`. No derivative rule: nothing here is differentiated.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jp


def fold_vmaps(flat: Callable) -> Callable:
    """`flat` as a function whose vmaps fold into its leading batch shape (see the module docstring)."""
    fn = jax.custom_batching.custom_vmap(flat)

    @fn.def_vmap
    def _rule(axis_size: int, in_batched, *args):
        def full(x, batched: bool):
            return x if batched else jp.broadcast_to(x, (axis_size, *jp.shape(x)))

        out = fn(*jax.tree.map(full, list(args), list(in_batched)))
        return out, jax.tree.map(lambda _: True, out)

    return fn
