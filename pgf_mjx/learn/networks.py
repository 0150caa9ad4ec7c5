"""The shared recurrent actor-critic of PGF-MAPPO (docs/training.md, "Network").

One trunk, shared by actor and critic: a 2-layer MLP (512 units, LayerNorm, Tanh) and a GRU (512),
then two linear heads: the actor's Gaussian parameters (mean and pre-softplus scale, as Brax's
`NormalTanhDistribution` takes them: tanh-squashed actions in [-1, 1]^2) and the critic's V(o_i)
from the agent's own observation. With 53 inputs that is 1,869,829 parameters (≈ 1.87 M, 7.5 MB in
float32). `shared_trunk=False` gives actor and critic a trunk each (≈ 3.74 M).

Everything is per agent (parameters shared across agents): the batch axis is envs × agents folded
together (`mappo.batchify`).
"""

from __future__ import annotations

import dataclasses

import flax.linen as nn
import jax
import jax.numpy as jp
from brax.training import distribution
from jaxtyping import Array, Bool, Float


class Trunk(nn.Module):
    """MLP encoder (LayerNorm, Tanh) and a GRU cell: one step for a batch of agents."""

    hidden: int = 512
    layers: int = 2

    @nn.compact
    def __call__(self, h: Float[Array, "b hidden"], obs: Float[Array, "b obs"]):
        x = obs
        for i in range(self.layers):
            x = nn.tanh(nn.LayerNorm(name=f"norm_{i}")(nn.Dense(self.hidden, name=f"dense_{i}")(x)))
        h, y = nn.GRUCell(self.hidden, name="gru")(h, x)
        return h, y


class ActorCritic(nn.Module):
    """One recurrent step: (h, obs) -> (h', action distribution parameters, value).

    The hidden state is (batch, hidden) with a shared trunk, (batch, 2 * hidden) with two trunks
    (actor's first).
    """

    action_size: int = 2
    hidden: int = 512
    shared_trunk: bool = True

    @nn.compact
    def __call__(self, h: Float[Array, "b hs"], obs: Float[Array, "b obs"]):
        if self.shared_trunk:
            h, y = Trunk(self.hidden, name="trunk")(h, obs)
            y_pi = y_v = y
        else:
            h_pi, y_pi = Trunk(self.hidden, name="actor_trunk")(h[:, : self.hidden], obs)
            h_v, y_v = Trunk(self.hidden, name="critic_trunk")(h[:, self.hidden :], obs)
            h = jp.concatenate([h_pi, h_v], axis=-1)
        logits = nn.Dense(2 * self.action_size, name="actor", kernel_init=nn.initializers.variance_scaling(0.01, "fan_in", "truncated_normal"))(y_pi)
        value = nn.Dense(1, name="critic")(y_v)[..., 0]
        return h, logits, value


@dataclasses.dataclass(frozen=True)
class Networks:
    """The module, its action distribution (Brax's tanh-Gaussian) and the hidden-state size."""

    module: ActorCritic
    dist: distribution.NormalTanhDistribution
    obs_size: int

    @property
    def hidden_size(self) -> int:
        m = self.module
        return m.hidden if m.shared_trunk else 2 * m.hidden

    def init(self, key: jax.Array):
        h = jp.zeros((1, self.hidden_size))
        return self.module.init(key, h, jp.zeros((1, self.obs_size)))

    def initial_hidden(self, batch: int) -> Float[Array, "b hs"]:
        return jp.zeros((batch, self.hidden_size))

    def apply(self, params, h, obs):
        """One step; see `ActorCritic`."""
        return self.module.apply(params, h, obs)

    def unroll(
        self,
        params,
        h0: Float[Array, "b hs"],
        obs: Float[Array, "t b obs"],
        done: Bool[Array, "t b"],
    ):
        """The policy over a sequence: step t sees the hidden state that steps < t left, zeroed
        after every step whose `done` is set (the env auto-resets inside its step, so the state
        after a done belongs to a new episode).

        Returns:
          logits [T, B, 2 A], values [T, B], and the hidden state after the last step [B, hs].
        """

        def step(h, x):
            o, d = x
            h, logits, value = self.apply(params, h, o)
            return jp.where(d[:, None], 0.0, h), (logits, value)

        h, (logits, values) = jax.lax.scan(step, h0, (obs, done))
        return logits, values, h


def make_networks(obs_size: int, action_size: int = 2, hidden: int = 512, shared_trunk: bool = True) -> Networks:
    """The PGF-MAPPO actor-critic for `obs_size` inputs (53 for 3 pursuers)."""
    return Networks(
        module=ActorCritic(action_size=action_size, hidden=hidden, shared_trunk=shared_trunk),
        dist=distribution.NormalTanhDistribution(event_size=action_size),
        obs_size=obs_size,
    )


def count_params(params) -> int:
    return sum(int(x.size) for x in jax.tree.leaves(params))
