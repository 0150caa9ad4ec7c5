"""Scratch check: the pursuers' static rays (8 wall-lidar rays and the belief map's 32) along
full-precision PID rollouts on dense 20x20 (Table I starts, seed 1), re-cast on the same poses
with TF32-rounded products (`sensitivity.tf32_dots`). Where do the two differ, and by how much?

    PYTHONPATH=. python results/screens/tf32_rays_in_rollout/rays_check.py > results/screens/tf32_rays_in_rollout/rays_check.txt
"""

import os

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_enable_concurrency_optimized_scheduler=false")

import jax  # noqa: E402
import jax.numpy as jp  # noqa: E402
import numpy as np  # noqa: E402

from pgf_mjx import pid, rule_eval, wrappers  # noqa: E402
from pgf_mjx.sensitivity import tf32_dots  # noqa: E402

ENVS, STEPS, SEED = 64, 512, 1
pe = rule_eval.make_envs(20, 50, {})
env = pe.env
lay, pose0 = rule_eval.starts(pe, ENVS, SEED)
keys = jax.random.split(jax.random.PRNGKey(SEED + 1), ENVS)


def body(s, _):
    a = jax.vmap(lambda st: pid.pid_action(pe, st))(s)
    nxt = wrappers.freeze_done(s, jax.vmap(pe.step)(s, a))
    return nxt, (s.env.pose, s.env.done)


@jax.jit
def rollout(lay, pose, keys):
    s0 = jax.vmap(pe.reset_to)(lay, pose, keys)
    return jax.lax.scan(body, s0, None, STEPS)[1]


poses, done = rollout(lay, pose0, keys)  # (t, e, r, 3), (t, e)
live = ~np.asarray(done).T.ravel()  # (e t)
P = jp.asarray(np.asarray(poses).transpose(1, 0, 2, 3).reshape(-1, *poses.shape[2:]))[live]
L = jp.asarray(np.repeat(np.asarray(lay), STEPS))[live]
params = env.default_params()


def cast(lay, pose):
    f = jax.jit(jax.vmap(lambda i, p: (env.sense(i, p, params).wall_lidar, env.static_rays(i, p, 32))))
    out = [f(lay[i:i + 4096], pose[i:i + 4096]) for i in range(0, len(lay), 4096)]
    return [np.concatenate([np.asarray(o[k]) for o in out]) for k in range(2)]


wall, rays = cast(L, P)
with tf32_dots():
    wall_t, rays_t = cast(L, P)
print(f"{len(L)} live pursuer-team states of {ENVS} PID episodes (full precision), seed {SEED}")
for name, a, b in (("wall lidar (8)", wall, wall_t), ("map rays (32)", rays, rays_t)):
    d = np.abs(a - b)
    print(f"{name}: {d.size} rays, |full - tf32| median {np.median(d):.2e}, p99 {np.percentile(d, 99):.2e}, max {d.max():.2f} m")
    for thr in (1e-3, 1e-2, 0.1, 1.0):
        print(f"  share above {thr:g} m: {(d > thr).mean():.4%}")
    big = d > 0.1
    print(f"  of those above 0.1 m: full < tf32 {np.mean(a[big] < b[big]):.1%}; full at range {np.mean(a[big] >= 9.999):.1%}, "
          f"tf32 at range {np.mean(b[big] >= 9.999):.1%}; full < 1 m {np.mean(a[big] < 1):.1%}, tf32 < 1 m {np.mean(b[big] < 1):.1%}")
g = pid.PIDGains()
ahead = lambda w: np.min(w[..., [0, 1, -1]], axis=-1)  # noqa: E731  (the rays pid_action slows down on)
sa, sb = (np.clip(ahead(w) / g.slow_distance, g.min_slow_speed, 1) for w in (wall, wall_t))
ds = np.abs(sa - sb)
print(f"PID slow-down factor (ahead rays < {g.slow_distance} m): differs by > 0.01 in {(ds > 0.01).mean():.4%} of pursuer-steps, "
      f"> 0.1 in {(ds > 0.1).mean():.4%}; slowed at all: full {(sa < 1).mean():.2%}, tf32 {(sb < 1).mean():.2%}")
