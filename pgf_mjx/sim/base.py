"""The env contract, as Brax's `envs/base.py` has one: what a controller, a learner or an evaluator
may rely on. `PursuitEnv`, the PGF env, `FastEnv` and the wrappers implement it; the trainer takes
any `LearnerEnv`. Protocols, so an env needs no base class: `isinstance(env, LearnerEnv)` checks
that the members are there."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import jax


@runtime_checkable
class EnvState(Protocol):
    """One env's state: a pytree. Episodes end on capture (`terminated`) or at the time limit (`truncated`)."""

    terminated: jax.Array
    truncated: jax.Array

    @property
    def done(self) -> jax.Array: ...


@runtime_checkable
class Env(Protocol):
    """Pure, unbatched `reset(key)` / `step(state, action)`: jit and vmap them. `action` is
    (n_pursuers, action_size) in the env's units, at most `action_scale` per component."""

    @property
    def n_pursuers(self) -> int: ...

    @property
    def action_size(self) -> int: ...

    @property
    def action_scale(self) -> tuple[float, ...]: ...

    @property
    def max_steps(self) -> int: ...

    def reset(self, key: jax.Array) -> Any: ...

    def step(self, state: Any, action: jax.Array) -> Any: ...


@runtime_checkable
class LearnerState(EnvState, Protocol):
    """What a learner reads after a step: per-agent observations (n_pursuers, observation_size) and
    rewards (n_pursuers,), and `info`, a dict of scalar metrics."""

    obs: jax.Array
    reward: jax.Array
    info: dict


@runtime_checkable
class LearnerEnv(Env, Protocol):
    """An `Env` a learner trains on: observations, a curriculum stage that is runtime data (`reset(key,
    stage)`, `with_stage`), and episodes that restart inside `step` (auto-reset)."""

    @property
    def observation_size(self) -> int: ...

    def with_stage(self, state: Any, stage: jax.Array | int) -> Any: ...


def missing_members(env: object, protocol: type) -> list[str]:
    """The members of `protocol` that `env` lacks (for an error that names them)."""
    names = [n for n in dir(protocol) if not n.startswith("_") and n not in ("register",)]
    return [n for n in names if not hasattr(env, n)]
