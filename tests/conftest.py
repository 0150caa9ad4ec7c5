"""Shared, session-scoped compiled functions: MJX compilation takes tens of seconds on CPU.

The XLA flags must be set before JAX is imported: without the scheduler flag `jit(vmap(mjx.step))`
can hang on the 2-core CPU (see the project's MJX notes).
"""

import os
import tempfile

# The suite is compile-bound: LLVM optimisation level 0 compiles faster than it runs slower
# (test_evader.py 62 s -> 54 s on the 2-core CPU).
os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_backend_optimization_level=0").strip()
# and the flags every command line sets (pgf_mjx/xla_flags.py, which imports no JAX), so a test that calls a
# command's main adds none after JAX has started
from pgf_mjx import xla_flags  # noqa: E402

xla_flags.set_defaults()
# Compiled executables go to JAX's persistent cache, shared by the two xdist workers (files that
# compile the same program compile it once: from an empty cache 509 s -> 420 s for the suite, back
# to back on the 2-core CPU) and by later runs. JAX keys an entry on the program, the XLA flags
# above and its own version, so a stale entry is never used; the cache is capped at 1 GiB (least
# recently used go). JAX_COMPILATION_CACHE_DIR sets another folder,
# JAX_ENABLE_COMPILATION_CACHE=false turns it off.
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", os.path.join(tempfile.gettempdir(), "pgf_mjx_test_jax_cache"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.5")
os.environ.setdefault("JAX_COMPILATION_CACHE_MAX_SIZE", str(2**30))
os.environ.setdefault("MUJOCO_GL", "egl")
# the suite is a CPU suite (CI has no GPU): references and tolerances are those of CPU float32
os.environ.setdefault("JAX_PLATFORMS", "cpu")

import jax  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from pgf_mjx.sim import layout, wrappers  # noqa: E402
from pgf_mjx.sim.config import make_config  # noqa: E402
from pgf_mjx.sim.env import PursuitEnv  # noqa: E402


class Compiled:
    """An env with its jitted reset/step (unbatched and batched)."""

    def __init__(self, env: PursuitEnv):
        self.env = env
        self.reset = jax.jit(env.reset)
        self.step = jax.jit(env.step)
        self.vreset = jax.jit(jax.vmap(env.reset))
        self.vstep = jax.jit(jax.vmap(env.step))
        auto = wrappers.AutoResetWrapper(env)
        self.auto_step = jax.jit(jax.vmap(auto.step))


@pytest.fixture(scope="session")
def train_env() -> Compiled:
    """The 10x10 training arena, 3 pursuers."""
    return Compiled(PursuitEnv(make_config()))


@pytest.fixture(scope="session")
def dense_env() -> Compiled:
    """A 20x20 arena with a bank of 4 evaluation layouts (36 obstacles each)."""
    return Compiled(PursuitEnv(make_config(arena_size=20.0, layout_set="eval", n_layouts=4, n_spawn_configs=8)))


@pytest.fixture(scope="session")
def open_layout() -> layout.Layout:
    return layout.Layout(10.0, np.zeros((0, 2)), np.zeros((0,)), seed=None)
