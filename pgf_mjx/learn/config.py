"""Training configuration: `TrainConfig` (the learner's settings), its presets, and `make_training`,
which builds a preset's env from the env's own configs (`EnvConfig`, `PGFConfig`) beside it.

A training run is an env and a `TrainConfig`. Overrides reach the three configs by their keys:
`env.KEY` an `EnvConfig` field (`env.arena_size=20 env.layout_seed=1000`), `layer.KEY` a `PGFConfig`
field (`layer.guidance=euclidean`, `layer.reward.sighting=500`), any other key a `TrainConfig`
field, and `env=fast` the tiny `FastEnv` of the smoke preset."""

from __future__ import annotations

import dataclasses
from typing import Any

from pgf_mjx import methods
from pgf_mjx.guidance import curriculum
from pgf_mjx.sim.config import _checked


# -- configuration ------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Everything a training run depends on. `PRESETS` holds named variants; the defaults are the
    CPU-sized "embedded default" that runs in a few minutes on a laptop."""

    seed: int = 0
    # a policy folder (policy.json + policy.msgpack, e.g. checkpoints/pgf_mappo) to start from
    # instead of random weights: its parameters and observation normaliser (fine-tuning, e.g. onto
    # env.arena_size=20 with first_stage=4). Network size and the method's layer switches must match the run's
    init_policy: str | None = None
    # rollout
    num_envs: int = 32
    unroll_length: int = 16
    # PPO (Brax's names and, where they suit, its defaults)
    num_minibatches: int = 4
    num_epochs: int = 2
    learning_rate: float = 3e-4
    max_grad_norm: float = 0.5
    discount: float = 0.99  # gamma; also the potential shaping's gamma
    gae_lambda: float = 0.95
    clip_epsilon: float = 0.2
    entropy_cost: float = 1e-3
    vf_coef: float = 0.5
    # the composite reward reaches +6000 on a clean capture: scaled before GAE
    reward_scaling: float = 0.01
    normalize_advantage: bool = True
    normalize_observations: bool = True
    # normalised observations clipped to +-obs_clip (None: not clipped, as the committed policy was
    # trained). A slot almost constant on the training map (the agent's own belief cell: std 1e-3)
    # turns a value it rarely takes into an input of ~1000 on other maps; clipping is untested in
    # training so far (clipping the committed policy only at inference lowered its 15x15 SR)
    obs_clip: float | None = None
    # Random Network Distillation (the "MAPPO + RND" baseline): intrinsic reward weight, in units of
    # the scaled reward (0: off), and predictor Adam steps per update on the unroll's observations
    rnd_coef: float = 0.0
    rnd_steps: int = 4
    # network
    hidden: int = 512
    shared_trunk: bool = True
    # curriculum, decided at segment boundaries: env steps per stage (0-based stages
    # first_stage..4); a stage also ends once the smoothed capture rate reaches advance_success
    # (None: budgets only) after min_stage_fraction of its budget
    stage_steps: tuple[int, ...] = (4096, 4096, 4096, 4096, 4096)
    first_stage: int = 0
    advance_success: float | None = 0.9
    min_stage_fraction: float = 0.1
    success_smoothing: float = 0.5  # EMA factor over segments of the segment's capture rate
    # bookkeeping: updates per segment (episodes restart, checkpoint, curriculum decision); a
    # segment must be at least one episode limit (T_max) long
    checkpoint_every: int = 32
    log_every: int = 1
    n_devices: int | None = None  # None: every local device

    def __post_init__(self):
        if len(self.stage_steps) != curriculum.N_STAGES:
            raise ValueError(f"stage_steps needs {curriculum.N_STAGES} budgets (one per stage), got {self.stage_steps}")
        if not 0 <= self.first_stage < curriculum.N_STAGES:
            raise ValueError(f"first_stage must be in [0, {curriculum.N_STAGES - 1}], got {self.first_stage}")
        for name in ("num_envs", "unroll_length", "num_minibatches", "num_epochs", "checkpoint_every", "log_every", "hidden"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.advance_success is not None and not 0 < self.advance_success <= 1:
            raise ValueError(f"advance_success must be in (0, 1] or None, got {self.advance_success}")
        for name in ("discount", "gae_lambda", "success_smoothing", "min_stage_fraction"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if self.obs_clip is not None and not self.obs_clip > 0:
            raise ValueError(f"obs_clip must be > 0 or None, got {self.obs_clip}")
        if self.rnd_coef < 0 or self.rnd_steps < 1:
            raise ValueError(f"rnd_coef must be >= 0 and rnd_steps >= 1, got {self.rnd_coef}, {self.rnd_steps}")
        if not 0 < self.clip_epsilon < 1:
            raise ValueError(f"clip_epsilon must be in (0, 1), got {self.clip_epsilon}")
        if any(b < 0 for b in self.stage_steps):
            raise ValueError(f"stage_steps must be >= 0, got {self.stage_steps}")

    @property
    def steps_per_update(self) -> int:
        return self.num_envs * self.unroll_length

    @property
    def total_env_steps(self) -> int:
        return int(sum(self.stage_steps[self.first_stage :]))


PGF_SWITCHES = ("guidance", "allocator", "suppression", "map_odds_hit", "line_of_sight")
"""The `PGFConfig` switches that define a method: a policy runs on the layer it was trained with."""

MAP_SWITCHES = ("map_odds_hit", "line_of_sight", "allocator")
"""PGF_SWITCHES that an `init_policy` may have been trained with differently (a fine-tune onto
log-odds maps, onto line-of-sight guidance, or onto another allocator's sub-goals: the policy's
inputs are the same slots); the others define the method and must match."""

ENV_KINDS = ("pgf", "fast")
"""`env=`: "pgf" (the PGF layer over the simulator) or "fast" (`fast_env.FastEnv`, for smoke runs)."""

TRAIN_BANK = dict(n_layouts=64, layout_set="dev")
"""A 15 or 20 m training env's layouts unless `env.` overrides say otherwise: 64 "dev" layouts
from seed `env.layout_seed` (below layout.EVAL_SEED_OFFSET: never an evaluation layout;
`evaluate --layout-set dev` uses dev seeds 0..49, so a fine-tune should start elsewhere, e.g. 1000)."""

PRESETS: dict[str, dict[str, Any]] = {
    # the full GPU run (one H100/H200): 4096 arenas x 3 pursuers, 32-step unrolls
    "paper": dict(
        num_envs=4096, unroll_length=32, num_minibatches=4, num_epochs=4, entropy_cost=5e-3,
        stage_steps=(6_000_000, 6_000_000, 8_000_000, 10_000_000, 20_000_000),
        checkpoint_every=20, log_every=5,
    ),
    # the learned methods of Table I (`methods.METHODS`), one budget for all: the paper preset's PPO, 16-update
    # segments (one T_max per arena, 2.1M env steps), one segment for each of stages 1-4 and four
    # for stage 5: 128 updates, 16.8M env steps for every method whatever its success (the paper's
    # 50M did not fit our GPU time for four methods); normalised observations clipped
    # to +-5. Chosen before any evaluation
    "table1": dict(
        num_envs=4096, unroll_length=32, num_minibatches=4, num_epochs=4, entropy_cost=5e-3,
        stage_steps=(2_000_000, 2_000_000, 2_000_000, 2_000_000, 8_000_000), obs_clip=5.0,
        checkpoint_every=16, log_every=4,
    ),
    # the embedded default: 16 arenas, one 512-step segment per stage
    "default": dict(num_envs=16, unroll_length=32, checkpoint_every=16, stage_steps=(8192,) * 5),
    # seconds on a CPU: the tiny env, for checking the machinery
    # (its rewards are O(1) per step: no scaling)
    "smoke": dict(env="fast", num_envs=8, unroll_length=8, num_minibatches=2, num_epochs=2, hidden=32,
                  learning_rate=3e-3, reward_scaling=1.0, stage_steps=(256, 256, 256, 256, 256), checkpoint_every=4),
}


def _coerced(field: dataclasses.Field, value: Any) -> Any:
    """A parsed command-line value (`cli.parse_overrides`) in its TrainConfig field's type: an
    integral float (4e6) for an int, a number or comma list for a tuple of ints."""
    kind = field.type if isinstance(field.type, str) else getattr(field.type, "__name__", str(field.type))
    if "tuple" in kind and isinstance(value, str):
        raise ValueError(f"TrainConfig.{field.name} takes numbers (on the command line, e.g. {field.name}=2e6,2e6,2e6,2e6,8e6), "
                         f"got the string {value!r}")
    if "tuple" in kind and isinstance(value, (int, float)):
        value = (value,)
    if "tuple" in kind and isinstance(value, (tuple, list)):
        return tuple(int(v) if isinstance(v, float) and v.is_integer() else v for v in value)
    if kind.startswith("int") and isinstance(value, float) and value.is_integer():
        return int(value)
    if kind.startswith("float") and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def split_overrides(values: dict[str, Any]) -> tuple[str, dict[str, Any], dict[str, Any], dict[str, Any]]:
    """`values` as (env kind, `EnvConfig` overrides, `PGFConfig` overrides, `TrainConfig` overrides)."""
    kind = values.get("env", "pgf")
    if kind not in ENV_KINDS:
        raise ValueError(f"env must be one of {ENV_KINDS}, got {kind!r}")
    env = {k[4:]: v for k, v in values.items() if k.startswith("env.")}
    layer = {k[6:]: v for k, v in values.items() if k.startswith("layer.")}
    train = {k: v for k, v in values.items() if k != "env" and not k.startswith(("env.", "layer."))}
    if kind == "fast" and (env or layer):
        raise ValueError(f"env=fast takes no env./layer. settings, got {sorted([*env, *layer])}")
    return kind, env, layer, train


def make_train_config(preset: str = "default", overrides: dict[str, Any] | None = None, method: str | None = None,
                      **kw: Any) -> TrainConfig:
    """The `TrainConfig` of `make_training` (the same arguments), without building its env."""
    return _resolve(preset, overrides, method, kw)[3]


def _resolve(preset: str, overrides: dict[str, Any] | None, method: str | None, kw: dict[str, Any]):
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; presets: {sorted(PRESETS)}")
    values = {**PRESETS[preset], **methods.train_overrides(method), **(overrides or {}), **kw}
    kind, env, layer, train = split_overrides(values)
    fields = {f.name: f for f in dataclasses.fields(TrainConfig)}
    unknown = sorted(set(train) - set(fields))
    if unknown:
        raise ValueError(f"unknown TrainConfig keys {unknown}; valid keys: {sorted(fields)} "
                         "(env.KEY for EnvConfig, layer.KEY for PGFConfig)")
    cfg = TrainConfig(**_checked(TrainConfig, {k: _coerced(fields[k], v) for k, v in train.items()}))
    if kind == "fast":
        return kind, None, None, cfg
    # the env's own configs, checked by their own constructors before anything is built
    return kind, training_env_config(**env), training_layer_config(cfg, **layer), cfg


def training_env_config(**overrides: Any):
    """The `EnvConfig` a training env runs on: the fixed 10x10 map, or for `arena_size` 15 or 20 a
    bank of `TRAIN_BANK` layouts unless `overrides` set them."""
    from pgf_mjx.sim.config import arena_config

    size = overrides.pop("arena_size", 10.0)
    if float(size) == 10.0:
        return arena_config(10, **overrides)
    return arena_config(size, **{**TRAIN_BANK, **overrides})


def training_layer_config(cfg: TrainConfig, **overrides: Any):
    """The `PGFConfig` a training env runs with: auto-resetting, its potential shaping discounted
    by the learner's `discount`."""
    from pgf_mjx.guidance.pgf import make_pgf_config

    if "reward.gamma" in overrides or "auto_reset" in overrides:
        raise ValueError("layer.reward.gamma and layer.auto_reset follow the trainer (discount; always on): drop them")
    return make_pgf_config(auto_reset=True, **{"reward.gamma": cfg.discount}, **overrides)


def make_training(preset: str = "default", overrides: dict[str, Any] | None = None, method: str | None = None,
                  **kw: Any):
    """(env, TrainConfig) of a preset, then a method's settings (`methods.METHODS`), then
    `overrides` and `kw` (keys as in the module's docstring; values parsed, e.g. by
    `cli.parse_overrides`). Unknown presets, methods or keys fail with the valid ones."""
    kind, env_cfg, layer_cfg, cfg = _resolve(preset, overrides, method, kw)
    if kind == "fast":
        from pgf_mjx.learn.fast_env import FastEnv

        return FastEnv(), cfg
    from pgf_mjx.guidance.pgf import PGFEnv
    from pgf_mjx.sim.env import PursuitEnv

    return PGFEnv(PursuitEnv(env_cfg), layer_cfg), cfg
