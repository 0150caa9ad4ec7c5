"""The XLA flags every command line of the project sets before JAX starts (JAX reads `XLA_FLAGS` once).

- `--xla_cpu_enable_concurrency_optimized_scheduler=false`: without it `jit(vmap(mjx.step))` can hang on a
  2-core CPU.
- `--xla_gpu_autotune_level=0`: on a GPU, XLA otherwise times candidate kernels for each fusion when a process
  compiles and keeps the fastest. The pick changes from one process to the next, the rounding with it, and a
  rollout of 512 steps turns rounding into other episodes (docs/results.md, "How far one run can move"). With
  autotuning off, every process compiles the same kernels and plays the same episodes, a little slower.

A flag that `XLA_FLAGS` already names keeps the caller's value, e.g. `XLA_FLAGS=--xla_gpu_autotune_level=4`
(XLA's own default) for autotuned kernels. The trainer (`train/mjx_train.py`) and the timing CLIs (`bench`,
`breakdown`, `compute_time`) keep XLA's autotuning unless told otherwise (`autotune=True` below): they measure or
need speed, and their recorded figures were measured with it. Without it training is reproducible but slower
(docs/training.md, "Determinism").
`train/mjx_train.py --deterministic`, or `XLA_FLAGS=--xla_gpu_autotune_level=0` for any of them, gives the
evaluation's kernels.
"""

from __future__ import annotations

import os
import sys
import warnings
from collections.abc import MutableMapping

DEFAULTS = {
    "--xla_cpu_enable_concurrency_optimized_scheduler": "false",
    "--xla_gpu_autotune_level": "0",
}


def set_defaults(environ: MutableMapping[str, str] = os.environ, *, autotune: bool = False) -> str:
    """Add each of `DEFAULTS` that `environ["XLA_FLAGS"]` does not name (with `autotune`, all but the autotune
    level, so XLA's own applies); returns the flags now set. XLA reads `XLA_FLAGS` once, when JAX starts its first
    backend (at the first array): a flag added to `os.environ` after that has no effect in this process, and this
    warns (RuntimeWarning) instead of letting it pass silently."""
    flags = environ.get("XLA_FLAGS", "").split()
    named = {f.split("=", 1)[0] for f in flags}
    if autotune:
        named.add("--xla_gpu_autotune_level")
    added = [f"{k}={v}" for k, v in DEFAULTS.items() if k not in named]
    if added and environ is os.environ and backend_started():
        warnings.warn(f"JAX's backend has already started, so {' '.join(added)} will not take effect in this "
                      "process: call pgf_mjx.xla_flags.set_defaults() before anything creates a JAX array",
                      RuntimeWarning, stacklevel=2)
    environ["XLA_FLAGS"] = " ".join(flags + added)
    return environ["XLA_FLAGS"]


def backend_started() -> bool:
    """Whether JAX has started a backend in this process (after which XLA_FLAGS is not read again)."""
    if "jax" not in sys.modules:
        return False
    from jax._src import xla_bridge

    # a JAX without this private helper must not stop every command line (tests/test_xla_flags.py would fail)
    return getattr(xla_bridge, "backends_are_initialized", lambda: False)()
