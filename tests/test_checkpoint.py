"""Policy checkpoints that say what they are: policy.json records the env, layer and training
configs, the version, the commit and the hash of policy.msgpack; `load_policy` checks the hash and
the keys, and rebuilds the layer. The committed policies (checkpoints/ and the package's copy) carry
the same records, reconstructed from git history for the ones trained on an earlier layer."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from types import SimpleNamespace

import jax
import numpy as np
import pytest

from pgf_mjx.guidance.hfsm import HFSMConfig
from pgf_mjx.guidance.pgf import PGFConfig, make_pgf_config
from pgf_mjx.guidance.reward import RewardConfig
from pgf_mjx.learn import checkpoint, networks
from pgf_mjx.learn.config import TrainConfig
from pgf_mjx.sim.config import EnvConfig, arena_config

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = sorted(p.parent for p in [*(ROOT / "checkpoints").rglob("policy.json"),
                                      *(ROOT / "pgf_mjx" / "policies").rglob("policy.json")])
OBS, HIDDEN = 53, 32

# a layer and an env away from the defaults, their nested configs included
ODD_LAYER = make_pgf_config(guidance="euclidean", allocator="greedy", map_odds_hit=2, search_memory=30,
                            n_candidates=7, auto_reset=True, hfsm=HFSMConfig(lkp_expiry=40),
                            reward=RewardConfig(gamma=0.97, potential_at="point", sighting=500.0))
ODD_ENV = arena_config(20, 16, layout_set="dev", layout_seed=1000, layout_family="boulders", max_obstacles=40,
                       fov_half_angle=math.pi / 3)


def _save(path, env_config=None, layer_config=None, cfg=None):
    cfg = cfg or TrainConfig(hidden=HIDDEN, obs_clip=5.0, stage_steps=(1, 2, 3, 4, 5))
    nets = networks.make_networks(OBS, 2, HIDDEN, True)
    params = nets.init(jax.random.PRNGKey(3))
    normalizer = SimpleNamespace(mean=np.linspace(-1, 1, OBS, dtype=np.float32), std=np.full(OBS, 2.0, np.float32))
    return checkpoint.save_policy(path, params, normalizer, cfg, OBS, (0.6, 0.4),
                                  env_config=env_config, layer_config=layer_config), params


@pytest.mark.parametrize("env_config, layer_config", [(EnvConfig(), PGFConfig()), (ODD_ENV, ODD_LAYER)])
def test_config_records_round_trip(env_config, layer_config):
    env_rec = json.loads(json.dumps(checkpoint.config_dict(env_config)))
    layer_rec = json.loads(json.dumps(checkpoint.config_dict(layer_config)))
    assert isinstance(layer_rec["hfsm"], dict) and isinstance(layer_rec["reward"], dict)
    assert checkpoint.env_config_from_dict(env_rec) == env_config
    assert checkpoint.pgf_config_from_dict(layer_rec) == layer_config
    # a field the record lacks (added since) takes its default; one today's config lacks is an error
    del layer_rec["search_memory"]
    assert checkpoint.pgf_config_from_dict(layer_rec).search_memory == PGFConfig.search_memory
    with pytest.raises(ValueError, match=r"layer_config.hfsm has keys .* \['gone'\]"):
        checkpoint.pgf_config_from_dict({**layer_rec, "hfsm": {**layer_rec["hfsm"], "gone": 1}})
    # tuples come back as tuples (a frozen config must stay hashable)
    odd = TrainConfig(stage_steps=(1, 2, 3, 4, 5), obs_clip=5.0)
    back = checkpoint.config_from_dict(TrainConfig, json.loads(json.dumps(checkpoint.config_dict(odd))))
    assert back == odd and isinstance(back.stage_steps, tuple)


def test_save_load_round_trip_with_full_configs(tmp_path):
    import pgf_mjx

    path, params = _save(tmp_path / "p", ODD_ENV, ODD_LAYER)
    info = json.loads((path / "policy.json").read_text())
    for key in (*checkpoint.REQUIRED_KEYS, *checkpoint.RECORD_KEYS):
        assert key in info, key
    assert info["layer"] == "current" and info["version"] == pgf_mjx.__version__
    assert info["sha256"] == hashlib.sha256((path / "policy.msgpack").read_bytes()).hexdigest()
    assert info["train_config"] == info["config"] == checkpoint.config_dict(TrainConfig(hidden=HIDDEN, obs_clip=5.0,
                                                                                          stage_steps=(1, 2, 3, 4, 5)))
    assert info["trained_at"] is None or len(info["trained_at"]) == 40
    assert checkpoint.env_config_from_dict(info["env_config"]) == ODD_ENV
    policy = checkpoint.load_policy(path)
    assert policy.layer == "current" and policy.layer_config == ODD_LAYER and policy.path == path
    assert policy.pgf_switches == {"guidance": "euclidean", "allocator": "greedy", "suppression": True,
                                   "map_odds_hit": 2, "line_of_sight": False}
    assert policy.check_layer(current_ok=False) == ODD_LAYER  # a current policy runs as it was trained
    for a, b in zip(jax.tree.leaves(policy.params), jax.tree.leaves(params)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    np.testing.assert_array_equal(np.asarray(policy.mean), np.linspace(-1, 1, OBS, dtype=np.float32))
    # an env without a PGF layer (the smoke FastEnv) records none
    bare = checkpoint.load_policy(_save(tmp_path / "bare")[0])
    assert bare.info["env_config"] is None and bare.layer_config is None and bare.layer == "current"


def test_corrupt_or_unhashed_policy_msgpack_is_refused(tmp_path):
    path, _ = _save(tmp_path / "p", EnvConfig(), PGFConfig())
    blob = path / "policy.msgpack"
    data = bytearray(blob.read_bytes())
    data[len(data) // 2] ^= 0x01
    blob.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"p/policy\.msgpack is corrupt.*restore it from git.*re-train"):
        checkpoint.load_policy(path)
    info = json.loads((path / "policy.json").read_text())
    del info["sha256"]
    (path / "policy.json").write_text(json.dumps(info))
    with pytest.raises(ValueError, match=r"p/policy\.msgpack: its policy.json records no sha256"):
        checkpoint.load_policy(path)


def test_broken_policy_json_is_refused_naming_the_file_and_key(tmp_path):
    path, _ = _save(tmp_path / "p")
    info = json.loads((path / "policy.json").read_text())
    (path / "policy.json").write_text(json.dumps({k: v for k, v in info.items() if k != "hidden"}))
    with pytest.raises(ValueError, match=r"p/policy\.json misses the key hidden"):
        checkpoint.load_policy(path)
    (path / "policy.json").write_text(json.dumps(info)[:-5])
    with pytest.raises(ValueError, match=r"p/policy\.json is not valid JSON"):
        checkpoint.load_policy(path)
    (path / "policy.json").write_text(json.dumps({**info, "layer": "later"}))
    with pytest.raises(ValueError, match="layer must be one of"):
        checkpoint.load_policy(path)


def test_an_earlier_policy_runs_on_todays_layer_only_when_asked(tmp_path, capsys):
    path, _ = _save(tmp_path / "p", cfg=TrainConfig(hidden=HIDDEN))
    info = json.loads((path / "policy.json").read_text())
    old = {**info, "layer": "earlier", "layer_config": {"res": 0.25, "a_field_of_old": 1},
           "config": {**info["config"], "guidance": "none", "suppression": False}}
    (path / "policy.json").write_text(json.dumps(old))
    policy = checkpoint.load_policy(path)
    assert policy.layer == "earlier"
    # today's defaults and the recorded switches, as the evaluator builds the layer of such a policy
    assert policy.layer_config == make_pgf_config(guidance="none", suppression=False)
    with pytest.raises(ValueError) as e:
        policy.check_layer(current_ok=False, name="vanilla_mappo")
    assert str(e.value) == (f"{path} was trained on an earlier guidance layer (layer: earlier in policy.json); "
                            "pass --layer current to run it on today's layer, or retrain it")
    capsys.readouterr()
    assert policy.check_layer(current_ok=True, name="vanilla_mappo") == policy.layer_config
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("warning: vanilla_mappo") and "earlier guidance layer" in err


def test_committed_policies_carry_their_records_and_hash():
    assert len(COMMITTED) >= 7, COMMITTED  # six under checkpoints/, the package's copy
    for folder in COMMITTED:
        info = json.loads((folder / "policy.json").read_text())
        missing = [k for k in (*checkpoint.REQUIRED_KEYS, *checkpoint.RECORD_KEYS, "layer_note") if k not in info]
        assert not missing, (folder, missing)
        assert info["sha256"] == hashlib.sha256((folder / "policy.msgpack").read_bytes()).hexdigest(), folder
        assert info["layer"] == "earlier" and len(info["trained_at"]) == 40, folder
        assert info["train_config"] == info["config"], folder
        # the recorded switches are the layer's, and the arena the training config's
        for key in ("guidance", "allocator", "suppression"):
            assert info["layer_config"][key] == info["config"][key], (folder, key)
        assert info["env_config"]["arena_size"] == float(info["config"].get("train_arena", 10)), folder
        assert isinstance(info["layer_config"]["hfsm"], dict) and isinstance(info["layer_config"]["reward"], dict)


def test_the_packaged_default_policy_is_checkpoints_pgf_mappo():
    shipped = checkpoint.default_policy_path()
    assert shipped.is_dir() and shipped.name == "pgf_mappo"
    for name in ("policy.msgpack", "policy.json"):
        assert (shipped / name).read_bytes() == (ROOT / "checkpoints" / "pgf_mappo" / name).read_bytes(), name


def test_committed_pgf_mappo_loads_on_todays_defaults_and_its_switches():
    policy = checkpoint.load_policy(ROOT / "checkpoints" / "pgf_mappo")
    assert policy.layer == "earlier" and policy.mean.shape == (OBS,)
    assert policy.pgf_switches == {"guidance": "astar", "allocator": "dfa", "suppression": True,
                                   "map_odds_hit": 0, "line_of_sight": False}
    assert policy.layer_config == make_pgf_config(**policy.pgf_switches)
    with pytest.raises(ValueError, match="pass --layer current"):
        policy.check_layer(current_ok=False)
