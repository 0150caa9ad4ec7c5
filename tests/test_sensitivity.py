"""The heading-nudge sensitivity run: nudges, pairing with the un-nudged starts, CLI errors."""

from __future__ import annotations

import jax.numpy as jp
import numpy as np
import pytest

from pgf_mjx import evaluate, sensitivity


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
    (["--size", "10", "--family", "boulders", "--nudge", "1e-6", "--out", "x"], "boulders"),
    (["--method", "pgf_mappo", "--checkpoints", "/nonexistent", "--nudge", "1e-6", "--out", "x"], "/nonexistent"),
    (["--nudge", "1e-6"], "--out"),
])
def test_bad_arguments_are_clear_errors(argv, says, monkeypatch, capsys):
    monkeypatch.setattr(sensitivity, "nudged_runs", lambda *a, **k: pytest.fail("ran despite bad arguments"))
    with pytest.raises(SystemExit):
        sensitivity.main(argv)
    assert says in capsys.readouterr().err
