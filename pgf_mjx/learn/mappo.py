"""Shared recurrent MAPPO, adapted from Brax PPO (`brax.training.agents.ppo`).

Taken from Brax as they are: the running observation statistics (`acme.running_statistics`), the
tanh-Gaussian action distribution (`distribution.NormalTanhDistribution`), GAE
(`ppo.losses.compute_gae`, with its truncation handling) and the clipped-surrogate loss structure.
Changed for a recurrent, multi-agent policy (docs/training.md, "What comes from Brax and what changed"):

- agents are folded into the batch by one `batchify` / `unbatchify` / `per_agent` trio: the
  sequence index is `env * n_agents + agent` for observations, actions, rewards, dones and hidden
  states alike (parameter sharing, a decentralized critic on the agent's own observation);
- the GRU state is carried through the rollout scan and zeroed after every step that ended an
  episode (the env auto-resets inside its step); each unroll stores its initial hidden state, and
  the loss replays every sequence from it (`Networks.unroll`: backpropagation through time);
- minibatches are sets of whole sequences (shuffled over sequences, never across time);
- data parallelism through `jax.sharding`: the env batch is split over a 1-D device mesh and the
  parameters replicated; the code is written for the global batch, so one device or eight run the
  same computation (no pmap, which breaks on JAX 0.11).

The trainer is small functions (`make_networks` in `networks.py`, `rollout`, `compute_gae`, `loss`,
`sgd_epochs`, `update`) and a host loop (`train`) that runs the curriculum, logs and checkpoints.

Segments: every `checkpoint_every` updates all episodes restart, a checkpoint is written and the
curriculum decides. A checkpoint then holds no env state, `--resume` reproduces an uninterrupted
run exactly, and the capture rate that drives the curriculum is unbiased: it counts only the
episodes that started early enough in the segment (at least T_max steps before its end) to end
inside it, captured or truncated. (Counting whatever ended in an update would read ~1.0 whenever
the arenas started together, since captures end before any truncation can.)
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from typing import Any, Callable

import jax
import jax.numpy as jp
import numpy as np
import optax
from brax.training.acme import running_statistics, specs
from brax.training.agents.ppo import losses as brax_losses
from flax import struct
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P
from jaxtyping import Array, Bool, Float, Int

from pgf_mjx.guidance import curriculum
from pgf_mjx.learn.agents import batchify, per_agent, unbatchify  # noqa: F401  (part of this module's API)
from pgf_mjx.learn.networks import Networks, make_networks
from pgf_mjx.learn.config import (  # noqa: F401  (part of this module's API)
    MAP_SWITCHES, PGF_SWITCHES, PRESETS, TrainConfig, make_train_config, make_training,
)
from pgf_mjx.sim.base import LearnerEnv, missing_members


# -- state --------------------------------------------------------------------------------------


@struct.dataclass
class TrainState:
    params: Any
    opt_state: Any
    normalizer: running_statistics.RunningStatisticsState
    key: jax.Array
    stage: jax.Array  # curriculum stage (0-based), runtime data of the env
    update: jax.Array  # updates done
    env_steps: jax.Array
    stage_env_steps: jax.Array
    success: jax.Array  # smoothed capture rate in the current stage
    rnd: Any = None  # rnd.RNDState when cfg.rnd_coef > 0


@struct.dataclass
class Carry:
    """What the rollout carries from one update to the next (never checkpointed)."""

    env_state: Any  # batched env state (B, ...)
    hidden: Float[Array, "bn hs"]
    episode_return: Float[Array, " b"]  # team-mean return of the running episodes
    episode_length: Float[Array, " b"]  # steps of the running episodes so far
    episode_start: Int[Array, " b"]  # segment step at which the running episode began


@struct.dataclass
class Batch:
    """One unroll, time-major, S = envs * agents sequences."""

    obs: Float[Array, "t1 s obs"]  # T + 1 observations (the last one bootstraps)
    raw_action: Float[Array, "t s a"]  # pre-tanh samples
    log_prob: Float[Array, "t s"]
    reward: Float[Array, "t s"]
    termination: Float[Array, "t s"]
    truncation: Float[Array, "t s"]
    done: Bool[Array, "t s"]
    hidden0: Float[Array, "s hs"]


# -- the pieces ---------------------------------------------------------------------------------


def compute_gae(
    truncation: Float[Array, "t s"],
    termination: Float[Array, "t s"],
    rewards: Float[Array, "t s"],
    values: Float[Array, "t s"],
    bootstrap_value: Float[Array, " s"],
    gae_lambda: float,
    discount: float,
):
    """GAE targets and advantages (Brax's `compute_gae`): terminations cut the bootstrap,
    truncated steps (time limit; the next observation is already a new episode's) get zero
    advantage and their value target is the value itself."""
    return brax_losses.compute_gae(
        truncation=truncation, termination=termination, rewards=rewards, values=values,
        bootstrap_value=bootstrap_value, lambda_=gae_lambda, discount=discount,
    )


def _normalize(normalizer, obs, cfg: TrainConfig):
    if not cfg.normalize_observations:
        return obs
    return running_statistics.normalize(obs, normalizer, max_abs_value=cfg.obs_clip)


def rollout(env, nets: Networks, cfg: TrainConfig, params, normalizer, carry: Carry, key: jax.Array,
            env_step: Callable | None = None):
    """`cfg.unroll_length` steps of every env under the stochastic policy; `env_step(states,
    actions)` steps the batch (default `jax.vmap(env.step)`; the trainer shards it over devices).

    Returns:
      the carry after the unroll, the `Batch`, and per-step metrics summed over the unroll.
    """
    n = env.n_pursuers
    scale = jp.asarray(env.action_scale, jp.float32)
    env_step = jax.vmap(env.step) if env_step is None else env_step

    def step(c: Carry, k):
        es = c.env_state
        obs = batchify(es.obs)
        h, logits, _ = nets.apply(params, c.hidden, _normalize(normalizer, obs, cfg))
        raw = nets.dist.sample_no_postprocessing(logits, k)
        log_prob = nets.dist.log_prob(logits, raw)
        action = unbatchify(nets.dist.postprocess(raw), n) * scale
        nxt = env_step(es, action)
        done = nxt.done
        h = jp.where(per_agent(done, n)[:, None], 0.0, h)
        ret = c.episode_return + jp.mean(nxt.reward, axis=-1)
        length = c.episode_length + 1.0
        # episodes that started early enough to end inside the segment (unbiased capture rate)
        counted = done & (c.episode_start + env.max_steps <= cfg.checkpoint_every * cfg.unroll_length)
        out = dict(
            obs=obs, raw_action=raw, log_prob=log_prob, reward=batchify(nxt.reward),
            termination=per_agent(nxt.terminated, n).astype(jp.float32),
            truncation=per_agent(nxt.truncated, n).astype(jp.float32), done=per_agent(done, n),
        )
        stats = dict(
            episodes=jp.sum(done), captures=jp.sum(nxt.terminated),
            counted_episodes=jp.sum(counted), counted_captures=jp.sum(counted & nxt.terminated),
            episode_return=jp.sum(jp.where(done, ret, 0.0)), episode_length=jp.sum(jp.where(done, length, 0.0)),
            **{k_: jp.mean(v) for k_, v in nxt.info.items()},
        )
        # the next episode starts at this segment step + 1 = episode_start + length
        c = Carry(env_state=nxt, hidden=h, episode_return=jp.where(done, 0.0, ret),
                  episode_length=jp.where(done, 0.0, length),
                  episode_start=jp.where(done, c.episode_start + length.astype(jp.int32), c.episode_start))
        return c, (out, stats)

    last, (data, stats) = jax.lax.scan(step, carry, jax.random.split(key, cfg.unroll_length))
    obs = jp.concatenate([data["obs"], batchify(last.env_state.obs)[None]], axis=0)
    batch = Batch(
        obs=obs, raw_action=data["raw_action"], log_prob=data["log_prob"], reward=data["reward"],
        termination=data["termination"], truncation=data["truncation"], done=data["done"],
        hidden0=carry.hidden,
    )
    summed = ("episodes", "captures", "counted_episodes", "counted_captures", "episode_return", "episode_length")
    stats = {k: jp.sum(v, axis=0) if k in summed else jp.mean(v, axis=0) for k, v in stats.items()}
    return last, batch, stats


def loss(params, normalizer, batch: Batch, key: jax.Array, nets: Networks, cfg: TrainConfig):
    """PPO loss of a minibatch of whole sequences, replayed from their stored hidden states.

    Brax's structure (`ppo.losses.compute_ppo_loss`): GAE with the current critic, clipped
    surrogate, 0.5 * vf_coef * squared value error, entropy bonus.
    """
    t = batch.raw_action.shape[0]
    obs = _normalize(normalizer, batch.obs, cfg)
    logits, values, h_last = nets.unroll(params, batch.hidden0, obs[:t], batch.done)
    _, _, bootstrap = nets.apply(params, h_last, obs[t])
    vs, advantages = compute_gae(
        batch.truncation, batch.termination, batch.reward * cfg.reward_scaling, values, bootstrap,
        cfg.gae_lambda, cfg.discount,
    )
    # truncated steps carry no advantage (their next observation is another episode's): they are
    # left out of the advantage statistics and of the policy loss
    valid = 1.0 - batch.truncation
    n_valid = jp.maximum(jp.sum(valid), 1.0)
    if cfg.normalize_advantage:
        mean = jp.sum(advantages * valid) / n_valid
        std = jp.sqrt(jp.sum(((advantages - mean) ** 2) * valid) / n_valid)
        advantages = (advantages - mean) / (std + 1e-8) * valid
    log_prob = nets.dist.log_prob(logits, batch.raw_action)
    rho = jp.exp(log_prob - batch.log_prob)
    surrogate = jp.minimum(rho * advantages, jp.clip(rho, 1 - cfg.clip_epsilon, 1 + cfg.clip_epsilon) * advantages)
    policy_loss = -jp.sum(surrogate * valid) / n_valid
    value_loss = 0.5 * cfg.vf_coef * jp.mean((vs - values) ** 2)
    entropy = jp.mean(nets.dist.entropy(logits, key))
    total = policy_loss + value_loss - cfg.entropy_cost * entropy
    return total, {
        "loss/total": total, "loss/policy": policy_loss, "loss/value": value_loss, "loss/entropy": entropy,
        "approx_kl": jp.mean(batch.log_prob - log_prob),
        "clip_fraction": jp.mean((jp.abs(rho - 1.0) > cfg.clip_epsilon).astype(jp.float32)),
    }


def make_optimizer(cfg: TrainConfig) -> optax.GradientTransformation:
    return optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), optax.adam(cfg.learning_rate))


def sgd_epochs(params, opt_state, normalizer, batch: Batch, key, nets: Networks, cfg: TrainConfig, optimizer,
               place: Callable[[Batch], Batch] = lambda b: b):
    """`num_epochs` passes over the unroll in `num_minibatches` minibatches of whole sequences.

    `place` lays a minibatch out over the devices (`Trainer` splits its sequences over the mesh,
    so every device runs the recurrent loss on its share and the gradients are all-reduced).
    """
    s = batch.hidden0.shape[0]
    mb = s // cfg.num_minibatches
    grad_fn = jax.value_and_grad(loss, has_aux=True)

    def minibatch_step(carry, x):
        params, opt_state = carry
        idx, k = x
        sub = Batch(
            obs=batch.obs[:, idx], raw_action=batch.raw_action[:, idx], log_prob=batch.log_prob[:, idx],
            reward=batch.reward[:, idx], termination=batch.termination[:, idx],
            truncation=batch.truncation[:, idx], done=batch.done[:, idx], hidden0=batch.hidden0[idx],
        )
        sub = place(sub)
        (_, metrics), grads = grad_fn(params, normalizer, sub, k, nets, cfg)
        updates, opt_state = optimizer.update(grads, opt_state, params)
        params = optax.apply_updates(params, updates)
        metrics["grad_norm"] = optax.tree.norm(grads)
        return (params, opt_state), metrics

    def epoch(carry, k):
        k_perm, k_loss = jax.random.split(k)
        order = jax.random.permutation(k_perm, s)[: mb * cfg.num_minibatches].reshape(cfg.num_minibatches, mb)
        return jax.lax.scan(minibatch_step, carry, (order, jax.random.split(k_loss, cfg.num_minibatches)))

    (params, opt_state), metrics = jax.lax.scan(epoch, (params, opt_state), jax.random.split(key, cfg.num_epochs))
    return params, opt_state, jax.tree.map(jp.mean, metrics)


def update(env, nets: Networks, cfg: TrainConfig, optimizer, ts: TrainState, carry: Carry,
           place: Callable[[Batch], Batch] = lambda b: b, env_step: Callable | None = None):
    """One PPO update: rollout at the state's curriculum stage (`env_step` as in `rollout`),
    normalizer update (before SGD, as in Brax), SGD epochs."""
    key, k_roll, k_sgd = jax.random.split(ts.key, 3)
    es = jax.vmap(env.with_stage, (0, None))(carry.env_state, ts.stage)
    carry = carry.replace(env_state=es)
    carry, batch, stats = rollout(env, nets, cfg, ts.params, ts.normalizer, carry, k_roll, env_step)
    rnd_state = ts.rnd
    if cfg.rnd_coef > 0:
        from pgf_mjx.learn.rnd import RND

        rnd = RND(nets.obs_size)
        rnd_state, intrinsic = rnd.intrinsic_reward(rnd_state, batch.obs[1:], batch.done)
        # added before `loss` scales rewards by reward_scaling, so rnd_coef is in scaled units
        batch = batch.replace(reward=batch.reward + (cfg.rnd_coef / cfg.reward_scaling) * intrinsic)
        rnd_state, rnd_loss = rnd.update(rnd_state, batch.obs[:-1].reshape(-1, nets.obs_size), cfg.rnd_steps)
        stats = {**stats, "reward/intrinsic": jp.mean(intrinsic), "rnd/loss": rnd_loss}
    normalizer = ts.normalizer
    if cfg.normalize_observations:
        normalizer = running_statistics.update(normalizer, batch.obs[:-1])
    params, opt_state, metrics = sgd_epochs(ts.params, ts.opt_state, normalizer, batch, k_sgd, nets, cfg, optimizer, place)
    steps = cfg.steps_per_update
    ts = ts.replace(
        params=params, opt_state=opt_state, normalizer=normalizer, key=key, update=ts.update + 1,
        env_steps=ts.env_steps + steps, stage_env_steps=ts.stage_env_steps + steps, rnd=rnd_state,
    )
    return ts, carry, {**stats, **metrics}


# -- devices, initial state, the jitted step ----------------------------------------------------


def make_mesh(n_devices: int | None = None) -> Mesh:
    """A 1-D mesh ("data") over the first `n_devices` local devices (all of them by default)."""
    devices = jax.local_devices()
    n = len(devices) if n_devices is None else n_devices
    if not 1 <= n <= len(devices):
        raise ValueError(f"n_devices={n_devices} but this host has {len(devices)} device(s)")
    return Mesh(np.asarray(devices[:n]), ("data",))


def env_configs(env) -> dict[str, Any]:
    """The configs of the env a run trains on that its checkpoints record: the simulator's
    `EnvConfig` and the layer's `PGFConfig` of a PGF env (None for other envs)."""
    from pgf_mjx.guidance.pgf import PGFEnv

    if isinstance(env, PGFEnv):
        return {"env_config": env.env.cfg, "layer_config": env.cfg}
    return {"env_config": None, "layer_config": None}


def env_record(env) -> dict[str, Any]:
    """`env_configs` as JSON data, with the env's type: a resumed run must train on the same env."""
    import json

    from pgf_mjx.learn.checkpoint import config_dict

    configs = env_configs(env)
    if configs["env_config"] is None and dataclasses.is_dataclass(env):  # a dataclass env is its own config
        configs["env_config"] = env
    return {"env": type(env).__name__,
            **{k: None if c is None else json.loads(json.dumps(config_dict(c))) for k, c in configs.items()}}


INIT_POLICY_COUNT = 1e6
"""Observations the normaliser of an `init_policy` run counts its source's statistics as."""


def _start_policy(cfg: TrainConfig, env):
    """The `init_policy` of `cfg`, checked against the run's network and PGF switches."""
    from pgf_mjx.learn.checkpoint import load_policy
    from pgf_mjx.guidance.pgf import PGFEnv

    policy = load_policy(cfg.init_policy)
    info = policy.info
    mine = dict(obs_size=env.observation_size, hidden=cfg.hidden, shared_trunk=cfg.shared_trunk,
                action_size=env.action_size, normalize_observations=cfg.normalize_observations)
    theirs = dict(obs_size=info["obs_size"], hidden=info["hidden"], shared_trunk=info["shared_trunk"],
                  action_size=len(info["action_scale"]), normalize_observations=info["normalize_observations"])
    if isinstance(env, PGFEnv):
        mine.update({k: getattr(env.cfg, k) for k in PGF_SWITCHES if k not in MAP_SWITCHES})
        theirs.update({k: v for k, v in policy.pgf_switches.items() if k not in MAP_SWITCHES})
    diff = {k: (theirs[k], mine[k]) for k in mine if theirs[k] != mine[k]}
    if diff:
        raise ValueError(
            f"init_policy={cfg.init_policy} does not fit this run: "
            + ", ".join(f"{k} is {a} there and {b} here" for k, (a, b) in diff.items())
            + "; change the run's settings (or the method) to the policy's"
        )
    return policy


def sharded_vmap(fn: Callable, mesh: Mesh, in_axes: tuple[int | None, ...]) -> Callable:
    """`jax.vmap(fn, in_axes)` with each device of `mesh` running its own share of the batch
    (`jax.shard_map`; arguments of axis None are replicated): the env's batch-level work (the
    distance fields' and the allocation's compactions, which gather the envs still running) stays
    within a device instead of gathering across the whole sharded batch. One device: the plain vmap."""
    f = jax.vmap(fn, in_axes=in_axes)
    if mesh.devices.size == 1:
        return f
    specs = tuple(P() if a is None else P("data") for a in in_axes)
    # check_vma=False: MJX's solver has lax.cond branches whose outputs are not typed per mesh axis;
    # the body has no collectives and every output is the device's own share (P("data"))
    return jax.shard_map(f, mesh=mesh, in_specs=specs, out_specs=P("data"), check_vma=False)


def sharded_env_step(env, mesh: Mesh) -> Callable:
    """`(states[B], actions[B]) -> states[B]`: `env.step` per env, each device stepping its own
    share (`sharded_vmap`)."""
    return sharded_vmap(env.step, mesh, (0, 0))


def sharded_env_reset(env, mesh: Mesh) -> Callable:
    """`(keys[B], stage) -> states[B]`: `env.reset` per key at one curriculum stage, each device
    resetting its own share (`sharded_vmap`)."""
    return sharded_vmap(env.reset, mesh, (0, None))


class Trainer:
    """The jitted pieces of one configuration, on one device mesh.

    `init(key)` -> TrainState; `reset(key, stage)` -> Carry (fresh episodes, zero hidden states);
    `step(ts, carry)` -> (ts, carry, metrics): one `update`, the env batch split over the mesh.
    """

    def __init__(self, env: LearnerEnv, cfg: TrainConfig, mesh: Mesh | None = None):
        if not isinstance(env, LearnerEnv):
            raise TypeError(f"{type(env).__name__} is not a LearnerEnv (pgf_mjx.sim.base): it lacks "
                            f"{missing_members(env, LearnerEnv)}")
        reward = getattr(getattr(env, "cfg", None), "reward", None)
        if reward is not None and reward.gamma != cfg.discount:
            raise ValueError(f"the env's potential shaping discounts by reward.gamma={reward.gamma} and the learner by "
                             f"discount={cfg.discount}: build the env with learn.config.training_layer_config(cfg)")
        self.cfg = cfg
        self.env = env
        self.nets = make_networks(self.env.observation_size, self.env.action_size, cfg.hidden, cfg.shared_trunk)
        self.start = None if cfg.init_policy is None else _start_policy(cfg, self.env)
        self.optimizer = make_optimizer(cfg)
        self.mesh = make_mesh(cfg.n_devices) if mesh is None else mesh
        d = self.mesh.devices.size
        n = self.env.n_pursuers
        if cfg.num_envs % d:
            raise ValueError(f"num_envs={cfg.num_envs} must be a multiple of the {d} devices in use")
        if (cfg.num_envs * n // cfg.num_minibatches) % d:
            raise ValueError(
                f"a minibatch of {cfg.num_envs * n // cfg.num_minibatches} sequences does not split over "
                f"{d} devices; change num_envs or num_minibatches"
            )
        segment = cfg.checkpoint_every * cfg.unroll_length
        if segment < self.env.max_steps:
            raise ValueError(
                f"a segment (checkpoint_every * unroll_length = {segment} steps) must be at least the "
                f"episode limit ({self.env.max_steps} steps), or no episode could be counted; raise checkpoint_every"
            )
        if (cfg.num_envs * n) % cfg.num_minibatches:
            raise ValueError(
                f"num_envs * n_agents = {cfg.num_envs * n} sequences do not split into "
                f"num_minibatches={cfg.num_minibatches}"
            )
        self.batch_sharding = NamedSharding(self.mesh, P("data"))
        self.replicated = NamedSharding(self.mesh, P())
        self.init = jax.jit(self._init, out_shardings=self.replicated)
        self.reset = jax.jit(functools.partial(self._reset, sharded_env_reset(self.env, self.mesh)),
                             out_shardings=self.batch_sharding)
        seq = NamedSharding(self.mesh, P(None, "data"))  # time-major [T, S, ...]

        def place(b: Batch) -> Batch:
            c = jax.lax.with_sharding_constraint
            return Batch(**{f.name: c(getattr(b, f.name), self.batch_sharding if f.name == "hidden0" else seq)
                            for f in dataclasses.fields(Batch)})

        env_step = sharded_env_step(self.env, self.mesh)
        self.step = jax.jit(
            functools.partial(update, self.env, self.nets, cfg, self.optimizer, place=place, env_step=env_step),
            in_shardings=(self.replicated, self.batch_sharding),
            out_shardings=(self.replicated, self.batch_sharding, self.replicated),
            donate_argnums=(1,),
        )

    def _init(self, key: jax.Array) -> TrainState:
        k_params, key = jax.random.split(key)
        params = self.nets.init(k_params)
        normalizer = running_statistics.init_state(specs.Array((self.env.observation_size,), jp.dtype("float32")))
        if self.start is not None:
            # the source's statistics, weighted as INIT_POLICY_COUNT observations
            params = self.start.params
            c = jp.float32(INIT_POLICY_COUNT)
            normalizer = normalizer.replace(mean=self.start.mean, std=self.start.std,
                                            summed_variance=self.start.std**2 * c, count=c)
        zero = jp.int32(0)
        rnd_state = None
        if self.cfg.rnd_coef > 0:
            from pgf_mjx.learn.rnd import RND

            key, k_rnd = jax.random.split(key)
            rnd_state = RND(self.env.observation_size).init(k_rnd)
        return TrainState(
            params=params, opt_state=self.optimizer.init(params), normalizer=normalizer, key=key,
            stage=jp.int32(self.cfg.first_stage), update=zero, env_steps=zero, stage_env_steps=zero,
            success=jp.float32(0.0), rnd=rnd_state,
        )

    def _reset(self, env_reset: Callable, key: jax.Array, stage: jax.Array) -> Carry:
        b, n = self.cfg.num_envs, self.env.n_pursuers
        es = env_reset(jax.random.split(key, b), stage)
        zeros = jp.zeros((b,), jp.int32)
        return Carry(env_state=es, hidden=self.nets.initial_hidden(b * n), episode_return=jp.zeros((b,)),
                     episode_length=jp.zeros((b,)), episode_start=zeros)

    def segment_key(self, segment: int) -> jax.Array:
        """The key of the episodes that start at checkpoint segment `segment`."""
        return jax.random.fold_in(jax.random.PRNGKey(self.cfg.seed + 1), segment)


def next_stage(cfg: TrainConfig, stage: int, stage_env_steps: int, success: float) -> tuple[int, bool]:
    """The curriculum rule: (stage to run next, training finished)."""
    budget = cfg.stage_steps[stage]
    last = stage == curriculum.N_STAGES - 1
    by_success = (
        cfg.advance_success is not None and not last and success >= cfg.advance_success
        and stage_env_steps >= cfg.min_stage_fraction * budget
    )
    if stage_env_steps >= budget or by_success:
        return (stage, True) if last else (stage + 1, False)
    return stage, False


def scalars(metrics: dict) -> dict[str, float]:
    """Host-side per-update metrics: counts turned into rates and means."""
    m = {k: float(v) for k, v in jax.device_get(metrics).items()}
    episodes, captures = m.pop("episodes"), m.pop("captures")
    ret, length = m.pop("episode_return"), m.pop("episode_length")
    per_episode = (lambda x: x / episodes) if episodes else (lambda x: math.nan)  # noqa: E731
    out = {"episodes": episodes, "capture_rate": per_episode(captures),
           "episode_return": per_episode(ret), "episode_length": per_episode(length)}
    out.update(m)
    return out


# -- the host loop ------------------------------------------------------------------------------


class _Log:
    """metrics.csv (one row per update; rows past a resumed checkpoint dropped) and TensorBoard."""

    def __init__(self, run_dir, keep_until: int | None):
        import csv

        self.path = run_dir / "metrics.csv"
        self.rows: list[dict] = []
        if keep_until is not None and self.path.exists():
            with self.path.open() as f:
                self.rows = [{k: _num(v) for k, v in r.items()} for r in csv.DictReader(f) if int(float(r["update"])) <= keep_until]
        elif keep_until is None and self.path.exists():
            self.path.unlink()
        self.fields: list[str] | None = list(self.rows[0]) if self.rows else None
        try:
            from tensorboardX import SummaryWriter

            self.tb = SummaryWriter(str(run_dir / "tb"))
        except ImportError:  # pragma: no cover - tensorboardX is a dependency
            self.tb = None
        self._write()

    def _write(self):
        import csv

        if not self.rows:
            return
        with self.path.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=self.fields)
            w.writeheader()
            w.writerows(self.rows)

    def add(self, row: dict):
        if self.fields is None:
            self.fields = list(row)
        self.rows.append({k: row.get(k, math.nan) for k in self.fields})
        if self.tb is not None:
            for k, v in row.items():
                if k not in ("update", "env_steps") and isinstance(v, float) and math.isfinite(v):
                    self.tb.add_scalar(k, v, int(row["env_steps"]))

    def flush(self):
        self._write()
        if self.tb is not None:
            self.tb.flush()

    def close(self):
        self.flush()
        if self.tb is not None:
            self.tb.close()


def _num(v: str):
    for kind in (int, float):
        try:
            return kind(v)
        except ValueError:
            pass
    return v


def stage_summary(rows: list[dict]) -> list[dict]:
    """Per curriculum stage: updates, env steps, its segments' capture rates (mean and last) and
    the mean episode return over its updates."""
    out = []
    for s in sorted({int(r["stage"]) for r in rows}):
        rs = [r for r in rows if int(r["stage"]) == s]
        rates = [r["segment_capture_rate"] for r in rs if math.isfinite(r.get("segment_capture_rate", math.nan))]
        rets = [r["episode_return"] for r in rs if math.isfinite(r["episode_return"])]
        out.append({
            "stage": s + 1, "updates": len(rs), "env_steps": int(sum(r["steps"] for r in rs)),
            "capture_rate_mean": float(np.mean(rates)) if rates else None,
            "capture_rate_last": rates[-1] if rates else None,
            "episode_return_mean": float(np.mean(rets)) if rets else None,
            "success_last": rs[-1]["success"],
        })
    return out


def next_segment_fits(elapsed: float, seg_times: list[float], time_limit: float) -> bool:
    """Whether one more segment ends within `time_limit` s, at 1.1 x the longest of the last three
    segments. The first segment holds the compilation: it counts only until another segment exists."""
    recent = (seg_times[1:] or seg_times)[-3:]
    return elapsed + 1.1 * max(recent) <= time_limit


def train(
    env: LearnerEnv,
    cfg: TrainConfig,
    run_dir: str,
    resume: bool = False,
    time_limit: float | None = None,
    max_updates: int | None = None,
    mesh: Mesh | None = None,
    progress: Callable[[str], None] = print,
    trainer: Trainer | None = None,
) -> dict:
    """Trains through the curriculum, checkpointing every `checkpoint_every` updates.

    Args:
      env: the env to train on (`make_training` builds a preset's).
      cfg: the learner's configuration.
      run_dir: folder for metrics.csv, tb/, resume/, policy.msgpack/.json and summary.json.
      resume: continue from `run_dir/resume/` (same config); the result equals an uninterrupted run.
      time_limit: seconds; the run stops at the last checkpoint boundary it can reach in time
        (resume it with `resume=True`).
      max_updates: stop at the first checkpoint boundary at or after this many updates.
      mesh: overrides the all-device mesh.
      trainer: an existing `Trainer` of `env` and `cfg` (reuses its compiled step; `mesh` unused).

    Returns:
      the summary written to run_dir/summary.json.
    """
    import json
    import time
    from pathlib import Path

    from pgf_mjx.learn import checkpoint

    t_start = time.perf_counter()
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    if trainer is None:
        trainer = Trainer(env, cfg, mesh)
    elif trainer.cfg != cfg or trainer.env is not env:
        raise ValueError("trainer was built for another env or config")
    ts = trainer.init(jax.random.PRNGKey(cfg.seed))
    if resume:
        ts, meta = checkpoint.load_resume(run_dir, ts, cfg)
        saved_env = meta.get("env_record")
        if saved_env is not None and saved_env != env_record(trainer.env):
            changed = sorted(k for k in saved_env if saved_env[k] != env_record(trainer.env)[k])
            raise ValueError(f"checkpoint {run_dir}/resume was written for another env (its {changed} differ); "
                             "resume with the same preset and overrides, or start a new --run-dir")
        ts = jax.device_put(ts, trainer.replicated)
        progress(f"resumed {run_dir} at update {meta['update']} (stage {meta['stage'] + 1}, {meta['env_steps']:,} env steps)")
    if not resume:
        import shutil

        shutil.rmtree(run_dir / "tb", ignore_errors=True)
    log = _Log(run_dir, int(ts.update) if resume else None)
    n_params = sum(int(x.size) for x in jax.tree.leaves(ts.params))
    progress(
        f"{type(env).__name__}, {cfg.num_envs} envs x {trainer.env.n_pursuers} agents on {trainer.mesh.devices.size} "
        f"{jax.devices()[0].platform} device(s), {n_params:,} parameters, {cfg.total_env_steps:,} env steps budget"
    )
    sgd_per_update = cfg.num_epochs * cfg.num_minibatches
    ce = cfg.checkpoint_every
    carry = None
    stage, success = int(ts.stage), float(ts.success)
    # a resumed run that had already finished stays finished
    finished = resume and next_stage(cfg, stage, int(ts.stage_env_steps), success)[1]
    window_t, window_steps, window_updates = None, 0, 0
    steady_t, steady_steps = 0.0, 0
    first_update_s = None
    stopped_for_time = False
    seg_t0 = time.perf_counter()
    seg_times: list[float] = []
    seg_episodes = seg_captures = 0.0
    while not finished:
        u = int(ts.update)
        if u % ce == 0 or carry is None:
            carry = trainer.reset(trainer.segment_key(u // ce), ts.stage)
            seg_episodes = seg_captures = 0.0
        t0 = time.perf_counter()
        ts, carry, metrics = trainer.step(ts, carry)
        row = scalars(metrics)
        dt = time.perf_counter() - t0
        u += 1
        if not (math.isfinite(row["loss/total"]) and math.isfinite(row["grad_norm"])):
            raise FloatingPointError(
                f"non-finite loss or gradient at update {u} (loss {row['loss/total']}, grad norm "
                f"{row['grad_norm']}); lower learning_rate or reward_scaling, or check the env's rewards"
            )
        if first_update_s is None:
            first_update_s = dt
        else:
            steady_t += dt
            steady_steps += cfg.steps_per_update
        window_steps += cfg.steps_per_update
        window_updates += 1
        if window_t is None:
            window_t, window_steps, window_updates = time.perf_counter(), 0, 0
        seg_episodes += row["counted_episodes"]
        seg_captures += row["counted_captures"]
        boundary = u % ce == 0
        seg_rate = math.nan
        if boundary and seg_episodes:
            seg_rate = seg_captures / seg_episodes
            a = cfg.success_smoothing
            success = a * success + (1 - a) * seg_rate if int(ts.stage_env_steps) > cfg.steps_per_update * ce else seg_rate
        stage_steps = int(ts.stage_env_steps)
        row = {"update": u, "env_steps": int(ts.env_steps), "stage": stage, "steps": cfg.steps_per_update,
               "segment_capture_rate": seg_rate, "success": success, **row, "wall_s": time.perf_counter() - t_start}
        log.add(row)
        if boundary:
            new_stage, finished = next_stage(cfg, stage, stage_steps, success)
            ts = ts.replace(success=jp.float32(success))
            if new_stage != stage:
                progress(f"stage {stage + 1} -> {new_stage + 1} after {stage_steps:,} env steps (smoothed capture rate {success:.2f})")
                ts = ts.replace(stage=jp.int32(new_stage), stage_env_steps=jp.int32(0), success=jp.float32(0.0))
                stage, success = new_stage, 0.0
            ts = jax.device_put(ts, trainer.replicated)
        if u % cfg.log_every == 0 or finished:
            elapsed = time.perf_counter() - window_t
            rate = window_steps / elapsed if elapsed > 0 and window_updates else math.nan
            sgd = window_updates * sgd_per_update / elapsed if elapsed > 0 and window_updates else math.nan
            progress(
                f"update {u:5d} | stage {row['stage'] + 1} | {int(ts.env_steps):>11,} env steps | "
                f"{rate:9,.0f} env-steps/s | {sgd:6.1f} sgd/s | return {row['episode_return']:9.1f} | "
                f"capture {row['capture_rate']:.2f} | success {row['success']:.2f} | loss {row['loss/total']:.3f}"
            )
            window_t, window_steps, window_updates = time.perf_counter(), 0, 0
        if boundary:
            checkpoint.save_resume(run_dir, ts, cfg, {"env_record": env_record(trainer.env)})
            checkpoint.save_policy(run_dir, ts.params, ts.normalizer, cfg, trainer.env.observation_size,
                                   trainer.env.action_scale, **env_configs(trainer.env))
            log.flush()
            seg_times.append(time.perf_counter() - seg_t0)
            seg_t0 = time.perf_counter()
            elapsed = time.perf_counter() - t_start
            if not finished and time_limit is not None and not next_segment_fits(elapsed, seg_times, time_limit):
                stopped_for_time = True
                progress(f"stopping for the time limit at update {u} ({elapsed:.0f} s); continue with --resume")
                break
            if not finished and max_updates is not None and u >= max_updates:
                break
    log.close()
    summary = {
        "finished": finished, "stopped_for_time": stopped_for_time, "updates": int(ts.update),
        "env_steps": int(ts.env_steps), "stage": int(ts.stage) + 1,
        "wall_s": time.perf_counter() - t_start, "first_update_s": first_update_s,
        "env_steps_per_s": steady_steps / steady_t if steady_t > 0 else None,
        "sgd_steps_per_s": (steady_steps / cfg.steps_per_update) * sgd_per_update / steady_t if steady_t > 0 else None,
        "devices": trainer.mesh.devices.size, "platform": jax.devices()[0].platform,
        "device_kind": jax.devices()[0].device_kind, "parameters": n_params,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "stages": stage_summary(log.rows), "config": checkpoint.config_dict(cfg),
    }
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary
