"""A tiny env with `PGFEnv`'s learner-facing API, for trainer tests and smoke runs (Brax keeps the
same kind of thing as `envs/fast.py`).

N point agents in the unit square steer toward a fixed target; the episode is captured (terminated)
when any agent comes within `capture_radius` of it and truncated after `max_steps`. Each agent is
rewarded for closing its own distance and the team gets a capture bonus. The curriculum stage is
runtime data and scales the capture radius down, so a stage change never recompiles. Auto-resets
inside `step` like `PGFEnv(auto_reset=True)`.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jp
from flax import struct
from jaxtyping import Array, Bool, Float, Int


@struct.dataclass
class FastState:
    pos: Float[Array, "n 2"]
    target: Float[Array, "2"]
    step_count: Int[Array, ""]
    key: jax.Array
    stage: Int[Array, ""]
    obs: Float[Array, "n obs"]
    reward: Float[Array, " n"]
    terminated: Bool[Array, ""]
    truncated: Bool[Array, ""]
    info: dict

    @property
    def done(self) -> Bool[Array, ""]:
        return self.terminated | self.truncated


@dataclasses.dataclass(frozen=True)
class FastEnv:
    n_pursuers: int = 3
    max_steps: int = 24
    capture_radius: float = 0.15
    speed: float = 0.08

    @property
    def observation_size(self) -> int:
        return 4 + self.n_pursuers  # own xy, target - own xy, id one-hot

    @property
    def action_size(self) -> int:
        return 2

    @property
    def action_scale(self) -> tuple[float, float]:
        return (1.0, 1.0)

    def _radius(self, stage):
        return self.capture_radius * (1.0 - 0.1 * stage.astype(jp.float32))

    def _obs(self, pos, target):
        ids = jp.eye(self.n_pursuers)
        return jp.concatenate([pos, target[None] - pos, ids], axis=-1)

    def reset(self, key: jax.Array, stage: jax.Array | int = 0) -> FastState:
        key, k_pos, k_target = jax.random.split(key, 3)
        pos = jax.random.uniform(k_pos, (self.n_pursuers, 2))
        target = jax.random.uniform(k_target, (2,))
        n = self.n_pursuers
        return FastState(
            pos=pos, target=target, step_count=jp.int32(0), key=key, stage=jp.int32(stage),
            obs=self._obs(pos, target), reward=jp.zeros((n,)), terminated=jp.bool_(False),
            truncated=jp.bool_(False), info={"reward/approach": jp.zeros((n,)), "reward/capture": jp.zeros((n,))},
        )

    def with_stage(self, state: FastState, stage) -> FastState:
        return state.replace(stage=jp.int32(stage))

    def step(self, state: FastState, action: Float[Array, "n 2"]) -> FastState:
        pos = jp.clip(state.pos + self.speed * jp.clip(action, -1.0, 1.0), 0.0, 1.0)
        d0 = jp.linalg.norm(state.pos - state.target, axis=-1)
        d1 = jp.linalg.norm(pos - state.target, axis=-1)
        terminated = jp.any(d1 < self._radius(state.stage))
        step_count = state.step_count + 1
        truncated = (step_count >= self.max_steps) & ~terminated
        approach = 10.0 * (d0 - d1)
        capture = jp.where(terminated, 5.0, 0.0) * jp.ones((self.n_pursuers,))
        fresh = self.reset(state.key, state.stage)
        done = terminated | truncated
        pos = jp.where(done, fresh.pos, pos)
        target = jp.where(done, fresh.target, state.target)
        return FastState(
            pos=pos, target=target, step_count=jp.where(done, 0, step_count),
            key=jp.where(done, fresh.key, jax.random.fold_in(state.key, 1)), stage=state.stage,
            obs=self._obs(pos, target), reward=approach + capture, terminated=terminated,
            truncated=truncated, info={"reward/approach": approach, "reward/capture": capture},
        )
