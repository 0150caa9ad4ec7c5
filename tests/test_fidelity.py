"""MJX's control step against MuJoCo C's `mj_step` on the same data (`pgf_mjx.eval.fidelity`)."""

from __future__ import annotations

import jax
import jax.numpy as jp
import mujoco
import numpy as np
import pytest

from pgf_mjx.eval import fidelity
from pgf_mjx.sim import layout

B, T = 4, 30  # dense_env batch, control steps


@pytest.fixture(scope="module")
def driven(dense_env):
    """Full-throttle, slowly turning robots on 20x20 evaluation layouts: they run into obstacles,
    walls and each other. Host copies of every step's (before, action, after)."""
    env = dense_env.env
    s = dense_env.vreset(jax.random.split(jax.random.PRNGKey(5), B))
    action = jp.broadcast_to(jp.asarray([0.15, env.cfg.max_accel]), (B, env.n_pursuers, 2))
    before, after = [], []
    for _ in range(T):
        nxt = dense_env.vstep(s, action)
        before.append(s)
        after.append(nxt)
        s = nxt
    stack = lambda xs: jax.tree.map(lambda *a: jp.stack(a), *xs)  # noqa: E731
    pairs = fidelity.physics_pairs(env, stack(before), jp.broadcast_to(action, (T, *action.shape)), stack(after))
    return env, pairs


def test_mjx_steps_match_mujoco_c_with_contacts(driven):
    env, pairs = driven
    c_qpos, contact = fidelity.c_reference(env, pairs)
    pos, yaw = fidelity.errors(env, pairs, c_qpos)
    assert pos.shape == contact.shape == (B * T, env.n_pursuers + 1)
    assert contact.sum() >= 10 and not contact.all()  # robot-steps with contacts are in the comparison
    assert pos.max() < 1e-4  # float32 MJX against float64 C, contacts included
    assert yaw.max() < 1e-4
    # and the comparison can fail: one substep short is centimetres off
    short, _ = fidelity.c_reference(env, pairs, n_substeps=env.cfg.n_substeps - 1)
    assert fidelity.errors(env, pairs, short)[0].max() > 1e-2


def test_host_model_has_the_layouts_obstacle_contacts(dense_env):
    """MuJoCo C on `host_model` touches a layout's obstacle where MJX does: a robot placed 3 cm from
    one has a contact with it (compilation built its bounding boxes)."""
    env = dense_env.env
    lay = env.bank.layout(1)
    m = env.host_model(1)
    d = mujoco.MjData(m)
    q = np.asarray(env._robot_qpos)
    c, r = lay.centers[0], lay.radii[0]
    d.qpos[q[0, :2]] = c + np.array([r + layout.ROBOT_RADIUS + 0.03, 0.0])
    mujoco.mj_forward(m, d)
    pairs = {frozenset(int(g) for g in d.contact.geom[k]) for k in range(d.ncon)}
    assert frozenset((int(env.ids.obstacle_geom[0]), int(env.ids.pursuer_geom[0]))) in pairs


def test_summary_and_markdown():
    pos = np.array([[1e-6, 2e-6], [3e-6, 1.0]])
    yaw = np.zeros_like(pos)
    s = fidelity.summary(pos, yaw)
    assert s["robot_steps"] == 4 and s["position_m"]["max"] == 1.0 and s["position_m"]["median"] == pytest.approx(2.5e-6)
    assert fidelity.summary(pos[:0], yaw[:0]) == {"robot_steps": 0}
    text = fidelity.markdown({"all": s, "contact": {"robot_steps": 0}})
    assert "| all | 4 | 2.50e-06 /" in text and "| contact | 0 | - | - |" in text


@pytest.mark.parametrize("argv, message", [
    (["--envs", "0"], "--envs and --steps must be >= 1"),
    (["--family", "boulders", "--size", "10"], "use --size 15 or 20"),
    ([], "--out"),
])
def test_cli_errors(argv, message, capsys, tmp_path):
    with pytest.raises(SystemExit):
        fidelity.main(argv + (["--out", str(tmp_path / "f.json")] if argv else []))
    assert message in capsys.readouterr().err
