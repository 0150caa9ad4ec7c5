"""Training configuration: `TrainConfig`, its presets and the learned methods of Table I."""

from __future__ import annotations

import dataclasses
from typing import Any

from pgf_mjx.guidance import curriculum
from pgf_mjx.guidance.reward import RewardConfig


# -- configuration ------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Everything a training run depends on. `PRESETS` holds named variants; the defaults are the
    CPU-sized "embedded default" that runs in a few minutes on a laptop."""

    seed: int = 0
    # env: "pgf" (PGFEnv on the fixed 10x10 training map) or "fast" (fast_env.FastEnv, for smoke runs)
    env: str = "pgf"
    # training arena of the "pgf" env: 10 = the fixed 10x10 training map; 15 or 20 = `train_layouts`
    # layouts of that size (family `train_layout_family`) from the "dev" seeds train_layout_seed..+train_layouts-1 (below
    # layout.EVAL_SEED_OFFSET: never an evaluation layout; `evaluate --layout-set dev` uses dev seeds
    # 0..49, so a fine-tune chosen with it should start elsewhere, e.g. train_layout_seed=1000)
    train_arena: int = 10
    train_layouts: int = 64
    train_layout_seed: int = 0
    train_layout_family: str = "dense"  # layout.FAMILIES of a 15/20 m training bank ("dense" or "boulders")
    # a policy folder (policy.json + policy.msgpack, e.g. checkpoints/pgf_mappo) to start from
    # instead of random weights: its parameters and observation normaliser (fine-tuning, e.g. onto
    # train_arena=20 with first_stage=4). Network size and PGF switches must match the run's
    init_policy: str | None = None
    guidance: str = "astar"  # PGFConfig.guidance: "astar" (PGF-MAPPO), "euclidean", "none" (Vanilla)
    allocator: str = "dfa"
    suppression: bool = True
    # PGFConfig.map_odds_hit: 0 = sticky occupancy maps (how the committed policies were trained),
    # >= 1 = log-odds maps (a hit adds this many counts, a free pass takes one). A map setting, not
    # the policy's interface: a fine-tune may start from a policy trained on the other kind
    map_odds_hit: int = 0
    # PGFConfig.line_of_sight (guidance "astar" only): the straight line's guidance where the map
    # shows nothing between an agent and its sub-goal. False: as the committed policies were
    # trained. The same inputs either way, so a fine-tune may switch it
    line_of_sight: bool = False
    # RewardConfig.potential_at: "cell" = Phi reads the A* distance of the agent's cell (0.25 m
    # steps; how the committed policies were trained), "point" = of the agent's position
    # (`astar.point_distance`). A reward setting: the policy's inputs are the same either way
    potential_at: str = "cell"
    # RewardConfig.sighting / .exposure, two terms beyond the paper (0 = off, as every committed policy
    # was trained): a team bonus each time the team acquires the target, and a per-step penalty for each
    # pursuer the evader perceives while the team neither sees it nor holds a valid LKP. Reward
    # settings: the policy's inputs are the same either way
    sighting: float = 0.0
    exposure: float = 0.0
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
        if self.env not in ("pgf", "fast"):
            raise ValueError(f"env must be 'pgf' or 'fast', got {self.env!r}")
        if self.train_arena not in (10, 15, 20):
            raise ValueError(f"train_arena must be 10 (the fixed training map), 15 or 20 (dev layouts), got {self.train_arena}")
        if self.train_layouts < 1:
            raise ValueError(f"train_layouts must be >= 1, got {self.train_layouts}")
        if self.train_layout_seed != 0 and self.train_arena == 10:
            raise ValueError(f"train_layout_seed={self.train_layout_seed} needs train_arena=15 or 20 (10 is the one fixed map)")
        from pgf_mjx.sim.layout import FAMILIES, check_dev_seeds

        check_dev_seeds(self.train_layout_seed, self.train_layouts, "train_layout_seed")
        if self.train_layout_family not in FAMILIES:
            raise ValueError(f"train_layout_family must be one of {', '.join(FAMILIES)}, got {self.train_layout_family!r}")
        if self.train_layout_family != "dense" and self.train_arena == 10:
            raise ValueError(f"train_layout_family={self.train_layout_family!r} needs train_arena=15 or 20 "
                             "(10 is the one fixed map)")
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
        # its checks, with the config, before a run starts
        RewardConfig(potential_at=self.potential_at, sighting=self.sighting, exposure=self.exposure)
        if self.env == "pgf":
            from pgf_mjx.guidance.pgf import make_pgf_config

            make_pgf_config(**self.pgf_switches)  # the layer's checks of the method's switches, likewise
        if any(b < 0 for b in self.stage_steps):
            raise ValueError(f"stage_steps must be >= 0, got {self.stage_steps}")

    @property
    def pgf_switches(self) -> dict[str, Any]:
        """The PGF layer settings that define the method (`PGFConfig` keys)."""
        return {k: getattr(self, k) for k in PGF_SWITCHES}

    @property
    def steps_per_update(self) -> int:
        return self.num_envs * self.unroll_length

    @property
    def total_env_steps(self) -> int:
        return int(sum(self.stage_steps[self.first_stage :]))


PGF_SWITCHES = ("guidance", "allocator", "suppression", "map_odds_hit", "line_of_sight")
"""TrainConfig fields passed to the PGF layer: a policy runs on the layer it was trained with."""

MAP_SWITCHES = ("map_odds_hit", "line_of_sight", "allocator")
"""PGF_SWITCHES that an `init_policy` may have been trained with differently (a fine-tune onto
log-odds maps, onto line-of-sight guidance, or onto another allocator's sub-goals: the policy's
inputs are the same slots); the others define the method and must match."""

PRESETS: dict[str, dict[str, Any]] = {
    # the full GPU run (one H100/H200): 4096 arenas x 3 pursuers, 32-step unrolls
    "paper": dict(
        num_envs=4096, unroll_length=32, num_minibatches=4, num_epochs=4, entropy_cost=5e-3,
        stage_steps=(6_000_000, 6_000_000, 8_000_000, 10_000_000, 20_000_000),
        checkpoint_every=20, log_every=5,
    ),
    # the learned methods of Table I (`METHODS`), one budget for all: the paper preset's PPO, 16-update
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


METHODS: dict[str, dict[str, Any]] = {
    "pgf_mappo": {},
    "euclidean": dict(guidance="euclidean"),
    "vanilla_mappo": dict(guidance="none"),
    # RND's intrinsic reward (normalised to ~1 per step) x 0.005 = ~0.5 raw reward per step, the
    # size of one newly observed cell's bonus
    "mappo_rnd": dict(guidance="none", rnd_coef=0.005),
}
"""The learned methods of Table I as TrainConfig overrides (`train/mjx_train.py --method NAME`);
everything else (network, PPO settings, budget, seed) is the preset's, the same for all."""


def _parse(field: dataclasses.Field, text: str):
    kind = field.type if isinstance(field.type, str) else getattr(field.type, "__name__", str(field.type))
    if "tuple" in kind:
        return tuple(int(float(v)) for v in text.split(","))
    if text in ("None", "none") and "None" in kind:
        return None
    if kind.startswith("bool"):
        if text.lower() not in ("true", "false", "1", "0"):
            raise ValueError(f"{field.name} takes true/false, got {text!r}")
        return text.lower() in ("true", "1")
    if kind.startswith("int"):
        return int(float(text))
    if kind.startswith("float"):
        return float(text)
    return text


def make_train_config(preset: str = "default", overrides: dict[str, Any] | None = None, method: str | None = None,
                      **kw: Any) -> TrainConfig:
    """A preset, then a method's switches (`METHODS`), then overrides (values may be strings from
    the command line, "a=1"-style). Unknown presets, methods or keys fail with the valid ones."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; presets: {sorted(PRESETS)}")
    if method is not None and method not in METHODS:
        raise ValueError(f"unknown method {method!r}; methods: {sorted(METHODS)}")
    fields = {f.name: f for f in dataclasses.fields(TrainConfig)}
    values = {**PRESETS[preset], **(METHODS[method] if method else {})}
    for key, value in {**(overrides or {}), **kw}.items():
        if key not in fields:
            raise ValueError(f"unknown TrainConfig key {key!r}; valid keys: {sorted(fields)}")
        values[key] = _parse(fields[key], value) if isinstance(value, str) else value
    return TrainConfig(**values)
