"""The XLA flags every command line of the project sets before JAX starts (JAX reads `XLA_FLAGS` once).

- `--xla_cpu_enable_concurrency_optimized_scheduler=false`: without it `jit(vmap(mjx.step))` can hang on a
  2-core CPU (MJX_NOTES.md).
- `--xla_gpu_autotune_level=0`: on a GPU, XLA otherwise times candidate kernels for each fusion when a process
  compiles and keeps the fastest. The pick changes from one process to the next, the rounding with it, and a
  rollout of 512 steps turns rounding into other episodes: the same policy, code and starts gave Table I 20x20
  rows from 54.0% to 65.5% in separate H100 processes (results/screens/gpu_determinism/README.md). With
  autotuning off, every process compiles the same kernels and plays the same episodes (three processes on two
  machines), and the rollouts run about 10% slower.

A flag that `XLA_FLAGS` already names keeps the caller's value, e.g. `XLA_FLAGS=--xla_gpu_autotune_level=4`
(XLA's own default) for autotuned kernels. The trainer (`train/mjx_train.py`) and the timing CLIs (`bench`,
`breakdown`, `compute_time`) keep XLA's autotuning unless told otherwise (`autotune=True` below): they measure or
need speed, and their recorded figures were measured with it. Without it training is reproducible but slow: two
16-update trainings from the same policy and seed wrote byte-identical policy files at 39k env-steps/s, against
81k with autotuning, whose policy differed (one H100; results/screens/gpu_determinism/README.md).
`train/mjx_train.py --deterministic`, or `XLA_FLAGS=--xla_gpu_autotune_level=0` for any of them, gives the
evaluation's kernels.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping

DEFAULTS = {
    "--xla_cpu_enable_concurrency_optimized_scheduler": "false",
    "--xla_gpu_autotune_level": "0",
}


def set_defaults(environ: MutableMapping[str, str] = os.environ, *, autotune: bool = False) -> str:
    """Add each of `DEFAULTS` that `environ["XLA_FLAGS"]` does not name (with `autotune`, all but the autotune
    level, so XLA's own applies); returns the flags now in force."""
    flags = environ.get("XLA_FLAGS", "").split()
    named = {f.split("=", 1)[0] for f in flags}
    if autotune:
        named.add("--xla_gpu_autotune_level")
    flags += [f"{k}={v}" for k, v in DEFAULTS.items() if k not in named]
    environ["XLA_FLAGS"] = " ".join(flags)
    return environ["XLA_FLAGS"]
