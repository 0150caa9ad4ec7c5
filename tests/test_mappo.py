"""The recurrent MAPPO trainer: GAE, hidden-state resets, agent folding, curriculum, checkpoints,
resume and the multi-device path (on the tiny `FastEnv`; one update on the real PGF env)."""

import dataclasses
import json
import os
import shutil
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jp
import numpy as np
import pytest

from pgf_mjx import cli
from pgf_mjx.guidance.pgf import make_pgf_config
from pgf_mjx.learn import checkpoint, mappo, networks
from pgf_mjx.learn.fast_env import FastEnv
from pgf_mjx.sim.base import LearnerEnv
from pgf_mjx.sim.config import EnvConfig
from pgf_mjx.sim.env import PursuitEnv


def _gae_reference(trunc, term, rewards, values, bootstrap, lam, gamma):
    """CleanRL-style backward loop over one sequence: the lambda-return advantage A_t, cut at
    terminations (no bootstrap) and at truncations (the next observation is another episode's,
    so the step carries no advantage and its target is its own value)."""
    t_len = len(rewards)
    adv = np.zeros(t_len)
    next_adv, next_value = 0.0, bootstrap
    for t in reversed(range(t_len)):
        if trunc[t]:
            adv[t], next_adv = 0.0, 0.0
        else:
            nonterminal = 1.0 - term[t]
            delta = rewards[t] + gamma * nonterminal * next_value - values[t]
            adv[t] = delta + gamma * lam * nonterminal * next_adv
            next_adv = adv[t]
        next_value = values[t]
    return adv


def test_gae_matches_python_loop_with_dones_and_truncation():
    rng = np.random.default_rng(0)
    t_len, s = 12, 5
    rewards = rng.normal(size=(t_len, s))
    values = rng.normal(size=(t_len, s))
    bootstrap = rng.normal(size=s)
    term = np.zeros((t_len, s))
    trunc = np.zeros((t_len, s))
    term[3, 0] = term[7, 1] = term[0, 2] = 1
    trunc[5, 0] = trunc[11, 3] = trunc[6, 2] = 1
    lam, gamma = 0.95, 0.99
    vs, adv = mappo.compute_gae(*(jp.asarray(x, jp.float32) for x in (trunc, term, rewards, values, bootstrap)), lam, gamma)
    vs, adv = np.asarray(vs), np.asarray(adv)
    for j in range(s):
        ref = _gae_reference(trunc[:, j], term[:, j], rewards[:, j], values[:, j], bootstrap[j], lam, gamma)
        # the value target is V + the lambda-return advantage
        np.testing.assert_allclose(vs[:, j] - values[:, j], ref, atol=1e-5)
        # the policy-gradient advantage (Brax's): r + gamma (1 - term) vs_{t+1} - V, zero when truncated
        vs_next = np.append(vs[1:, j], bootstrap[j])
        pg = (rewards[:, j] + gamma * (1 - term[:, j]) * vs_next - values[:, j]) * (1 - trunc[:, j])
        np.testing.assert_allclose(adv[:, j], pg, atol=1e-5)
    assert np.all(adv[trunc == 1] == 0)


def test_parameter_count_shared_and_separate_trunks():
    shared = networks.count_params(networks.make_networks(53).init(jax.random.PRNGKey(0)))
    separate = networks.count_params(networks.make_networks(53, shared_trunk=False).init(jax.random.PRNGKey(0)))
    print(f"parameters: shared trunk {shared:,}, separate trunks {separate:,}")
    # 53->512 (+LN), 512->512 (+LN), GRU(512) with flax's biases, heads 512->4 and 512->1
    expected = (53 * 512 + 512 + 1024) + (512 * 512 + 512 + 1024) + (6 * 512 * 512 + 4 * 512) + (512 * 4 + 4) + 513
    assert shared == expected == 1_869_829  # the paper's ~1.87 M
    assert separate == 2 * (expected - 2565) + 2565  # two trunks, the same heads: ~3.7 M


def test_hidden_state_reset_inside_a_sequence():
    nets = networks.make_networks(6, hidden=16)
    params = nets.init(jax.random.PRNGKey(1))
    t_len, b, k = 9, 4, 3
    obs = jax.random.normal(jax.random.PRNGKey(2), (t_len, b, 6))
    h0 = jax.random.normal(jax.random.PRNGKey(3), (b, 16))
    done = jp.zeros((t_len, b), bool).at[k, 1].set(True).at[k, 3].set(True)
    logits, values, h_end = nets.unroll(params, h0, obs, done)
    fresh_logits, fresh_values, fresh_end = nets.unroll(params, jp.zeros((b, 16)), obs[k + 1 :], done[k + 1 :])
    for j in (1, 3):  # after the done: exactly a fresh sequence
        np.testing.assert_allclose(logits[k + 1 :, j], fresh_logits[:, j], atol=1e-6)
        np.testing.assert_allclose(values[k + 1 :, j], fresh_values[:, j], atol=1e-6)
        np.testing.assert_allclose(h_end[j], fresh_end[j], atol=1e-6)
    for j in (0, 2):  # no done: the stored hidden state still matters
        assert not np.allclose(logits[k + 1 :, j], fresh_logits[:, j], atol=1e-4)
    # before the done the sequence is its own
    no_done, _, _ = nets.unroll(params, h0, obs, jp.zeros_like(done))
    np.testing.assert_allclose(logits[: k + 1], no_done[: k + 1], atol=1e-6)


def test_batchify_ordering_and_the_loss_replays_the_rollout():
    b, n = 5, 3  # b != n: a swapped order cannot broadcast silently
    idx = np.stack(np.meshgrid(np.arange(b), np.arange(n), indexing="ij"), axis=-1)  # [env, agent]
    obs = jp.asarray(idx, jp.float32)
    flat = mappo.batchify(obs)
    assert flat.shape == (b * n, 2)
    np.testing.assert_array_equal(np.asarray(flat), [[i // n, i % n] for i in range(b * n)])
    np.testing.assert_array_equal(mappo.unbatchify(flat, n), obs)
    done = jp.asarray([False, True, False, False, True])
    np.testing.assert_array_equal(mappo.per_agent(done, n), [bool(done[i // n]) for i in range(b * n)])
    with pytest.raises(ValueError, match="multiple of n_agents"):
        mappo.unbatchify(jp.zeros((7, 2)), 3)

    # the rollout: rewards, dones and hidden resets in the same order as the observations
    env = FastEnv(max_steps=5)
    cfg = mappo.make_train_config("smoke", num_envs=b, unroll_length=7, num_minibatches=3)
    trainer = mappo.Trainer(env, cfg)
    ts = trainer.init(jax.random.PRNGKey(0))
    carry = trainer.reset(jax.random.PRNGKey(1), ts.stage)
    carry = carry.replace(hidden=jp.ones_like(carry.hidden))
    last, batch, _ = mappo.rollout(env, trainer.nets, cfg, ts.params, ts.normalizer, carry, jax.random.PRNGKey(2))
    ids = np.asarray(batch.obs[..., 4:]).argmax(-1)  # FastEnv's id one-hot
    np.testing.assert_array_equal(ids, np.broadcast_to(np.arange(b * n) % n, ids.shape))
    done = np.asarray(batch.done)
    assert done.any() and not done.all()
    np.testing.assert_array_equal(done, np.repeat(done[:, ::n], n, axis=1))  # one done per env, all its agents
    np.testing.assert_array_equal(np.asarray(batch.termination) + np.asarray(batch.truncation), done)
    # reward rows follow the env's (env, agent) reward: replay the unroll's env steps from its actions
    es = carry.env_state
    scale = jp.asarray(env.action_scale)
    for t in range(cfg.unroll_length):
        act = mappo.unbatchify(trainer.nets.dist.postprocess(batch.raw_action[t]), n) * scale
        es = jax.vmap(env.step)(es, act)
        np.testing.assert_allclose(batch.reward[t], mappo.batchify(es.reward), atol=1e-6)
        np.testing.assert_array_equal(batch.done[t], mappo.per_agent(es.done, n))
    # hidden rows zeroed exactly where the last step ended an episode
    zero = np.all(np.asarray(last.hidden) == 0, axis=-1)
    np.testing.assert_array_equal(zero, done[-1])
    # the loss's replay from the stored hidden state gives the behaviour log-probs (ratio 1) with
    # the rollout's parameters and normalizer: hidden carry and resets line up
    _, aux = mappo.loss(ts.params, ts.normalizer, batch, jax.random.PRNGKey(4), trainer.nets, cfg)
    assert abs(float(aux["approx_kl"])) < 1e-6 and float(aux["clip_fraction"]) == 0.0
    logits, _, _ = trainer.nets.unroll(ts.params, batch.hidden0, batch.obs[:-1], batch.done)
    np.testing.assert_allclose(trainer.nets.dist.log_prob(logits, batch.raw_action), batch.log_prob, atol=1e-5)


def test_curriculum_rule():
    cfg = mappo.make_train_config("smoke", stage_steps=(100, 100, 100, 100, 100), advance_success=0.9,
                                  min_stage_fraction=0.5)
    assert mappo.next_stage(cfg, 0, 99, 0.0) == (0, False)
    assert mappo.next_stage(cfg, 0, 100, 0.0) == (1, False)  # budget spent
    assert mappo.next_stage(cfg, 1, 40, 0.95) == (1, False)  # successful but too early
    assert mappo.next_stage(cfg, 1, 50, 0.95) == (2, False)  # success threshold
    assert mappo.next_stage(cfg, 4, 60, 1.0) == (4, False)  # the last stage runs its whole budget
    assert mappo.next_stage(cfg, 4, 100, 0.0) == (4, True)
    budget_only = mappo.make_train_config("smoke", advance_success=None)
    assert mappo.next_stage(budget_only, 2, 255, 1.0) == (2, False)


def test_config_errors():
    with pytest.raises(ValueError, match=r"unknown TrainConfig keys \['num_env'\]"):
        mappo.make_train_config("default", num_env=8)
    with pytest.raises(ValueError, match="unknown preset"):
        mappo.make_train_config("papr")
    with pytest.raises(ValueError, match="5 budgets"):
        mappo.make_train_config("default", stage_steps=(10, 10))
    with pytest.raises(ValueError, match="stage_steps takes numbers"):
        mappo.make_train_config("default", stage_steps="10,10")
    # the command line's values, parsed once (cli.parse_overrides), in each field's type
    cfg = mappo.make_train_config("default", cli.parse_overrides(["num_envs=64", "advance_success=None", "stage_steps=2e4,2e4,2e4,2e4,4e4"]))
    assert (cfg.num_envs, cfg.advance_success, cfg.stage_steps) == (64, None, (20000, 20000, 20000, 20000, 40000))
    assert all(type(b) is int for b in cfg.stage_steps)
    with pytest.raises(ValueError, match="TrainConfig.num_epochs takes a number"):
        mappo.make_train_config("default", num_epochs="four")
    with pytest.raises(ValueError, match="num_minibatches"):
        mappo.Trainer(FastEnv(), mappo.make_train_config("smoke", num_envs=5, num_minibatches=4))
    # the env's own configs check the env. and layer. keys, before anything is built
    with pytest.raises(ValueError, match="unknown EnvConfig keys"):
        mappo.make_train_config("default", **{"env.arena": 12})
    with pytest.raises(ValueError, match="the fixed training layout is 10x10"):
        mappo.make_train_config("default", **{"env.arena_size": 12, "env.layout_set": "train"})
    with pytest.raises(ValueError, match=r"potential_at must be one of \('cell', 'point'\), got 'centre'"):
        mappo.make_train_config("default", **{"layer.reward.potential_at": "centre"})
    with pytest.raises(ValueError, match="line_of_sight shortcuts the A\\* guidance: it needs guidance='astar', got 'euclidean'"):
        mappo.make_train_config("default", method="euclidean", **{"layer.line_of_sight": True})
    with pytest.raises(ValueError, match="follow the trainer"):
        mappo.make_train_config("default", **{"layer.reward.gamma": 0.9})
    with pytest.raises(ValueError, match="env=fast takes no env./layer. settings"):
        mappo.make_train_config("smoke", **{"layer.guidance": "none"})
    with pytest.raises(ValueError, match="unknown learned method 'no_suppression'"):
        mappo.make_train_config("default", method="no_suppression")


def test_the_trainer_takes_any_learner_env_and_refuses_others():
    cfg = mappo.make_train_config("smoke")
    assert isinstance(FastEnv(), LearnerEnv)
    with pytest.raises(TypeError, match=r"PursuitEnv is not a LearnerEnv .*observation_size"):
        mappo.Trainer(PursuitEnv(), cfg)
    env, cfg = mappo.make_training("default", discount=0.97)
    assert isinstance(env, LearnerEnv) and env.cfg.reward.gamma == 0.97
    with pytest.raises(ValueError, match="reward.gamma=0.97 and the learner by discount=0.99"):
        mappo.Trainer(env, mappo.make_train_config("default"))


def test_the_methods_layer_switches_reach_the_training_env():
    env, _ = mappo.make_training("table1", method="euclidean")
    assert (env.cfg.guidance, env.cfg.auto_reset, env.cfg.reward.gamma) == ("euclidean", True, 0.99)
    env, cfg = mappo.make_training("table1", method="mappo_rnd")
    assert env.cfg.guidance == "none" and cfg.rnd_coef == 0.005
    env, _ = mappo.make_training("default")
    assert env.cfg == make_pgf_config(auto_reset=True)  # the paper's layer, unchanged
    assert env.env.cfg == EnvConfig()  # the fixed 10x10 training map


def test_potential_at_reaches_the_reward_of_the_training_env():
    assert mappo.make_training("default")[0].cfg.reward.potential_at == "cell"
    pe, _ = mappo.make_training("default", {"layer.reward.potential_at": "point", "discount": 0.97})
    assert (pe.cfg.reward.potential_at, pe.cfg.reward.gamma) == ("point", 0.97)


def test_sighting_and_exposure_reach_the_reward_of_the_training_env():
    r = mappo.make_training("default")[0].cfg.reward
    assert (r.sighting, r.exposure) == (0.0, 0.0)  # off, as the committed policies were trained
    r = mappo.make_training("default", cli.parse_overrides(["layer.reward.sighting=500", "layer.reward.exposure=-2"]))[0].cfg.reward
    assert (r.sighting, r.exposure) == (500.0, -2.0)
    with pytest.raises(ValueError, match="sighting is a bonus"):
        mappo.make_train_config("default", **{"layer.reward.sighting": -5.0})
    with pytest.raises(ValueError, match="exposure is a penalty"):
        mappo.make_train_config("default", **{"layer.reward.exposure": 2.0})


def test_time_limit_estimate_leaves_out_the_compiling_segment():
    # the first segment holds the compilation (here 95 s against 26 s for the others): a run at 158 s
    # with a 250 s limit has room for one more 26 s segment
    assert mappo.next_segment_fits(158.0, [95.0, 26.0, 26.0, 26.0], 250.0)
    assert not mappo.next_segment_fits(230.0, [95.0, 26.0, 26.0, 26.0], 250.0)
    assert not mappo.next_segment_fits(100.0, [95.0], 200.0)  # nothing else known yet: the first counts
    assert mappo.next_segment_fits(100.0, [95.0], 205.0)
    assert not mappo.next_segment_fits(120.0, [20.0, 30.0, 60.0, 20.0], 180.0)  # the longest of the last three


def test_dense_training_arena_uses_dev_layouts_only():
    from pgf_mjx.sim import layout

    def training_env(**env):
        return mappo.make_training("default", {f"env.{k}": v for k, v in env.items()})[0]

    pe = training_env(arena_size=15, n_layouts=3)
    assert (pe.env.cfg.arena_size, pe.shape) == (15.0, (60, 60))
    # the dev seeds 0..2, disjoint from the evaluation seeds
    assert tuple(pe.env.bank.seeds) == (0, 1, 2)
    assert all(seed < layout.EVAL_SEED_OFFSET for seed in pe.env.bank.seeds)
    # a fine-tune's bank away from the dev seeds 0..49 that `evaluate --layout-set dev` uses
    pe = training_env(arena_size=15, n_layouts=2, layout_seed=1000)
    assert tuple(pe.env.bank.seeds) == (1000, 1001)
    assert mappo.make_training("default", {"env.arena_size": 20})[0].env.cfg.n_layouts == 64  # the training bank
    # the same seeds in the boulders family: other, larger obstacles
    boulders = training_env(arena_size=15, n_layouts=2, layout_seed=1000, layout_family="boulders")
    assert tuple(boulders.env.bank.seeds) == (1000, 1001) and boulders.env.bank.n_obstacles.tolist() == [8, 8]
    assert boulders.env.bank.radii[:, :8].min() >= 1.0 and pe.env.bank.n_obstacles.tolist() == [20, 20]
    with pytest.raises(ValueError, match="needs 15 or 20 m layouts"):
        mappo.make_train_config("default", **{"env.layout_family": "boulders"})
    with pytest.raises(ValueError, match="layout_family must be one of dense, boulders"):
        mappo.make_train_config("default", **{"env.arena_size": 20, "env.layout_family": "maze"})
    with pytest.raises(ValueError, match="only applies to layout_set='dev'"):
        mappo.make_train_config("default", **{"env.layout_seed": 5})
    with pytest.raises(ValueError, match="stay below the evaluation seeds"):  # caught with the config, before a run starts
        mappo.make_train_config("default", **{"env.arena_size": 15, "env.n_layouts": 2, "env.layout_seed": layout.EVAL_SEED_OFFSET - 1})
    from pgf_mjx.sim.config import arena_config

    assert arena_config(15, 2, layout_set="dev", layout_seed=layout.EVAL_SEED_OFFSET - 2).layout_seed == layout.EVAL_SEED_OFFSET - 2
    with pytest.raises(ValueError, match="stay below the evaluation seeds"):
        arena_config(15, 2, layout_set="dev", layout_seed=layout.EVAL_SEED_OFFSET - 1)
    with pytest.raises(ValueError, match="only applies to layout_set='dev'"):
        arena_config(15, 2, layout_seed=5)  # the evaluation bank has no seed to move
    with pytest.raises(ValueError, match="only applies to layout_set='dev'"):
        arena_config(10, layout_seed=5)


@pytest.fixture(scope="module")
def smoke_runs(tmp_path_factory):
    """The smoke preset run through, and the same run stopped at a checkpoint and resumed."""
    cfg = mappo.make_train_config("smoke", stage_steps=(1024, 1024, 1024, 1024, 1024), advance_success=None)
    full = tmp_path_factory.mktemp("full")
    part = tmp_path_factory.mktemp("part")
    quiet = lambda s: None  # noqa: E731
    trainer = mappo.Trainer(FastEnv(), cfg)
    s_full = mappo.train(trainer.env, cfg, full, trainer=trainer, progress=quiet)
    s_part = mappo.train(trainer.env, cfg, part, trainer=trainer, max_updates=40, progress=quiet)
    s_resumed = mappo.train(trainer.env, cfg, part, resume=True, trainer=trainer, progress=quiet)
    return cfg, full, part, (s_full, s_part, s_resumed), trainer


def test_init_policy_starts_from_a_saved_policy(smoke_runs):
    cfg, full, *_ = smoke_runs
    saved = checkpoint.load_policy(full)
    trainer = mappo.Trainer(FastEnv(), dataclasses.replace(cfg, init_policy=str(full)))
    ts = trainer.init(jax.random.PRNGKey(5))
    for a, b in zip(jax.tree.leaves(ts.params), jax.tree.leaves(saved.params)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    np.testing.assert_allclose(np.asarray(ts.normalizer.mean), np.asarray(saved.mean))
    np.testing.assert_allclose(np.asarray(ts.normalizer.std), np.asarray(saved.std), rtol=1e-6)
    with pytest.raises(ValueError, match="hidden is 32 there and 16 here"):
        mappo.Trainer(FastEnv(), dataclasses.replace(cfg, init_policy=str(full), hidden=16))
    with pytest.raises(FileNotFoundError, match="no policy in"):
        mappo.Trainer(FastEnv(), dataclasses.replace(cfg, init_policy=str(full / "nowhere")))


def test_init_policy_must_fit_the_method():
    committed = os.path.join(os.path.dirname(__file__), "..", "checkpoints", "pgf_mappo")
    with pytest.raises(ValueError, match="guidance is astar there and euclidean here"):
        mappo.Trainer(*mappo.make_training("table1", {"layer.map_odds_hit": 2}, method="euclidean", init_policy=committed))
    # the map kind is not the method: a policy trained on sticky maps fine-tunes onto log-odds maps
    policy = checkpoint.load_policy(committed)
    assert "map_odds_hit" not in policy.info["config"]  # saved before the switch existed: trained sticky
    assert policy.pgf_switches == {k: getattr(mappo.make_training("table1", method="pgf_mappo")[0].cfg, k)
                                   for k in mappo.PGF_SWITCHES}
    trainer = mappo.Trainer(*mappo.make_training("table1", {"layer.map_odds_hit": 2}, method="pgf_mappo", init_policy=committed))
    assert trainer.env.cfg.map_odds_hit == 2 and trainer.start is not None
    # likewise the line-of-sight shortcut of the guidance (the policy's inputs are the same slots)
    trainer = mappo.Trainer(*mappo.make_training("table1", {"layer.line_of_sight": True}, method="pgf_mappo",
                                                 init_policy=committed))
    assert trainer.env.cfg.line_of_sight and policy.pgf_switches["line_of_sight"] is False and trainer.start is not None
    # and the allocator whose sub-goals it follows
    trainer = mappo.Trainer(*mappo.make_training("table1", {"layer.allocator": "greedy"}, method="pgf_mappo",
                                                 init_policy=committed))
    assert trainer.env.cfg.allocator == "greedy" and policy.pgf_switches["allocator"] == "dfa"


def _rows(run_dir):
    import csv

    with open(run_dir / "metrics.csv") as f:
        return list(csv.DictReader(f))


def test_training_runs_the_curriculum_and_learns(smoke_runs):
    cfg, full, _, (summary, _, _), _ = smoke_runs
    assert summary["finished"] and summary["stage"] == 5
    assert summary["env_steps"] == cfg.total_env_steps
    rows = _rows(full)
    stages = [int(r["stage"]) for r in rows]
    assert stages == sorted(stages) and set(stages) == {0, 1, 2, 3, 4}
    # FastEnv rewards closing in on the target (at most ~1.1 per step; a random policy gets ~0)
    approach = np.array([float(r["reward/approach"]) for r in rows])
    assert approach[:8].mean() < 0.2 and approach[-8:].mean() > 0.4, (approach[:8].mean(), approach[-8:].mean())
    for name in ("metrics.csv", "summary.json", "policy.msgpack", "policy.json", "resume/meta.json"):
        assert (full / name).exists(), name
    assert list((full / "tb").iterdir())  # TensorBoard event file
    assert json.loads((full / "summary.json").read_text())["stages"][0]["stage"] == 1


def test_resume_reproduces_the_uninterrupted_run(smoke_runs):
    cfg, full, part, (s_full, s_part, s_resumed), trainer = smoke_runs
    assert not s_part["finished"] and s_part["updates"] == 40
    assert s_resumed["finished"] and s_resumed["updates"] == s_full["updates"]
    template = trainer.init(jax.random.PRNGKey(cfg.seed))
    a, _ = checkpoint.load_resume(full, template, cfg)
    b, _ = checkpoint.load_resume(part, template, cfg)
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    keys = ("update", "stage", "loss/total", "episode_return", "capture_rate")
    assert [[r[k] for k in keys] for r in _rows(full)] == [[r[k] for k in keys] for r in _rows(part)]


def test_checkpoint_errors(smoke_runs, tmp_path):
    cfg, full, _, _, trainer = smoke_runs
    template = trainer.init(jax.random.PRNGKey(0))
    with pytest.raises(FileNotFoundError, match="start without --resume"):
        checkpoint.load_resume(tmp_path, template, cfg)
    with pytest.raises(ValueError, match="different config"):
        checkpoint.load_resume(full, template, mappo.make_train_config("smoke", learning_rate=1e-2))
    with pytest.raises(FileNotFoundError, match="policy.msgpack"):
        checkpoint.load_policy(tmp_path)
    mismatched = tmp_path / "mismatched"
    mismatched.mkdir()
    shutil.copy(full / "policy.msgpack", mismatched / "policy.msgpack")
    info = json.loads((full / "policy.json").read_text())
    (mismatched / "policy.json").write_text(json.dumps({**info, "hidden": 2 * info["hidden"]}))
    with pytest.raises(ValueError, match="does not match its policy.json"):
        checkpoint.load_policy(mismatched)
    import dataclasses

    # extending the budgets of the stage in progress and later ones is allowed, not the past
    longer = dataclasses.replace(cfg, stage_steps=cfg.stage_steps[:4] + (4 * cfg.stage_steps[4],))
    ts, meta = checkpoint.load_resume(full, template, longer)
    assert meta["stage"] == 4 and int(ts.update) == meta["update"]
    with pytest.raises(ValueError, match="stage_steps"):
        checkpoint.load_resume(full, template, dataclasses.replace(cfg, stage_steps=(2048,) + cfg.stage_steps[1:]))
    # a run written before a config field existed resumes when the field is at its default, not otherwise
    older = tmp_path / "older"
    shutil.copytree(full / "resume", older / "resume")
    meta_path = older / "resume" / "meta.json"
    saved = json.loads(meta_path.read_text())
    assert saved["config"]["rnd_steps"] == mappo.TrainConfig.rnd_steps and cfg.learning_rate != mappo.TrainConfig.learning_rate
    del saved["config"]["rnd_steps"]
    meta_path.write_text(json.dumps(saved))
    assert checkpoint.load_resume(older, template, cfg)[1]["update"] == meta["update"]
    del saved["config"]["learning_rate"]  # missing, so the default 3e-4, which this run did not use
    meta_path.write_text(json.dumps(saved))
    with pytest.raises(ValueError, match="'learning_rate': \\(0.0003"):
        checkpoint.load_resume(older, template, cfg)
    broken = tmp_path / "broken"
    shutil.copytree(full / "resume", broken / "resume")
    part = broken / "resume" / "state.msgpack.00"
    part.write_bytes(part.read_bytes()[:-1] + b"\0")
    with pytest.raises(ValueError, match="corrupt"):
        checkpoint.load_resume(broken, template, cfg)


def test_resume_refuses_another_env(smoke_runs, tmp_path):
    cfg, _, part, _, trainer = smoke_runs
    run = tmp_path / "run"
    shutil.copytree(part, run)
    with pytest.raises(ValueError, match=r"written for another env \(its \['env_config'\] differ\)"):
        mappo.train(FastEnv(speed=0.05), cfg, run, resume=True, progress=lambda s: None)


def test_policy_loader_is_deterministic_and_matches_training_params(smoke_runs):
    cfg, full, _, _, trainer = smoke_runs
    policy = checkpoint.load_policy(full)
    env = FastEnv()
    state = env.reset(jax.random.PRNGKey(5))
    h = policy.init(env.n_pursuers)
    step = jax.jit(policy.step)
    h1, a1 = step(h, state.obs)
    h2, a2 = step(h, state.obs)
    np.testing.assert_array_equal(a1, a2)
    assert a1.shape == (env.n_pursuers, 2) and np.all(np.abs(a1) <= 1.0)
    # the same mean action as the trained parameters give
    ts, _ = checkpoint.load_resume(full, trainer.init(jax.random.PRNGKey(0)), cfg)
    nets = networks.make_networks(env.observation_size, hidden=cfg.hidden)
    from brax.training.acme import running_statistics

    _, logits, _ = nets.apply(ts.params, h, running_statistics.normalize(state.obs, ts.normalizer))
    np.testing.assert_allclose(a1, np.tanh(np.asarray(logits[:, :2])), atol=1e-6)
    with pytest.raises(ValueError, match="observations of size"):
        policy.step(h, jp.zeros((3, 5)))
    # with a clip, observations far outside the training statistics saturate
    assert policy.obs_clip == cfg.obs_clip is None
    far, farther = state.obs.at[:, 0].set(1e3), state.obs.at[:, 0].set(1e4)
    clipped = checkpoint.load_policy(full, obs_clip=5.0)
    np.testing.assert_array_equal(clipped.step(h, far)[1], clipped.step(h, farther)[1])
    assert not np.allclose(policy.step(h, far)[1], policy.step(h, farther)[1])


def test_policy_controller_in_the_shared_rollout_equals_a_python_loop(smoke_runs):
    """The one rollout (`pgf_mjx.sim.rollout`) with a trained policy's controller steps exactly as a
    Python loop of `Policy.step` does, holding the hidden state of an env that has ended."""
    from pgf_mjx.sim.rollout import rollout

    _, full, _, _, _ = smoke_runs
    policy = checkpoint.load_policy(full)
    env, b = FastEnv(), 4
    n = env.n_pursuers
    s0 = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(7), b))
    last, hidden, obs = jax.jit(lambda s: rollout(jax.vmap(env.step), policy.controller(n), s, 30, policy.init(b * n),
                                                  lambda s, a, nxt: s.obs, freeze=False))(s0)
    ref, h, done_seen = s0, policy.init(b * n), False
    for t in range(30):
        np.testing.assert_allclose(obs[t], ref.obs, atol=1e-6)
        h2, action = policy.step(h, mappo.batchify(ref.obs))
        h = jp.where(mappo.per_agent(ref.done, n)[:, None], h, h2)
        done_seen |= bool(np.any(ref.done))
        ref = jax.vmap(env.step)(ref, mappo.unbatchify(action, n))
    np.testing.assert_allclose(hidden, h, atol=1e-6)
    np.testing.assert_allclose(last.pos, ref.pos, atol=1e-6)
    assert done_seen and not np.allclose(np.asarray(h), 0.0)  # episodes ended on the way (FastEnv: T_max 24)
    with pytest.raises(ValueError, match="observations"):
        policy.step(h, jp.zeros((3, 5)))


def test_stage_reaches_the_env(smoke_runs):
    trainer = smoke_runs[-1]
    ts = jax.device_put(trainer.init(jax.random.PRNGKey(0)).replace(stage=jp.int32(3)), trainer.replicated)
    carry = trainer.reset(jax.random.PRNGKey(1), jp.int32(0))
    ts, carry, _ = trainer.step(ts, carry)
    assert np.all(np.asarray(carry.env_state.stage) == 3)


_TWO_DEVICES = textwrap.dedent(
    r"""
    import os
    os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=2 --xla_cpu_enable_concurrency_optimized_scheduler=false --xla_backend_optimization_level=0"
    import json, re, jax, numpy as np
    from pgf_mjx.learn import mappo
    from pgf_mjx.learn.fast_env import FastEnv
    assert len(jax.devices()) == 2, jax.devices()
    cfg = mappo.make_train_config("smoke", num_envs=4, num_minibatches=2)
    out = {}
    for n in (1, 2):
        tr = mappo.Trainer(FastEnv(), cfg, mappo.make_mesh(n))
        ts = tr.init(jax.random.PRNGKey(0))
        carry = tr.reset(tr.segment_key(0), ts.stage)
        step = tr.step.lower(ts, carry).compile()
        hlo = step.as_text()
        losses = []
        for _ in range(3):
            ts, carry, m = step(ts, carry)
            losses.append(float(m["loss/total"]))
        # the GRU's matmuls in the loss run on this device's share of a minibatch (6 / n sequences)
        per_device = sorted(set(int(r) for r in re.findall(r"f32\[(\d+),32\]\{1,0\} dot\(", hlo)))
        out[n] = {"losses": losses, "shards": len(carry.hidden.sharding.device_set), "dot_rows": per_device,
                  "param": float(np.asarray(jax.tree.leaves(ts.params)[0]).sum())}
    # the PGF env's step and reset on 2 devices: each device solves the distance fields of its own
    # 2 envs x 3 agents (6 grids of 40 x 40), never the global 12 (no compaction across the sharded batch)
    import jax.numpy as jp
    from pgf_mjx.eval import rule_eval
    pe = rule_eval.make_envs(10, 1, {})
    keys = jax.random.split(jax.random.PRNGKey(0), 4)
    es = jax.eval_shape(jax.vmap(lambda k: pe.reset(k, jp.int32(4))), keys)
    act = jax.ShapeDtypeStruct((4, pe.n_pursuers, pe.action_size), jp.float32)
    count = lambda txt: {g: len(re.findall(r"\[" + g + r",40,40\]", txt)) for g in ("12", "6")}
    mesh = mappo.make_mesh(2)  # (traced only: one device would show the 12 grids, ~10 s more to trace on 2 cores)
    out[2]["grids"] = count(str(jax.make_jaxpr(mappo.sharded_env_step(pe, mesh))(es, act)))
    out[2]["reset_grids"] = count(str(jax.make_jaxpr(mappo.sharded_env_reset(pe, mesh))(keys, jp.int32(4))))
    # the sharded reset gives the plain vmap's states
    ref = jax.jit(jax.vmap(lambda k: pe.reset(k, jp.int32(4))))(keys)
    got = jax.jit(mappo.sharded_env_reset(pe, mappo.make_mesh(2)))(keys, jp.int32(4))
    leaves = list(zip(jax.tree.leaves(ref), jax.tree.leaves(got)))
    out["reset_leaves"] = len(leaves)
    out["reset_mismatch"] = [i for i, (a, b) in enumerate(leaves)
                             if not np.array_equal(np.asarray(a), np.asarray(b), equal_nan=np.asarray(a).dtype.kind == "f")]
    print(json.dumps(out))
    """
)


def test_two_cpu_devices_match_one():
    env = dict(os.environ)
    env.pop("XLA_FLAGS", None)
    res = subprocess.run([sys.executable, "-c", _TWO_DEVICES], capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["1"]["shards"] == 1 and out["2"]["shards"] == 2
    assert 3 in out["2"]["dot_rows"] and 3 not in out["1"]["dot_rows"], out  # SGD split over the 2 devices
    np.testing.assert_allclose(out["2"]["losses"], out["1"]["losses"], rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(out["2"]["param"], out["1"]["param"], rtol=1e-4)
    assert out["2"]["grids"]["6"] > 0 and out["2"]["grids"]["12"] == 0, out["2"]["grids"]
    assert out["2"]["reset_grids"]["6"] > 0 and out["2"]["reset_grids"]["12"] == 0, out["2"]["reset_grids"]
    assert out["reset_leaves"] > 10 and out["reset_mismatch"] == [], out["reset_mismatch"]


def test_one_update_on_the_pgf_env():
    """The trainer on the real env: 53-dim observations, scaled actions, the curriculum stage and
    the named reward terms reach the metrics, finite losses, parameters move."""
    env, cfg = mappo.make_training("default", num_envs=2, unroll_length=3, num_minibatches=2, num_epochs=1,
                                   hidden=16, first_stage=2, checkpoint_every=200)
    trainer = mappo.Trainer(env, cfg)
    assert trainer.env.observation_size == 53 and trainer.env.action_scale == (0.6, 0.4)
    ts = trainer.init(jax.random.PRNGKey(0))
    carry = trainer.reset(trainer.segment_key(0), ts.stage)
    before = jax.tree.map(np.asarray, ts.params)
    ts, carry, metrics = trainer.step(ts, carry)
    assert np.all(np.asarray(carry.env_state.stage) == 2)
    np.testing.assert_allclose(np.asarray(carry.env_state.env.params.r_fov), 1.5)  # stage 3's R_fov
    for name in ("time", "capture", "collision", "static", "potential", "align", "explore"):
        assert f"reward/{name}" in metrics
    assert float(metrics["reward/time"]) == pytest.approx(-0.5)
    m = mappo.scalars(metrics)
    assert all(np.isfinite(m[k]) for k in ("loss/total", "loss/value", "loss/policy", "grad_norm"))
    moved = [not np.array_equal(a, np.asarray(b)) for a, b in zip(jax.tree.leaves(before), jax.tree.leaves(ts.params))]
    assert all(moved)


def test_curriculum_counts_only_episodes_that_can_end_in_the_segment():
    """Episodes count toward the capture rate only if they started >= T_max steps before the
    segment's end: FastEnv with T_max 24 in 32-step segments counts starts 0..8."""
    import functools

    cfg = mappo.make_train_config("smoke", num_envs=4, num_minibatches=2)  # 4 updates x 8 steps
    for radius, episodes, captures in ((2.0, 4 * 9, 4 * 9), (0.0, 4, 0)):
        # radius 2: every episode is captured on its first step (starts 0, 1, ..., 8 count);
        # radius 0: nothing is ever captured, each env's one counted episode is truncated at 24
        env = FastEnv(capture_radius=radius)
        trainer = mappo.Trainer(env, cfg)
        ts = trainer.init(jax.random.PRNGKey(0))
        carry = trainer.reset(trainer.segment_key(0), ts.stage)
        roll = jax.jit(functools.partial(mappo.rollout, env, trainer.nets, cfg, ts.params, ts.normalizer))
        counted = np.zeros(2)
        for u in range(cfg.checkpoint_every):  # one segment of unrolls (the counting lives in `rollout`)
            carry, _, m = roll(carry, jax.random.PRNGKey(u))
            counted += [float(m["counted_episodes"]), float(m["counted_captures"])]
        assert counted.tolist() == [episodes, captures], (radius, counted)
