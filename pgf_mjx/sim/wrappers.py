"""The batching wrapper and the auto-reset wrapper (Brax's `VmapWrapper` / `AutoResetWrapper` pattern).

Both keep the env's API: `reset(key)` and `step(state, action)`, now over a leading batch axis or
with episodes restarting by themselves.
"""

from __future__ import annotations

import jax
import jax.numpy as jp

from pgf_mjx.sim.env import EnvParams, PursuitEnv, State


class AutoResetWrapper:
    """Replaces an episode's final state by a fresh `reset` (new layout, spawn and key).

    As in Brax: the state returned by the step that ends an episode is already the first state of
    the next one, but keeps that step's `terminated`, `truncated` and `metrics`, so a learner reads
    the end of the episode and bootstraps on `truncated`. Runtime parameters carry over.
    """

    def __init__(self, env: PursuitEnv):
        self.env = env

    def reset(self, key: jax.Array, params: EnvParams | None = None) -> State:
        return self.env.reset(key, params)

    def step(self, state: State, action: jax.Array) -> State:
        return self.env.observe(self.restart(self.env.advance(state, action)))

    def restart(self, nxt: State) -> State:
        """`nxt` (an advanced, not yet sensed state) with ended episodes replaced by fresh spawns,
        still unsensed: the caller senses once (`env.observe`)."""
        key, k_reset = jax.random.split(nxt.key)
        fresh = self.env.spawn(k_reset, nxt.params)
        pick = lambda a, b: jp.where(nxt.done, a, b)  # noqa: E731
        # Only the small fields are chosen: `advance` rewrites the MJX data's qpos, qvel and applied
        # forces from pose and speed every step, so the ended episode's data serves the next one.
        # The choice comes before sensing, so a step casts its rays once either way.
        return nxt.replace(
            pose=pick(fresh.pose, nxt.pose), speed=pick(fresh.speed, nxt.speed),
            layout=pick(fresh.layout, nxt.layout), step=pick(fresh.step, nxt.step),
            key=pick(fresh.key, key),
        )

    def __getattr__(self, name):
        return getattr(self.env, name)


class VmapWrapper:
    """Vectorises `reset` over a batch of keys and `step` over a batch of states and actions."""

    def __init__(self, env):
        self.env = env

    def reset(self, keys: jax.Array, params: EnvParams | None = None) -> State:
        if keys.ndim != 2:
            raise ValueError(f"VmapWrapper.reset takes a batch of keys [B, 2], got shape {keys.shape}")
        return jax.vmap(lambda k: self.env.reset(k, params))(keys)

    def step(self, state: State, action: jax.Array) -> State:
        return jax.vmap(self.env.step)(state, action)

    def __getattr__(self, name):
        return getattr(self.env, name)


def freeze_done(state, nxt):
    """`nxt` with the environments already done in `state` kept as they ended (a batch of
    episodes, or one, run without auto-reset, each frozen at its last step)."""
    done = state.done  # (batch,) or, for one episode, ()
    return jax.tree.map(lambda a, b: jp.where(done.reshape(done.shape + (1,) * (a.ndim - done.ndim)), b, a), nxt, state)
