"""Random Network Distillation: novelty falls on repeated states and stays high on new ones, and
the trainer adds it as an intrinsic reward."""

import jax
import jax.numpy as jp
import numpy as np

from pgf_mjx.learn import mappo
from pgf_mjx.learn.fast_env import FastEnv
from pgf_mjx.learn.rnd import RND


def test_predictor_error_falls_on_repeated_states_and_stays_high_on_novel_ones():
    rnd = RND(obs_size=10, learning_rate=1e-3)
    state = rnd.init(jax.random.PRNGKey(0))
    seen = jax.random.normal(jax.random.PRNGKey(1), (64, 10))
    novel = jax.random.normal(jax.random.PRNGKey(2), (64, 10)) + 3.0  # another region of obs space
    update = jax.jit(lambda s, o: rnd.update(s, o, steps=10))
    before = float(rnd.error(state, seen).mean())
    for _ in range(30):
        state, _ = update(state, seen)
    after_seen = float(rnd.error(state, seen).mean())
    after_novel = float(rnd.error(state, novel).mean())
    assert after_seen < 0.01 * before
    assert after_novel > 100 * after_seen
    state, reward = rnd.intrinsic_reward(state, jp.stack([seen, novel]), jp.zeros((2, 64), bool).at[1, :8].set(True))
    reward = np.asarray(reward)
    assert np.all(reward[1, :8] == 0)  # steps that ended an episode get none
    assert reward[1, 8:].mean() > 100 * reward[0].mean() and np.all(reward >= 0)


def test_trainer_adds_the_intrinsic_reward():
    cfg = mappo.make_train_config("smoke", rnd_coef=0.5)
    trainer = mappo.Trainer(FastEnv(), cfg)
    ts = trainer.init(jax.random.PRNGKey(0))
    assert ts.rnd is not None
    carry = trainer.reset(trainer.segment_key(0), ts.stage)
    before = jax.tree.map(np.asarray, ts.rnd.params)
    for _ in range(2):
        ts, carry, metrics = trainer.step(ts, carry)
    assert float(metrics["reward/intrinsic"]) > 0 and np.isfinite(float(metrics["rnd/loss"]))
    assert not all(np.array_equal(a, np.asarray(b)) for a, b in zip(jax.tree.leaves(before), jax.tree.leaves(ts.rnd.params)))
    assert mappo.make_train_config("smoke").rnd_coef == 0 and trainer.init(jax.random.PRNGKey(0)).rnd is not None
