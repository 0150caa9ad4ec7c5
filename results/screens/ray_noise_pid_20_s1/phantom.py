"""Phantom obstacles: cells of the team map believed occupied whose centre is free in the true
layout, at the end of PID episodes (dense 20x20, Table I starts of seed 1, the first N episodes),
per variant of `ray_noise.py`:

    PYTHONPATH=. python results/screens/ray_noise_pid_20_s1/phantom.py N VARIANT [VARIANT ...]

Output of `... phantom.py 32 full gauss_map:0.002 gausshit_map:0.002` (2-core CPU) in phantom.txt.
Without noise most of these cells are real: a cell an obstacle's circle cuts but whose centre is
outside it.
"""
import sys
import time
from pathlib import Path

import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import ray_noise  # noqa: E402

from pgf_mjx import belief, evaluate  # noqa: E402

N = int(sys.argv[1]) if len(sys.argv) > 1 else 32
ev = evaluate.Evaluator(20, N, 50, 512, 1, "eval", "dense")
for variant in sys.argv[2:]:
    kind, _, value = variant.partition(":")
    ray_noise.patch(kind, float(value or 0)); jax.clear_caches(); evaluate._COMPILED.clear()
    t0 = time.time()
    last, _ = ev.trace({}, None, lambda pe, s: s.env.metrics.steps)
    pe = ev._env({})
    free = np.asarray(pe._free)[np.asarray(ev.lay)]  # (N,h,w) True free
    team = np.asarray(last.layer.belief.team)
    occ = team == belief.OCCUPIED
    phantom = occ & free
    missed = (team == belief.FREE) & ~free
    print(variant, f"{time.time()-t0:.0f}s captured {np.asarray(last.env.terminated).mean():.3f}",
          "occ/ep", occ.sum((1,2)).mean(), "phantom/ep", phantom.sum((1,2)).mean(),
          "free-but-wall/ep", missed.sum((1,2)).mean(), flush=True)
