"""Checkpoints of the trainer (flax serialization, msgpack), and the inference-policy loader.

Two kinds, both plain files in a run folder:

- `resume/`: the whole `TrainState` (parameters, Adam state, observation normalizer, curriculum
  stage and its counters, RNG key) as `state.msgpack.NN` parts of at most `PART_BYTES` each (a full
  state is ≈ 22 MB, and the GPU machine returns files of ≤ 16 MiB), plus `meta.json` (the
  config, the update count and a checksum). Written to a temporary folder and renamed, so a run
  killed while saving leaves the previous checkpoint intact.
- `policy.msgpack` + `policy.json`: parameters and normalizer only (≈ 7.5 MB), with the network
  and env settings needed to rebuild it. `load_policy` turns them into a deterministic inference
  function for evaluation and rendering.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jp
from brax.training.acme import running_statistics
from flax import serialization, struct
from jaxtyping import Array, Float

PART_BYTES = 15 * 2**20
RESUME = "resume"


def config_dict(cfg) -> dict[str, Any]:
    """`cfg` (a dataclass) as JSON-ready data (tuples as lists), as saved with checkpoints."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(cfg).items()}


def save_resume(run_dir: str | Path, ts, cfg, extra: dict | None = None) -> Path:
    """Writes `ts` (a `mappo.TrainState`) under `run_dir/resume/`."""
    run_dir = Path(run_dir)
    data = serialization.to_bytes(jax.device_get(ts))
    tmp = run_dir / f".{RESUME}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    parts = [data[i : i + PART_BYTES] for i in range(0, len(data), PART_BYTES)]
    for i, part in enumerate(parts):
        (tmp / f"state.msgpack.{i:02d}").write_bytes(part)
    meta = {
        "update": int(ts.update), "stage": int(ts.stage), "env_steps": int(ts.env_steps),
        "parts": len(parts), "bytes": len(data), "sha256": hashlib.sha256(data).hexdigest(),
        "config": config_dict(cfg), **(extra or {}),
    }
    (tmp / "meta.json").write_text(json.dumps(meta, indent=1))
    final = run_dir / RESUME
    old = run_dir / f".{RESUME}.old"
    shutil.rmtree(old, ignore_errors=True)
    if final.exists():
        os.replace(final, old)
    os.replace(tmp, final)
    shutil.rmtree(old, ignore_errors=True)
    return final


def load_resume(run_dir: str | Path, template, cfg) -> tuple[Any, dict]:
    """The `TrainState` saved under `run_dir/resume/`, restored into `template`'s structure.

    Raises:
      FileNotFoundError: no checkpoint there (says what to run instead).
      ValueError: parts missing or corrupt, or saved by a different configuration.
    """
    folder = Path(run_dir) / RESUME
    if not folder.exists() and (Path(run_dir) / f".{RESUME}.old").exists():
        folder = Path(run_dir) / f".{RESUME}.old"  # killed between the two renames of `save_resume`
    meta_path = folder / "meta.json"
    if not meta_path.exists():
        raise FileNotFoundError(
            f"no resume checkpoint in {folder} (expected meta.json and state.msgpack.NN); "
            "start without --resume, or point --run-dir at the folder of an earlier run"
        )
    meta = json.loads(meta_path.read_text())
    parts = [folder / f"state.msgpack.{i:02d}" for i in range(meta["parts"])]
    missing = [p.name for p in parts if not p.exists()]
    if missing:
        raise ValueError(f"checkpoint {folder} is incomplete: missing {missing}")
    data = b"".join(p.read_bytes() for p in parts)
    if hashlib.sha256(data).hexdigest() != meta["sha256"]:
        raise ValueError(f"checkpoint {folder} is corrupt (checksum mismatch); copy its parts again")
    # a key the saved config lacks (a field added since it was written) counts as that field's default
    saved, now = {**config_dict(type(cfg)()), **meta["config"]}, config_dict(cfg)
    changed = {k: (saved.get(k), v) for k, v in now.items() if saved.get(k) != v and k not in RESUMABLE_CHANGES}
    stage = meta["stage"]
    if "stage_steps" in changed and saved["stage_steps"][:stage] == now["stage_steps"][:stage]:
        # budgets of the stages still to run (the current one included) may change: extending a run
        del changed["stage_steps"]
    if changed:
        raise ValueError(
            f"checkpoint {folder} was written with a different config: {changed} (saved, now); "
            "resume with the same preset and overrides, or start a new --run-dir"
        )
    return serialization.from_bytes(jax.device_get(template), data), meta


# config keys a resumed run may change (bookkeeping, not the computation); besides these, the
# budgets of the current and later curriculum stages (`stage_steps`) may change, to extend a run
RESUMABLE_CHANGES = ("log_every", "n_devices")


def save_policy(path: str | Path, params, normalizer, cfg, obs_size: int, action_scale) -> Path:
    """Parameters and observation normalizer for inference: `path/policy.msgpack` + `policy.json`."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    blob = {"params": jax.device_get(params), "mean": jax.device_get(normalizer.mean), "std": jax.device_get(normalizer.std)}
    tmp = path / ".policy.msgpack.tmp"
    tmp.write_bytes(serialization.to_bytes(blob))
    os.replace(tmp, path / "policy.msgpack")
    info = {
        "obs_size": obs_size, "hidden": cfg.hidden, "shared_trunk": cfg.shared_trunk,
        "normalize_observations": cfg.normalize_observations, "obs_clip": cfg.obs_clip,
        "action_scale": list(action_scale),
        "config": config_dict(cfg),
    }
    tmp = path / ".policy.json.tmp"
    tmp.write_text(json.dumps(info, indent=1))
    os.replace(tmp, path / "policy.json")
    return path


@dataclasses.dataclass(frozen=True)
class Policy:
    """A trained policy for inference: `h = init(batch)`, then `h, action = step(h, obs)` with
    obs (batch, obs_size) (agents folded in) and actions already scaled to the env's units.
    Deterministic (the tanh of the Gaussian mean). Both are pure and jit/vmap-able."""

    nets: Any
    params: Any
    mean: Float[Array, " obs"]
    std: Float[Array, " obs"]
    normalize: bool
    action_scale: tuple[float, float]
    info: dict
    obs_clip: float | None = None  # normalised observations clipped to +-obs_clip, as in training

    @property
    def pgf_switches(self) -> dict[str, Any]:
        """The PGF layer settings the policy was trained with (`PGFConfig` keys). A switch added
        after the policy was saved takes `TrainConfig`'s default, which is how it was trained."""
        from pgf_mjx.learn.config import PGF_SWITCHES, TrainConfig

        return {k: self.info["config"].get(k, getattr(TrainConfig, k)) for k in PGF_SWITCHES}

    def init(self, batch: int) -> Float[Array, "b hs"]:
        return self.nets.initial_hidden(batch)

    def step(self, h, obs):
        if obs.shape[-1] != self.mean.shape[0]:
            raise ValueError(f"policy takes observations of size {self.mean.shape[0]}, got shape {obs.shape}")
        if self.normalize:
            obs = running_statistics.normalize(
                obs, running_statistics.NestedMeanStd(mean=self.mean, std=self.std), max_abs_value=self.obs_clip)
        h, logits, _ = self.nets.apply(self.params, h, obs)
        return h, self.nets.dist.mode(logits) * jp.asarray(self.action_scale, jp.float32)


def load_policy(path: str | Path, obs_clip: float | None | str = "trained") -> Policy:
    """The inference policy saved by `save_policy` (a folder holding policy.msgpack and policy.json).

    `obs_clip`: "trained" uses the clip the policy was trained with (none for policies saved before
    the option existed); a number or None overrides it (an inference-time variant)."""
    from pgf_mjx.learn.networks import make_networks

    path = Path(path)
    if not (path / "policy.json").exists() or not (path / "policy.msgpack").exists():
        raise FileNotFoundError(
            f"no policy in {path}: expected policy.msgpack and policy.json (written by "
            "train/mjx_train.py into its run folder, or committed under checkpoints/)"
        )
    info = json.loads((path / "policy.json").read_text())
    nets = make_networks(info["obs_size"], len(info["action_scale"]), info["hidden"], info["shared_trunk"])
    template = {
        "params": nets.init(jax.random.PRNGKey(0)),
        "mean": jp.zeros((info["obs_size"],)), "std": jp.ones((info["obs_size"],)),
    }
    blob = serialization.from_bytes(template, (path / "policy.msgpack").read_bytes())
    bad = [jax.tree_util.keystr(k) for (k, a), b in zip(jax.tree_util.tree_leaves_with_path(template), jax.tree.leaves(blob))
           if jp.shape(a) != jp.shape(b)]
    if bad:
        raise ValueError(f"{path}/policy.msgpack does not match its policy.json (shapes differ at {bad[:3]})")
    return Policy(nets=nets, params=blob["params"], mean=jp.asarray(blob["mean"]), std=jp.asarray(blob["std"]),
                  normalize=info["normalize_observations"], action_scale=tuple(info["action_scale"]), info=info,
                  obs_clip=info.get("obs_clip") if obs_clip == "trained" else obs_clip)


@struct.dataclass
class DrivenState:
    """An env state with the policy's hidden state beside it (`PolicyDriver`)."""

    inner: Any
    hidden: Float[Array, "n hs"]

    # the guidance layer's fields, for renderers and evaluators
    @property
    def env(self):
        return self.inner.env

    @property
    def done(self):
        return self.inner.done

    @property
    def obs(self):
        return self.inner.obs

    @property
    def hfsm(self):
        return self.inner.hfsm

    @property
    def belief(self):
        return self.inner.belief

    @property
    def path(self):
        return self.inner.path

    @property
    def waypoint(self):
        return self.inner.waypoint


class PolicyDriver:
    """An env driven by a recurrent `Policy` through a stateless `act(state)`, for code that rolls
    out `state -> action` functions (the renderers): the state carries the GRU state, `act` reads
    the action off it and `step` advances both (the network runs twice per step; both are the
    same deterministic function of the same inputs)."""

    def __init__(self, env, policy: Policy):
        if env.observation_size != policy.mean.shape[0]:
            raise ValueError(f"the policy takes {policy.mean.shape[0]} observations, the env gives {env.observation_size}")
        self.env = env
        self.policy = policy

    def reset(self, key: jax.Array) -> DrivenState:
        return DrivenState(inner=self.env.reset(key), hidden=self.policy.init(self.env.n_pursuers))

    def act(self, state: DrivenState):
        return self.policy.step(state.hidden, state.inner.obs)[1]

    def step(self, state: DrivenState, action) -> DrivenState:
        hidden, _ = self.policy.step(state.hidden, state.inner.obs)
        return DrivenState(inner=self.env.step(state.inner, action), hidden=hidden)
