"""Random Network Distillation (Burda et al. 2018) for the "MAPPO + RND" baseline.

A fixed, randomly initialised target network maps an observation to a feature vector; a predictor
network learns to reproduce it on the observations the policy visits. The prediction error is the
novelty: it falls on states seen often and stays high on new ones. The intrinsic reward is that
error, divided by a running standard deviation of it, for each agent's next observation (zero on
steps that ended an episode, whose next observation belongs to a new one).

Observations enter both networks normalised by RND's own running statistics and clipped to ±5, as
in the paper. All functions are pure; `RNDState` is a pytree that rides in the trainer's state.
"""

from __future__ import annotations

import dataclasses

import flax.linen as nn
import jax
import jax.numpy as jp
import optax
from brax.training.acme import running_statistics, specs
from flax import struct
from jaxtyping import Array, Bool, Float


class Features(nn.Module):
    hidden: int = 256
    out: int = 64

    @nn.compact
    def __call__(self, x):
        x = nn.relu(nn.Dense(self.hidden)(x))
        x = nn.relu(nn.Dense(self.hidden)(x))
        return nn.Dense(self.out)(x)


@struct.dataclass
class RNDState:
    target: dict  # fixed
    params: dict  # the predictor
    opt_state: optax.OptState
    obs_norm: running_statistics.RunningStatisticsState
    error_norm: running_statistics.RunningStatisticsState  # of the raw prediction errors


@dataclasses.dataclass(frozen=True)
class RND:
    obs_size: int
    hidden: int = 256
    out: int = 64
    learning_rate: float = 1e-4
    clip: float = 5.0

    @property
    def module(self) -> Features:
        return Features(self.hidden, self.out)

    @property
    def optimizer(self) -> optax.GradientTransformation:
        return optax.adam(self.learning_rate)

    def init(self, key: jax.Array) -> RNDState:
        k_target, k_pred = jax.random.split(key)
        x = jp.zeros((1, self.obs_size))
        params = self.module.init(k_pred, x)
        return RNDState(
            target=self.module.init(k_target, x), params=params, opt_state=self.optimizer.init(params),
            obs_norm=running_statistics.init_state(specs.Array((self.obs_size,), jp.dtype("float32"))),
            error_norm=running_statistics.init_state(specs.Array((), jp.dtype("float32"))),
        )

    def _input(self, state: RNDState, obs):
        return jp.clip(running_statistics.normalize(obs, state.obs_norm), -self.clip, self.clip)

    def error(self, state: RNDState, obs: Float[Array, "... obs"], params=None) -> Float[Array, "..."]:
        """Mean squared prediction error per observation (the raw novelty)."""
        x = self._input(state, obs)
        target = jax.lax.stop_gradient(self.module.apply(state.target, x))
        pred = self.module.apply(state.params if params is None else params, x)
        return jp.mean((pred - target) ** 2, axis=-1)

    def intrinsic_reward(
        self, state: RNDState, next_obs: Float[Array, "t s obs"], done: Bool[Array, "t s"]
    ) -> tuple[RNDState, Float[Array, "t s"]]:
        """Novelty of each next observation over its running std; 0 where the step ended an episode.
        Updates the error statistics with this batch first."""
        err = self.error(state, next_obs)
        error_norm = running_statistics.update(state.error_norm, err.reshape(-1))
        reward = err / jp.maximum(error_norm.std, 1e-6)
        return state.replace(error_norm=error_norm), jp.where(done, 0.0, reward)

    def update(self, state: RNDState, obs: Float[Array, "n obs"], steps: int = 1) -> tuple[RNDState, Float[Array, ""]]:
        """Observation statistics, then `steps` Adam steps of the predictor on `obs`."""
        state = state.replace(obs_norm=running_statistics.update(state.obs_norm, obs))

        def loss(params):
            return jp.mean(self.error(state, obs, params))

        def step(carry, _):
            params, opt_state = carry
            value, grads = jax.value_and_grad(loss)(params)
            updates, opt_state = self.optimizer.update(grads, opt_state, params)
            return (optax.apply_updates(params, updates), opt_state), value

        (params, opt_state), losses = jax.lax.scan(step, (state.params, state.opt_state), None, steps)
        return state.replace(params=params, opt_state=opt_state), losses[-1]
