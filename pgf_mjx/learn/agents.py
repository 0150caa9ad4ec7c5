"""Agents folded into the batch: parameter sharing runs one network over every agent of every env,
row `env * n_agents + agent` for observations, actions, rewards, dones and hidden states alike."""

from __future__ import annotations

import jax.numpy as jp
from jaxtyping import Array, Float


def batchify(x: Float[Array, "b n ..."]) -> Float[Array, "bn ..."]:
    """(envs, agents, ...) -> (envs * agents, ...): row `env * n_agents + agent`."""
    return x.reshape((x.shape[0] * x.shape[1],) + x.shape[2:])


def unbatchify(x: Float[Array, "bn ..."], n_agents: int) -> Float[Array, "b n ..."]:
    """Inverse of `batchify`."""
    if x.shape[0] % n_agents:
        raise ValueError(f"leading axis {x.shape[0]} is not a multiple of n_agents={n_agents}")
    return x.reshape((x.shape[0] // n_agents, n_agents) + x.shape[1:])


def per_agent(x: Float[Array, "b ..."], n_agents: int) -> Float[Array, "bn ..."]:
    """An env-level array (done, terminated, ...) repeated for each agent, in `batchify`'s order."""
    return batchify(jp.broadcast_to(x[:, None], (x.shape[0], n_agents) + x.shape[1:]))
