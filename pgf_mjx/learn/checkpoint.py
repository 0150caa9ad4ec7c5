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

What a policy.json records (`save_policy`):

- the network: `obs_size`, `hidden`, `shared_trunk`, `normalize_observations`, `obs_clip`, `action_scale`;
- `train_config`: every `TrainConfig` field (also under its older name `config`, which readers use);
- `env_config` and `layer_config`: every field of the `EnvConfig` and the `PGFConfig` (nested
  configs included) of the env it was trained on, null for an env without them (`FastEnv`);
  `env_config_from_dict` and `pgf_config_from_dict` rebuild them;
- `version` (`pgf_mjx.__version__`), `trained_at` (the commit of the package's repository, null
  outside one) and `sha256` (of policy.msgpack, which `load_policy` checks before reading it);
- `layer`: "current" (saved with these records by today's trainer) or "earlier" (a committed
  policy trained on an earlier guidance layer: its records were reconstructed from git history by
  scripts/reconstruct_policy_json.py, `layer_note` says how, and `Policy.check_layer` refuses to run
  it on today's layer unless asked to).
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.resources
import json
import os
import shutil
import subprocess
import sys
import typing
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jp
from brax.training.acme import running_statistics
from flax import serialization
from jaxtyping import Array, Float

PART_BYTES = 15 * 2**20
RESUME = "resume"


def config_dict(cfg) -> dict[str, Any]:
    """`cfg` (a dataclass) as JSON-ready data (nested dataclasses as dicts, tuples as lists), as
    saved with checkpoints."""
    return _jsonable(dataclasses.asdict(cfg))


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (tuple, list)):
        return [_jsonable(v) for v in x]
    return x


def config_from_dict(cls: type, data: dict[str, Any], what: str | None = None):
    """The dataclass `cls` rebuilt from `config_dict`'s data: nested dataclass fields from their
    dicts, tuples from lists. A field the data lacks (added since it was written) takes its default;
    a key `cls` lacks (a field removed since) is an error, as the config was not today's.

    Raises:
      ValueError: `data` is not a dict, or has keys that are not fields of `cls` (`what` names the record).
    """
    what = what or cls.__name__
    if not isinstance(data, dict):
        raise ValueError(f"{what} must be a dict of {cls.__name__} fields, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ValueError(f"{what} has keys that are not {cls.__name__} fields today: {unknown} "
                         "(it was written by a version of the package whose config differs)")
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for key, value in data.items():
        sub = _dataclass_of(hints.get(key), fields[key])
        if sub is not None and isinstance(value, dict):
            kwargs[key] = config_from_dict(sub, value, f"{what}.{key}")
        else:
            kwargs[key] = _tuples(value)
    return cls(**kwargs)


def _dataclass_of(hint, field: dataclasses.Field) -> type | None:
    """The dataclass type a field holds (from its annotation, else its default), or None."""
    for t in (hint, *typing.get_args(hint)):
        if isinstance(t, type) and dataclasses.is_dataclass(t):
            return t
    default = field.default if field.default is not dataclasses.MISSING else None
    return type(default) if dataclasses.is_dataclass(default) else None


def _tuples(x):
    return tuple(_tuples(v) for v in x) if isinstance(x, list) else x


def env_config_from_dict(data: dict[str, Any]):
    """The `pgf_mjx.sim.config.EnvConfig` of a policy.json's `env_config` (the inverse of `config_dict`)."""
    from pgf_mjx.sim.config import EnvConfig

    return config_from_dict(EnvConfig, data, "env_config")


def pgf_config_from_dict(data: dict[str, Any]):
    """The `pgf_mjx.guidance.pgf.PGFConfig` of a policy.json's `layer_config`, its `hfsm` and
    `reward` configs included (the inverse of `config_dict`)."""
    from pgf_mjx.guidance.pgf import PGFConfig

    return config_from_dict(PGFConfig, data, "layer_config")


def _git_commit() -> str | None:
    """`git rev-parse HEAD` of the repository the package runs from (a checkout or an editable
    install), or None: an installed copy, no git, or any failure."""
    root = Path(__file__).resolve().parents[2]  # the folder holding pgf_mjx/
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "--show-toplevel", "HEAD"],
                             capture_output=True, text=True, timeout=10, check=True).stdout.split()
        # a site-packages inside some other repository is not the package's repository
        return out[1] if len(out) == 2 and Path(out[0]).resolve() == root else None
    except Exception:  # noqa: BLE001 - never fail a save on it
        return None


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


def save_policy(path: str | Path, params, normalizer, cfg, obs_size: int, action_scale,
                env_config=None, layer_config=None) -> Path:
    """Parameters and observation normalizer for inference: `path/policy.msgpack` + `policy.json`.

    `cfg`: the `TrainConfig`; `env_config` / `layer_config`: the `EnvConfig` and `PGFConfig` of the
    env it was trained on (`PGFEnv`: `env.env.cfg` and `env.cfg`), None for an env without them."""
    from pgf_mjx import __version__

    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    blob = {"params": jax.device_get(params), "mean": jax.device_get(normalizer.mean), "std": jax.device_get(normalizer.std)}
    data = serialization.to_bytes(blob)
    tmp = path / ".policy.msgpack.tmp"
    tmp.write_bytes(data)
    os.replace(tmp, path / "policy.msgpack")
    as_dict = lambda c: None if c is None else config_dict(c) if dataclasses.is_dataclass(c) else _jsonable(dict(c))  # noqa: E731
    info = {
        "obs_size": obs_size, "hidden": cfg.hidden, "shared_trunk": cfg.shared_trunk,
        "normalize_observations": cfg.normalize_observations, "obs_clip": cfg.obs_clip,
        "action_scale": list(action_scale),
        "layer": "current", "version": __version__, "trained_at": _git_commit(),
        "sha256": hashlib.sha256(data).hexdigest(),
        "config": config_dict(cfg),
        "train_config": config_dict(cfg),
        "env_config": as_dict(env_config),
        "layer_config": as_dict(layer_config),
    }
    tmp = path / ".policy.json.tmp"
    tmp.write_text(json.dumps(info, indent=1))
    os.replace(tmp, path / "policy.json")
    return path


LAYERS = ("current", "earlier")
REQUIRED_KEYS = ("obs_size", "hidden", "shared_trunk", "normalize_observations", "action_scale", "config")
"""policy.json keys `load_policy` needs (besides `sha256`, checked on its own)."""
RECORD_KEYS = ("sha256", "version", "trained_at", "layer", "train_config", "env_config", "layer_config")
"""The keys every policy.json written or reconstructed since the records exist has, besides `REQUIRED_KEYS`."""


def default_policy_path() -> Path:
    """The policy shipped with the package (a copy of checkpoints/pgf_mappo): PGF-MAPPO of Table I."""
    folder = importlib.resources.files("pgf_mjx") / "policies" / "pgf_mappo"
    return folder if isinstance(folder, Path) else Path(str(folder))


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
    # "current": trained on today's layer, `layer_config` rebuilt from its record (None for an env
    # without a PGF layer); "earlier": trained on an earlier layer, `layer_config` is today's
    # `make_pgf_config(**pgf_switches)` (how the evaluator runs it: see `check_layer`)
    layer: str = "current"
    layer_config: Any = None
    path: Path | None = None  # the folder it was loaded from

    def check_layer(self, current_ok: bool = False, name: str | None = None):
        """Whether the policy may run on today's guidance layer; returns `layer_config`.

        A "current" policy always may. An "earlier" one (trained on a layer whose code has changed
        since) only with `current_ok` (the command lines' `--layer current`), and then one warning
        line goes to stderr; `name` (the method) labels it.

        Raises:
          ValueError: an "earlier" policy without `current_ok`.
        """
        if self.layer == "earlier":
            if not current_ok:
                raise ValueError(
                    f"{self.path} was trained on an earlier guidance layer (layer: earlier in policy.json); "
                    "pass --layer current to run it on today's layer, or retrain it")
            label = f"{name} ({self.path})" if name else f"{self.path}"
            print(f"warning: {label} was trained on an earlier guidance layer; running it on today's layer "
                  "(--layer current), with its recorded switches and today's defaults", file=sys.stderr)
        return self.layer_config

    def layer_switches(self, current_ok: bool = False, name: str | None = None) -> dict[str, Any]:
        """`make_pgf_config` overrides that rebuild the layer the policy runs on (after `check_layer`):
        an earlier policy's `pgf_switches` over today's defaults; for a current one every recorded
        field that differs from today's defaults (nested ones dotted, `reward.gamma`), `auto_reset`
        left to the caller."""
        from pgf_mjx.guidance.pgf import make_pgf_config

        cfg = self.check_layer(current_ok, name)
        if self.layer == "earlier":
            return dict(self.pgf_switches)
        default, out = make_pgf_config(), {}
        for f in dataclasses.fields(cfg):
            mine, theirs = getattr(cfg, f.name), getattr(default, f.name)
            if f.name == "auto_reset" or mine == theirs:
                continue
            if dataclasses.is_dataclass(mine):
                out.update({f"{f.name}.{g.name}": getattr(mine, g.name) for g in dataclasses.fields(mine)
                            if getattr(mine, g.name) != getattr(theirs, g.name)})
            else:
                out[f.name] = mine
        return out

    @property
    def pgf_switches(self) -> dict[str, Any]:
        """The PGF layer settings that define the policy's method (`PGFConfig` keys), from its
        recorded `layer_config` or, for a policy without one, the switches its training config
        recorded. A switch added after the policy was saved takes `PGFConfig`'s default, which is
        how it was trained."""
        from pgf_mjx.guidance.pgf import PGFConfig
        from pgf_mjx.learn.config import PGF_SWITCHES

        record = self.info.get("layer_config") if self.layer == "current" else None
        record = record if record is not None else self.info["config"]
        return {k: record.get(k, getattr(PGFConfig, k)) for k in PGF_SWITCHES}

    def init(self, batch: int) -> Float[Array, "b hs"]:
        return self.nets.initial_hidden(batch)

    def step(self, h, obs):
        """One deterministic step of the policy: `apply_policy` with this policy's `weights`."""
        if obs.shape[-1] != self.mean.shape[0]:
            raise ValueError(f"policy takes observations of size {self.mean.shape[0]}, got shape {obs.shape}")
        return apply_policy(self.nets, self.weights(), h, obs)

    def weights(self) -> dict:
        """The arrays that differ between trained policies of one architecture (parameters,
        observation statistics, clip, action scale): as a jitted function's argument, one compile
        serves all of them."""
        d = self.mean.shape[0]
        mean, std = (self.mean, self.std) if self.normalize else (jp.zeros((d,)), jp.ones((d,)))
        clip = jp.inf if self.obs_clip is None else float(self.obs_clip)
        return {"params": self.params, "mean": mean, "std": std, "clip": jp.asarray(clip, jp.float32),
                "scale": jp.asarray(self.action_scale, jp.float32)}

    def controller(self, n_agents: int):
        """`policy_controller` of this policy (its weights as constants)."""
        return policy_controller(self.nets, self.weights(), n_agents)


def apply_policy(nets, w: dict, h, obs):
    """(hidden, action) of the deterministic policy (the tanh of the Gaussian mean) with its arrays
    `w` (`Policy.weights`) as arguments: obs (batch, obs_size), agents folded into the batch."""
    x = running_statistics.normalize(obs, running_statistics.NestedMeanStd(mean=w["mean"], std=w["std"]))
    x = jp.clip(x, -w["clip"], w["clip"])
    h, logits, _ = nets.apply(w["params"], h, x)
    return h, nets.dist.mode(logits) * w["scale"]


def policy_controller(nets, w: dict, n_agents: int):
    """A recurrent policy as a controller of `pgf_mjx.sim.rollout.rollout`, `(hidden, states) ->
    (hidden, actions)` on a batch of envs (hidden: (envs * n_agents, hidden_size), from
    `nets.initial_hidden`); an env that has ended keeps its agents' hidden state."""
    from pgf_mjx.learn.agents import batchify, per_agent, unbatchify

    def act(h, s):
        h2, action = apply_policy(nets, w, h, batchify(s.obs))
        return jp.where(per_agent(s.done, n_agents)[:, None], h, h2), unbatchify(action, n_agents)

    return act


def _read_info(path: Path) -> dict:
    """policy.json of the policy folder `path`, checked for the keys `load_policy` needs."""
    file = path / "policy.json"
    try:
        info = json.loads(file.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{file} is not valid JSON ({e}); restore it from git, or re-train the policy") from None
    if not isinstance(info, dict):
        raise ValueError(f"{file} must hold a JSON object, got {type(info).__name__}; restore it from git")
    missing = [k for k in REQUIRED_KEYS if k not in info]
    if missing:
        raise ValueError(f"{file} misses the key{'s' if len(missing) > 1 else ''} {', '.join(missing)} "
                         f"(a policy.json needs {', '.join(REQUIRED_KEYS)}); restore it from git, or re-train the policy")
    layer = info.get("layer", "earlier")  # a file without the records predates them
    if layer not in LAYERS:
        raise ValueError(f"{file}: layer must be one of {LAYERS}, got {layer!r}")
    return info


def _check_hash(path: Path, info: dict) -> bytes:
    """The bytes of `path/policy.msgpack`, once their sha256 is the one policy.json records."""
    file = path / "policy.msgpack"
    data = file.read_bytes()
    if "sha256" not in info:
        raise ValueError(
            f"{file}: its policy.json records no sha256 (written before policies recorded their hash), so the "
            "file cannot be checked; re-train the policy, or restore policy.msgpack and policy.json from git "
            "(the committed ones carry their hash; scripts/reconstruct_policy_json.py adds it to others)")
    got = hashlib.sha256(data).hexdigest()
    if got != info["sha256"]:
        raise ValueError(
            f"{file} is corrupt or not the file its policy.json describes (sha256 {got[:16]}..., policy.json "
            f"records {str(info['sha256'])[:16]}...); restore it from git (git checkout -- {file}), or re-train the policy")
    return data


def load_policy(path: str | Path, obs_clip: float | None | str = "trained") -> Policy:
    """The inference policy saved by `save_policy` (a folder holding policy.msgpack and policy.json).

    `obs_clip`: "trained" uses the clip the policy was trained with (none for policies saved before
    the option existed); a number or None overrides it (an inference-time variant).

    Raises:
      FileNotFoundError: no policy there.
      ValueError: policy.json is not valid JSON, misses a key or records another sha256 than
        policy.msgpack's; or policy.msgpack does not fit policy.json's network.
    """
    from pgf_mjx.learn.networks import make_networks

    path = Path(path)
    if not (path / "policy.json").exists() or not (path / "policy.msgpack").exists():
        raise FileNotFoundError(
            f"no policy in {path}: expected policy.msgpack and policy.json (written by "
            "train/mjx_train.py into its run folder, or committed under checkpoints/)"
        )
    info = _read_info(path)
    data = _check_hash(path, info)
    nets = make_networks(info["obs_size"], len(info["action_scale"]), info["hidden"], info["shared_trunk"])
    template = {
        "params": nets.init(jax.random.PRNGKey(0)),
        "mean": jp.zeros((info["obs_size"],)), "std": jp.ones((info["obs_size"],)),
    }
    blob = serialization.from_bytes(template, data)
    bad = [jax.tree_util.keystr(k) for (k, a), b in zip(jax.tree_util.tree_leaves_with_path(template), jax.tree.leaves(blob))
           if jp.shape(a) != jp.shape(b)]
    if bad:
        raise ValueError(f"{path}/policy.msgpack does not match its policy.json (shapes differ at {bad[:3]})")
    policy = Policy(nets=nets, params=blob["params"], mean=jp.asarray(blob["mean"]), std=jp.asarray(blob["std"]),
                    normalize=info["normalize_observations"], action_scale=tuple(info["action_scale"]), info=info,
                    obs_clip=info.get("obs_clip") if obs_clip == "trained" else obs_clip,
                    layer=info.get("layer", "earlier"), path=path)
    return dataclasses.replace(policy, layer_config=_layer_config(policy))


def _layer_config(policy: Policy):
    """The `PGFConfig` a policy runs on (see `Policy.layer`)."""
    from pgf_mjx.guidance.pgf import make_pgf_config

    if policy.layer == "earlier":
        return make_pgf_config(**policy.pgf_switches)  # today's defaults and its switches, as the evaluator runs it
    record = policy.info.get("layer_config")
    if record is None:
        return None  # an env without a PGF layer (FastEnv)
    try:
        return pgf_config_from_dict(record)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{policy.path}/policy.json: its layer_config does not rebuild today's PGFConfig: {e}") from None
