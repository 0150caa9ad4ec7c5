"""The 5-stage curriculum as data (PGF-MAPPO, Methodology E; all stages on the fixed 10x10 map).

Values the paper leaves open are the project's choice (docs/training.md, "Segments and curriculum"): evader 1.0 m/s in
stages 1-3, stage 3's penalties as stages 1-2, stage 4's R_fov 2.0 m, exploration scale 1 except
the "boosted" stage 3 (x2). A stage is picked by a traced index, so the env step never recompiles
when the curriculum advances.
"""

from __future__ import annotations

import jax.numpy as jp
import numpy as np
from flax import struct
from jaxtyping import Array, Float

from pgf_mjx.sim.env import EnvParams

#            R_fov  evader v_max  time penalty  collision penalty  exploration scale
STAGES = (
    (10.0, 1.0, -0.5, -10.0, 1.0),  # 1 warm-up
    (4.0, 1.0, -0.5, -10.0, 1.0),  # 2 warm-up
    (1.5, 1.0, -0.5, -10.0, 2.0),  # 3 information bottleneck (boosted exploration)
    (2.0, 1.1, -2.0, -20.0, 1.0),  # 4 hard constraints
    (2.0, 1.3, -2.0, -20.0, 1.0),  # 5 hard constraints = evaluation setting
)
N_STAGES = len(STAGES)


@struct.dataclass
class Stage:
    r_fov: Float[Array, ""]
    evader_v_max: Float[Array, ""]
    time_penalty: Float[Array, ""]  # per step (negative)
    collision_penalty: Float[Array, ""]  # per collision (negative)
    exploration_scale: Float[Array, ""]

    def env_params(self) -> EnvParams:
        return EnvParams(r_fov=self.r_fov, evader_v_max=self.evader_v_max)


_TABLE = np.asarray(STAGES, dtype=np.float32)  # numpy: importing the module starts no JAX backend (xla_flags)


def stage(index) -> Stage:
    """Stage `index` (0-based, may be traced; clipped to the table)."""
    row = jp.asarray(_TABLE)[jp.clip(jp.asarray(index), 0, N_STAGES - 1)]
    return Stage(*(row[i] for i in range(row.shape[0])))
