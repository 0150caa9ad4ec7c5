"""Scratch check quoted in the README ("Where the rounding acts"): the wall lidar of 400 pursuer
triples at the 20x20 Table I spawns with random headings (9,600 rays), at full float32 and with
TF32-rounded products (`sensitivity.tf32_dots`), and MuJoCo C's `mj_ray` on the rays that moved
by more than 0.1 m.

    python results/screens/tf32_scopes_pid_20_s1/lidar_check.py > results/screens/tf32_scopes_pid_20_s1/lidar_check.txt
"""

import os

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_enable_concurrency_optimized_scheduler=false")

import jax  # noqa: E402
import jax.numpy as jp  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from pgf_mjx import arena, rule_eval  # noqa: E402
from pgf_mjx.sensitivity import tf32_dots  # noqa: E402

pe = rule_eval.make_envs(20, 50, {})
env = pe.env
lay, pose = rule_eval.starts(pe, 400, 3)
pose = np.asarray(pose).copy()
pose[..., 2] = np.random.default_rng(0).uniform(-np.pi, np.pi, pose.shape[:2])
params = env.default_params()


def lidar():
    return np.asarray(jax.jit(jax.vmap(lambda i, p: env.sense(i, p, params).wall_lidar))(lay, jp.asarray(pose)))


full = lidar()
with tf32_dots():
    tf = lidar()
d = np.abs(full - tf)
print(f"{d.size} rays: |full - tf32| median {np.median(d):.2e} m, p99 {np.percentile(d, 99):.2e} m, max {d.max():.2f} m")
for thr in (1e-3, 1e-2, 0.1):
    print(f"  share above {thr} m: {(d > thr).mean():.4%}")
group = np.zeros(6, np.uint8)
group[arena.GROUP_STATIC] = 1
for e, r, k in np.argwhere(d > 0.1):
    m = env.host_model(int(np.asarray(lay)[e]))
    data = mujoco.MjData(m)
    mujoco.mj_forward(m, data)
    x, y, th = pose[e, r]
    ang = th + k * np.pi / 4
    hit = mujoco.mj_ray(m, data, np.array([x, y, arena.SENSOR_HEIGHT]), np.array([np.cos(ang), np.sin(ang), 0.0]),
                        group, 1, -1, np.array([-1], np.int32))
    c = min(hit if hit >= 0 else np.inf, env.cfg.lidar_range)
    print(f"  episode {e} pursuer {r} ray {k}: full {full[e, r, k]:.4f} m, tf32 {tf[e, r, k]:.4f} m, MuJoCo C {c:.4f} m")
