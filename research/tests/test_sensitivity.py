"""The heading-nudge sensitivity run: nudges, pairing with the un-nudged starts, CLI errors."""

from __future__ import annotations

import dataclasses
import jax.numpy as jp
import numpy as np
import pytest

from pgf_mjx.eval import evaluate
from research import sensitivity


def test_nudge_turns_only_the_headings():
    pose = jp.asarray(np.random.default_rng(0).uniform(-3, 3, (5, 4, 3)), jp.float32)
    got = np.asarray(sensitivity.nudge_headings(pose, 1e-3))
    np.testing.assert_array_equal(got[..., :2], np.asarray(pose)[..., :2])
    np.testing.assert_allclose(got[..., 2] - np.asarray(pose)[..., 2], 1e-3, atol=1e-6)
    assert got.dtype == np.float32


def test_pair_counts_on_hand_made_outcomes():
    a = [True, True, False, False, True, True, True]
    b = [True, False, True, False, False, False, False]
    got = evaluate.pair_counts(a, b)
    assert got == {"episodes": 7, "both": 1, "only_reference": 4, "only_method": 1, "neither": 1,
                   "mcnemar_p": evaluate.mcnemar_p(4, 1)}
    with pytest.raises(ValueError, match="same episodes"):
        evaluate.pair_counts(a, b[:-1])


def test_nudged_runs_pair_each_nudge_with_the_unnudged_run_and_restore_the_starts():
    """A real PID rollout (10x10, 3 episodes, 24 steps): the un-nudged row repeats `evaluate`'s
    outcomes on the same starts, a nudged row has other starts, and the evaluator keeps its own."""
    ev = evaluate.Evaluator(10, 3, 4, 24, seed=3)
    pose, starts = np.asarray(ev.pose), ev.starts
    rows = sensitivity.nudged_runs(ev, ({}, None), [1e-6, 0.0, 0.5])
    assert [r["nudge_rad"] for r in rows] == [0.0, 1e-6, 0.5]  # 0 first, once
    np.testing.assert_array_equal(np.asarray(ev.pose), pose)
    assert ev.starts == starts == rows[0]["starts"]
    assert len({r["starts"] for r in rows}) == 3
    _, records = evaluate.evaluate(["pid"], sizes=[10], episodes=3, layouts=4, steps=24, seed=3)
    captured = [r["captured"] for r in records]
    assert rows[0]["sr"] == pytest.approx(np.mean(captured))
    assert rows[0]["paired_with_unnudged"] == evaluate.pair_counts(captured, captured)
    for r in rows:
        p = r["paired_with_unnudged"]
        assert p["episodes"] == 3 and p["both"] + p["only_method"] == round(3 * r["sr"])
    md = sensitivity.markdown(rows, "title")
    assert f"Over the 3 runs: SR {100 * sensitivity.spread(rows)['sr_mean']:.1f}% on average" in md
    assert "Over the" not in sensitivity.markdown(rows[:2], "title")  # two runs: no spread line


def test_nudged_runs_restore_the_starts_when_a_run_fails():
    class Failing:
        pose = jp.zeros((2, 4, 3))
        starts = "x"

        def run(self, switches, policy):
            raise RuntimeError("device lost")

    ev = Failing()
    with pytest.raises(RuntimeError, match="device lost"):
        sensitivity.nudged_runs(ev, ({}, None), [1e-3])
    np.testing.assert_array_equal(np.asarray(ev.pose), 0.0)


@pytest.mark.parametrize("argv, says", [
    (["--nudge", "nan", "--out", "x"], "small heading turns"),
    (["--nudge", "4", "--out", "x"], "small heading turns"),
    (["--method", "all", "--nudge", "1e-6", "--out", "x"], "one method"),
    (["--method", "pgf", "--nudge", "1e-6", "--out", "x"], "unknown method"),
    (["--size", "10", "--family", "boulders", "--nudge", "1e-6", "--out", "x"], "use --size 15 or 20"),
    (["--method", "pgf_mappo", "--checkpoints", "/nonexistent", "--nudge", "1e-6", "--out", "x"], "/nonexistent"),
    (["--nudge", "1e-6"], "--out"),
    (["--nudge", "1e-3", "-1e-3", "--out", "x"], "write negative --nudge turns as decimals (e.g. -0.001)"),
    (["--nudge", "1e-3", "--bogus", "--out", "x"], "unrecognized arguments: --bogus"),
])
def test_bad_arguments_are_clear_errors(argv, says, monkeypatch, capsys):
    monkeypatch.setattr(sensitivity, "nudged_runs", lambda *a, **k: pytest.fail("ran despite bad arguments"))
    with pytest.raises(SystemExit):
        sensitivity.main(argv)
    assert says in capsys.readouterr().err


def test_round_to_tf32_keeps_ten_mantissa_bits_rounding_to_nearest():
    x = np.array([1.0, 1.0 + 2**-10, 1.0 + 2**-11 + 2**-13, 1.0 + 2**-12, -3.0e-5 * (1 + 2**-20), 7.0], np.float32)
    got = np.asarray(sensitivity.round_to_tf32(jp.asarray(x)))
    want = [1.0, 1.0 + 2**-10, 1.0 + 2**-10, 1.0, -3.0e-5, 7.0]  # 2^-11 + 2^-13 > half a step: up; 2^-12: down
    np.testing.assert_allclose(got, np.float32(want), rtol=2**-11)
    np.testing.assert_array_equal(got[[0, 1, 2, 3, 5]], np.float32([1.0, 1.0 + 2**-10, 1.0 + 2**-10, 1.0, 7.0]))
    bits = got.view(np.uint32)
    assert np.all(bits & 0x1FFF == 0)  # the 13 dropped mantissa bits are zero
    ints = jp.arange(3)
    assert sensitivity.round_to_tf32(ints) is ints  # other dtypes untouched


def _product(m: int, k: int, n: int, fn):
    """fn(a, b)[0, 0] for a (m, k) of 1 + 2^-12 (11 mantissa bits) and b (k, n) the identity's
    first columns: exactly 1 + 2^-12 at full precision, 1.0 with TF32 inputs. Each call of the
    test uses shapes no other test traces, so no cached trace of another precision is reused."""
    a = jp.full((m, k), 1.0 + 2**-12, jp.float32)
    b = jp.eye(k, n, dtype=jp.float32)
    return float(fn(a, b)[0, 0])


@pytest.mark.parametrize("scope, rounded", [
    ("physics", (True, False, False)), ("rays", (False, True, False)), ("other", (False, True, True)), ("all", (True, True, True)),
])
def test_tf32_scope_splits_the_physics_the_rays_and_the_rest(scope, rounded, monkeypatch):
    """Which products a scope rounds: inside `physics.integrate`, inside `PursuitEnv.sense`, and
    elsewhere (stand-ins that are one product each)."""
    from pgf_mjx.sim import physics
    from pgf_mjx.sim.env import PursuitEnv

    exact = float(np.float32(1.0 + 2**-12))
    monkeypatch.setattr(physics, "integrate", lambda a, b: jp.dot(a, b))
    monkeypatch.setattr(PursuitEnv, "sense", lambda self, a, b: jp.dot(a, b))
    m = {"physics": 43, "rays": 59, "other": 47, "all": 53}[scope]  # shapes of this case only
    fns = (lambda a, b: physics.integrate(a, b), lambda a, b: PursuitEnv.sense(None, a, b), jp.dot)  # looked up at call
    with sensitivity.tf32_dots(clear_caches=False, scope=scope):
        got = tuple(_product(m, 3, 3, fn) == 1.0 for fn in fns)  # one shape: the traces must not be shared
    assert got == rounded
    assert _product(m, 9, 3, fns[0]) == exact and _product(m, 11, 3, fns[1]) == exact  # restored
    with pytest.raises(ValueError, match="scope must be one of"):
        with sensitivity.tf32_dots(clear_caches=False, scope="solver"):
            pass


def test_tf32_dots_rounds_products_inside_the_block_only():
    import jax

    exact = float(np.float32(1.0 + 2**-12))
    assert _product(7, 9, 5, jp.dot) == exact
    with sensitivity.tf32_dots(clear_caches=False):
        assert _product(13, 17, 11, jp.dot) == 1.0
        assert _product(13, 19, 11, jax.jit(lambda x, y: x @ y)) == 1.0
        with pytest.raises(RuntimeError, match="already active"):
            with sensitivity.tf32_dots(clear_caches=False):
                pass
    assert _product(19, 23, 29, jax.jit(lambda x, y: jp.dot(x, y))) == exact
    with pytest.raises(ValueError):
        with sensitivity.tf32_dots(clear_caches=False):
            raise ValueError("inside")
    assert _product(31, 37, 41, jp.dot) == exact  # restored after an error too


@pytest.mark.parametrize("scope", ["evader_rays", "pursuer_rays", "fov_rays", "lidar_rays"])
def test_tf32_evader_and_pursuer_rays_split_the_sensors(scope, monkeypatch):
    """`sense` is traced rounded and exact; the evader's fields come from one, the pursuers' from the
    other (a stand-in `sense` whose every field is one product)."""
    from pgf_mjx.sim.env import PursuitEnv, Sensors

    fields = [f.name for f in dataclasses.fields(Sensors)]
    monkeypatch.setattr(PursuitEnv, "sense", lambda self, a, b: Sensors(**{f: jp.dot(a, b)[0, 0] for f in fields}))
    m = {"evader_rays": 61, "pursuer_rays": 67, "fov_rays": 71, "lidar_rays": 73}[scope]
    with sensitivity.tf32_dots(clear_caches=False, scope=scope):
        a = jp.full((m, 3), 1.0 + 2**-12, jp.float32)
        got = PursuitEnv.sense(None, a, jp.eye(3, 3, dtype=jp.float32))
        other = float(_product(m, 5, 3, jp.dot))
    rounded = {f for f in fields if float(getattr(got, f)) == 1.0}
    evader = set(sensitivity.EVADER_SENSORS)
    want = {"evader_rays": evader, "pursuer_rays": set(fields) - evader,
            "fov_rays": {"target_los", "target_visible"}, "lidar_rays": {"wall_lidar", "mate_lidar"}}[scope]
    assert rounded == want
    assert other == float(np.float32(1.0 + 2**-12))  # nothing else is rounded


def test_tf32_map_rays_rounds_the_belief_map_rays_only(monkeypatch):
    from pgf_mjx.sim.env import PursuitEnv

    monkeypatch.setattr(PursuitEnv, "static_rays", lambda self, a, b: jp.dot(a, b))
    monkeypatch.setattr(PursuitEnv, "sense", lambda self, a, b: jp.dot(a, b))
    with sensitivity.tf32_dots(clear_caches=False, scope="map_rays"):
        got = [_product(79, 3, 3, fn) == 1.0 for fn in (lambda a, b: PursuitEnv.static_rays(None, a, b),
                                                          lambda a, b: PursuitEnv.sense(None, a, b), jp.dot)]
    assert got == [True, False, False]


def test_spread_of_hand_made_runs():
    # 4 episodes, 3 runs: SR 0.25, 0.5, 0.75; episode 0 always captured, 3 never, 1 and 2 sometimes
    runs = [[True, False, False, False], [True, True, False, False], [True, True, True, False]]
    rows = [{"sr": sum(c) / 4, "captured": c} for c in runs]
    sp = sensitivity.spread(rows)
    assert sp["runs"] == 3 and sp["episodes"] == 4
    np.testing.assert_allclose([sp["sr_mean"], sp["sr_sd"], sp["binomial_sd"]], [0.5, 0.25, np.sqrt(0.25 / 4)])
    assert (sp["captured_in_every_run"], sp["captured_in_some"], sp["captured_in_none"]) == (1, 2, 1)
    with pytest.raises(ValueError, match="at least 2 runs"):
        sensitivity.spread(rows[:1])
